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

Where the parts live: the generalised plant and its PBH tests in ``_of_plant``; the closed
loop in ``_of_loop``; the norm with a feedthrough in ``_of_norm``; the scaling in
``_of_scaling``; the LMI problem and its solve in ``_of_lmi``; the reconstruction and the D22
loop transformation in ``_of_reconstruct``. This module checks the options, runs them in that
order and certifies the result (``_certify``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab.errors import DesignError
from ridelab.synthesis._of_lmi import (
    OF_LMI_MARGIN,
    OF_SOLVER_OPTIONS,
    OF_VARIABLE_BOUND,
    _relaxed,
    _solve_min,
)
from ridelab.synthesis._of_loop import closed_loop
from ridelab.synthesis._of_norm import _sweep_peak, hinf_norm_proper
from ridelab.synthesis._of_plant import GeneralisedPlant, _as_plant, _pbh_failures
from ridelab.synthesis._of_reconstruct import _loop_transform, _reconstruct
from ridelab.synthesis._of_scaling import _make_scaling, _scaled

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

_HURWITZ_RTOL = 1e-9
"""The closed loop counts as Hurwitz when max Re(eig) < -1e-9 max(1, spectral radius): far
above the rounding of the eigen-solver (~1e-15 relative) and far below any meaningful decay."""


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
    # hinf_norm_proper and _sweep_peak are looked up in this module, where the tests
    # replace them (test_output_feedback.py::test_uncertified_is_refused_or_flagged)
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
