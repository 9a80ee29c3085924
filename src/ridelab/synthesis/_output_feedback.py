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

import dataclasses
import math
import time
from collections.abc import Iterator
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
from ridelab.synthesis._of_riccati import (
    _full_rank,
    central_controller,
    normalise,
    regular_reason,
    riccati_gamma_min,
)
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
        The bound the controller is certified against: the H-infinity norm w -> z is at
        most ``gamma (1 + gamma_tol)`` (in the plant's units of z per w).
    gamma_min : float
        The optimum found by the path (the Riccati bisection's infimum to 1e-7, or the LMI's
        minimum); ``gamma = (1 + gamma_relax) gamma_min``.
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
        The back-off delta the controller was built at: gamma = (1 + delta) gamma_min.
    solver : str
        ``"riccati"`` on the Riccati path, else the LMI solver.
    status : str
        Solver status of the last solve (``"solved"`` on the Riccati path).
    solve_s : float
        Wall time of the design, certificates of the attempts included (s).
    cond_I_minus_XY : float
        Condition number of I - X Y in the scaled coordinates on the LMI path (the
        reconstruction divides by it); nan on the Riccati path.
    method : str
        ``"riccati"`` or ``"lmi"``: the path taken.
    attempts : tuple of str
        One line per back-off tried, in order: gamma, the certified norm, the verdict.
    regularisation : float
        epsilon of :data:`REGULARISATIONS` when ``method="auto"`` solved a singular plant by
        Riccati on its regularisation (0: not regularised); ``gamma_min`` is then the
        regularised infimum, above the singular one by at most about 1e-5.

    Examples
    --------
    >>> import numpy as np
    >>> P = GeneralisedPlant(A=[[1.0]], B1=[[1.0, 0.0]], B2=[[1.0]], C1=[[1.0], [0.0]],
    ...                      C2=[[1.0]], D11=np.zeros((2, 2)), D12=[[0.0], [1.0]],
    ...                      D21=[[0.0, 1.0]], D22=[[0.0]])
    >>> d = hinf_output_feedback(P, 1, 1)
    >>> d.Ak.shape, d.certified, round(d.gamma_min, 4)     # gamma_opt = 1 + sqrt(3)
    ((1, 1), True, 2.7321)
    >>> bool(d.gamma_min <= d.closed_loop_hinf <= d.gamma)  # the optimum, 1e-4 backed off
    True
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
    method: str = "lmi"
    attempts: tuple[str, ...] = ()
    regularisation: float = 0.0

    def __post_init__(self) -> None:
        for name in ("Ak", "Bk", "Ck", "Dk"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def to_statespace(self) -> Any:
        """The controller as a ``control.StateSpace`` (y in, u out), for python-control.

        Examples
        --------
        >>> import numpy as np
        >>> P = GeneralisedPlant(A=[[1.0]], B1=[[1.0, 0.0]], B2=[[1.0]], C1=[[1.0], [0.0]],
        ...                      C2=[[1.0]], D11=np.zeros((2, 2)), D12=[[0.0], [1.0]],
        ...                      D21=[[0.0, 1.0]], D22=[[0.0]])
        >>> K = hinf_output_feedback(P, 1, 1).to_statespace()
        >>> K.ninputs, K.noutputs, K.nstates
        (1, 1, 1)
        """
        import control  # python-control: a dependency, imported where it is used

        return control.ss(self.Ak, self.Bk, self.Ck, self.Dk)

    def summary(self) -> str:
        """A short human-readable summary (several lines)."""
        verdict = "CERTIFIED" if self.certified else "NOT CERTIFIED"
        relaxed = (
            f"   (gamma_min {self.gamma_min:.6g}, backed off by {self.gamma_relax:g})"
            if self.gamma_relax > 0
            else ""
        )
        rows = [
            (
                "controller",
                f"{self.Ak.shape[0]} states, {self.Dk.shape[1]} in, {self.Dk.shape[0]} out",
            ),
            ("method", self.method),
            ("gamma (bound)", f"{self.gamma:.6g}{relaxed}"),
            (
                "closed-loop H-inf norm",
                f"{self.closed_loop_hinf:.6g}   (independent Hamiltonian bisection, peak at "
                f"{self.hinf_peak_frequency:.3g} rad/s)",
            ),
            ("max Re eig (closed loop)", f"{self.closed_loop_poles_max_real:.4g} 1/s"),
            ("cond(I - XY)", f"{self.cond_I_minus_XY:.3g}"),
            ("attempts", f"{len(self.attempts)}"),
            ("solver", f"{self.solver} ({self.status}), {self.solve_s:.3g} s"),
            ("verdict", verdict),
        ]
        width = max(len(k) for k, _ in rows)
        lines = ["output-feedback H-infinity design"]
        lines += [f"  {k:<{width}}  {v}" for k, v in rows]
        lines += [f"  failure: {f}" for f in self.failures]
        return "\n".join(lines)


METHODS = ("auto", "riccati", "lmi")
"""``method=`` of :func:`hinf_output_feedback`: ``auto`` takes the Riccati path on a regular
plant (D12 of full column rank, D21 of full row rank), on a singular one the Riccati path on its
regularisation (:data:`REGULARISATIONS`), and the LMIs where neither solves."""

RICCATI_BACKOFFS = (1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
"""Back-offs delta tried in turn on the Riccati path (gamma = (1 + delta) gamma_min): at the
infimum itself Z = (I - Y X / gamma^2)^-1 or X is unbounded, at 1e-4 above it the central
controller certifies on every plant of the tests; the rest are there for hard cases."""

LMI_BACKOFFS = (0.0, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
"""Back-offs tried in turn on the LMI path: the min-gamma point itself (0), then the relaxed
pass at each delta (the most interior point). The min-gamma point lies on
the boundary of the LMI set, where I - X Y is often nearly singular; the relaxed point keeps
eig(X Y) >= 1 + delta, so the reconstruction divides by at least delta."""


def hinf_output_feedback(
    plant: GeneralisedPlant | Any,
    n_meas: int,
    n_con: int,
    *,
    method: str = "auto",
    gamma_tol: float = 1e-6,
    solver: str = "CLARABEL",
    gamma_relax: float | None = None,
    scale: bool = True,
    margin: float = OF_LMI_MARGIN,
    variable_bound: float = OF_VARIABLE_BOUND,
    allow_uncertified: bool = False,
) -> OutputFeedbackDesign:
    """Full-order dynamic output-feedback H-infinity controller, certified independently.

    Two paths, each certified the same way (the controller closed around the original plant is
    Hurwitz and its H-infinity norm, by Hamiltonian bisection cross-checked by a frequency
    sweep, is at most ``gamma (1 + gamma_tol)``; nothing from the solver is trusted):

    * ``"riccati"``: Glover-Doyle's two Riccati equations with gamma bisection, the central
      controller; regular plants (D12 of full column
      rank, D21 of full row rank), or with ``"auto"`` a singular plant's regularisation;
      milliseconds.
    * ``"lmi"``: Scherer, Gahinet & Chilali's LMIs (module docstring), any plant, singular
      included; cvxpy + Clarabel.

    The controller is built a little above the optimum gamma_min, where it is well
    conditioned: with ``gamma_relax=None`` (the default) the back-offs of
    :data:`RICCATI_BACKOFFS` / :data:`LMI_BACKOFFS` are tried in turn and the first controller
    that certifies is returned, with its back-off in ``gamma_relax`` and every attempt in
    ``attempts``.

    Parameters
    ----------
    plant : GeneralisedPlant or control.StateSpace
        Continuous-time generalised plant. A ``StateSpace`` is split as python-control's
        ``hinfsyn(P, nmeas, ncon)``: the last ``n_meas`` outputs are y, the last ``n_con``
        inputs are u (w and z first).
    n_meas, n_con : int
        Number of measurements y and of controls u (for a ``GeneralisedPlant`` they must equal
        its ny and nu).
    method : {"auto", "riccati", "lmi"}
        ``auto``: Riccati on a regular plant; on a singular plant Riccati on its
        regularisation (z gains eps u, y gains eps noise, eps down :data:`REGULARISATIONS`
        until gamma converges; the controller is certified on the original plant), the LMIs
        if that does not solve. ``riccati`` on a singular plant is refused with the reason.
    gamma_tol : float
        Relative tolerance of the certificate ``||T_zw||_inf <= gamma (1 + gamma_tol)``;
        covers the norm computation (1e-10) and the rounding of the reconstruction.
    solver : str
        cvxpy solver of the LMI path; only ``"CLARABEL"`` is allowed.
    gamma_relax : float or None
        The back-off delta >= 0 (gamma = (1 + delta) gamma_min) to use, alone; None (default)
        tries the ladder above. On the LMI path the automatic back-off re-solves at each gamma
        for the most interior point; an explicit delta > 0 re-solves for the smallest
        controller variables at that gamma (small gains, the ``hinf-of`` controller's
        choice); 0 keeps the min-gamma point. On the
        Riccati path delta must be > 0.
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
        Bad input (shapes, counts, non-finite entries, discrete time, an unknown method), an
        infeasible problem (with the PBH diagnosis: (A, B2) not stabilisable or (C2, A) not
        detectable), a solver failure, an ill-posed D22 loop, ``method="riccati"`` on a
        singular plant, or (unless ``allow_uncertified``) no back-off that certifies.

    Examples
    --------
    First-order plant x' = x + w1 + u, z = [x; u], y = x + w2 (gamma_opt = 1 + sqrt(3)):

    >>> import numpy as np
    >>> P = GeneralisedPlant(A=[[1.0]], B1=[[1.0, 0.0]], B2=[[1.0]], C1=[[1.0], [0.0]],
    ...                      C2=[[1.0]], D11=np.zeros((2, 2)), D12=[[0.0], [1.0]],
    ...                      D21=[[0.0, 1.0]], D22=[[0.0]])
    >>> d = hinf_output_feedback(P, 1, 1)
    >>> d.method, d.certified, round(d.gamma_min, 4), d.gamma_relax
    ('riccati', True, 2.7321, 0.0001)
    >>> lmi = hinf_output_feedback(P, 1, 1, method="lmi")
    >>> lmi.certified, round(lmi.gamma_min, 4)
    (True, 2.7321)
    """
    p = _as_plant(plant, n_meas, n_con)
    _check_options(method, solver, gamma_tol, gamma_relax, margin, variable_bound)
    unreachable = _pbh_failures(p)
    if unreachable:
        raise DesignError(
            "no stabilising output-feedback controller exists: " + "; ".join(unreachable)
        )
    t0 = time.perf_counter()
    sc = _make_scaling(p, scale)
    m = _scaled(p, sc)
    skipped: list[str] = []  # rungs of the LMI ladder that gave no controller
    levels = None  # a singular plant's regularisations, when "auto" takes the Riccati path
    if method == "auto":
        method = "riccati"
        if regular_reason(p) is not None:
            try:
                levels = _regularised_levels(m)
            except DesignError:
                method = "lmi"  # no regularisation solves: the LMIs take any plant
    if method == "riccati":
        candidates = _riccati_candidates(p, m, gamma_relax, levels)
    else:
        candidates = _lmi_candidates(
            p, m, gamma_relax, float(margin), float(variable_bound), solver, skipped
        )
    attempts: list[str] = []
    best: OutputFeedbackDesign | None = None
    for cand in candidates:
        Aks, Bks, Cks, Dks = cand.controller
        # back to the plant's units: u = su us, ys = y / sy (the controller state is free)
        Ak, Bk = Aks, Bks / sc.sy[None, :]
        Ck, Dk = sc.su[:, None] * Cks, sc.su[:, None] * Dks / sc.sy[None, :]
        if np.any(p.D22 != 0):
            Ak, Bk, Ck, Dk = _loop_transform(p.D22, Ak, Bk, Ck, Dk)
        gamma = cand.gamma_s * sc.sz / sc.sw
        gamma_min = cand.gamma_s_min * sc.sz / sc.sw
        failures, norm, peak, max_re = _certify(p, Ak, Bk, Ck, Dk, gamma, gamma_tol)
        reg = f"eps = {cand.regularisation:g}, " if cand.regularisation else ""
        attempts += skipped
        skipped.clear()
        attempts.append(
            f"{reg}delta = {cand.delta:g}: gamma = {gamma:.8g}, closed-loop norm {norm:.8g}, "
            + ("certified" if not failures else "not certified: " + "; ".join(failures))
        )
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
            gamma_relax=float(cand.delta),
            solver=cand.solver,
            status=cand.status,
            solve_s=time.perf_counter() - t0,
            cond_I_minus_XY=cand.cond,
            method=method,
            attempts=tuple(attempts),
            regularisation=cand.regularisation,
        )
        best = design
        if not failures:
            return design
    attempts += skipped
    if best is None:  # every candidate failed before a controller existed
        raise DesignError(
            "output-feedback design not certified: no controller could be reconstructed at "
            "any back-off: " + "; ".join(attempts)
        )
    failures = list(best.failures)
    if allow_uncertified:
        return dataclasses.replace(best, attempts=tuple(attempts))
    tried = ", ".join(f"{d:g}" for d in _ladder(method, gamma_relax))
    other = "lmi" if method == "riccati" else "riccati"
    raise DesignError(
        f"output-feedback design ({method}) not certified at any back-off tried (delta = "
        f"{tried}); at the last: " + "; ".join(failures) + f" (try method={other!r}, or pass "
        "allow_uncertified=True to inspect it)"
    )


@dataclass(frozen=True)
class _Candidate:
    """A controller in scaled units at gamma_s = (1 + delta) gamma_s_min."""

    controller: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    gamma_s: float
    gamma_s_min: float
    delta: float
    cond: float
    solver: str
    status: str
    regularisation: float = 0.0


def _ladder(method: str, gamma_relax: float | None) -> tuple[float, ...]:
    if gamma_relax is not None:
        return (float(gamma_relax),)
    return RICCATI_BACKOFFS if method == "riccati" else LMI_BACKOFFS


def _riccati_candidates(
    p: GeneralisedPlant,
    m: dict[str, np.ndarray],
    gamma_relax: float | None,
    levels: list[tuple[float, Any, float]] | None,
) -> Iterator[_Candidate]:
    """The Riccati path's controllers; ``levels``: a singular plant's regularisations
    (eps, normalised plant, gamma_min), None for the plant itself (regular, or refused)."""
    reason = regular_reason(p)
    if reason is not None and levels is None:
        raise DesignError(f"method='riccati' needs a regular plant: {reason}; use method='lmi'")
    if gamma_relax is not None and not gamma_relax > 0:
        raise DesignError(
            "gamma_relax must be > 0 on the Riccati path (at gamma_min itself the central "
            "controller does not exist), or None for the automatic back-off"
        )
    if levels is None:
        pn = normalise(m)
        levels = [(0.0, pn, riccati_gamma_min(pn)[1])]
    # every (eps, delta) in order of the gamma it would certify: the first that certifies is
    # the lowest bound on offer (a tiny eps gives a high-gain controller whose certificate
    # may fail where a larger eps at a small back-off succeeds)
    trials = []
    for eps, pn, g_min in levels:
        trials += [((1.0 + d) * g_min, d, eps, g_min, pn) for d in _ladder("riccati", gamma_relax)]
    for g, delta, eps, g_min, pn in sorted(trials, key=lambda t: (t[0], -t[2])):
        K = central_controller(pn, g)
        if K is None:
            continue
        yield _Candidate(K, g, g_min, delta, math.nan, "riccati", "solved", eps)


REGULARISATIONS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
"""epsilon tried on a singular plant by ``method="auto"`` (scaled units, where the control and
measurement channels have unit norm): z gains eps u, y gains eps v (v new noise), which makes
the plant regular. A controller for the regularised plant has at most its norm on the
original (fewer inputs and outputs), so it certifies there; its gamma tends to the singular
infimum from above as eps -> 0. The ladder stops where gamma has converged."""

_CONVERGED_RTOL = 1e-5
"""The regularisation ladder stops once gamma changes by less than this (relative)."""


def _regularised_levels(m: dict[str, np.ndarray]) -> list[tuple[float, Any, float]]:
    """(eps, normalised plant, gamma_min) for the regularisations that solve, down to
    convergence."""
    levels: list[tuple[float, Any, float]] = []
    last = math.inf
    for eps in REGULARISATIONS:
        try:
            pn = normalise(_regularise(m, eps))
            _, g = riccati_gamma_min(pn)
        except (DesignError, np.linalg.LinAlgError):
            break
        levels.append((eps, pn, g))
        if abs(last - g) <= _CONVERGED_RTOL * g:
            break
        last = g
    if not levels:
        raise DesignError(
            "the regularised Riccati equations have no solution at any epsilon tried: use "
            "method='lmi'"
        )
    return levels


def _regularise(m: dict[str, np.ndarray], eps: float) -> dict[str, np.ndarray]:
    """m with z augmented by eps u (where D12 lacks column rank) and y by eps v (where D21
    lacks row rank); both augmentations are harmless when added to a regular side."""
    out = dict(m)
    n, nu, ny = m["A"].shape[0], m["B2"].shape[1], m["C2"].shape[0]
    nw = m["B1"].shape[1]
    if not _full_rank(m["D12"], rows=False):
        out["C1"] = np.vstack([m["C1"], np.zeros((nu, n))])
        out["D11"] = np.vstack([m["D11"], np.zeros((nu, nw))])
        out["D12"] = np.vstack([m["D12"], eps * np.eye(nu)])
    if not _full_rank(m["D21"], rows=True):
        nz = out["C1"].shape[0]
        out["B1"] = np.hstack([m["B1"], np.zeros((n, ny))])
        out["D11"] = np.hstack([out["D11"], np.zeros((nz, ny))])
        out["D21"] = np.hstack([m["D21"], eps * np.eye(ny)])
    return out


def _lmi_candidates(
    p: GeneralisedPlant,
    m: dict[str, np.ndarray],
    gamma_relax: float | None,
    margin: float,
    bound: float,
    solver: str,
    skipped: list[str],
) -> Iterator[_Candidate]:
    """The LMI path's controllers, back-off by back-off; a rung that gives no controller
    adds its reason to ``skipped`` (reported with the attempts)."""
    import cvxpy as cp  # heavy: imported only when a design is actually solved

    values, g_min, status = _solve_min(cp, p, m, margin, bound, solver)
    for delta in _ladder("lmi", gamma_relax):
        if delta > 0:
            try:
                values, status = _relaxed(
                    cp,
                    m,
                    margin,
                    bound,
                    (1.0 + delta) * g_min,
                    delta,
                    solver,
                    centre=gamma_relax is None,
                )
            except DesignError as exc:
                skipped.append(f"delta = {delta:g}: no controller: {exc}")
                continue  # the solver failed at this gamma: the next back-off may not
        if not all(np.all(np.isfinite(v)) for v in values.values()):
            skipped.append(f"delta = {delta:g}: no controller: non-finite solver output")
            continue
        try:
            Ak, Bk, Ck, Dk, cond = _reconstruct(m, values)
        except DesignError as exc:
            skipped.append(f"delta = {delta:g}: no controller: {exc} (status {status})")
            continue  # I - X Y singular at this point: the next back-off moves inside
        yield _Candidate(
            (Ak, Bk, Ck, Dk), (1.0 + delta) * g_min, g_min, delta, cond, solver, status
        )


def _check_options(
    method: Any,
    solver: Any,
    gamma_tol: Any,
    gamma_relax: Any,
    margin: Any,
    variable_bound: Any,
) -> None:
    if method not in METHODS:
        raise DesignError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if solver not in OF_SOLVER_OPTIONS:
        raise DesignError(
            f"solver must be one of {sorted(OF_SOLVER_OPTIONS)}, got {solver!r} (SCS is not "
            "accurate enough for the controller reconstruction)"
        )
    checks: list[tuple[str, Any]] = [("gamma_tol", gamma_tol)]
    if gamma_relax is not None:
        checks.append(("gamma_relax", gamma_relax))
    for name, value in checks:
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not (math.isfinite(value) and value >= 0)
        ):
            extra = " (or None for the automatic back-off)" if name == "gamma_relax" else ""
            raise DesignError(f"{name} must be a finite number >= 0{extra}, got {value!r}")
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
    radius = float(np.abs(eig).max())
    threshold = -_HURWITZ_RTOL * max(1.0, radius)
    if not max_re < threshold:
        if max_re >= 0:
            text = f"the closed loop is unstable: max Re(eig) = {max_re:.4g} 1/s"
        else:
            text = (
                f"the closed loop is too close to the imaginary axis to be called stable: "
                f"max Re(eig) = {max_re:.4g} 1/s is not below -1e-9 x the fastest pole's "
                f"modulus ({radius:.3g} 1/s), the eigen-solver's resolution there"
            )
        failures.append(text)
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
            f"the closed-loop H-infinity norm {norm:.8g} exceeds the bound gamma = "
            f"{gamma:.8g} (tolerance {gamma_tol:g} relative)"
        )
    return failures, norm, peak, max_re
