"""The scipy reference path: ``scipy.integrate.solve_ivp`` (LSODA) on the readable numpy
model. :func:`run_scipy` is its driver: it wires the right-hand side
(``_scipy_rhs``: the law of each capability kind and the state derivative), the events
(``_scipy_events``: where the integration restarts, plant-element switches located within
a segment) and the sampler (``_scipy_sampler``: a sampled law measured, stepped and held at
its instants), integrates segment by segment within its evaluation budget, and reads what
the law applied at the output times. It is what the tests hold the fast path to."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from ridelab.actuators import ElectroHydraulic
from ridelab.controllers import (
    CommandLaw,
    Controller,
    ForceLoopLaw,
    Law,
    LinearLaw,
    SampledLaw,
    fast_refusal,
    law_of,
)
from ridelab.errors import InvariantError, SimulationError
from ridelab.roads import Road
from ridelab.simulation._bounds import divergence_message
from ridelab.simulation._raw import Raw
from ridelab.simulation._sampled_law import sampled_law_of
from ridelab.simulation._scipy_events import (
    Event,
    divergence_event,
    kink_times,
    solve_segment,
)
from ridelab.simulation._scipy_rhs import (
    Budget,
    Layout,
    ScipyLaw,
    ScipyRhs,
    Tally,
    layout,
    scipy_law,
)
from ridelab.simulation._scipy_sampler import Sampler
from ridelab.vehicles import PlantElements, Vehicle, plant_elements

__all__ = ["SCIPY_EVALUATIONS_PER_RESTART", "SCIPY_EVALUATIONS_PER_S", "run_scipy"]

SCIPY_EVALUATIONS_PER_S = 20_000
"""Right-hand-side evaluations per simulated second (at least 100 000) after which the scipy
path gives up: a 5 s bump run needs 3 000-16 000 at rtol 1e-10; an unstable or chattering
loop needs millions."""


SCIPY_EVALUATIONS_PER_RESTART = 100
"""Evaluations added to the scipy path's budget per restart (LSODA restarts cost ~40)."""


def run_scipy(
    plant: Vehicle,
    actuator: ElectroHydraulic | None,
    controller: Controller,
    road: Road,
    *,
    t_out: np.ndarray,
    x0: np.ndarray,
    f0: np.ndarray,
    rtol: float = 1e-9,
    seed: int | None = None,
) -> Raw:
    """Reference path: ``scipy.integrate.solve_ivp`` (LSODA) on the readable numpy model.

    The right-hand side uses the controllers' and actuator's numpy methods (not the compiled
    kernels or the closed-loop matrices), so agreement with the fast path checks both the
    integrator and the compiled laws. Integration restarts at every road breakpoint,
    disturbance switch and, for sampled laws, every sample and actuation instant, so that no
    step straddles a kink. A controller whose class overrides the law its fast capability
    compiles runs its own ``command`` here (the fast path refuses it).
    """
    n_x, m = plant.n_states, plant.n_corners
    offer = law_of(controller)
    valve = offer.hydraulic
    if valve:
        if actuator is None:
            raise InvariantError("setup_loop gives a valve controller the plant's hydraulics")
    # read only where `valve`
    hyd = cast(ElectroHydraulic, actuator)
    lag = valve and hyd.params.spool_tau > 0.0
    law = scipy_law(offer, plant)
    sampled = sampled_law_of(controller)
    c0 = np.zeros(0) if isinstance(offer, SampledLaw) else controller.init_state()
    pe = plant_elements(plant)
    sampler = Sampler(plant, sampled, road, pe)
    lay = layout(n_x, m, valve, lag, sampler.n_l)
    y0 = _initial_state(lay, sampler, x0, f0, c0)
    t_end = float(t_out[-1])
    kinks = kink_times(road, t_end, valve and hyd.params.d_amp > 0)
    edges = sorted(kinks | sampler.start(t_end, seed))
    tally = Tally(_budget(t_end, len(edges) - 1))
    run = _Run(
        controller=controller, offer=offer, plant=plant, hyd=hyd, road=road, pe=pe, lay=lay,
        law=law, sampler=sampler, tally=tally, rtol=rtol, atol=rtol * _scale(plant, lay, c0),
        rhs=ScipyRhs(plant, hyd, law, road, pe, lay, sampler, tally),
        diverged=divergence_event(valve, hyd, n_x, lay.n_f),
        switching=(lambda t, y_: pe.switching(y_[:n_x], road(t))) if pe.active else None,
    )  # fmt: skip
    ys, hv_out, st_out, n_fev = _integrate(run, edges, t_out, y0)
    return _raw(run, t_out, ys, hv_out, st_out, n_fev)


@dataclass(frozen=True, eq=False)
class _Run:
    """One scipy run's parts, as the driver's steps share them: the loop (``hyd`` read only
    where ``lay.valve``), the readable law, the sampler, the evaluation tally, the
    tolerances (``atol`` per state), the right-hand side and the events."""

    controller: Controller
    offer: Law
    plant: Vehicle
    hyd: ElectroHydraulic
    road: Road
    pe: PlantElements
    lay: Layout
    law: ScipyLaw
    sampler: Sampler
    tally: Tally
    rtol: float
    atol: np.ndarray
    rhs: ScipyRhs
    diverged: Event
    switching: Callable[[float, np.ndarray], np.ndarray] | None


def _initial_state(
    lay: Layout, sampler: Sampler, x0: np.ndarray, f0: np.ndarray, c0: np.ndarray
) -> np.ndarray:
    """``y0 = [x0; f0; 0; l0; c0]``: spools at rest, lagged sensors settled on their
    initial signal."""
    y0 = np.concatenate([x0, f0[: lay.n_f], np.zeros(lay.n_v), np.zeros(lay.n_l), c0])
    if lay.n_l:
        F0 = f0 if lay.valve else np.zeros(lay.m)
        y0[lay.o_l : lay.o_c] = sampler.settled_lags(x0, F0)
    return y0


def _scale(plant: Vehicle, lay: Layout, c0: np.ndarray) -> np.ndarray:
    """Each state's typical size: ``rtol`` times it is LSODA's absolute tolerance."""
    return np.concatenate(
        [
            np.full(plant.n_dof, 1e-2),
            np.full(plant.n_dof, 1e-1),
            np.full(lay.n_f, 1e2),
            np.full(lay.n_v, 1e-5),
            np.full(lay.n_l, 1e-2),
            np.abs(c0) + 1.0,
        ]
    )


def _budget(t_end: float, n_segments: int) -> int:
    """The right-hand-side evaluations the run may take before the path gives up."""
    budget = max(100_000, int(SCIPY_EVALUATIONS_PER_S * t_end))
    # every restart costs LSODA a fresh start-up (~40 evaluations on this model): a road
    # with a kink at every grid node needs that much more than a smooth one
    return budget + SCIPY_EVALUATIONS_PER_RESTART * n_segments


def _integrate(
    run: _Run, edges: list[float], t_out: np.ndarray, y0: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """LSODA segment by segment between ``edges``, the sampler applying and sampling at
    each segment's start: the states at ``t_out``, the output held and the law's recorded
    state there, and the evaluations LSODA took."""
    lay, sampler, t_end = run.lay, run.sampler, float(t_out[-1])
    n_x = lay.n_x
    ys = np.empty((len(t_out), len(y0)))
    hv_out = np.zeros((len(t_out), lay.m))
    st_out = np.zeros((len(t_out), sampler.n_rec))
    y, n_fev = y0, 0
    for ta, tb in itertools.pairwise(edges):
        f = y[n_x : n_x + lay.m] if lay.valve else None
        sampler.at_edge(ta, y[:n_x], f, y[lay.o_l : lay.o_c])
        sel = (t_out >= ta) & ((t_out < tb) | (tb == t_end))
        t_eval = np.unique(np.concatenate([t_out[sel], [tb]]))
        sol = _segment(run, ta, tb, y, t_eval, len(edges) - 1)
        ys[sel] = sol.y.T[np.searchsorted(t_eval, t_out[sel])]
        hv_out[sel] = sampler.hv
        if sampler.n_rec:
            st_out[sel] = sampler.record(ta)
        y, n_fev = sol.y[:, -1], n_fev + sol.nfev
    return ys, hv_out, st_out, n_fev


def _segment(
    run: _Run, ta: float, tb: float, y: np.ndarray, t_eval: np.ndarray, n_segments: int
) -> Any:
    """One segment ``[ta, tb]`` from ``y``; a used-up budget, a diverging force or an LSODA
    failure is a SimulationError."""
    n_x, n_f = run.lay.n_x, run.lay.n_f
    try:
        sol = solve_segment(
            run.rhs, ta, tb, y, t_eval, run.rtol, run.atol, run.diverged, run.switching
        )
    except Budget:
        raise SimulationError(
            f"the scipy reference gave up at t = {ta:g}..{tb:g} s after {run.tally.budget} "
            f"right-hand-side evaluations over {n_segments} integration segments: "
            f"{run.tally.saturated} evaluations saw a saturated valve; the loop chatters "
            "or is too stiff for LSODA here (method='fast' integrates it exactly)"
        ) from None
    if sol.status == 1:  # the divergence event fired
        peak = float(np.max(np.abs(sol.y_events[0][-1][n_x : n_x + n_f])))
        raise SimulationError(divergence_message(run.controller, run.plant, run.hyd, peak))
    if not sol.success:
        raise SimulationError(f"scipy reference failed on [{ta}, {tb}] s: {sol.message}")
    return sol


def _applied(
    run: _Run, t_out: np.ndarray, ys: np.ndarray, hv_out: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What the law applied at the output instants, from the readable law itself: the
    hydraulic forces (zeros without a valve), the road, the command and the virtual force."""
    lay, pe = run.lay, run.pe
    x_o = ys[:, : lay.n_x]
    f_o = ys[:, lay.n_x : lay.n_x + lay.n_f] if lay.valve else np.zeros((len(t_out), lay.m))
    w_o = run.road.displacement(t_out)
    cmds, Fas = [], []
    for j in range(len(t_out)):
        p_j = pe.residual(x_o[j], w_o[j]) if pe.active else None
        cmd, _, fa = run.law(t_out[j], x_o[j], f_o[j], ys[j, lay.o_c :], w_o[j], hv_out[j], p_j)
        cmds.append(cmd)
        Fas.append(fa)
    return f_o, w_o, np.array(cmds).reshape(-1, lay.m), np.array(Fas).reshape(-1, lay.m)


def _raw(
    run: _Run,
    t_out: np.ndarray,
    ys: np.ndarray,
    hv_out: np.ndarray,
    st_out: np.ndarray,
    n_fev: int,
) -> Raw:
    """The run's :class:`Raw`: the state histories, what the law applied and tracked, and
    the controller's columns (theta_hat, a linear law's state)."""
    controller, offer, lay, sampler = run.controller, run.offer, run.lay, run.sampler
    valve, n_x, n_f, o_c = lay.valve, lay.n_x, lay.n_f, lay.o_c
    f_o, w_o, cmd_o, Fa_o = _applied(run, t_out, ys, hv_out)
    if valve:
        F_o = f_o
    elif not offer.applies_force:
        F_o = np.zeros((len(t_out), lay.m))
    else:
        F_o = cmd_o
    th = controller.theta_hat(ys[:, o_c:]) if valve else None
    states = np.ascontiguousarray(ys[:, : lay.o_l])
    extra = {"rtol": run.rtol, "n_fev": n_fev}
    if sampler.law is not None:
        extra["n_samples"] = len(sampler.samples)
        extra.update(sampler.preview_facts)
    xc = None
    if fast_refusal(controller) is None:  # the law's own continuous state, where it has one
        if isinstance(offer, ForceLoopLaw):
            xc = ys[:, o_c + 1 :]
        elif isinstance(offer, LinearLaw):
            xc = ys[:, o_c:]
    return Raw(
        t_out,
        states,
        ys[:, :n_x],
        f_o if valve else None,
        ys[:, n_x + n_f : n_x + n_f + lay.n_v] if lay.lag else None,
        th,
        cmd_o if valve else None,
        n_fev,
        run.tally.saturated,
        extra,
        w_o,
        F=F_o,
        Fa=None if isinstance(offer, CommandLaw) and offer.hydraulic else Fa_o,
        xc=xc,
        held_state=st_out if sampler.law is not None else None,
    )
