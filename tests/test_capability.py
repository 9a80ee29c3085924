"""The typed laws a controller offers (``law_of``): one per controller, matched on by type.

Independent checks: the paper's force-loop matrices written out here from eqs. (8)-(11)
(not read from the code), the virtual force of a scipy run against ``H x`` of its own state,
and the refusal of a valve law the engine has no model of.
"""

from __future__ import annotations

import numpy as np
import pytest

import ridelab
from ridelab.config import load_config
from ridelab.controllers import (
    ARC,
    CommandLaw,
    Controller,
    ForceLoopLaw,
    LinearController,
    LinearLaw,
    SampledController,
    SampledLaw,
    controller_kind,
    fast_refusal,
    law_of,
    make_controller,
)
from ridelab.errors import SimulationError


class _Sky(SampledController):
    def step(self, t, y, state):
        return -1500.0 * y[: self.n_corners], state


class _Bare(Controller):
    name = "bare"
    n_corners = 1

    def command(self, t, x, f, state):
        return np.zeros(1), state


class _ValveLinear(LinearController):
    actuation = "valve"  # a valve opening from a linear law: no model of the valve


@pytest.fixture(scope="module")
def cfg():
    return load_config("sun2013")


@pytest.mark.parametrize(
    ("name", "law", "applies_force", "hydraulic"),
    [
        ("passive", LinearLaw, False, False),
        ("ideal", LinearLaw, True, False),
        ("lqr", LinearLaw, True, False),
        ("arc", ForceLoopLaw, True, True),
        ("backstepping", ForceLoopLaw, True, True),
    ],
)
def test_each_registered_controller_offers_one_typed_law(cfg, name, law, applies_force, hydraulic):
    offer = law_of(make_controller(name, cfg))
    assert type(offer) is law
    assert offer.applies_force is applies_force and offer.hydraulic is hydraulic
    assert controller_kind(offer.controller) == offer.label


def test_the_papers_virtual_force_is_a_static_linear_law_on_the_state(cfg):
    arc = make_controller("arc", cfg)
    offer = law_of(arc)
    assert isinstance(offer, ForceLoopLaw) and isinstance(offer.virtual, LinearLaw)
    v = offer.virtual.law
    assert v.sensors == ("x",) and v.n_states == 0
    np.testing.assert_array_equal(v.D, arc.H)


def test_force_loop_matrices_of_the_paper_are_eqs_8_to_11_to_the_bit(cfg):
    """K1 = [H Ap - 2 Bp' P + eps1 H, H Bp - eps1 I], Ks = c [H, -I], K0 = [A^2 C2', Ctp I]
    + Ks, E1 = [-H, I]: the paper's law for Fa = H x (spec Sec. 3), written out here. The
    general law of a linear virtual controller must give exactly these for Ideal(H)."""
    for name in ("arc", "backstepping"):
        loop = make_controller(name, cfg)
        car, p, g = loop.vehicle, loop.actuator.params, loop.gains
        H, m = loop.H, car.n_corners
        c = loop.robust_gain
        K1 = np.hstack([H @ car.Ap - 2.0 * car.Bp.T @ loop.P + g.eps1 * H,
                        H @ car.Bp - g.eps1 * np.eye(m)])  # fmt: skip
        Ks = np.hstack([c * H, -c * np.eye(m)])
        K0 = np.hstack([p.A**2 * car.C2dot, p.Ctp * np.eye(m)]) + Ks
        law = loop.law_matrices()
        for got, want in (
            (law.K1, K1),
            (law.Ks, Ks),
            (law.K0, K0),
            (law.E1, np.hstack([-H, np.eye(m)])),
        ):
            np.testing.assert_array_equal(got, want)
        assert law.n_e == 0


def test_sampled_and_force_loop_over_a_sampled_law():
    q = load_config("sun2013-quarter")
    sky = _Sky(rate=500.0, sensors=["zc1_dot"], n_corners=1)
    assert isinstance(law_of(sky), SampledLaw) and law_of(sky).law is sky
    loop = ARC(ridelab.build_vehicle(q), ridelab.actuators.build_actuator(q), q.controller, sky)
    offer = law_of(loop)
    assert isinstance(offer, ForceLoopLaw) and isinstance(offer.virtual, SampledLaw)


def test_a_bare_command_is_a_command_law_refused_by_the_fast_engine():
    offer = law_of(_Bare())
    assert isinstance(offer, CommandLaw) and not offer.hydraulic and offer.applies_force
    assert "offers none of linear_law()" in fast_refusal(_Bare())


def test_a_valve_law_without_a_force_loop_is_refused_with_its_reason():
    bad = _ValveLinear([], np.zeros((0, 1)), np.zeros((1, 0)), [[1.0]], ["zc1_dot"], name="v")
    with pytest.raises(SimulationError, match="drives valves but offers no force_loop"):
        law_of(bad)
    assert "drives valves" in fast_refusal(bad)
    with pytest.raises(SimulationError, match="drives valves"):
        ridelab.simulate("sun2013-quarter", bad, "bump", t_end=0.01)


@pytest.mark.parametrize("method", ["fast", "scipy"])
def test_the_virtual_force_of_the_papers_arc_is_H_x_on_both_paths(method):
    """fa is the H x of the run's own state (both paths; a scipy run once left it zero)."""
    res = ridelab.simulate("sun2013-quarter", "arc", "bump", t_end=0.3, method=method)
    H = make_controller("arc", load_config("sun2013-quarter")).H
    want = res.x @ H.T
    assert np.max(np.abs(want)) > 0
    # rounding only: the products are summed in another order (reassociated kernel)
    np.testing.assert_allclose(res.fa, want, rtol=0, atol=1e-12 * np.max(np.abs(want)))


def test_the_law_is_remembered_per_object_and_a_copy_gets_its_own():
    """law_of is memoised on the controller (the engine asks for it a dozen times a run);
    a copy (the bench copies a sampled law to give it the suite's sensing) must not read
    its original's law, and the memo must not keep a controller alive."""
    import copy
    import gc
    import weakref

    sky = _Sky(rate=500.0, sensors=["zc1_dot"], n_corners=1)
    assert law_of(sky) is law_of(sky)
    twin = copy.copy(sky)
    assert law_of(twin).law is twin and law_of(sky).law is sky
    ref = weakref.ref(sky)
    del sky
    gc.collect()
    assert ref() is None


def test_the_fast_refusal_is_asked_once_per_controller_object(monkeypatch):
    """fast_refusal reads the controller and its class only, so it is kept beside the law:
    runs of one controller object inspect its class once (issue 27), a copy answers for
    itself, and a refusal is kept as faithfully as a pass."""
    import copy

    from ridelab.controllers import _capability

    asked = []
    real = _capability._refusal

    def counting(law):
        asked.append(law.controller)
        return real(law)

    monkeypatch.setattr(_capability, "_refusal", counting)
    q = load_config("sun2013-quarter")
    lqr = make_controller("lqr", q)
    for road in ("bump", "random", "bump"):
        ridelab.simulate(q, lqr, road, t_end=0.05)
    assert asked == [lqr]
    twin = copy.copy(lqr)
    assert fast_refusal(twin) is None and asked == [lqr, twin]
    bare = _Bare()
    first = fast_refusal(bare)
    assert "offers none of linear_law()" in first and fast_refusal(bare) == first
    assert asked == [lqr, twin, bare]
