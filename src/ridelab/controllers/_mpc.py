"""Constrained model predictive control, ``mpc`` and ``mpc-preview``, solved by OSQP.

Every ``1 / rate`` s the controller measures the state, predicts the car over ``H``
samples with the sampled model of :func:`~ridelab.controllers._preview.preview_model`
(the force held over each sample) and applies the first force of the plan that minimises
``lqr``'s cost (the weights of ``[lqr]``, integrated exactly over each sample) plus the
terminal cost ``x_H' P x_H`` of the discrete Riccati solution, subject to

- the forces: ``|F_i| <= [design] force_limit`` at every sample of the plan;
- the suspension travel: ``|s_i| <= travel_margin y_max`` at every predicted sample;
- optionally the dynamic tyre load: ``|k_t y~_i / W_i| <= tyre_load_max``.

Both predict in the deviation ``x~ = x + G w`` from the static equilibrium on the road.
``mpc`` reads the full state and the tyre deflections (both privileged, as ``lqr``'s state
is), which give the road under each wheel, ``w = y - tyre``, and predicts a road that stays
where it is; ``mpc-preview`` reads the full state and the road ahead of each wheel
(``[preview]``: range, noise, bias; its samples at the MPC's rate over ``[preview]
horizon``), predicts with its increments (a road beyond the preview stays where it was
last seen), and adds the rest of a preview longer than the horizon to the terminal cost.
With the terminal cost, the unconstrained plan's first force is the sampled-data LQR's on
the deviation, ``-K x~`` (``mpc``) or :mod:`lq-preview <ridelab.controllers._preview>`'s
(``mpc-preview``), for any horizon (the principle of optimality): where no constraint
binds, the MPC *is* that LQ law.

The quadratic programme is condensed onto the forces (``H m`` variables), set up once and
solved each sample by OSQP, warm-started from the previous plan shifted by one sample and
the previous multipliers (both in the law's state, so a run does not depend on what the
solver did before it). When a solve does not return a solution (infeasible, the iteration
or time limit), the law falls back, explicitly: first to the plan that exceeds the travel
and tyre bounds least within the force limits (an exact-penalty softening of those
bounds: always feasible), then to the previous plan's next force if there
is one, else the sampled LQR's force clipped to the force limit. Every sample's outcome is
the output column ``law_fallback`` (0 where the force applied is the solution, else the
fallback's level, :meth:`MPC.step`), which the run's metrics count and the validity
verdict reports (``sim.law_fallback``).

Mayne, Rawlings, Rao & Scokaert (2000), "Constrained model predictive control: stability
and optimality", Automatica 36(6); Stellato et al. (2020), "OSQP: an operator splitting
solver for quadratic programs", Math. Prog. Comp. 12; for suspensions Göhrle, Schindler,
Wagner & Sawodny (2014), "Design and vehicle implementation of preview active suspension
controllers", IEEE TCST 22(3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse

from ridelab.config import Config
from ridelab.controllers._baselines import tyre_load_rows
from ridelab.controllers._preview import PreviewModel, preview_model, preview_sensor
from ridelab.controllers._sampled import SampledController
from ridelab.errors import ConfigError
from ridelab.vehicles import Vehicle, build_vehicle

__all__ = ["MPC", "MPCProblem", "mpc_controller", "mpc_problem"]


@dataclass(frozen=True, eq=False)
class MPCProblem:
    """The condensed QP of one MPC on one car: ``min 1/2 U'Hq U + q'U`` s.t.
    ``lo <= A U <= hi``, with ``q = Mq c + Ms s_H`` for the free response ``c`` (all the
    predicted states with ``U = 0``) and ``lo, hi = b_lo - Ac c, b_hi - Ac c`` plus the
    road's part of the travel (``Aw w``).

    Attributes
    ----------
    model : the sampled model and cost.
    H : horizon (samples); m, n : forces and states.
    S0, Td : the free response ``c = S0 x0 + Td D`` ((H+1) n) of the state and the road
        increments ``D`` (H m, samples first).
    Tu : the forces' response ((H+1) n, H m).
    Hq, Mq, Ms : the Hessian, and the maps of ``c`` and of the terminal linear term ``s_H``.
    A, Ac, b_lo, b_hi, Aw : the constraints on ``U`` (forces, travel, tyre load).
    n_force, n_travel, n_tyre : rows of each kind.
    """

    model: PreviewModel
    H: int
    m: int
    n: int
    S0: np.ndarray
    Td: np.ndarray
    Tu: np.ndarray
    Hq: np.ndarray
    Mq: np.ndarray
    Ms: np.ndarray
    A: np.ndarray
    Ac: np.ndarray
    b_lo: np.ndarray
    b_hi: np.ndarray
    Aw: np.ndarray
    n_force: int
    n_travel: int
    n_tyre: int

    def qp(
        self, x0: np.ndarray, D: np.ndarray, w: np.ndarray, s_H: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(Hq, q, lo, hi)`` at the measured state ``x0`` (deviation coordinates), the
        road increments ``D`` (H, m), the road heights ``w`` (H, m) at the predicted
        samples 1..H and the terminal linear term ``s_H`` (n)."""
        c = self.S0 @ x0 + self.Td @ D.reshape(-1)
        q = self.Mq @ c + self.Ms @ s_H
        shift = self.Ac @ c - self.Aw @ w.reshape(-1)
        return self.Hq, q, self.b_lo - shift, self.b_hi - shift


def mpc_problem(
    car: Vehicle,
    model: PreviewModel,
    H: int,
    *,
    force_limit: float,
    travel_limit: float,
    tyre_load_max: float | None,
) -> MPCProblem:
    """Condense the MPC of ``car`` over ``H`` samples of ``model`` (see :class:`MPCProblem`).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> cfg = load_config("sun2013-quarter")
    >>> car = build_vehicle(cfg)
    >>> prob = mpc_problem(car, preview_model(car, cfg.lqr, 100.0), 20, force_limit=2000.0,
    ...                    travel_limit=0.09, tyre_load_max=None)
    >>> prob.Hq.shape, prob.A.shape, prob.n_travel            # 20 forces; force + travel rows
    ((20, 20), (40, 20), 20)
    """
    Ad, Bd, Ed = model.Ad, model.Bd, model.Ed
    n, m = Bd.shape
    N = (H + 1) * n
    S0 = np.zeros((N, n))
    Tu = np.zeros((N, H * m))
    Td = np.zeros((N, H * m))
    S0[:n] = np.eye(n)
    for j in range(1, H + 1):
        S0[j * n : (j + 1) * n] = Ad @ S0[(j - 1) * n : j * n]
        Tu[j * n : (j + 1) * n] = Ad @ Tu[(j - 1) * n : j * n]
        Td[j * n : (j + 1) * n] = Ad @ Td[(j - 1) * n : j * n]
        Tu[j * n : (j + 1) * n, (j - 1) * m : j * m] += Bd
        Td[j * n : (j + 1) * n, (j - 1) * m : j * m] += Ed
    Qbar = scipy.linalg.block_diag(*([model.Qd] * H + [model.P]))
    Nbar = np.zeros((N, H * m))
    for j in range(H):
        Nbar[j * n : (j + 1) * n, j * m : (j + 1) * m] = model.Nd
    Rbar = np.kron(np.eye(H), model.Rd)
    Hq = 2.0 * (Tu.T @ Qbar @ Tu + Tu.T @ Nbar + Nbar.T @ Tu + Rbar)
    Hq = 0.5 * (Hq + Hq.T)
    Mq = 2.0 * (Tu.T @ Qbar + Nbar.T)
    Ms = 2.0 * Tu[H * n :].T
    # constraints: forces, then travel at samples 1..H, then tyre load at samples 1..H
    rows_A = [np.eye(H * m)]
    rows_Ac = [np.zeros((H * m, N))]
    lo = [np.full(H * m, -force_limit)]
    hi = [np.full(H * m, force_limit)]
    rows_Aw = [np.zeros((H * m, H * m))]

    def bound(out: np.ndarray, limit: float, road: np.ndarray) -> None:
        """|out x_j - road w_j| <= limit at the predicted samples j = 1..H."""
        sel = np.kron(np.eye(H + 1)[1:], out)  # (H m, (H + 1) n): out x_j
        rows_A.append(sel @ Tu)
        rows_Ac.append(sel)
        lo.append(np.full(H * m, -limit))
        hi.append(np.full(H * m, limit))
        rows_Aw.append(np.kron(np.eye(H), road))

    # travel s = C2 x = C2 (x~ - G w): the road's own part, C2 G w_j, moves the bounds
    bound(car.C2, travel_limit, car.C2 @ model.G)
    n_tyre = 0
    if tyre_load_max is not None:
        bound(tyre_load_rows(car), tyre_load_max, np.zeros((m, m)))
        n_tyre = H * m
    return MPCProblem(
        model=model, H=H, m=m, n=n, S0=S0, Td=Td, Tu=Tu, Hq=Hq, Mq=Mq, Ms=Ms,
        A=np.vstack(rows_A), Ac=np.vstack(rows_Ac), b_lo=np.concatenate(lo),
        b_hi=np.concatenate(hi), Aw=np.vstack(rows_Aw), n_force=H * m, n_travel=H * m,
        n_tyre=n_tyre,
    )  # fmt: skip


_SOLVED = ("solved",)  # OSQP's status strings of a solution the law applies
_SLACK_PRICE = 1e4  # per metre-equivalent of bound exceeded, in the normalised cost: exact
_SLACK_Q = 1e2  # (far above any multiplier of the hard problem), plus a small quadratic


class MPC(SampledController):
    """Constrained MPC on the full state, solved by OSQP every sample (module docstring).

    Parameters
    ----------
    problem
        The condensed QP (:func:`mpc_problem`).
    rate
        Sample rate (Hz); the model's.
    preview
        The road preview (``mpc-preview``) at the MPC's spacing, or None (``mpc``).
    eps, max_iter, time_limit
        OSQP's tolerance, iteration limit and time limit per solve (0: none).
    name
        Display name.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> law = make_controller("mpc", load_config("sun2013-quarter"))
    >>> law.rate, law.problem.H, law.state_names
    (100.0, 20, ('law_fallback',))
    >>> x = np.array([0.0, 0.0, 0.5, 0.0])          # the body rising at 0.5 m/s
    >>> u, state = law.step(0.0, np.concatenate([x, [0.0]]), law.reset(None))  # x, tyre1
    >>> bool(abs(u[0] + law.problem.model.K[0] @ x) < 1e-3 * abs(u[0])), state[0]   # = -K x
    (True, np.float64(0.0))
    """

    state_names = ("law_fallback",)

    def __init__(
        self,
        problem: MPCProblem,
        *,
        rate: float,
        preview: Any = None,
        eps: float = 1e-6,
        max_iter: int = 4000,
        time_limit: float = 0.0,
        name: str = "mpc",
    ) -> None:
        m = problem.m
        # without a preview, the road under each wheel from its tyre deflection (w = y - tyre)
        sensors = ["x"] if preview is not None else ["x", *(f"tyre{i + 1}" for i in range(m))]
        super().__init__(rate, sensors, m, name=name, preview=preview)
        self._nb = problem.n // 2 - m  # body coordinates before the wheels in q
        self.problem = problem
        self.eps, self.max_iter, self.time_limit = float(eps), int(max_iter), float(time_limit)
        if preview is not None:
            want = np.arange(len(preview.times)) / float(rate)
            if not np.allclose(preview.times, want, rtol=0.0, atol=1e-9 / float(rate)):
                raise ConfigError(
                    "an MPC's preview must be a window from 0 s at its own spacing 1 / rate "
                    f"(RoadPreview.window(horizon, {1.0 / rate:g})), got times "
                    f"{list(preview.times)[:4]}..."
                )
        self._solver: Any = None
        self._relaxed: Any = None
        # the QP in forces over the cost's force scale (the force whose held cost over a
        # sample is 1: 1/sqrt(r_force), ~3 kN), its cost over its Hessian's scale: OSQP
        # converges in tens of iterations instead of thousands (measured, sun2013 class C)
        mdl = problem.model
        S = float(1.0 / np.sqrt(np.mean(np.diag(mdl.Rd)) / mdl.T))
        self._scales = (S, float(np.max(np.abs(problem.Hq))) * S * S)
        self._n_pv = 0 if preview is None else len(preview.times)
        self._s_gain = self._terminal_gains()

    def _terminal_gains(self) -> np.ndarray:
        """``s_H = sum_j S_j d_{H+j}`` for the previewed increments beyond the horizon."""
        extra = max(0, self._n_pv - 1 - self.problem.H)
        mdl = self.problem.model
        Ac = mdl.Ad - mdl.Bd @ mdl.K
        out = np.zeros((extra, self.problem.n, self.problem.m))
        v = Ac.T @ mdl.P @ mdl.Ed
        for j in range(extra):
            out[j] = v
            v = Ac.T @ v
        return out

    # the state: [fallback flag, plan (H m), multipliers (rows)]
    def reset(self, rng: np.random.Generator | None) -> np.ndarray:
        # a fresh solver per run: OSQP adapts its step size rho as it goes, so a solver
        # carried from one run to the next would make the second run differ from the first
        self._solver = self._relaxed = None
        return np.zeros(1 + self.problem.H * self.problem.m + self.problem.A.shape[0])

    def _osqp(self, relaxed: bool = False) -> Any:
        """The solver of the QP (set up once), or of its relaxation: the travel and tyre
        bounds softened by a slack ``e >= 0`` per row at an exact-penalty price, so the
        plan exceeds them as little as the force limits allow (always feasible)."""
        if (self._relaxed if relaxed else self._solver) is None:
            import osqp

            prob = self.problem
            S, c = self._scales
            nu = prob.H * prob.m
            P = np.triu(prob.Hq) * (S * S / c)
            A = prob.A * S
            lo, hi = prob.b_lo, prob.b_hi
            if relaxed:
                ns = len(prob.A) - prob.n_force
                At = A[prob.n_force :]
                P = scipy.linalg.block_diag(P, _SLACK_Q * np.eye(ns))
                A = np.block([
                    [A[: prob.n_force], np.zeros((prob.n_force, ns))],
                    [At, np.eye(ns)], [At, -np.eye(ns)], [np.zeros((ns, nu)), np.eye(ns)],
                ])  # fmt: skip
                inf = np.full(ns, np.inf)
                lo = np.concatenate([lo[: prob.n_force], lo[prob.n_force :], -inf, np.zeros(ns)])
                hi = np.concatenate([hi[: prob.n_force], inf, hi[prob.n_force :], inf])
            solver = osqp.OSQP()
            solver.setup(
                P=scipy.sparse.csc_matrix(P), q=np.zeros(P.shape[0]),
                A=scipy.sparse.csc_matrix(A), l=lo, u=hi, eps_abs=self.eps, eps_rel=self.eps,
                max_iter=self.max_iter, warm_starting=True, polishing=False, verbose=False,
                **({"time_limit": self.time_limit} if self.time_limit else {}),
            )  # fmt: skip
            if relaxed:
                self._relaxed = solver
            else:
                self._solver = solver
        return self._relaxed if relaxed else self._solver

    def split(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(x0, D, w, s_H)`` of the QP from the measurement ``y`` = [x; preview]."""
        prob = self.problem
        n, m, H = prob.n, prob.m, prob.H
        x = np.asarray(y[:n], dtype=float)
        if self.preview is None:  # the road stays where it is under each wheel
            w0 = x[self._nb : self._nb + m] - np.asarray(y[n : n + m], dtype=float)
            return x + prob.model.G @ w0, np.zeros((H, m)), np.tile(w0, (H, 1)), np.zeros(n)
        pv = np.asarray(y[n : n + m * self._n_pv], dtype=float).reshape(m, self._n_pv).T
        x0 = x + prob.model.G @ pv[0]
        heights = np.vstack([pv, np.repeat(pv[-1:], max(0, H + 1 - self._n_pv), axis=0)])
        D = np.diff(heights[: H + 1], axis=0)
        w = heights[1 : H + 1]
        s_H = np.zeros(n)
        if len(self._s_gain):
            d_after = np.diff(pv[H:], axis=0)
            s_H = np.einsum("jnm,jm->n", self._s_gain, d_after)
        return x0, D, w, s_H

    def solve(
        self, y: np.ndarray, state: np.ndarray, *, relaxed: bool = False
    ) -> tuple[np.ndarray, str, np.ndarray]:
        """One QP at measurement ``y``, warm-started from ``state``: (plan (H, m), OSQP's
        status, multipliers). ``relaxed``: with the force limits only (always feasible)."""
        prob = self.problem
        x0, D, w, s_H = self.split(y)
        _, q, lo, hi = prob.qp(x0, D, w, s_H)
        S, c = self._scales
        solver = self._osqp(relaxed)
        Hm = prob.H * prob.m
        plan0 = np.asarray(state[1 : 1 + Hm]).reshape(prob.H, prob.m)
        warm = np.vstack([plan0[1:], plan0[-1:]]).reshape(-1) / S
        if relaxed:
            nf, ns = prob.n_force, len(prob.A) - prob.n_force
            inf = np.full(ns, np.inf)
            solver.update(
                q=np.concatenate([q * (S / c), np.full(ns, _SLACK_PRICE)]),
                l=np.concatenate([lo[:nf], lo[nf:], -inf, np.zeros(ns)]),
                u=np.concatenate([hi[:nf], inf, hi[nf:], inf]),
            )
            solver.warm_start(x=np.concatenate([warm, np.zeros(ns)]))
        else:
            solver.update(q=q * (S / c), l=lo, u=hi)
            duals = np.asarray(state[1 + Hm :], dtype=float)  # the scaled QP's
            solver.warm_start(x=warm, y=duals)
        res = solver.solve(raise_error=False)
        status = str(res.info.status)
        if res.x is None or not np.all(np.isfinite(res.x)):
            return np.full((prob.H, prob.m), np.nan), status, np.zeros(0)
        duals = np.asarray(res.y, dtype=float) if not relaxed else np.zeros(0)
        return res.x[:Hm].reshape(prob.H, prob.m) * S, status, duals

    def step(self, t: float, y: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Solve; on failure fall back, explicitly (``law_fallback``): 1, the plan that
        exceeds the travel and tyre bounds least within the force limits (they cannot all
        be met); 2, the last plan's next force; 3, the sampled LQR's force, clipped."""
        prob = self.problem
        Hm = prob.H * prob.m
        new = np.array(state, dtype=float, copy=True)
        for level, relaxed in ((0.0, False), (1.0, True)):
            plan, status, duals = self.solve(y, state, relaxed=relaxed)
            if status in _SOLVED:
                new[0] = level
                new[1 : 1 + Hm] = plan.reshape(-1)
                new[1 + Hm :] = 0.0
                new[1 + Hm : 1 + Hm + len(duals)] = duals
                return plan[0].copy(), new
        old = np.asarray(state[1 : 1 + Hm]).reshape(prob.H, prob.m)
        limit = prob.b_hi[0]
        if np.any(old) and prob.H > 1:
            new[0], u = 2.0, old[1]
        else:
            new[0], u = 3.0, -prob.model.K @ self.split(y)[0]
        new[1 : 1 + Hm] = np.vstack([old[1:], old[-1:]]).reshape(-1)
        new[1 + Hm :] = 0.0
        return np.clip(u, -limit, limit), new

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "horizon_samples": self.problem.H, "solver": "osqp"}


def mpc_controller(config: Config, *, preview: bool) -> MPC:
    """``mpc`` (``preview=False``) or ``mpc-preview`` on ``config``'s car and ``[mpc]``.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> law = mpc_controller(load_config("sun2013-quarter"), preview=True)
    >>> law.name, len(law.preview.times), law.problem.n_travel      # 0.2 s at 100 Hz
    ('mpc-preview', 21, 20)
    """
    p = config.mpc
    car = build_vehicle(config)
    rate = p.rate
    H = round(p.horizon * rate)
    pv = preview_sensor(config, rate) if preview else None
    if preview and pv is None:
        raise ConfigError("mpc-preview needs a road preview: set [preview] horizon > 0")
    model = preview_model(car, config.lqr, rate)
    if config.design.force_limit is None:
        raise ConfigError("mpc needs a force limit: set [design] force_limit (N)")
    prob = mpc_problem(
        car, model, H, force_limit=float(config.design.force_limit),
        travel_limit=p.travel_margin * car.params.y_max, tyre_load_max=p.tyre_load_max,
    )  # fmt: skip
    return MPC(prob, rate=rate, preview=pv, eps=p.eps, max_iter=int(p.max_iter),
               time_limit=p.time_limit, name="mpc-preview" if preview else "mpc")  # fmt: skip
