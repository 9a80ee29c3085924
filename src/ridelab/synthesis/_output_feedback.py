"""Dynamic output-feedback H-infinity synthesis by LMIs, certified independently.

The generalised plant (continuous time) is::

    x' = A x  + B1 w  + B2 u
    z  = C1 x + D11 w + D12 u        (performance outputs, nz)
    y  = C2 x + D21 w + D22 u        (measurements, ny)

and the controller, of the plant's order n, is ``xk' = Ak xk + Bk y``, ``u = Ck xk + Dk y``.

Formulation (Scherer, Gahinet & Chilali, "Multiobjective output-feedback control via LMI
optimization", IEEE TAC 42(7), 1997, Sec. IV; equivalently Gahinet & Apkarian, Int. J. Robust
Nonlinear Control 4, 1994). With the closed-loop Lyapunov matrix ``P = [[X, U], [U', *]]``,
``P^-1 = [[Y, V], [V', *]]`` and the change of variables::

    Ahat = U Ak V' + X B2 Ck V' + U Bk C2 Y + X (A + B2 Dk C2) Y
    Bhat = U Bk + X B2 Dk,     Chat = Ck V' + Dk C2 Y,     Dhat = Dk

the bounded-real lemma for the closed loop (with D22 = 0) becomes the LMI in (X, Y, Ahat, Bhat,
Chat, Dhat, gamma)::

    [[sym(Abold), Bbold, Cbold'],
     [*,         -gamma I, Dbold'],       <= -eps I,      [[Y, I], [I, X]] >= eps I
     [*,          *,       -gamma I]]

    Abold = [[A Y + B2 Chat, A + B2 Dhat C2], [Ahat, X A + Bhat C2]]
    Bbold = [[B1 + B2 Dhat D21], [X B1 + Bhat D21]]
    Cbold = [C1 Y + D12 Chat, C1 + D12 Dhat C2],     Dbold = D11 + D12 Dhat D21

and gamma (linear here, not squared) is minimised. The controller is recovered by choosing
``U V' = I - X Y`` from an SVD (balanced factors, the best conditioned choice) and inverting the
change of variables. A plant with D22 != 0 is solved for D22 = 0 and its controller K0 mapped
to ``K = K0 (I + D22 K0)^-1`` (the loop transformation: u = K0 (y - D22 u)), which gives the
same closed loop on the true plant.

Numerics: the solve is done in scaled coordinates (a diagonal state similarity balancing the
rows and columns of the plant, unit-norm control and measurement channels, and one common
factor on w and one on z; none of these changes the problem), with the explicit margin eps
(:data:`OF_LMI_MARGIN`) for the strict inequalities, ``X, Y <= OF_VARIABLE_BOUND I`` (which
makes infeasibility detectable), and Clarabel at tolerance 1e-10 (1e-8 if it breaks down).

At the minimum gamma the point lies on the boundary of the LMI set, where typically I - X Y is
nearly singular and the controller has very fast poles. An optional second pass
(``gamma_relax = delta > 0``) re-solves at gamma = (1 + delta) gamma_min for a point well
inside: coupling ``[[Y, b I], [b I, X]] >= 0`` with b^2 = 1 + delta, minimising a bound on the
norms of X, Y and of (Ahat, Bhat, Chat, Dhat) (see :func:`_relaxed`).

Certification never reuses the LMI: the controller is closed around the original (SI) plant by
:func:`closed_loop`, the closed loop must be Hurwitz, and its H-infinity norm, computed by
:func:`hinf_norm_proper` (Hamiltonian bisection with a feedthrough, Boyd & Balakrishnan 1990)
and cross-checked by a dense frequency sweep, must be at most ``gamma (1 + gamma_tol)``.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab.errors import DesignError

__all__ = [
    "OF_LMI_MARGIN",
    "OF_SOLVER_OPTIONS",
    "OF_VARIABLE_BOUND",
    "GeneralisedPlant",
    "OutputFeedbackDesign",
    "closed_loop",
    "hinf_norm_proper",
    "hinf_output_feedback",
]

OF_SOLVER_OPTIONS: dict[str, dict[str, float]] = {
    "CLARABEL": {"tol_feas": 1e-10, "tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10}
}
"""Options passed to each allowed solver (SCS is deliberately absent: its first-order accuracy,
~1e-4, is far too coarse for a reconstruction that divides by I - X Y)."""

_FALLBACK_OPTIONS: dict[str, dict[str, float]] = {
    "CLARABEL": {"tol_feas": 1e-8, "tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8}
}

OF_LMI_MARGIN = 1e-7
"""Margin eps of the strict LMIs, in the scaled coordinates (entries of order 1): 10^3 times
the solver tolerance, so the returned point is strictly feasible despite solver error, and small
enough to move gamma by ~1e-7 relative."""

OF_VARIABLE_BOUND = 1e6
"""Bound on ||X|| and ||Y|| in the scaled coordinates (where a regular problem needs 1 to 1e3).
Without it an infeasible problem (an unstabilisable plant) is only weakly infeasible: the
solver chases X, Y to infinity and stops with ``optimal_inaccurate`` instead of detecting it;
and a singular problem, whose infimum is not attained, returns an unbounded, useless point."""

_HURWITZ_RTOL = 1e-9
"""The closed loop counts as Hurwitz when max Re(eig) < -1e-9 max(1, spectral radius): far
above the rounding of the eigen-solver (~1e-15 relative) and far below any meaningful decay."""

_SINGULAR_RCOND = 1e-12
"""A matrix (I + D22 Dk, I - Dk D22, I - X Y) counts as singular below this reciprocal
condition number: past it fewer than four digits would survive the inverse."""

_PBH_RTOL = 1e-9
"""PBH rank test: [A - lambda I, B2] is rank deficient when its smallest singular value is below
1e-9 times its norm."""

# -- the generalised plant ------------------------------------------------------------------------


_FIELDS = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")


@dataclass(frozen=True, eq=False)
class GeneralisedPlant:
    """A continuous-time generalised plant (module docstring), all matrices 2-D float arrays.

    Shapes: A (n, n), B1 (n, nw), B2 (n, nu), C1 (nz, n), C2 (ny, n), D11 (nz, nw),
    D12 (nz, nu), D21 (ny, nw), D22 (ny, nu); n, nw, nu, nz, ny >= 1. Units are the user's
    (SI in ridelab); the arrays are copied and made read-only.

    Raises
    ------
    DesignError
        A matrix is not 2-D, not finite, or has a shape that does not fit the others.

    Examples
    --------
    The unstable first-order plant x' = x + w1 + u, z = [x; u], y = x + w2:

    >>> import numpy as np
    >>> P = GeneralisedPlant(A=[[1.0]], B1=[[1.0, 0.0]], B2=[[1.0]], C1=[[1.0], [0.0]],
    ...                      C2=[[1.0]], D11=np.zeros((2, 2)), D12=[[0.0], [1.0]],
    ...                      D21=[[0.0, 1.0]], D22=[[0.0]])
    >>> P.n_states, P.n_w, P.n_u, P.n_z, P.n_y
    (1, 2, 1, 2, 1)
    >>> P.A.flags.writeable
    False
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray

    def __post_init__(self) -> None:
        for name in _FIELDS:
            raw = getattr(self, name)
            try:
                arr = np.array(raw, dtype=float)
            except (TypeError, ValueError):
                raise DesignError(
                    f"plant matrix {name} is not a real numeric array (got {type(raw).__name__})"
                ) from None
            if arr.ndim != 2:
                raise DesignError(f"plant matrix {name} must be 2-D, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise DesignError(f"plant matrix {name} has non-finite entries (nan or inf)")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        n = self.A.shape[0]
        if self.A.shape != (n, n) or n == 0:
            raise DesignError(f"plant matrix A must be square and non-empty, got {self.A.shape}")
        nw, nu = self.B1.shape[1], self.B2.shape[1]
        nz, ny = self.C1.shape[0], self.C2.shape[0]
        expected = {
            "B1": (n, nw),
            "B2": (n, nu),
            "C1": (nz, n),
            "C2": (ny, n),
            "D11": (nz, nw),
            "D12": (nz, nu),
            "D21": (ny, nw),
            "D22": (ny, nu),
        }
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise DesignError(
                    f"plant matrix {name} has shape {getattr(self, name).shape}, expected "
                    f"{shape} (n={n} states, nw={nw}, nu={nu}, nz={nz}, ny={ny})"
                )
        for label, size in (("w", nw), ("u", nu), ("z", nz), ("y", ny)):
            if size == 0:
                raise DesignError(f"the generalised plant has no {label} channel (size 0)")

    @property
    def n_states(self) -> int:
        """n, the plant (and controller) order."""
        return int(self.A.shape[0])

    @property
    def n_w(self) -> int:
        """Number of exogenous inputs w."""
        return int(self.B1.shape[1])

    @property
    def n_u(self) -> int:
        """Number of control inputs u."""
        return int(self.B2.shape[1])

    @property
    def n_z(self) -> int:
        """Number of performance outputs z."""
        return int(self.C1.shape[0])

    @property
    def n_y(self) -> int:
        """Number of measurements y."""
        return int(self.C2.shape[0])

    @classmethod
    def from_statespace(cls, sys: Any, n_meas: int, n_con: int) -> GeneralisedPlant:
        """Split a python-control ``StateSpace`` as ``control.hinfsyn(P, nmeas, ncon)`` does.

        The last ``n_meas`` outputs are y and the last ``n_con`` inputs are u (w and z first).

        Parameters
        ----------
        sys : control.StateSpace
            Continuous time (``dt == 0``).
        n_meas, n_con : int
            Number of measurements and of controls; each at least 1 and below the number of
            outputs and inputs respectively.

        Raises
        ------
        DesignError
            Not a continuous-time state space, or n_meas / n_con out of range.
        """
        try:
            A, B, C, D = (np.array(getattr(sys, k), dtype=float) for k in "ABCD")
        except (AttributeError, TypeError, ValueError):
            raise DesignError(
                f"plant must be a GeneralisedPlant or a control.StateSpace, got "
                f"{type(sys).__name__}"
            ) from None
        dt = getattr(sys, "dt", 0)
        if dt not in (0, None) and dt is not False:
            raise DesignError(f"plant must be continuous time (dt = 0), got dt = {dt!r}")
        if A.ndim != 2 or B.ndim != 2 or C.ndim != 2 or D.ndim != 2:
            raise DesignError("plant state-space matrices must be 2-D")
        n_out, n_in = D.shape
        _check_count("n_meas", n_meas, n_out, "outputs")
        _check_count("n_con", n_con, n_in, "inputs")
        nz, nw = n_out - n_meas, n_in - n_con
        return cls(
            A=A,
            B1=B[:, :nw],
            B2=B[:, nw:],
            C1=C[:nz, :],
            C2=C[nz:, :],
            D11=D[:nz, :nw],
            D12=D[:nz, nw:],
            D21=D[nz:, :nw],
            D22=D[nz:, nw:],
        )

    def with_d22(self, D22: np.ndarray) -> GeneralisedPlant:
        """The same plant with another D22 (shape (ny, nu))."""
        kw = {name: getattr(self, name) for name in _FIELDS}
        kw["D22"] = D22
        return GeneralisedPlant(**kw)


def _check_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise DesignError(f"{name} must be an integer, got {value!r}")


def _check_count(name: str, value: Any, total: int, what: str) -> None:
    _check_int(name, value)
    if not 1 <= value <= total - 1:
        raise DesignError(
            f"{name} = {value} out of range: the plant has {total} {what}, so {name} must be "
            f"between 1 and {total - 1} (at least one exogenous/performance channel must remain)"
        )


def _as_plant(plant: Any, n_meas: int, n_con: int) -> GeneralisedPlant:
    if isinstance(plant, GeneralisedPlant):
        _check_int("n_meas", n_meas)
        _check_int("n_con", n_con)
        if n_meas != plant.n_y:
            raise DesignError(
                f"n_meas = {n_meas} does not match plant.C2, which has {plant.n_y} rows"
            )
        if n_con != plant.n_u:
            raise DesignError(
                f"n_con = {n_con} does not match plant.B2, which has {plant.n_u} columns"
            )
        return plant
    return GeneralisedPlant.from_statespace(plant, n_meas, n_con)


# -- closed loop and the H-infinity norm with feedthrough -----------------------------------------


def closed_loop(
    plant: GeneralisedPlant,
    Ak: np.ndarray,
    Bk: np.ndarray,
    Ck: np.ndarray,
    Dk: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space of the closed loop w -> z with ``xk' = Ak xk + Bk y``, ``u = Ck xk + Dk y``.

    The D22 term is handled exactly: ``u = (I - Dk D22)^-1 (Ck xk + Dk C2 x + Dk D21 w)``.

    Parameters
    ----------
    plant : GeneralisedPlant
    Ak, Bk, Ck, Dk : ndarray
        Controller, shapes (nk, nk), (nk, ny), (nu, nk), (nu, ny); nk may be 0.

    Returns
    -------
    Acl, Bcl, Ccl, Dcl : ndarray
        Shapes (n + nk, n + nk), (n + nk, nw), (nz, n + nk), (nz, nw); state ``[x; xk]``.

    Raises
    ------
    DesignError
        Shapes do not fit, or the loop is ill-posed (I - Dk D22 singular).

    Examples
    --------
    A static gain u = -2 y (nk = 0) on the plant of :class:`GeneralisedPlant`:

    >>> import numpy as np
    >>> P = GeneralisedPlant(A=[[1.0]], B1=[[1.0, 0.0]], B2=[[1.0]], C1=[[1.0], [0.0]],
    ...                      C2=[[1.0]], D11=np.zeros((2, 2)), D12=[[0.0], [1.0]],
    ...                      D21=[[0.0, 1.0]], D22=[[0.0]])
    >>> Acl, Bcl, Ccl, Dcl = closed_loop(P, np.zeros((0, 0)), np.zeros((0, 1)),
    ...                                  np.zeros((1, 0)), [[-2.0]])
    >>> Acl.tolist(), Bcl.tolist(), Dcl.tolist()          # x' = -x + w1 - 2 w2: stable
    ([[-1.0]], [[1.0, -2.0]], [[0.0, 0.0], [0.0, -2.0]])
    """
    Ak, Bk, Ck, Dk = (np.asarray(M, dtype=float) for M in (Ak, Bk, Ck, Dk))
    n, nu, ny = plant.n_states, plant.n_u, plant.n_y
    nk = Ak.shape[0] if Ak.ndim == 2 else -1
    for name, M, shape in (
        ("Ak", Ak, (nk, nk)),
        ("Bk", Bk, (nk, ny)),
        ("Ck", Ck, (nu, nk)),
        ("Dk", Dk, (nu, ny)),
    ):
        if M.shape != shape:
            raise DesignError(f"controller matrix {name} has shape {M.shape}, expected {shape}")
    E = np.eye(nu) - Dk @ plant.D22
    if _rcond(E) < _SINGULAR_RCOND:
        raise DesignError(
            "the loop is ill-posed: I - Dk D22 is singular, so u is not determined by the "
            "controller and the plant"
        )
    # u = F xi + G w with xi = [x; xk]
    F = np.linalg.solve(E, np.hstack([Dk @ plant.C2, Ck]))
    G = np.linalg.solve(E, Dk @ plant.D21)
    # y = Cy xi + Dy w
    Cy = np.hstack([plant.C2, np.zeros((ny, nk))]) + plant.D22 @ F
    Dy = plant.D21 + plant.D22 @ G
    Bu = np.vstack([plant.B2, np.zeros((nk, nu))])
    By = np.vstack([np.zeros((n, ny)), Bk])
    A0 = np.block([[plant.A, np.zeros((n, nk))], [np.zeros((nk, n)), Ak]])
    Acl = A0 + Bu @ F + By @ Cy
    Bcl = np.vstack([plant.B1, np.zeros((nk, plant.n_w))]) + Bu @ G + By @ Dy
    Ccl = np.hstack([plant.C1, np.zeros((plant.n_z, nk))]) + plant.D12 @ F
    Dcl = plant.D11 + plant.D12 @ G
    return Acl, Bcl, Ccl, Dcl


def _sigma_max(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, omega: np.ndarray
) -> np.ndarray:
    """Largest singular value of ``C (j w I - A)^-1 B + D`` at each frequency (rad/s)."""
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    n = A.shape[0]
    M = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    G = C[None] @ np.linalg.solve(M, np.broadcast_to(B, (w.size, *B.shape))) + D[None]
    return np.linalg.svd(G, compute_uv=False)[:, 0]


def _crossings(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, gamma: float
) -> np.ndarray:
    """Frequencies w >= 0 at which gamma is a singular value of G(j w): the imaginary-axis
    eigenvalues of the Hamiltonian with R = gamma^2 I - D'D (gamma > sigma_max(D))::

        [[A + B R^-1 D'C,          B R^-1 B'             ],
         [-C'(I + D R^-1 D')C,     -(A + B R^-1 D'C)'    ]]

    Generous test (|Re| <= 1e-6 |lambda|): a spurious frequency only adds a midpoint to evaluate.
    """
    nw = B.shape[1]
    R = gamma**2 * np.eye(nw) - D.T @ D
    Ri_Dt_C = np.linalg.solve(R, D.T @ C)
    Ri_Bt = np.linalg.solve(R, B.T)
    Af = A + B @ Ri_Dt_C
    Q = C.T @ C + C.T @ D @ Ri_Dt_C
    Hm = np.block([[Af, B @ Ri_Bt], [-Q, -Af.T]])
    ev = np.linalg.eigvals(Hm)
    scale = np.maximum(np.abs(ev), 1e-12 * max(float(np.linalg.norm(Hm, 1)), 1e-300))
    on_axis = ev[(np.abs(ev.real) <= 1e-6 * scale) & (ev.imag >= 0)]
    return np.unique(np.abs(on_axis.imag))


def hinf_norm_proper(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    *,
    rtol: float = 1e-10,
    max_iter: int = 100,
) -> tuple[float, float]:
    """H-infinity norm of a stable proper system ``C (sI - A)^-1 B + D``, without any LMI.

    Boyd-Balakrishnan iteration (Syst. Control Lett. 15, 1990) with a feedthrough: from a
    lower bound gamma_lb attained at some frequency (or at infinity, sigma_max(D)), test
    gamma = (1 + 2 rtol) gamma_lb with the Hamiltonian of :func:`_crossings`; without
    imaginary-axis eigenvalues the norm is below gamma, otherwise the gain at the midpoints of
    the crossing frequencies raises gamma_lb (quadratic convergence).

    Parameters
    ----------
    A, B, C, D : ndarray
        Shapes (n, n), (n, m), (p, n), (p, m).
    rtol : float
        Relative width of the final bracket [gamma_lb, (1 + 2 rtol) gamma_lb].
    max_iter : int

    Returns
    -------
    norm : float
        Upper end of the bracket (``inf`` if A is not Hurwitz).
    peak_frequency : float
        Frequency (rad/s) of the gain gamma_lb (``inf`` if attained at infinity, ``nan`` if
        unstable).

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[-1.0]]); B = np.array([[1.0]]); C = np.array([[-2.0]])
    >>> D = np.array([[1.0]])       # (s - 1) / (s + 1): all-pass, norm 1
    >>> round(hinf_norm_proper(A, B, C, D)[0], 8)
    1.0
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (A, B, C, D))
    d_norm = float(np.linalg.norm(D, 2)) if D.size else 0.0
    if A.shape[0] == 0:
        return d_norm, float("inf")
    eig = np.linalg.eigvals(A)
    if eig.real.max() >= 0:
        return float("inf"), float("nan")
    candidates = np.concatenate([[0.0], np.abs(eig), np.abs(eig.imag)])
    gains = _sigma_max(A, B, C, D, candidates)
    k = int(np.argmax(gains))
    lower, peak = float(gains[k]), float(candidates[k])
    if d_norm >= lower:
        lower, peak = d_norm, float("inf")
    if lower == 0.0:
        return 0.0, 0.0
    for _ in range(max_iter):
        crossings = _crossings(A, B, C, D, (1.0 + 2.0 * rtol) * lower)
        if crossings.size == 0:
            break
        mids = np.concatenate([[crossings[0] / 2.0], (crossings[:-1] + crossings[1:]) / 2.0])
        mids = np.concatenate([mids, [2.0 * crossings[-1]]])
        gains = _sigma_max(A, B, C, D, mids)
        k = int(np.argmax(gains))
        if gains[k] <= lower * (1.0 + rtol):
            break  # the crossings were rounding artefacts near the peak: converged
        lower, peak = float(gains[k]), float(mids[k])
    return (1.0 + 2.0 * rtol) * lower, peak


def _sweep_peak(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> float:
    """Largest gain on a dense log grid around the poles (a lower bound of the norm)."""
    mags = np.abs(np.linalg.eigvals(A))
    mags = mags[mags > 0]
    lo, hi = (mags.min(), mags.max()) if mags.size else (1.0, 1.0)
    w = np.concatenate([[0.0], np.logspace(np.log10(lo) - 2, np.log10(hi) + 2, 2000), mags])
    peak = float(_sigma_max(A, B, C, D, w).max())
    return max(peak, float(np.linalg.norm(D, 2)) if D.size else 0.0)


def _rcond(M: np.ndarray) -> float:
    if M.size == 0:
        return 1.0
    s = np.linalg.svd(M, compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0


# -- the result -----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OutputFeedbackDesign:
    """A dynamic output-feedback controller ``xk' = Ak xk + Bk y``, ``u = Ck xk + Dk y``.

    Units follow the plant's (y in, u out); arrays are read-only.

    Attributes
    ----------
    Ak, Bk, Ck, Dk : ndarray
        Shapes (n, n), (n, ny), (nu, n), (nu, ny), for the plant's true D22.
    gamma : float
        The LMI bound on the H-infinity norm w -> z (in the plant's units of z per w).
    gamma_min : float
        The minimum gamma of the LMI; equals ``gamma`` unless ``gamma_relax > 0``.
    closed_loop_hinf : float
        H-infinity norm w -> z of the closed loop around the original plant, computed
        independently (:func:`hinf_norm_proper`; ``inf`` if unstable).
    hinf_peak_frequency : float
        Frequency of the peak gain (rad/s).
    closed_loop_poles_max_real : float
        Largest real part of the closed-loop eigenvalues (1/s).
    certified : bool
        True when the closed loop is Hurwitz and ``closed_loop_hinf <= gamma (1 + gamma_tol)``.
    failures : tuple of str
        Why it is not certified; empty when certified.
    gamma_tol : float
        Relative tolerance of the certificate.
    gamma_relax : float
        delta of the second pass (0: off).
    solver : str
    status : str
        Solver status of the last solve.
    solve_s : float
        Wall time of building and solving the LMI problem(s) (s).
    cond_I_minus_XY : float
        Condition number of I - X Y in the scaled coordinates (the reconstruction divides by
        it; large values mean a badly conditioned controller).

    Examples
    --------
    >>> import numpy as np
    >>> P = GeneralisedPlant(A=[[1.0]], B1=[[1.0, 0.0]], B2=[[1.0]], C1=[[1.0], [0.0]],
    ...                      C2=[[1.0]], D11=np.zeros((2, 2)), D12=[[0.0], [1.0]],
    ...                      D21=[[0.0, 1.0]], D22=[[0.0]])
    >>> d = hinf_output_feedback(P, 1, 1)
    >>> d.Ak.shape, d.certified, round(d.closed_loop_hinf, 4)     # gamma_opt = 1 + sqrt(3)
    ((1, 1), True, 2.7321)
    >>> bool(d.closed_loop_poles_max_real < 0)
    True
    """

    Ak: np.ndarray
    Bk: np.ndarray
    Ck: np.ndarray
    Dk: np.ndarray
    gamma: float
    gamma_min: float
    closed_loop_hinf: float
    hinf_peak_frequency: float
    closed_loop_poles_max_real: float
    certified: bool
    failures: tuple[str, ...]
    gamma_tol: float
    gamma_relax: float
    solver: str
    status: str
    solve_s: float
    cond_I_minus_XY: float

    def __post_init__(self) -> None:
        for name in ("Ak", "Bk", "Ck", "Dk"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def summary(self) -> str:
        """A short human-readable summary (several lines)."""
        verdict = "CERTIFIED" if self.certified else "NOT CERTIFIED"
        relaxed = (
            f"   (gamma_min {self.gamma_min:.6g}, relaxed by {self.gamma_relax:g})"
            if self.gamma_relax > 0
            else ""
        )
        rows = [
            (
                "controller",
                f"{self.Ak.shape[0]} states, {self.Dk.shape[1]} in, {self.Dk.shape[0]} out",
            ),
            ("gamma (LMI bound)", f"{self.gamma:.6g}{relaxed}"),
            (
                "closed-loop H-inf norm",
                f"{self.closed_loop_hinf:.6g}   (independent Hamiltonian bisection, peak at "
                f"{self.hinf_peak_frequency:.3g} rad/s)",
            ),
            ("max Re eig (closed loop)", f"{self.closed_loop_poles_max_real:.4g} 1/s"),
            ("cond(I - XY)", f"{self.cond_I_minus_XY:.3g}"),
            ("solver", f"{self.solver} ({self.status}), {self.solve_s:.3g} s"),
            ("verdict", verdict),
        ]
        width = max(len(k) for k, _ in rows)
        lines = ["output-feedback H-infinity design"]
        lines += [f"  {k:<{width}}  {v}" for k, v in rows]
        lines += [f"  failure: {f}" for f in self.failures]
        return "\n".join(lines)


# -- scaling --------------------------------------------------------------------------------------


def _pow2(v: np.ndarray) -> np.ndarray:
    """Round positive factors to powers of two (exact in floating point); 0 -> 1."""
    v = np.asarray(v, dtype=float)
    out = np.ones_like(v)
    ok = v > 0
    out[ok] = 2.0 ** np.round(np.log2(v[ok]))
    return out


@dataclass(frozen=True, eq=False)
class _Scaling:
    """x = t * xs, u = su * us, y = sy * ys, w = sw ws, z = sz zs (elementwise / scalar)."""

    t: np.ndarray
    su: np.ndarray
    sy: np.ndarray
    sw: float
    sz: float


def _make_scaling(p: GeneralisedPlant, enabled: bool) -> _Scaling:
    n = p.n_states
    if not enabled:
        return _Scaling(np.ones(n), np.ones(p.n_u), np.ones(p.n_y), 1.0, 1.0)
    t = np.ones(n)
    A_off = p.A - np.diag(np.diag(p.A))
    B = np.hstack([p.B1, p.B2])
    C = np.vstack([p.C1, p.C2])
    for _ in range(20):  # Osborne-type balancing of the state rows against the state columns
        As = A_off * t[None, :] / t[:, None]
        r = np.sqrt(np.sum(As**2, axis=1) + np.sum((B / t[:, None]) ** 2, axis=1))
        c = np.sqrt(np.sum(As**2, axis=0) + np.sum((C * t[None, :]) ** 2, axis=0))
        ok = (r > 0) & (c > 0)
        f = np.ones(n)
        f[ok] = np.sqrt(r[ok] / c[ok])
        if np.all(np.abs(np.log2(f)) < 0.5):
            break
        t = t * f
    t = _pow2(t)
    B2s = p.B2 / t[:, None]
    su = _pow2(1.0 / np.maximum(np.linalg.norm(np.vstack([B2s, p.D12]), axis=0), 1e-300))
    sy = _pow2(np.maximum(np.linalg.norm(np.hstack([p.C2 * t[None, :], p.D21]), axis=1), 1e-300))
    colw = np.linalg.norm(np.vstack([p.B1 / t[:, None], p.D11, p.D21 / sy[:, None]]), 2)
    rowz = np.linalg.norm(np.hstack([p.C1 * t[None, :], p.D11, p.D12 * su[None, :]]), 2)
    sw = float(_pow2(np.array([1.0 / colw]))[0]) if colw > 0 else 1.0
    sz = float(_pow2(np.array([rowz]))[0]) if rowz > 0 else 1.0
    return _Scaling(t, su, sy, sw, sz)


def _scaled(p: GeneralisedPlant, s: _Scaling) -> dict[str, np.ndarray]:
    """Plant matrices in scaled coordinates (D22 omitted: the solve is for D22 = 0)."""
    t = s.t
    return {
        "A": p.A * t[None, :] / t[:, None],
        "B1": p.B1 * s.sw / t[:, None],
        "B2": p.B2 * s.su[None, :] / t[:, None],
        "C1": p.C1 * t[None, :] / s.sz,
        "C2": p.C2 * t[None, :] / s.sy[:, None],
        "D11": p.D11 * s.sw / s.sz,
        "D12": p.D12 * s.su[None, :] / s.sz,
        "D21": p.D21 * s.sw / s.sy[:, None],
    }


# -- the LMI --------------------------------------------------------------------------------------


def _build(
    cp: Any,
    m: dict[str, np.ndarray],
    eps: float,
    bound: float,
    gamma_fixed: float | None = None,
    coupling: float = 1.0,
) -> tuple[Any, dict[str, Any], Any]:
    """cvxpy problem of the module docstring (minimise gamma); with ``gamma_fixed``, the
    second pass at that gamma with the coupling ``[[Y, b I], [b I, X]] >= 0``, b = ``coupling``,
    minimising a bound t on ||[[Ahat, Bhat], [Chat, Dhat]]||, ||X|| and ||Y||."""
    A, B1, B2, C1, C2 = m["A"], m["B1"], m["B2"], m["C1"], m["C2"]
    D11, D12, D21 = m["D11"], m["D12"], m["D21"]
    n, nw, nu, nz, ny = A.shape[0], B1.shape[1], B2.shape[1], C1.shape[0], C2.shape[0]
    X = cp.Variable((n, n), symmetric=True, name="X")
    Y = cp.Variable((n, n), symmetric=True, name="Y")
    Ah = cp.Variable((n, n), name="Ahat")
    Bh = cp.Variable((n, ny), name="Bhat")
    Ch = cp.Variable((nu, n), name="Chat")
    Dh = cp.Variable((nu, ny), name="Dhat")
    g = cp.Variable(nonneg=True, name="gamma") if gamma_fixed is None else gamma_fixed
    A11 = A @ Y + B2 @ Ch
    A12 = A + B2 @ Dh @ C2
    A22 = X @ A + Bh @ C2
    Bb1 = B1 + B2 @ Dh @ D21
    Bb2 = X @ B1 + Bh @ D21
    Cb1 = C1 @ Y + D12 @ Ch
    Cb2 = C1 + D12 @ Dh @ C2
    Db = D11 + D12 @ Dh @ D21
    M = cp.bmat(
        [
            [A11 + A11.T, A12 + Ah.T, Bb1, Cb1.T],
            [Ah + A12.T, A22 + A22.T, Bb2, Cb2.T],
            [Bb1.T, Bb2.T, -g * np.eye(nw), Db.T],
            [Cb1, Cb2, Db, -g * np.eye(nz)],
        ]
    )
    I = np.eye(n)
    Xb = cp.bmat([[Y, coupling * I], [coupling * I, X]])
    # M and Xb are symmetric by construction; the explicit symmetrisation tells cvxpy so.
    cons = [
        (M + M.T) / 2 << -eps * np.eye(2 * n + nw + nz),
        (Xb + Xb.T) / 2 >> eps * np.eye(2 * n),
        X << bound * I,
        Y << bound * I,
    ]
    variables = {"X": X, "Y": Y, "Ahat": Ah, "Bhat": Bh, "Chat": Ch, "Dhat": Dh}
    if gamma_fixed is None:
        return cp.Problem(cp.Minimize(g), cons), variables, g
    tv = cp.Variable(nonneg=True, name="t")
    V = cp.bmat([[Ah, Bh], [Ch, Dh]])
    k, l = n + nu, n + ny
    W = cp.bmat([[tv * np.eye(k), V], [V.T, tv * np.eye(l)]])
    cons += [(W + W.T) / 2 >> 0, X << tv * I, Y << tv * I]
    return cp.Problem(cp.Minimize(tv), cons), variables, None


_SOLVER_FAILED = "solver_error"


def _run(cp: Any, problem: Any, solver: str) -> str:
    """Solve at :data:`OF_SOLVER_OPTIONS`; if the solver breaks down there (Clarabel does on
    problems whose infimum needs X -> infinity), once more at its default tolerances 1e-8.
    A solver exception becomes the status ``solver_error`` (diagnosed by the caller)."""
    for options in (OF_SOLVER_OPTIONS[solver], _FALLBACK_OPTIONS[solver]):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": see status
                problem.solve(solver=solver, **options)
        except cp.error.SolverError:
            continue
        return str(problem.status)
    return _SOLVER_FAILED


def _relaxed(
    cp: Any,
    m: dict[str, np.ndarray],
    eps: float,
    bound: float,
    gamma_s: float,
    delta: float,
    solver: str,
) -> tuple[dict[str, np.ndarray], str]:
    """The second pass at gamma_s = (1 + delta) gamma_min (scaled units).

    Minimising only the size of the variables drives X Y towards I (the coupling constraint's
    boundary), where the reconstruction divides by I - X Y ~ 0 and the controller gets poles
    at -1e7 (found on the first-order example). So the coupling is tightened to
    ``[[Y, b I], [b I, X]] >= 0`` with b^2 = 1 + delta, i.e. eig(X Y) >= 1 + delta: at the
    relaxed gamma the Riccati coupling rho(X_inf Y_inf) < gamma^2 has a slack of about
    (1 + delta)^2 when it was the binding condition at gamma_min. Where that is infeasible (the
    Riccati existence was binding) the pass falls back to b = 1.
    """
    status = "not solved"
    for b in (math.sqrt(1.0 + delta), 1.0):
        problem, var, _ = _build(cp, m, eps, bound, gamma_fixed=gamma_s, coupling=b)
        status = _run(cp, problem, solver)
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and all(
            v.value is not None for v in var.values()
        ):
            return {k: np.asarray(v.value, dtype=float) for k, v in var.items()}, status
    raise DesignError(
        f"the gamma relaxation (gamma = (1 + {delta:g}) gamma_min) returned no solution "
        f"(status {status}) although the min-gamma problem was solved: a solver failure; "
        "try gamma_relax = 0"
    )


def _reconstruct(
    m: dict[str, np.ndarray], v: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Invert the change of variables (module docstring) with U V' = I - X Y by SVD."""
    A, B2, C2 = m["A"], m["B2"], m["C2"]
    X, Y = (v["X"] + v["X"].T) / 2, (v["Y"] + v["Y"].T) / 2
    n = A.shape[0]
    W, sv, Zt = np.linalg.svd(np.eye(n) - X @ Y)
    if not sv[-1] > _SINGULAR_RCOND * sv[0]:
        cond = sv[0] / sv[-1] if sv[-1] > sv[0] * 1e-300 else math.inf
        raise DesignError(
            f"the LMI solution has I - X Y singular (cond {cond:.3g}): no controller can be "
            "reconstructed; try gamma_relax > 0"
        )
    root = np.sqrt(sv)
    U = W * root[None, :]
    Vt = root[:, None] * Zt  # V'
    U_inv = W.T / root[:, None]
    Vt_inv = Zt.T / root[None, :]
    Dk = v["Dhat"]
    Ck = (v["Chat"] - Dk @ C2 @ Y) @ Vt_inv
    Bk = U_inv @ (v["Bhat"] - X @ B2 @ Dk)
    inner = v["Ahat"] - X @ (A + B2 @ Dk @ C2) @ Y - X @ B2 @ Ck @ Vt - U @ Bk @ C2 @ Y
    Ak = U_inv @ inner @ Vt_inv
    return Ak, Bk, Ck, Dk, float(sv[0] / sv[-1])


def _loop_transform(
    D22: np.ndarray, Ak: np.ndarray, Bk: np.ndarray, Ck: np.ndarray, Dk: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controller K = K0 (I + D22 K0)^-1 for the plant with D22 from K0 = (Ak, Bk, Ck, Dk)
    designed for D22 = 0 (u = K0 (y - D22 u)).

    Raises
    ------
    DesignError
        I + D22 Dk is singular (the transformed loop is ill-posed).
    """
    ny, nu = D22.shape
    R = np.eye(ny) + D22 @ Dk
    if _rcond(R) < _SINGULAR_RCOND:
        raise DesignError(
            "the D22 loop transformation is ill-posed: I + D22 Dk is singular for the "
            "controller designed at D22 = 0"
        )
    Rt = np.eye(nu) + Dk @ D22  # invertible with R
    Ck_new = np.linalg.solve(Rt, Ck)
    Ak_new = Ak - Bk @ D22 @ Ck_new
    Bk_new = np.linalg.solve(R.T, Bk.T).T
    Dk_new = np.linalg.solve(Rt, Dk)
    return Ak_new, Bk_new, Ck_new, Dk_new


def _pbh_failures(p: GeneralisedPlant) -> list[str]:
    """Unstable (Re >= 0) modes that B2 cannot reach or C2 cannot see (PBH rank tests)."""
    out: list[str] = []
    n = p.n_states
    for lam in np.linalg.eigvals(p.A):
        if lam.real < -1e-9 * max(1.0, abs(lam)):
            continue
        Mb = np.hstack([p.A - lam * np.eye(n), p.B2])
        Mc = np.vstack([p.A - lam * np.eye(n), p.C2])
        for label, Mx in (("(A, B2) is not stabilisable", Mb), ("(C2, A) is not detectable", Mc)):
            s = np.linalg.svd(Mx, compute_uv=False)
            if s[min(Mx.shape) - 1] <= _PBH_RTOL * max(s[0], 1e-300):
                text = f"{label}: mode {lam.real:.4g}{lam.imag:+.4g}j"
                if text not in out:
                    out.append(text)
    return out


def hinf_output_feedback(
    plant: GeneralisedPlant | Any,
    n_meas: int,
    n_con: int,
    *,
    gamma_tol: float = 1e-6,
    solver: str = "CLARABEL",
    gamma_relax: float = 0.0,
    scale: bool = True,
    margin: float = OF_LMI_MARGIN,
    variable_bound: float = OF_VARIABLE_BOUND,
    allow_uncertified: bool = False,
) -> OutputFeedbackDesign:
    """Full-order dynamic output-feedback H-infinity controller by LMIs, certified.

    Minimises the LMI bound gamma on the H-infinity norm w -> z (module docstring; Scherer,
    Gahinet & Chilali, IEEE TAC 42(7), 1997), reconstructs the controller, and certifies it
    without the LMI: the closed loop around the original plant is Hurwitz and its norm
    (Hamiltonian bisection) is at most ``gamma (1 + gamma_tol)``.

    Parameters
    ----------
    plant : GeneralisedPlant or control.StateSpace
        Continuous-time generalised plant. A ``StateSpace`` is split as python-control's
        ``hinfsyn(P, nmeas, ncon)``: the last ``n_meas`` outputs are y, the last ``n_con``
        inputs are u (w and z first).
    n_meas, n_con : int
        Number of measurements y and of controls u (for a ``GeneralisedPlant`` they must equal
        its ny and nu).
    gamma_tol : float
        Relative tolerance of the certificate ``||T_zw||_inf <= gamma (1 + gamma_tol)``;
        covers the norm computation (1e-10) and the rounding of the reconstruction.
    solver : str
        cvxpy solver; only ``"CLARABEL"`` is allowed.
    gamma_relax : float
        delta >= 0: when positive, re-solve at gamma = (1 + delta) gamma_min minimising a bound
        on the spectral norms of X, Y and of the controller variables, for a better
        conditioned controller (0: off; the returned ``gamma`` is then the minimum).
    scale : bool
        Solve in balanced coordinates (recommended; the result is mapped back exactly).
    margin : float
        Margin eps of the strict LMIs in the scaled coordinates.
    variable_bound : float
        Bound on ||X|| and ||Y|| in the scaled coordinates (:data:`OF_VARIABLE_BOUND`); it
        makes infeasibility detectable and singular problems bounded.
    allow_uncertified : bool
        Return an uncertified design (``certified=False``) instead of raising.

    Returns
    -------
    OutputFeedbackDesign

    Raises
    ------
    DesignError
        Bad input (shapes, counts, non-finite entries, discrete time), an infeasible LMI
        (with the PBH diagnosis: (A, B2) not stabilisable or (C2, A) not detectable), a solver
        failure, an ill-posed D22 loop, or (unless ``allow_uncertified``) a failed certificate.

    Examples
    --------
    First-order plant x' = x + w1 + u, z = [x; u], y = x + w2 (gamma_opt = 1 + sqrt(3)):

    >>> import numpy as np
    >>> P = GeneralisedPlant(A=[[1.0]], B1=[[1.0, 0.0]], B2=[[1.0]], C1=[[1.0], [0.0]],
    ...                      C2=[[1.0]], D11=np.zeros((2, 2)), D12=[[0.0], [1.0]],
    ...                      D21=[[0.0, 1.0]], D22=[[0.0]])
    >>> d = hinf_output_feedback(P, 1, 1)
    >>> d.certified, round(d.gamma, 4)
    (True, 2.7321)
    """
    p = _as_plant(plant, n_meas, n_con)
    if solver not in OF_SOLVER_OPTIONS:
        raise DesignError(
            f"solver must be one of {sorted(OF_SOLVER_OPTIONS)}, got {solver!r} (SCS is not "
            "accurate enough for the controller reconstruction)"
        )
    for name, value, lo in (("gamma_tol", gamma_tol, 0.0), ("gamma_relax", gamma_relax, 0.0)):
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not (math.isfinite(value) and value >= lo)
        ):
            raise DesignError(f"{name} must be a finite number >= {lo:g}, got {value!r}")
    if (
        isinstance(margin, bool)
        or not isinstance(margin, int | float)
        or not (math.isfinite(margin) and 0 < margin < 1)
    ):
        raise DesignError(f"margin must be a number in (0, 1), got {margin!r}")
    if (
        isinstance(variable_bound, bool)
        or not isinstance(variable_bound, int | float)
        or not (math.isfinite(variable_bound) and variable_bound > 1)
    ):
        raise DesignError(f"variable_bound must be a finite number > 1, got {variable_bound!r}")

    import cvxpy as cp  # heavy: imported only when a design is actually solved

    t0 = time.perf_counter()
    sc = _make_scaling(p, scale)
    m = _scaled(p, sc)
    values, gamma_s_min, status = _solve_min(cp, p, m, float(margin), float(variable_bound), solver)
    gamma_s = gamma_s_min
    if gamma_relax > 0:
        gamma_s = (1.0 + gamma_relax) * gamma_s_min
        values, status = _relaxed(
            cp, m, float(margin), float(variable_bound), gamma_s, gamma_relax, solver
        )
    solve_s = time.perf_counter() - t0
    if not all(np.all(np.isfinite(v)) for v in values.values()):
        raise DesignError(f"the solver {solver} returned non-finite values (status {status})")

    Aks, Bks, Cks, Dks, cond_ixy = _reconstruct(m, values)
    # back to the plant's units: u = su us, ys = y / sy (the controller state is free)
    Ak, Bk = Aks, Bks / sc.sy[None, :]
    Ck, Dk = sc.su[:, None] * Cks, sc.su[:, None] * Dks / sc.sy[None, :]
    if np.any(p.D22 != 0):
        Ak, Bk, Ck, Dk = _loop_transform(p.D22, Ak, Bk, Ck, Dk)
    gamma = gamma_s * sc.sz / sc.sw
    gamma_min = gamma_s_min * sc.sz / sc.sw

    failures, norm, peak, max_re = _certify(p, Ak, Bk, Ck, Dk, gamma, gamma_tol)
    if failures:
        failures += _pbh_failures(p)
    design = OutputFeedbackDesign(
        Ak=Ak,
        Bk=Bk,
        Ck=Ck,
        Dk=Dk,
        gamma=float(gamma),
        gamma_min=float(gamma_min),
        closed_loop_hinf=float(norm),
        hinf_peak_frequency=float(peak),
        closed_loop_poles_max_real=max_re,
        certified=not failures,
        failures=tuple(failures),
        gamma_tol=float(gamma_tol),
        gamma_relax=float(gamma_relax),
        solver=solver,
        status=status,
        solve_s=solve_s,
        cond_I_minus_XY=cond_ixy,
    )
    if failures and not allow_uncertified:
        hint = (
            "; the min-gamma point lies on the boundary of the LMI set, where the solver's "
            "error can break the reconstruction: gamma_relax = 1e-3 often certifies"
            if gamma_relax == 0
            else ""
        )
        raise DesignError(
            "output-feedback design not certified: "
            + "; ".join(failures)
            + hint
            + " (pass allow_uncertified=True to inspect it)"
        )
    return design


def _solve_min(
    cp: Any,
    p: GeneralisedPlant,
    m: dict[str, np.ndarray],
    eps: float,
    bound: float,
    solver: str,
) -> tuple[dict[str, np.ndarray], float, str]:
    """Pass 1: minimise gamma (scaled units). Raises DesignError when no point comes back."""
    problem, var, g = _build(cp, m, eps, bound)
    status = _run(cp, problem, solver)
    ok = status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    if not ok or g.value is None or any(v.value is None for v in var.values()):
        raise DesignError(_infeasible_message(p, status, solver, bound))
    values = {k: np.asarray(v.value, dtype=float) for k, v in var.items()}
    return values, float(g.value), status


def _certify(
    p: GeneralisedPlant,
    Ak: np.ndarray,
    Bk: np.ndarray,
    Ck: np.ndarray,
    Dk: np.ndarray,
    gamma: float,
    gamma_tol: float,
) -> tuple[list[str], float, float, float]:
    """The independent checks: (failures, norm, peak frequency, max Re eig) of the closed loop
    around the original plant; nothing from the LMI but gamma is used."""
    failures: list[str] = []
    if not all(np.all(np.isfinite(M)) for M in (Ak, Bk, Ck, Dk)):
        return ["the reconstructed controller has non-finite entries"], math.inf, math.nan, math.nan
    Acl, Bcl, Ccl, Dcl = closed_loop(p, Ak, Bk, Ck, Dk)
    eig = np.linalg.eigvals(Acl)
    max_re = float(eig.real.max())
    if not max_re < -_HURWITZ_RTOL * max(1.0, float(np.abs(eig).max())):
        failures.append(f"the closed loop is not Hurwitz: max Re(eig) = {max_re:.4g} 1/s")
        return failures, math.inf, math.nan, max_re
    norm, peak = hinf_norm_proper(Acl, Bcl, Ccl, Dcl)
    sweep = _sweep_peak(Acl, Bcl, Ccl, Dcl)
    if sweep > norm * (1.0 + 1e-8):
        failures.append(
            f"the Hamiltonian norm {norm:.8g} is below the frequency-sweep peak {sweep:.8g}: "
            "the independent norm computation failed"
        )
        norm = sweep
    if not norm <= gamma * (1.0 + gamma_tol):
        failures.append(
            f"the closed-loop H-infinity norm {norm:.8g} exceeds the LMI bound gamma = "
            f"{gamma:.8g} (tolerance {gamma_tol:g} relative)"
        )
    return failures, norm, peak, max_re


def _infeasible_message(p: GeneralisedPlant, status: str, solver: str, bound: float) -> str:
    what = (
        f"infeasible or numerically intractable (the solver {solver} broke down)"
        if status == _SOLVER_FAILED
        else f"infeasible (solver status {status!r})"
    )
    reasons = _pbh_failures(p)
    if reasons:
        return f"{what}: no stabilising output-feedback controller exists: " + "; ".join(reasons)
    return (
        f"{what}: the output-feedback H-infinity LMIs have no solution with ||X||, ||Y|| <= "
        f"{bound:g} (scaled units) although (A, B2) is stabilisable and (C2, A) detectable; the "
        "problem may be singular (D12 without full column rank, D21 without full row rank, or "
        "invariant zeros on the imaginary axis): raise variable_bound or regularise the plant"
    )
