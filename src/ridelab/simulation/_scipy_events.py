"""The scipy reference path's events: where the integration must restart, so that no LSODA
step straddles a kink. The kinks known in advance (:func:`kink_times`: road breakpoints,
disturbance switches) and a sampled law's instants (:func:`sample_instants`: samples and
delayed applications) split the run into segments; within a segment,
:func:`solve_segment` locates each plant-element switch (tyre lift-off, a stop's contact)
as an event and restarts there, and :func:`divergence_event` stops a runaway force."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import numpy as np

from ridelab.actuators import ElectroHydraulic
from ridelab.roads import Road
from ridelab.simulation._bounds import DIVERGENCE_FACTOR

__all__ = ["Event", "divergence_event", "kink_times", "sample_instants", "solve_segment"]

Event = Callable[[float, np.ndarray], float]
"""A solve_ivp event: a function of ``(t, y)`` whose zero is the event."""


def kink_times(road: Road, t_end: float, disturbed: bool) -> set[float]:
    """The run's ends, the road's breakpoints in between and, where the valve has a
    disturbance (``disturbed``), its switches at every half second off the whole ones."""
    cuts = {0.0, t_end, *(b for b in road.breakpoints if 0.0 < b < t_end)}
    if disturbed:
        cuts |= {k + 0.5 for k in range(int(t_end + 1)) if k + 0.5 < t_end}
    return cuts


def sample_instants(
    n_samp: int, T: float, delay: float, t_end: float
) -> tuple[dict[float, int], set[float]]:
    """A sampled law's sample instants before ``t_end`` (each mapped to its sample index)
    and, with a ``delay``, the instants its outputs apply; both rounded to 1e-12 s, the key
    the driver looks them up by."""
    samples: dict[float, int] = {}
    applies: set[float] = set()
    for n in range(n_samp):
        tn = round(n * T, 12)
        if tn < t_end:
            samples[tn] = n
            if delay > 0 and tn + delay < t_end:
                applies.add(round(tn + delay, 12))
    return samples, applies


def divergence_event(valve: bool, hyd: ElectroHydraulic, n_x: int, n_f: int) -> Event:
    """Zero when a hydraulic force (``y[n_x : n_x + n_f]``) leaves the divergence bound:
    a terminal event that stops LSODA before it grinds (never zero without a valve)."""
    f_bound = DIVERGENCE_FACTOR * hyd.params.Ps * hyd.params.A if valve else np.inf

    def diverged(t: float, y: np.ndarray) -> float:
        """Zero when a force leaves the divergence bound: stops LSODA before it grinds."""
        return f_bound - np.max(np.abs(y[n_x : n_x + n_f])) if valve else 1.0

    diverged.terminal = True  # type: ignore[attr-defined]  # the flag solve_ivp reads
    return diverged


def solve_segment(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    ta: float,
    tb: float,
    y: np.ndarray,
    t_eval: np.ndarray,
    rtol: float,
    atol: np.ndarray,
    diverged: Event,
    switching: Callable[[float, np.ndarray], np.ndarray] | None,
) -> Any:
    """LSODA over ``[ta, tb]``; with plant elements (``switching`` the functions whose zeros
    are their switches), stopped at every switch and restarted there, so that no step
    straddles a kink of the tyre or stop forces. Returns a solve_ivp-like result over all of
    ``t_eval`` (``status`` 1 only for the divergence event)."""
    from scipy.integrate import solve_ivp

    if switching is None:
        return solve_ivp(
            rhs, (ta, tb), y, method="LSODA", t_eval=t_eval, rtol=rtol, atol=atol, events=diverged
        )
    return _solve_across_switches(rhs, ta, tb, y, t_eval, rtol, atol, diverged, switching)


def _solve_across_switches(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    ta: float,
    tb: float,
    y: np.ndarray,
    t_eval: np.ndarray,
    rtol: float,
    atol: np.ndarray,
    diverged: Event,
    switching: Callable[[float, np.ndarray], np.ndarray],
) -> Any:
    """:func:`solve_segment` with plant elements: LSODA to the first switch, then again
    from there, each switch that just changed sign masked to its new side at the restart."""
    from types import SimpleNamespace

    from scipy.integrate import solve_ivp

    g_all = _memoised(switching)
    n_g = len(switching(ta, y))
    Y = np.empty((len(y), len(t_eval)))
    t_cur, y_cur, nfev = ta, y, 0
    masked: dict[int, float] = {}
    while True:
        todo = np.nonzero(t_eval >= t_cur)[0]
        sol = solve_ivp(
            rhs, (t_cur, tb), y_cur, method="LSODA", t_eval=t_eval[todo], rtol=rtol, atol=atol,
            events=[diverged, *(_switch_event(g_all, j, t_cur, masked) for j in range(n_g))],
        )  # fmt: skip
        nfev += sol.nfev
        got = np.asarray(sol.y, dtype=float).reshape(len(y), -1)
        Y[:, todo[: got.shape[1]]] = got
        if sol.status != 1 or len(sol.t_events[0]):
            sol.t, sol.y, sol.nfev = t_eval, Y, nfev
            return sol
        t_cur = min(float(te[0]) for te in sol.t_events[1:] if len(te))
        j_hit = [
            j for j in range(n_g) if len(sol.t_events[1 + j]) and sol.t_events[1 + j][0] == t_cur
        ]
        y_cur = sol.y_events[1 + j_hit[0]][0]
        if t_cur >= tb:
            break
        masked = _sides_after_switch(rhs, switching, t_cur, y_cur, j_hit, n_g)
    sol_end = SimpleNamespace(t=t_eval, y=Y, status=0, success=True, nfev=nfev, message="")
    Y[:, t_eval >= t_cur] = y_cur[:, None]
    return sol_end


def _memoised(
    switching: Callable[[float, np.ndarray], np.ndarray],
) -> Callable[[float, np.ndarray], np.ndarray]:
    """``switching`` remembering its last call: solve_ivp asks each event function at the
    same ``(t, y)``, and one call gives them all."""
    memo: dict[str, Any] = {"key": None, "g": None}

    def g_all(t: float, y_: np.ndarray) -> np.ndarray:
        key = (t, y_.tobytes())
        if memo["key"] != key:
            memo["key"], memo["g"] = key, switching(t, y_)
        return cast(np.ndarray, memo["g"])

    return g_all


def _switch_event(
    g_all: Callable[[float, np.ndarray], np.ndarray],
    j: int,
    start: float,
    after: dict[int, float],
) -> Event:
    """The terminal event of switching function ``j``; at the segment's ``start``, one
    masked in ``after`` reads its sign after the switch just located there."""

    def event(t: float, y_: np.ndarray) -> float:
        if j in after and t <= start:
            return after[j]  # the switch just located: its sign after the kink
        return float(g_all(t, y_)[j])

    event.terminal = True  # type: ignore[attr-defined]  # the flag solve_ivp reads
    return event


def _sides_after_switch(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    switching: Callable[[float, np.ndarray], np.ndarray],
    t_cur: float,
    y_cur: np.ndarray,
    j_hit: list[int],
    n_g: int,
) -> dict[int, float]:
    """The switching functions to mask at a restart at ``t_cur``, each with its sign after
    the switch."""
    # the sign of each switching function just before and after the kink, from short
    # Euler probes: every function that changes sign here (several may at once, e.g. a
    # stop's penetration and its clamp) starts the next segment on its new side
    delta = 1e-9 * max(1.0, abs(t_cur))
    slope = rhs(t_cur, y_cur)
    g_before = np.sign(switching(t_cur - delta, y_cur - delta * slope))
    g_after = np.sign(switching(t_cur + delta, y_cur + delta * slope))
    return {
        j: float(g_after[j] or 1.0) for j in range(n_g) if j in j_hit or g_after[j] != g_before[j]
    }
