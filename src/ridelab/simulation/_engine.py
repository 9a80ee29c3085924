"""The two integration paths: the compiled exponential integrator ("fast") and the scipy
LSODA reference ("scipy"). Both return raw state histories on the output grid; turning them
into a :class:`SimResult` is shared (:func:`assemble`), so the paths differ only in how they
integrate."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ridelab.actuators import ElectroHydraulic, disturbance
from ridelab.controllers import Controller
from ridelab.errors import SimulationError
from ridelab.roads import Road
from ridelab.simulation import _kernel as K
from ridelab.simulation._linear import closed_loop, discretise
from ridelab.vehicles import Vehicle

__all__ = ["Raw", "run_fast", "run_scipy", "stability_limit"]

DIVERGENCE_FACTOR = 100.0
"""A run whose actuator force exceeds this many times the cylinder's limit Ps A has diverged:
the model (paper eq. 1) bounds nothing once the valve saturates, so an unstable closed loop
grows without limit instead of stopping at a physical pressure."""


def divergence_message(controller: Controller, plant: Vehicle, actuator, peak: float) -> str:
    """Why a run stopped: the force reached, the bound, and the linearised loop's stability."""
    limit = actuator.params.Ps * actuator.params.A
    loop = closed_loop(plant, actuator, controller, float(controller.init_state()[0]))
    growth = float(np.max(np.linalg.eigvals(loop.L).real))
    return (
        f"the {controller.name} run diverged: actuator force reached {peak:.3g} N, more than "
        f"{DIVERGENCE_FACTOR:g} x the cylinder limit Ps A = {limit:.3g} N; the closed loop "
        f"linearised at theta0 has max Re eig {growth:+.3g} 1/s"
        + (" (unstable for this plant)" if growth > 0 else "")
    )


SCIPY_EVALUATIONS_PER_S = 20_000
"""Right-hand-side evaluations per simulated second (at least 100 000) after which the scipy
path gives up: a 5 s bump run needs 3 000-16 000 at rtol 1e-10; an unstable or chattering
loop needs millions."""


class _Budget(Exception):
    """Raised inside the scipy right-hand side when its evaluation budget is used up."""


RELIN_TOL = 1e-2
"""Relative drift of theta_hat from the linearisation point after which the fast engine
re-forms its matrices. The drift term is integrated explicitly (ETD2); at 1 % its stiffness
is ~1 % of the force loop's, far inside the explicit limit at the default step."""

_COMPILE_S: list[float] = []  # first-call compile/load time of the kernels, measured once


@dataclass(frozen=True, eq=False)
class Raw:
    """State histories on the output grid: ``x`` (N, 2n), ``f`` (N, m) hydraulic forces
    (None without hydraulics), ``xv`` (N, m) spool positions (None without lag),
    ``theta_hat`` (N,) and valve commands ``u`` (N, m) (None without a force loop, or u None
    when the path leaves it to :func:`assemble`), the road at the output times (``road``,
    None when the path did not sample it there), plus run facts (``extra``)."""

    t: np.ndarray
    S: np.ndarray  # (N, ns) C-contiguous state [x; f; x_v] the views below are taken from
    x: np.ndarray
    f: np.ndarray | None
    xv: np.ndarray | None
    theta_hat: np.ndarray | None
    u: np.ndarray | None
    n_steps: int
    n_saturated: int
    extra: dict
    road: np.ndarray | None = None


def compile_seconds() -> float:
    """Seconds the first compile (or numba cache load) of the kernels took in this process."""
    if not _COMPILE_S:
        _COMPILE_S.append(K.warm_up())
    return _COMPILE_S[0]


_LIMIT_CACHE: dict[bytes, float] = {}


def _loop_limit(L: np.ndarray) -> float:
    key = L.tobytes()
    if key not in _LIMIT_CACHE:
        if len(_LIMIT_CACHE) >= 64:
            _LIMIT_CACHE.pop(next(iter(_LIMIT_CACHE)))
        _LIMIT_CACHE[key] = 2.0 / float(np.max(np.abs(np.linalg.eigvals(L))))
    return _LIMIT_CACHE[key]


def stability_limit(plant: Vehicle, actuator, controller: Controller) -> float:
    """Largest step (s) the fast engine accepts for this closed loop.

    The linear part is integrated exactly, but saturation and the theta_hat drift enter as
    an explicit (ETD2RK) correction whose stiffness can reach that of the whole force loop;
    an explicit second-order stage is stable for h |lambda| < 2. The limit is therefore
    ``2 / max |lambda(L)|``. Without hydraulics (passive, ideal) the step is limited only by
    how finely the output is wanted, so the limit is infinite.
    """
    if controller.actuation != "valve":
        return np.inf
    return _loop_limit(closed_loop(plant, actuator, controller, controller.gains.theta0).L)


def _road_nodes(road: Road, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    W = np.ascontiguousarray(road.displacement(t), dtype=float)
    v = road.velocity(t)
    Wd = np.zeros((0, W.shape[1])) if v is None else np.ascontiguousarray(v, dtype=float)
    return W, Wd


def run_fast(
    plant: Vehicle,
    actuator: ElectroHydraulic | None,
    controller: Controller,
    road: Road,
    *,
    n_out: int,
    sub: int,
    h: float,
    x0: np.ndarray,
    f0: np.ndarray,
) -> Raw:
    """Integrate with the compiled exponential integrator: ``n_out - 1`` output intervals of
    ``sub`` steps of length ``h`` (s). Raises :class:`SimulationError` if ``h`` exceeds
    :func:`stability_limit`."""
    compile_s = compile_seconds()
    n_steps = (n_out - 1) * sub
    t_nodes = np.arange(n_steps + 1) * h
    W, Wd = _road_nodes(road, t_nodes)
    t_out = t_nodes[::sub]
    valve = controller.actuation == "valve"
    theta = float(controller.init_state()[0]) if valve else 0.0
    loop = closed_loop(plant, actuator, controller, theta)
    if valve and h > (limit := _loop_limit(loop.L)):
        raise SimulationError(
            f"integration step {h:g} s is too large for this closed loop: the fast engine "
            f"needs dt <= {limit:.3g} s (2 / fastest closed-loop rate); pass a smaller dt "
            "or output_dt"
        )
    disc = discretise(loop, h)
    s0 = np.concatenate([x0, f0 if loop.n_f else [], np.zeros(loop.n_v)])
    out = np.empty((n_out, loop.n_states))
    facts = {"compile_s": compile_s}
    if not valve:
        K.run_lti(s0, n_steps, sub, h, disc.PhiT, disc.GT, W, Wd, out)
        return Raw(
            t_out, out, out[:, : loop.n_x], None, None, None, None, n_steps, 0, facts, W[::sub]
        )
    law = controller.law_matrices()
    KT = np.ascontiguousarray(np.vstack([law.K0, law.K1, law.E1]).T)
    out_th = np.empty(n_out)
    out_u = np.empty((n_out, loop.n_f))
    out[0], out_th[0] = s0, theta
    s, th = s0.copy(), np.array([theta])
    counters = np.zeros(1, dtype=np.int64)
    k, n_relin = 0, 0
    while True:
        k = K.run_force_loop(
            s, th, k, n_steps, sub, 0.0, h, disc.PhiT, disc.GT, disc.Gn1T, disc.Gn2T, W, Wd,
            loop.n_f, loop.n_x + loop.n_f, KT, loop.prm, RELIN_TOL, out, out_th, out_u,
            counters,
        )  # fmt: skip
        if k >= n_steps:
            break
        # theta_hat drifted: re-form L about the new estimate and go on from step k
        loop = closed_loop(plant, actuator, controller, float(th[0]))
        disc = discretise(loop, h)
        n_relin += 1
    nx, m = loop.n_x, loop.n_f
    xv = out[:, nx + m :] if loop.n_v else None
    facts["n_relinearised"] = n_relin
    return Raw(
        t_out, out, out[:, :nx], out[:, nx : nx + m], xv, out_th, out_u, n_steps,
        int(counters[0]), facts, W[::sub],
    )  # fmt: skip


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
) -> Raw:
    """Reference path: ``scipy.integrate.solve_ivp`` (LSODA) on the readable numpy model.

    The right-hand side uses the controllers' and actuator's numpy methods (not the compiled
    kernels), so agreement with the fast path checks both the integrator and the compiled
    laws. Integration restarts at every road breakpoint and disturbance switch so that no
    step straddles a kink.
    """
    from scipy.integrate import solve_ivp

    n_x, m = plant.n_states, plant.n_corners
    valve = controller.actuation == "valve"
    lag = valve and actuator.params.spool_tau > 0.0
    n_f = m if valve else 0
    n_v = m if lag else 0
    c0 = controller.init_state()
    Ap, Bp, Bw, C2dot = plant.Ap, plant.Bp, plant.Bw, plant.C2dot
    d_amp = actuator.params.d_amp if valve else 0.0
    counts = {"saturated": 0, "evaluations": 0}
    budget = max(100_000, int(SCIPY_EVALUATIONS_PER_S * float(t_out[-1])))

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        counts["evaluations"] += 1
        if counts["evaluations"] > budget:
            raise _Budget
        x = y[:n_x]
        f = y[n_x : n_x + n_f] if valve else np.zeros(m)
        cs = y[n_x + n_f + n_v :]
        cmd, cs_dot = controller.command(t, x, f, cs)
        force = f if valve else cmd
        x_dot = Ap @ x + Bp @ force + Bw @ road(t)
        if not valve:
            return np.concatenate([x_dot, cs_dot])
        d = disturbance(t, d_amp)
        if lag:
            xv = y[n_x + n_f : n_x + n_f + n_v]
            xv_dot = (cmd - xv) / actuator.params.spool_tau
            opening = xv
        else:
            xv_dot = np.zeros(0)
            opening = cmd
        if np.any(actuator.flow(opening, f)[1]):
            counts["saturated"] += 1
        f_dot = actuator.force_rate(f, opening, C2dot @ x, d)
        return np.concatenate([x_dot, f_dot, xv_dot, cs_dot])

    f_bound = DIVERGENCE_FACTOR * actuator.params.Ps * actuator.params.A if valve else np.inf

    def diverged(t: float, y: np.ndarray) -> float:
        """Zero when a force leaves the divergence bound: stops LSODA before it grinds."""
        return f_bound - np.max(np.abs(y[n_x : n_x + n_f])) if valve else 1.0

    diverged.terminal = True

    y0 = np.concatenate([x0, f0[:n_f], np.zeros(n_v), c0])
    scale = np.concatenate(
        [
            np.full(plant.n_dof, 1e-2),
            np.full(plant.n_dof, 1e-1),
            np.full(n_f, 1e2),
            np.full(n_v, 1e-5),
            np.abs(c0) + 1.0,
        ]
    )
    t_end = float(t_out[-1])
    cuts = {0.0, t_end, *(b for b in road.breakpoints if 0.0 < b < t_end)}
    if valve and d_amp > 0:
        cuts |= {k + 0.5 for k in range(int(t_end + 1)) if k + 0.5 < t_end}
    edges = sorted(cuts)
    ys = np.empty((len(t_out), len(y0)))
    y, n_fev = y0, 0
    for ta, tb in itertools.pairwise(edges):
        sel = (t_out >= ta) & (t_out <= tb)
        t_eval = np.unique(np.concatenate([t_out[sel], [tb]]))
        try:
            sol = solve_ivp(
                rhs, (ta, tb), y, method="LSODA", t_eval=t_eval, rtol=rtol, atol=rtol * scale,
                events=diverged,
            )  # fmt: skip
        except _Budget:
            raise SimulationError(
                f"the scipy reference gave up at t = {ta:g}..{tb:g} s after "
                f"{budget} right-hand-side evaluations: the closed loop is "
                "unstable or chatters (valve saturation) here; method='fast' reports why"
            ) from None
        if sol.status == 1:  # the divergence event fired
            peak = float(np.max(np.abs(sol.y_events[0][-1][n_x : n_x + n_f])))
            raise SimulationError(divergence_message(controller, plant, actuator, peak))
        if not sol.success:
            raise SimulationError(f"scipy reference failed on [{ta}, {tb}] s: {sol.message}")
        ys[sel] = sol.y.T[np.searchsorted(t_eval, t_out[sel])]
        y, n_fev = sol.y[:, -1], n_fev + sol.nfev
    th = controller.theta_hat(ys[:, n_x + n_f + n_v :]) if valve else None
    return Raw(
        t_out,
        np.ascontiguousarray(ys[:, : n_x + n_f + n_v]),
        ys[:, :n_x],
        ys[:, n_x : n_x + n_f] if valve else None,
        ys[:, n_x + n_f : n_x + n_f + n_v] if lag else None,
        th,
        None,
        n_fev,
        counts["saturated"],
        {"rtol": rtol, "n_fev": n_fev},
    )
