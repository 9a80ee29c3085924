"""The validity verdict (valid / caution / invalid, with reasons): each figure recomputed here
from the run's arrays with the model's sign conventions, each level against its threshold."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ridelab
from ridelab.cli import main
from ridelab.config import ValidityParams, load_config
from ridelab.controllers import SampledController
from ridelab.errors import ConfigError
from ridelab.metrics import LEVELS, limit_cycle, run_verdict, worst_level
from ridelab.sensors import SensorNoise

CORNER_RATES = ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"]


def _bump(height: float) -> dict[str, float]:
    return {"start": 0.2, "height_left": height, "height_right": height}


def _codes(res: ridelab.SimResult) -> dict[str, dict]:
    return {r["code"]: r for r in res.metrics["sim"]["reasons"]}


def _loads(res: ridelab.SimResult) -> np.ndarray:
    """Total tyre loads W + k_t (yo - y) (N), written out from the model's coordinates."""
    car = res.vehicle
    y = res.q[:, car.n_body :]
    return car.static_wheel_loads() + np.asarray(car.params.k_t) * (res.road - y)


def test_nominal_runs_are_valid_with_no_reasons():
    res = ridelab.simulate("sun2013", "passive", "bump", t_end=3.0, road_options={"start": 0.2})
    sim = res.metrics["sim"]
    assert (sim["verdict"], sim["reasons"], sim["valid"]) == ("valid", [], True)
    # a 3 s bump run ends on a still road: the limit cycle check ran and found none
    assert sim["limit_cycle"]["assessed"] and not sim["limit_cycle"]["detected"]


def test_linear_tyre_pull_is_caution_when_brief_and_invalid_when_long():
    low = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0, road_options=_bump(0.10))
    pulled = np.any(_loads(low) < 0.0, axis=1)
    reason = _codes(low)["tyre_pull"]
    assert reason["figure"] == pytest.approx(np.mean(pulled))
    assert 0 < reason["figure"] <= 0.05 and reason["threshold"] == 0.05
    assert low.metrics["sim"]["verdict"] == "caution" and low.metrics["sim"]["valid"] is True
    assert "unilateral" in reason["advice"]
    # the threshold is the config's
    strict = ridelab.simulate(
        "sun2013", "passive", "bump", t_end=1.0, road_options=_bump(0.10),
        plant={"validity.tyre_pull_max": 0.01},
    )  # fmt: skip
    assert strict.metrics["sim"]["verdict"] == "invalid"
    assert _codes(strict)["tyre_pull"]["threshold"] == 0.01
    high = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0, road_options=_bump(0.15))
    sim = high.metrics["sim"]
    assert sim["verdict"] == "invalid" and sim["valid"] is False
    # worst first; travel without stops goes through a stop that is not modelled
    assert [r["level"] for r in sim["reasons"]] == sorted(
        (r["level"] for r in sim["reasons"]), key=lambda lv: -LEVELS.index(lv)
    )
    travel = _codes(high)["travel"]
    assert travel["figure"] == pytest.approx(np.max(np.abs(high.q @ high.vehicle.T.T)) / 0.1)
    assert "not modelled" in travel["message"]


def test_unilateral_flight_is_judged_by_its_time_fraction():
    res = ridelab.simulate(
        "sun2013", "passive", "bump", t_end=1.0, road_options=_bump(0.10),
        plant={"vehicle.tyre": "unilateral"},
    )  # fmt: skip
    # in flight the unilateral tyre's load is zero: the linear expression is <= 0
    flying = np.any(_loads(res) <= 0.0, axis=1)
    reason = _codes(res)["flight"]
    assert reason["figure"] == pytest.approx(np.mean(flying)) and reason["figure"] > 0
    assert reason["level"] == ("invalid" if np.mean(flying) > 0.05 else "caution")
    assert "tyre_pull" not in _codes(res)


def test_stop_contact_uses_compression_and_extension_signs():
    """Bump stop: compression, T q <= -bump_stop; rebound stop: extension, T q >= stop."""
    plant = {"vehicle.bump_stop": 0.02, "vehicle.rebound_stop": 0.06}
    res = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0, road_options=_bump(0.05),
                           plant=plant)  # fmt: skip
    defl = res.q @ res.vehicle.T.T
    on = np.any((defl <= -0.02) | (defl >= 0.06), axis=1)
    assert np.any(defl <= -0.02) and not np.any(defl >= 0.06)  # only the bump stop is hit
    reason = _codes(res)["stop_contact"]
    assert reason["figure"] == pytest.approx(np.mean(on))
    assert res.metrics["sim"]["limits"]["stop_contact"]["time_fraction"] == reason["figure"]
    assert "beyond the car's travel" in reason["advice"]
    # the same stops swapped: the rebound stop at 2 cm is not reached by a bump's compression
    swapped = ridelab.simulate(
        "sun2013", "passive", "bump", t_end=1.0, road_options=_bump(0.05),
        plant={"vehicle.bump_stop": 0.06, "vehicle.rebound_stop": 0.02},
    )  # fmt: skip
    d2 = swapped.q @ swapped.vehicle.T.T
    frac = np.mean(np.any((d2 <= -0.06) | (d2 >= 0.02), axis=1))
    assert _codes(swapped).get("stop_contact", {"figure": 0.0})["figure"] == pytest.approx(frac)
    assert frac != pytest.approx(np.mean(on))


def test_spool_at_its_limit_counts_as_valve_saturation():
    res = ridelab.simulate("sun2013", "arc", "bump", t_end=1.0, road_options={"start": 0.2},
                           plant={"actuator.xv_max": 2e-5})  # fmt: skip
    at = np.any(np.abs(res.u) >= 2e-5 * (1 - 1e-12), axis=1)
    reason = _codes(res)["valve_saturation"]
    assert reason["figure"] >= np.mean(at) > 0
    assert reason["level"] == ("invalid" if reason["figure"] > 0.05 else "caution")


def test_force_beyond_ps_a_is_invalid():
    """The ideal force actuator has no valve: a force above Ps A is what no ram could give."""
    res = ridelab.simulate("sun2013", "ideal", "bump", t_end=1.0, road_options={"start": 0.2},
                           plant={"actuator.A": 6e-5})  # fmt: skip
    reason = _codes(res)["force"]
    assert reason["level"] == "invalid"  # Ps A = 300 N, the ideal loop asks for ~470 N
    assert reason["figure"] == pytest.approx(np.max(np.abs(res.f)) / (5e6 * 6e-5))


class _NegativeDamper(SampledController):
    """Pushes the body the way it moves, up to 300 N: a self-excited, saturated oscillation."""

    def step(self, t, y, state):
        return np.clip(3000.0 * y, -300.0, 300.0), state


class _Relay(SampledController):
    def __init__(self, *args, amp=200.0, **kwargs):
        super().__init__(*args, **kwargs)
        self.amp = amp

    def step(self, t, y, state):
        return -self.amp * np.sign(y), state


class _NoisySkyhook(SampledController):
    def __init__(self, *args, gain=2500.0, **kwargs):
        super().__init__(*args, **kwargs)
        self.gain = gain

    def step(self, t, y, state):
        return np.clip(-self.gain * y, -500.0, 500.0), state


@pytest.mark.parametrize(
    ("ctrl", "detected"),
    [
        (_NegativeDamper(rate=1000.0, sensors=CORNER_RATES, n_corners=4), True),
        (_Relay(rate=200.0, sensors=CORNER_RATES, n_corners=4, delay=5e-3), True),
        (_Relay(rate=200.0, sensors=CORNER_RATES, n_corners=4, delay=5e-3, amp=50.0), True),
        # sustained but broadband: the sensor noise drives it, it is not a limit cycle
        (
            _NoisySkyhook(
                rate=1000.0, sensors=CORNER_RATES, n_corners=4, noise=SensorNoise(std=0.01)
            ),
            False,
        ),
        # the bench's sensing on a 200 Hz law: the hold shapes the noise (18 % of the power
        # in the 10 strongest bins, against 48 % for the weakest relay above)
        (
            _NoisySkyhook(
                rate=200.0,
                sensors=CORNER_RATES,
                n_corners=4,
                delay=1e-3,
                noise=SensorNoise(std=1e-3),
                gain=3000.0,
            ),
            False,
        ),
    ],
    ids=["negative-damper", "relay", "weak-relay", "noise-driven", "noise-driven-200Hz"],
)
def test_limit_cycles_on_a_quiet_road_are_invalid(ctrl, detected):
    res = ridelab.simulate("sun2013", ctrl, "bump", t_end=6.0, seed=1)
    lc = res.metrics["sim"]["limit_cycle"]
    assert lc["assessed"] and lc["detected"] is detected
    assert lc["rms"] > 0.01  # all move above the floor: the periodicity test decides
    if detected:
        assert res.metrics["sim"]["verdict"] == "invalid"
        assert _codes(res)["limit_cycle"]["threshold"] == 0.01


def test_limit_cycle_not_assessed_while_the_road_moves():
    res = ridelab.simulate("sun2013", "passive", "random", t_end=3.0,
                           road_options={"road_class": "A", "seed": 1})  # fmt: skip
    lc = limit_cycle(res, window=2.0, floor=0.01)
    assert not lc["assessed"] and "road still moves" in lc["why"]
    short = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0)
    assert not limit_cycle(short, window=2.0, floor=0.01)["assessed"]


def test_unstable_run_kept_is_invalid_with_its_eigenvalue(sun2013, design):
    res = ridelab.simulate(sun2013, "arc", "bump", t_end=1.0, design=design,
                           plant={"actuator.A": 0.006 * 0.92}, allow_unstable=True)  # fmt: skip
    reason = _codes(res)["unstable"]
    assert reason["level"] == "invalid" and reason["figure"] > 0
    assert reason["figure"] == res.metrics["sim"]["stability"]["start"]["max_real"]


def test_verdict_thresholds_are_validated_config():
    with pytest.raises(ConfigError, match=r"validity\.flight_max must lie in \[0, 1\]"):
        ValidityParams(flight_max=2.0)
    with pytest.raises(ConfigError, match=r"validity\.limit_cycle_window must be > 0"):
        load_config("sun2013", {"validity.limit_cycle_window": 0.0})
    assert worst_level(["caution", "invalid", "valid"]) == "invalid"


def test_cli_prints_the_verdict_and_json_carries_it(capsys):
    argv = ["simulate", "--controller", "passive", "--t-end", "2", "--json", "--road",
            "random", "--road-class", "D", "--road-method", "harmonic", "--seed", "1"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr()
    sim = json.loads(out.out)["sim"]
    assert sim["verdict"] == "invalid" and sim["reasons"][0]["code"] == "tyre_pull"
    assert "this run is INVALID" in out.err and "use a unilateral tyre" in out.err
    assert main([*argv[:-2], "--seed", "1", "--road-class", "A"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_run_verdict_recomputes_what_metrics_json_holds():
    res = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0, road_options=_bump(0.1))
    v = run_verdict(res)
    assert v["level"] == res.metrics["sim"]["verdict"]
    assert v["reasons"] == res.metrics["sim"]["reasons"]
