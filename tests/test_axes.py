"""Sign conventions of the body angles: ridelab's (the default) and ISO 8855's.

ISO 8855: x forward, y left, z up, rotations right-handed. A rotation theta about +y moves
the point (x, 0, 0) to height -x sin(theta): positive pitch lowers the nose. A rotation phi
about +x moves (0, y, 0) to height +y sin(phi): positive roll raises the left side, lowering
the right. ridelab counts both the other way (the paper's L matrix).
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import ridelab
from ridelab.cli import main
from ridelab.config import load_config
from ridelab.errors import RidelabError
from ridelab.reporting import write_run
from ridelab.simulation import CSV_COLUMNS
from ridelab.vehicles import build_vehicle

EPS = 0.01  # rad, size of the initial rotation


def _corners(car) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of FL FR RL RR in ISO 8855's frame: x forward, y left (m), from the params."""
    p = car.params
    return np.array([p.a, p.a, -p.b, -p.b]), np.array([p.c, -p.d, p.c, -p.d])


def _from_corner_heights(car, heights) -> np.ndarray:
    """Initial state whose body corners stand at ``heights`` (m), wheels at rest at 0."""
    body, *_ = np.linalg.lstsq(car.L, heights, rcond=None)
    x0 = np.zeros(car.n_states)
    x0[: car.n_body] = body
    return x0


@pytest.fixture(scope="module")
def car():
    return build_vehicle(load_config("sun2013"))


def _run(x0):
    flat = {"height_left": 0.0, "height_right": 0.0}
    return ridelab.simulate("sun2013", "passive", "bump", t_end=0.5, road_options=flat, x0=x0)


def test_nose_down_pitch_is_negative_in_ridelab_positive_in_iso(car):
    x, _ = _corners(car)
    # nose down by EPS about the CG: the front corners sink by a EPS, the rear rise by b EPS
    res = _run(_from_corner_heights(car, -x * EPS))
    assert res.columns["s1"][0] < 0 and res.columns["s2"][0] < 0  # front springs compressed
    assert res.columns["theta"][0] == pytest.approx(-EPS, rel=1e-12)
    iso = res.in_axes("iso8855")
    assert iso.axes == "iso8855" and iso.info["axes"] == "iso8855"
    assert iso.columns["theta_iso8855"][0] == pytest.approx(EPS, rel=1e-12)
    for name in ("theta", "theta_dot", "theta_acc", "phi", "phi_dot", "phi_acc"):
        np.testing.assert_array_equal(iso.columns[f"{name}_iso8855"], -res.columns[name])
    for name in ("z", "z_acc", "y1", "s1", "s4", "road3", "f2"):
        np.testing.assert_array_equal(iso.columns[name], res.columns[name])
    np.testing.assert_array_equal(iso.deflection, res.deflection)
    np.testing.assert_array_equal(iso.tyre_deflection, res.tyre_deflection)


def test_left_side_down_roll_is_positive_in_ridelab_negative_in_iso(car):
    _, y = _corners(car)
    # left side down by EPS about the CG's x axis: a corner at y (left +) sinks by y EPS
    res = _run(_from_corner_heights(car, -y * EPS))
    assert res.columns["s1"][0] < 0 and res.columns["s3"][0] < 0  # left springs compressed
    assert res.columns["phi"][0] == pytest.approx(EPS, rel=1e-12)
    assert abs(res.columns["theta"][0]) < 1e-15 and abs(res.columns["z"][0]) < 1e-15
    iso = res.in_axes("iso8855")
    assert iso.columns["phi_iso8855"][0] == pytest.approx(-EPS, rel=1e-12)


def test_iso_vehicle_geometry_is_right_handed(car):
    # height of the body at (x, y) in ISO 8855 (module docstring): z - x theta + y phi
    x, y = _corners(car)
    iso = car.in_axes("iso8855")
    np.testing.assert_array_equal(iso.L, np.column_stack([np.ones(4), -x, y]))
    np.testing.assert_array_equal(iso.corner_x, car.corner_x)  # positions do not change
    # the same car: its matrices are ridelab's in the flipped coordinates
    D = np.diag(np.tile([1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0], 2))
    np.testing.assert_allclose(iso.Ap, D @ car.Ap @ D, rtol=0, atol=0)
    np.testing.assert_array_equal(iso.static_wheel_loads(), car.static_wheel_loads())


def test_round_trip_and_metrics_are_the_same_numbers():
    res = ridelab.simulate("sun2013", "passive", "bump", t_end=2.0)
    iso = res.in_axes("iso8855")
    back = iso.in_axes("ridelab")
    np.testing.assert_array_equal(back.x, res.x)
    np.testing.assert_array_equal(back.x_dot, res.x_dot)
    assert res.in_axes("ridelab") is res
    m, mi = res.metrics, iso.metrics
    assert m["axes"]["convention"] == "ridelab" and mi["axes"]["convention"] == "iso8855"
    assert "nose down" in mi["axes"]["theta"] and "right side down" in mi["axes"]["phi"]
    assert {k: v for k, v in m.items() if k != "axes"} == {
        k: v for k, v in mi.items() if k != "axes"
    }
    with pytest.raises(RidelabError, match="axes must be one of ridelab, iso8855, got 'sae'"):
        res.in_axes("sae")


@pytest.mark.parametrize("model", ["sun2013-half", "sun2013-quarter"])
def test_smaller_cars_flip_what_they_have(model):
    res = ridelab.simulate(model, "passive", "bump", t_end=1.2)
    iso = res.in_axes("iso8855")
    cols = iso.columns
    assert "theta" not in cols and "phi_iso8855" in cols
    assert np.all(cols["phi_iso8855"] == 0)  # no roll in a half or quarter car
    np.testing.assert_array_equal(cols["theta_iso8855"], -res.columns["theta"])


def test_write_run_in_iso_axes(tmp_path):
    res = ridelab.simulate("sun2013", "passive", "bump", t_end=1.5)
    write_run(res, tmp_path / "iso", axes="iso8855")
    write_run(res, tmp_path / "default")
    iso = pd.read_csv(tmp_path / "iso" / "timeseries.csv")
    default = pd.read_csv(tmp_path / "default" / "timeseries.csv")
    assert tuple(default.columns) == CSV_COLUMNS
    assert "theta_iso8855" in iso.columns and "theta" not in iso.columns
    assert "theta_hat" in iso.columns  # the theta1 estimate is not an angle
    np.testing.assert_array_equal(iso["theta_iso8855"], -default["theta"])
    np.testing.assert_array_equal(iso["phi_acc_iso8855"], -default["phi_acc"])
    m_iso = json.loads((tmp_path / "iso" / "metrics.json").read_text())
    m_default = json.loads((tmp_path / "default" / "metrics.json").read_text())
    assert m_iso["axes"]["convention"] == "iso8855"
    assert m_default["axes"]["convention"] == "ridelab"
    assert m_iso["peak"] == m_default["peak"]
    with pytest.raises(RidelabError, match="axes must be one of"):
        write_run(res, tmp_path / "bad", axes="ISO")
    assert not (tmp_path / "bad").exists()


def test_cli_simulate_axes(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["simulate", "--t-end", "1.5", "--axes", "iso8855", "--out", str(out)]
    assert main(argv) == 0
    frame = pd.read_csv(out / "timeseries.csv")
    assert "theta_iso8855" in frame.columns and "theta" not in frame.columns
    assert json.loads((out / "metrics.json").read_text())["axes"]["convention"] == "iso8855"
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--t-end", "1", "--axes", "sae", "--out", str(tmp_path / "x")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'sae'" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()
