"""A loop prepared once (``ridelab.prepare``) and the solvers as objects.

What is checked: a prepared loop gives exactly the runs and analyses of the arguments it
was prepared from (the same arithmetic, so equality to the bit), the closed loop is built
once for every run of it (counted), and arguments that contradict it are refused.
"""

from __future__ import annotations

import numpy as np
import pytest

import ridelab
from ridelab.analysis import frequency_response, random_road_rms, stability_margins
from ridelab.errors import SimulationError
from ridelab.simulation import Fast, PreparedLoop, Scipy, prepare
from ridelab.simulation import _linear as linear_module
from ridelab.simulation._stability import loop_stability

COLUMNS = ("x", "f", "u", "fa", "theta_hat", "x_dot")


def _same(a, b):
    for k in COLUMNS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


@pytest.mark.parametrize("controller", ["passive", "lqr", "arc"])
def test_a_prepared_loop_runs_exactly_as_its_arguments(controller):
    loop = prepare("sun2013-quarter", controller, plant={"vehicle.M": 320.0})
    assert isinstance(loop, PreparedLoop)
    for road in ("bump", "random"):
        direct = ridelab.simulate(
            "sun2013-quarter", controller, road, t_end=0.5, plant={"vehicle.M": 320.0}
        )
        _same(ridelab.simulate(loop, road=road, t_end=0.5), direct)


def test_the_closed_loop_is_built_once_for_every_run_of_a_prepared_loop(monkeypatch):
    built = []
    real = linear_module.linear_loop

    def counting(*args, **kwargs):
        built.append(args[2].name)
        return real(*args, **kwargs)

    monkeypatch.setattr(linear_module, "linear_loop", counting)
    loop = prepare("sun2013-quarter", "lqr")
    for road in ("bump", "random", "bump"):
        ridelab.simulate(loop, road=road, t_end=0.2)
    assert built == ["lqr"]  # the stability check and the engine read the same loop


def test_the_prepared_stability_is_the_loops_own():
    for name in ("passive", "arc"):
        loop = prepare("sun2013", name)
        want = loop_stability(loop.vehicle, loop.hydraulics, loop.controller)
        assert loop.stability == want


def test_a_prepared_loop_refuses_its_parts_given_again():
    loop = prepare("sun2013-quarter", "arc")
    with pytest.raises(SimulationError, match=r"already has its controller.*controller"):
        ridelab.simulate(loop, "lqr", "bump", t_end=0.1)
    with pytest.raises(SimulationError, match="do not pass plant"):
        ridelab.simulate(loop, road="bump", t_end=0.1, plant={"vehicle.M": 300.0})
    with pytest.raises(SimulationError, match="do not pass"):
        frequency_response(loop, "arc", freqs=[1.0])


def test_the_analyses_accept_a_prepared_loop_and_agree_exactly():
    loop = prepare("sun2013-quarter", "arc")
    a = frequency_response(loop, freqs=[1.0, 5.0])
    b = frequency_response("sun2013-quarter", "arc", freqs=[1.0, 5.0])
    np.testing.assert_array_equal(a.data, b.data)
    assert a.config == b.config == "sun2013-quarter"
    assert random_road_rms(loop) == random_road_rms("sun2013-quarter", "arc")
    ma = stability_margins(loop, None, ["vehicle.M"], tol=1e-2)
    mb = stability_margins("sun2013-quarter", "arc", ["vehicle.M"], tol=1e-2)
    da, db = ma.to_dict(), mb.to_dict()
    da.pop("elapsed_s"), db.pop("elapsed_s")  # wall time
    assert da == db


def test_solver_objects_are_the_methods_with_their_options():
    fast = ridelab.simulate("sun2013-quarter", "arc", t_end=0.2, method=Fast(dt=5e-4))
    named = ridelab.simulate("sun2013-quarter", "arc", t_end=0.2, dt=5e-4)
    _same(fast, named)
    ref = ridelab.simulate("sun2013-quarter", "lqr", t_end=0.2, method=Scipy(rtol=1e-10))
    assert ref.info["method"] == "scipy" and ref.info["rtol"] == 1e-10
    _same(ref, ridelab.simulate("sun2013-quarter", "lqr", t_end=0.2, method="scipy", rtol=1e-10))
    with pytest.raises(SimulationError, match="give dt as its option"):
        ridelab.simulate("sun2013-quarter", t_end=0.1, method=Fast(), dt=1e-4)
    with pytest.raises(SimulationError, match="unknown method 'rk4'"):
        ridelab.simulate("sun2013-quarter", t_end=0.1, method="rk4")
    with pytest.raises(SimulationError, match="dt must be a finite number > 0"):
        ridelab.simulate("sun2013-quarter", t_end=0.1, method=Fast(dt=-1.0))


def test_prepare_refuses_bad_parts_with_one_line():
    with pytest.raises(SimulationError, match="config must be a Config"):
        prepare(42)
    with pytest.raises(SimulationError, match=r"design must be a ridelab\.synthesis\.Design"):
        prepare("sun2013-quarter", "arc", design=object())
    with (
        pytest.warns(UserWarning, match="implausible"),
        pytest.raises(SimulationError, match="numerically stiff"),
    ):
        prepare("sun2013-quarter", plant={"vehicle.m_u": 1e-12})
