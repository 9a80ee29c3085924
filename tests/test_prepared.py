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


def _counting(monkeypatch):
    built = []
    real = linear_module.linear_loop

    def counting(*args, **kwargs):
        built.append(args[0].params.M)  # the plant's body mass (kg): which car was built
        return real(*args, **kwargs)

    monkeypatch.setattr(linear_module, "linear_loop", counting)
    return built


def test_a_controller_objects_loop_is_built_once_on_the_same_configs(monkeypatch):
    """``simulate(config, ctrl, ...)`` again with the same controller object and equal
    configs takes the loop kept in the controller (issue 27: built once per controller
    object), and runs exactly as a prepared loop does."""
    from ridelab.config import load_config
    from ridelab.controllers import make_controller

    cfg = load_config("sun2013-quarter")
    ctrl = make_controller("lqr", cfg)
    built = _counting(monkeypatch)
    first = ridelab.simulate(cfg, ctrl, "bump", t_end=0.2)
    again = ridelab.simulate(load_config("sun2013-quarter"), ctrl, "random", t_end=0.2)  # equal
    assert built == [cfg.vehicle.M]
    _same(first, ridelab.simulate(prepare(cfg, ctrl), road="bump", t_end=0.2))
    _same(again, ridelab.simulate(prepare(cfg, ctrl), road="random", t_end=0.2))
    assert built == [cfg.vehicle.M]  # prepare takes the kept loop too


def test_a_kept_loop_is_never_another_plants_design_or_controllers(monkeypatch):
    """Another plant, another design object or a copy of the controller builds its own
    loop; what is kept is bounded (LOOPS_KEPT), the oldest dropped first."""
    import copy

    from ridelab.config import load_config
    from ridelab.controllers import make_controller
    from ridelab.simulation._prepared import LOOPS_KEPT

    cfg = load_config("sun2013-quarter")
    ctrl = make_controller("lqr", cfg)
    built = _counting(monkeypatch)
    heavy = ridelab.simulate(cfg, ctrl, "random", t_end=0.2, plant={"vehicle.M": 320.0})
    nominal = ridelab.simulate(cfg, ctrl, "random", t_end=0.2)
    assert built == [320.0, cfg.vehicle.M]
    assert not np.array_equal(heavy.x, nominal.x)  # the heavy car's own loop
    _same(heavy, ridelab.simulate(prepare(cfg, "lqr", plant={"vehicle.M": 320.0}),
                                  road="random", t_end=0.2))  # fmt: skip
    twin = copy.copy(ctrl)  # its __dict__ (the kept loops) copied with it
    del built[:]
    ridelab.simulate(cfg, twin, "random", t_end=0.2)
    assert built == [cfg.vehicle.M]
    assert prepare(cfg, twin).controller is twin and prepare(cfg, ctrl).controller is ctrl
    from ridelab.synthesis import load_or_design

    design = load_or_design(cfg)
    del built[:]
    given = ridelab.simulate(cfg, ctrl, "random", t_end=0.2, design=design)
    assert built == [cfg.vehicle.M] and given.info["design"]["key"] == design.key
    assert "design" not in ridelab.simulate(cfg, ctrl, "random", t_end=0.2).info
    other_model = load_config("sun2013-quarter", {"vehicle.M": 320.0})
    assert prepare(other_model, ctrl).design_config == other_model  # not the kept cfg's
    masses = [400.0 + i for i in range(LOOPS_KEPT + 1)]  # none of the cars above
    for M in masses:
        ridelab.simulate(cfg, ctrl, "random", t_end=0.2, plant={"vehicle.M": M})
    del built[:]
    ridelab.simulate(cfg, ctrl, "random", t_end=0.2, plant={"vehicle.M": masses[1]})
    assert built == []  # kept, and now the most recently run
    ridelab.simulate(cfg, ctrl, "random", t_end=0.2, plant={"vehicle.M": masses[0]})
    assert built == [masses[0]]  # the oldest was dropped
    ridelab.simulate(cfg, ctrl, "random", t_end=0.2, plant={"vehicle.M": masses[1]})
    assert built == [masses[0]]  # kept: the hit moved it past masses[2], dropped for [0]
    ridelab.simulate(cfg, ctrl, "random", t_end=0.2, plant={"vehicle.M": masses[2]})
    assert built == [masses[0], masses[2]]
