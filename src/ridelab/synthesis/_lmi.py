"""The LMI solve of the H-infinity virtual-force design (spec Sec. 2, paper Lemma 1).

With X = P^-1, Y = H X and g = gamma^2 (a variable for gamma^2, so everything is linear), the
problem solved is, in the scaled coordinates of :mod:`ridelab.synthesis._scaling`::

    minimise g subject to
    (5)  [[A X + X A' + Bp Y + Y' Bp',  Bd,    (Cz X + Dz Y)'],
          [*,                           -g I,  0            ],
          [*,                           *,     -I           ]]  <= -eps I
    (6)  sigma C2_i X C2_i' / y_max^2 <= 1 - eps               i = 1..m   (if y_max)
    (F)  [[-1, sqrt(sigma)/f_max Y_i], [*, -X]]  <= -eps I     i = 1..m   (if force_limit)
         X >= eps I                                                       (if no (F))

(5) is the paper's LMI after the congruence diag(X, I, I); with a control penalty rho the
performance output is z = [C1 x; rho F], i.e. Cz = [C1; 0], Dz = [0; rho I] (the standard
state-feedback H-infinity LMI with D12). (6) is the Schur complement of the paper's
``[[-1, sqrt(sigma) C2_i X], [*, -y_max^2 X]] < 0`` (exact, given X > 0), written as the scalar
it is: the 2n+1 blocks cost Clarabel about three times the solve time for nothing. The force
LMI (F) is the spec's ``[[-1, sqrt(sigma) Y_i], [*, -f_max^2 X]] < 0`` divided by f_max (a
congruence). The certification re-evaluates the paper's own blocks, unreduced, in SI.

Strict inequalities are imposed with the explicit margin ``eps`` = :data:`LMI_MARGIN` = 1e-6 in
the scaled coordinates, where the blocks' entries are of order 1 to 100 and X of order 1 to 100:
10^4 times the solver tolerance (:data:`SOLVER_OPTIONS`, 1e-10), so that the returned point
satisfies the strict inequalities despite solver error, and small enough not to move gamma
measurably (< 1e-5 relative on the presets). The certification re-checks every block against
zero, not against the margin.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab.errors import DesignError
from ridelab.synthesis._request import LMI_MARGIN, SOLVER_OPTIONS, DesignRequest
from ridelab.synthesis._scaling import Scaling

__all__ = ["LMI_MARGIN", "LMISolution", "ScaledProblemData", "scaled_data", "solve_lmi"]


@dataclass(frozen=True, eq=False)
class ScaledProblemData:
    """The model in scaled coordinates: ``A = S^-1 Ap S``, ``Bp = S^-1 Bp f``, ``Bd = S^-1 Bd``,
    ``Cz = Cz S``, ``Dz = Dz f``, ``C2 = C2 S`` (disturbance and outputs stay SI)."""

    A: np.ndarray
    Bp: np.ndarray
    Bd: np.ndarray
    Cz: np.ndarray
    Dz: np.ndarray
    C2: np.ndarray


def scaled_data(request: DesignRequest, scaling: Scaling) -> ScaledProblemData:
    """Transform the request's matrices to the scaled coordinates of ``scaling``."""
    s = np.asarray(scaling.state)
    f = scaling.force
    return ScaledProblemData(
        A=request.Ap * s[None, :] / s[:, None],
        Bp=request.Bp * f / s[:, None],
        Bd=request.Bd / s[:, None],
        Cz=request.Cz * s[None, :],
        Dz=request.Dz * f,
        C2=request.C2 * s[None, :],
    )


@dataclass(frozen=True, eq=False)
class LMISolution:
    """The solver's point, in SI and in the scaled coordinates.

    Attributes
    ----------
    X, P : ndarray (2n x 2n)
        X = P^-1 (SI).
    Y, H : ndarray (m x 2n)
        Y = H X and the gain H (N per state unit).
    X_scaled, Y_scaled : ndarray
        The same point in the scaled coordinates (what the solver returned).
    gamma : float
        The LMI bound: sqrt of the returned g.
    gamma_min : float
        The minimum gamma (equals ``gamma`` unless a gamma relaxation was solved).
    status : str
        cvxpy status of the last solve (``optimal`` is the only acceptable one).
    solve_time_s : float
        Wall time of building and solving all problems (s).
    iterations : int
        Interior-point iterations of all solves.
    """

    X: np.ndarray
    Y: np.ndarray
    H: np.ndarray
    P: np.ndarray
    X_scaled: np.ndarray
    Y_scaled: np.ndarray
    gamma: float
    gamma_min: float
    status: str
    solve_time_s: float
    iterations: int


def _build(
    cp: Any,
    data: ScaledProblemData,
    request: DesignRequest,
    scaling: Scaling,
    *,
    space: bool,
    force: bool,
    gamma2: float | None = None,
) -> tuple[Any, Any, Any, Any]:
    """cvxpy problem of the module docstring; with ``gamma2`` fixed, the relaxation problem."""
    n, m = request.n_states, request.n_inputs
    eps = LMI_MARGIN
    X = cp.Variable((n, n), symmetric=True, name="X")
    Y = cp.Variable((m, n), name="Y")
    g = cp.Variable(nonneg=True, name="gamma2") if gamma2 is None else gamma2
    nd, nz = data.Bd.shape[1], data.Cz.shape[0]
    AXB = data.A @ X + data.Bp @ Y
    Z = data.Cz @ X + data.Dz @ Y
    M = cp.bmat(
        [
            [AXB + AXB.T, data.Bd, Z.T],
            [data.Bd.T, -g * np.eye(nd), np.zeros((nd, nz))],
            [Z, np.zeros((nz, nd)), -np.eye(nz)],
        ]
    )
    # M is symmetric by construction; the explicit symmetrisation tells cvxpy so.
    constraints = [(M + M.T) / 2 << -eps * np.eye(n + nd + nz)]
    if space and request.y_max is not None:
        w = request.sigma / request.y_max**2
        constraints += [w * (c @ X @ c) <= 1.0 - eps for c in data.C2]
    if force and request.force_limit is not None:
        k = np.sqrt(request.sigma) * scaling.force / request.force_limit
        for i in range(m):
            row = k * Y[i : i + 1, :]
            block = cp.bmat([[-np.ones((1, 1)), row], [row.T, -X]])
            constraints.append((block + block.T) / 2 << -eps * np.eye(n + 1))
    else:
        constraints.append(X >> eps * np.eye(n))
    if gamma2 is None:
        objective = cp.Minimize(g)
    else:
        # Relaxation: gamma^2 fixed, minimise phi, the guaranteed peak-force bound
        # max_i sigma Y_i X^-1 Y_i' (in scaled force units squared): the force LMI with f_max^2
        # made a variable. Minimising the norm of Y instead (with a floor on X) was tried and
        # made |H| larger; this halves it on the full car at delta = 0.1.
        phi = cp.Variable(nonneg=True, name="phi")
        for i in range(m):
            row = np.sqrt(request.sigma) * Y[i : i + 1, :]
            block = cp.bmat([[-cp.reshape(phi, (1, 1), order="C"), row], [row.T, -X]])
            constraints.append((block + block.T) / 2 << 0)
        objective = cp.Minimize(phi)
    return cp.Problem(objective, constraints), X, Y, g


_SOLVER_FAILED = "solver_error"


def _run(cp: Any, problem: Any, solver: str) -> tuple[str, int]:
    """Solve; a solver exception becomes the status ``solver_error`` (diagnosed by the caller,
    so the user never sees a raw cvxpy traceback)."""
    try:
        with warnings.catch_warnings():
            # cvxpy warns "Solution may be inaccurate"; the status says so and is reported.
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=solver, **SOLVER_OPTIONS[solver])
    except cp.error.SolverError:
        return _SOLVER_FAILED, 0
    stats = problem.solver_stats
    iters = int(stats.num_iters) if stats is not None and stats.num_iters is not None else 0
    return str(problem.status), iters


def solve_lmi(request: DesignRequest, scaling: Scaling) -> LMISolution:
    """Solve the LMIs of the module docstring (and the gamma relaxation, if asked for).

    Returns
    -------
    LMISolution
        Also when the status is not ``optimal`` (e.g. ``optimal_inaccurate``): judging the
        point is the certification's job.

    Raises
    ------
    DesignError
        The problem is infeasible or the solver broke down on it (the message names the
        constraint set found responsible), or the solver returned no point.
    """
    _check_space_resolvable(request, scaling)
    import cvxpy as cp  # heavy: imported only when a design is actually solved

    t0 = time.perf_counter()
    data = scaled_data(request, scaling)
    problem, X, Y, g = _build(cp, data, request, scaling, space=True, force=True)
    status, iters = _run(cp, problem, request.solver)
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE, _SOLVER_FAILED):
        raise DesignError(_diagnose_infeasible(cp, data, request, scaling, status))
    if X.value is None or Y.value is None or g.value is None:
        raise DesignError(f"the solver {request.solver} returned no solution (status {status})")
    Xs, Ys = np.asarray(X.value), np.asarray(Y.value)
    gamma_min = float(np.sqrt(max(float(g.value), 0.0)))
    gamma = gamma_min

    if request.gamma_relax > 0 and status == cp.OPTIMAL:
        gamma = (1.0 + request.gamma_relax) * gamma_min
        problem, X, Y, _ = _build(
            cp, data, request, scaling, space=True, force=True, gamma2=gamma**2
        )
        status, iters2 = _run(cp, problem, request.solver)
        iters += iters2
        if X.value is None or Y.value is None:
            raise DesignError(
                f"the gamma relaxation (gamma = (1 + {request.gamma_relax:g}) gamma_min) returned "
                f"no solution (status {status}) although the min-gamma problem was solved: a "
                "solver failure; try gamma_relax = 0"
            )
        Xs, Ys = np.asarray(X.value), np.asarray(Y.value)
    elapsed = time.perf_counter() - t0

    Xs = (Xs + Xs.T) / 2
    s = np.asarray(scaling.state)
    f = scaling.force
    # H = Y X^-1 is formed in the scaled coordinates, where X is far better conditioned
    # (cond ~1e2 against ~1e4 in SI on the full car), then mapped back: H = f H_s S^-1.
    try:
        Hs = np.linalg.solve(Xs, Ys.T).T
        Xs_inv = np.linalg.inv(Xs)
    except np.linalg.LinAlgError:
        raise DesignError(
            f"the solver {request.solver} returned a singular X (status {status}); "
            "no gain H = Y X^-1 can be formed"
        ) from None
    return LMISolution(
        X=Xs * s[:, None] * s[None, :],
        Y=f * Ys * s[None, :],
        H=f * Hs / s[None, :],
        P=(Xs_inv + Xs_inv.T) / 2 / s[:, None] / s[None, :],
        X_scaled=Xs,
        Y_scaled=Ys,
        gamma=gamma,
        gamma_min=gamma_min,
        status=status,
        solve_time_s=elapsed,
        iterations=iters,
    )


def _space_floor(request: DesignRequest, scaling: Scaling) -> float:
    """Smallest y_max (m) the constraints (6) can meet at all: X_s >= eps I is imposed (or
    implied by the force LMIs), so sigma C2_i X C2_i' >= sigma eps |C2_i S|^2."""
    c2 = request.C2 * np.asarray(scaling.state)[None, :]
    eps = LMI_MARGIN
    return float(np.sqrt(request.sigma * eps / (1.0 - eps)) * np.max(np.linalg.norm(c2, axis=1)))


def _check_space_resolvable(request: DesignRequest, scaling: Scaling) -> None:
    if request.y_max is None:
        return
    floor = _space_floor(request, scaling)
    if request.y_max <= floor:
        raise DesignError(
            f"infeasible: the suspension-space constraints (6) with y_max = {request.y_max:g} m, "
            f"sigma = {request.sigma:g} cannot be met: at the LMI margin {LMI_MARGIN:g} (scaled "
            f"units) they need y_max > {floor:.3g} m (they would need X = P^-1 below the margin, "
            "a guarantee for a vanishing disturbance energy sigma/gamma^2); raise y_max or "
            "lower sigma"
        )


def _feasible(
    cp: Any, data: ScaledProblemData, request: DesignRequest, scaling: Scaling, **drop: bool
) -> bool:
    problem, *_ = _build(cp, data, request, scaling, **drop)
    status, _ = _run(cp, problem, request.solver)
    return status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


def _diagnose_infeasible(
    cp: Any, data: ScaledProblemData, request: DesignRequest, scaling: Scaling, status: str
) -> str:
    """Name the constraint set that makes the problem fail, by re-solving without it."""
    eps = LMI_MARGIN
    what = (
        "infeasible"
        if status != _SOLVER_FAILED
        else f"infeasible or numerically intractable (the solver {request.solver} broke down)"
    )
    space = (
        f"the suspension-space constraints (6) with y_max = {request.y_max:g} m, "
        f"sigma = {request.sigma:g}"
    )
    force = f"the actuator-force constraints with force_limit = {request.force_limit:g} N"
    why = (
        f"at the LMI margin {eps:g} (scaled units): together with the H-infinity LMI (5) they "
        "push X = P^-1 towards the margin, a guarantee for a vanishing disturbance energy "
        "sigma/gamma^2"
    )
    has_space = request.y_max is not None
    has_force = request.force_limit is not None
    if has_space and _feasible(cp, data, request, scaling, space=False, force=True):
        return f"{what}: {space} cannot be met {why}; raise y_max or lower sigma"
    if has_force and _feasible(cp, data, request, scaling, space=True, force=False):
        return f"{what}: {force} cannot be met {why}; raise force_limit or lower sigma"
    if has_space and has_force and _feasible(cp, data, request, scaling, space=False, force=False):
        return (
            f"{what}: {space} together with {force} cannot be met {why}; "
            "relax y_max, force_limit or sigma"
        )
    return (
        f"{what}: the H-infinity LMI (5) itself has no solution at the LMI margin {eps:g}; "
        "the model may not be stabilisable by its actuators"
    )
