"""Every run states whether it is valid: the linearised loop's stability and the physical
limits, each checked against a computation written here."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ridelab.actuators import build_actuator
from ridelab.cli import main
from ridelab.config import apply_overrides, theta1_overrides
from ridelab.controllers import make_controller
from ridelab.errors import SimulationError
from ridelab.simulation import simulate
from ridelab.simulation._linear import closed_loop
from ridelab.simulation._stability import loop_stability
from ridelab.vehicles import build_vehicle

SMALL_RAM = {"actuator.A": 0.006 * 0.92}  # the ram 8 % smaller than the design believes


def test_nominal_run_is_stable_with_no_limit_exceeded(sun2013, design):
    res = simulate(sun2013, "arc", "bump", t_end=3.0, design=design)
    sim = res.metrics["sim"]
    assert sim["stable"] is True and sim["valid"] is True
    assert not any(v["exceeded"] for v in sim["limits"].values())
    # the verdict is that of the engine's own matrix, at theta0 and at the final estimate
    L = closed_loop(res.vehicle, build_actuator(sun2013), make_controller("arc", sun2013,
                    design=design), sun2013.controller.theta0).L  # fmt: skip
    assert np.isclose(sim["stability"]["start"]["max_real"], np.max(np.linalg.eigvals(L).real))
    assert sim["stability"]["final"]["theta_hat"] == pytest.approx(res.theta_hat[-1])


def test_small_ram_is_refused_then_flagged(sun2013, design, capsys):
    with pytest.raises(SimulationError, match=r"unstable on this plant.*most responsible: "
                       r"actuator\.A"):  # fmt: skip
        simulate(sun2013, "arc", "bump", t_end=3.0, design=design, plant=SMALL_RAM)
    res = simulate(sun2013, "arc", "bump", t_end=3.0, design=design, plant=SMALL_RAM,
                   allow_unstable=True)  # fmt: skip
    sim = res.metrics["sim"]
    assert sim["stable"] is False and sim["valid"] is False
    travel = sim["limits"]["travel"]
    # by hand: the first output time at which some |T q| exceeds y_max
    over = np.any(np.abs(res.q @ res.vehicle.T.T) > res.vehicle.params.y_max, axis=1)
    assert travel["exceeded"] and travel["first_time"] == res.t[np.argmax(over)]
    assert travel["worst_ratio"] == pytest.approx(np.max(np.abs(res.deflection)) / 0.1)
    # from the CLI: refused with one line and exit 2, then run with warnings
    argv = ["simulate", "--controller", "arc", "--t-end", "3", "--plant-set", "actuator.A=0.00552"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unstable on this plant" in err[0]
    assert main([*argv, "--allow-unstable", "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["sim"]["stable"] is False
    assert "INVALID" in out.err and "the linearised closed loop is unstable" in out.err
    assert "suspension travel reaches" in out.err


def test_theta1_alone_never_destabilises_arc_over_its_bounds(sun2013, design):
    """The valve inversion cancels theta1 exactly: with kv fixed, any true theta1 and any
    estimate within the projection bounds leave the linearised loop stable."""
    arc = make_controller("arc", sun2013, design=design)
    g = sun2013.controller
    for theta1 in np.linspace(g.theta_min, g.theta_max, 7):
        plant = apply_overrides(sun2013, theta1_overrides(sun2013, theta1))
        for th in (g.theta_min, g.theta0, g.theta_max):
            st = loop_stability(build_vehicle(plant), build_actuator(plant), arc, th)
            assert st.stable, (theta1, th, st.describe())


def test_limits_lift_off_and_force_against_hand_computation(sun2013):
    res = simulate(sun2013, "lqr", "random", t_end=3.0, road_options={"road_class": "E",
                   "method": "filtered", "seed": 3})  # fmt: skip
    lim = res.metrics["sim"]["limits"]
    car = res.vehicle
    load = car.static_wheel_loads() - np.asarray(car.params.k_t) * (res.q[:, 3:] - res.road)
    lifted = np.any(load < 0, axis=1)
    assert lim["lift_off"]["exceeded"] == bool(np.any(lifted))
    if np.any(lifted):
        assert lim["lift_off"]["first_time"] == res.t[np.argmax(lifted)]
    force = np.max(np.abs(res.f)) / (sun2013.actuator.Ps * sun2013.actuator.A)
    assert lim["force"]["worst_ratio"] == pytest.approx(force)
    assert res.metrics["sim"]["valid"] is not any(v["exceeded"] for v in lim.values())


def test_sampled_runs_are_not_assessed_but_limits_still_hold(sun2013):
    from ridelab.controllers import SampledController

    class Sky(SampledController):
        def step(self, t, y, state):
            return -2000.0 * y, state

    res = simulate(sun2013, Sky(500.0, ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"], 4),
                   "bump", t_end=2.0)  # fmt: skip
    sim = res.metrics["sim"]
    assert sim["stable"] is None and "sampled" in sim["stability"]["start"]["reason"]
    assert sim["valid"] is True and sim["limits"]["travel"]["exceeded"] is False
