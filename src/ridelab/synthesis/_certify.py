"""Independent checks of a returned design: nothing here uses the solver's own claims.

A design is certified only when all of these hold at the returned point (issue 3, item 4):

* the solver status is ``optimal`` and something bounds the gain (a force limit or a
  control penalty; without either the problem is the paper's ill-posed one, spec Sec. 2);
* H and P are finite and X is numerically invertible (cond(X_s) <= :data:`MAX_COND_X`);
* the closed loop Acl = Ap + Bp H is Hurwitz (largest real part of its eigenvalues < 0);
* its H-infinity norm from the disturbance to z, computed by :func:`hinf_norm` (Hamiltonian
  bisection, no LMI involved) and cross-checked by a dense frequency sweep, is at most
  gamma (1 + :data:`HINF_RTOL`);
* every LMI block of spec Sec. 2 — (5), each (6), each force LMI, and X > 0 — rebuilt from the
  SI matrices and the SI point (X, Y), has all eigenvalues below the rounding floor; they are
  evaluated after the congruence with the recorded diagonal scaling (so the numbers are in
  the scaled units where the margin was imposed; by Sylvester's law of inertia the signs are
  those of the SI blocks);
* each suspension space and each actuator force has a positive margin under the energy bound:
  ``y_max - sqrt(sigma C2_i X C2_i') > 0`` (m) and ``f_max - sqrt(sigma H_i X H_i') > 0`` (N).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ridelab.synthesis._request import DesignRequest
from ridelab.synthesis._scaling import Scaling

__all__ = [
    "HINF_METHOD",
    "HINF_RTOL",
    "MAX_COND_X",
    "Certificate",
    "certify",
    "certify_design",
    "frequency_sweep_peak",
    "hinf_norm",
    "lmi_blocks",
    "sigma_max",
]

HINF_RTOL = 1e-6
"""Relative tolerance of the test ``norm <= gamma``. The LMI bound is strict for the exact
point, so the slack only has to cover the norm computation (bracketed to 2e-10 relative) and
the rounding of forming Acl; 1e-6 does with room and cannot hide a real violation."""

MAX_COND_X = 1e10
"""Largest accepted condition number of X in the scaled coordinates: H = Y X^-1 loses about
log10(cond) digits, so beyond 1e10 fewer than six would be left."""

_RESIDUAL_FLOOR = 1e-12
"""A block counts as negative definite when lambda_max < -floor * ||block||_2: well above the
rounding error of forming the block and of the symmetric eigen-solver (~1e-15 relative), far
below the imposed margin (1e-6)."""

HINF_METHOD = "Hamiltonian bisection (Boyd-Balakrishnan), cross-checked by a dense frequency sweep"


# -- frequency response and the H-infinity norm ----------------------------------------------


def sigma_max(A: np.ndarray, B: np.ndarray, C: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Largest singular value of ``G(j w) = C (j w I - A)^-1 B`` at each frequency.

    Parameters
    ----------
    A, B, C : ndarray
        State space (n x n, n x k, q x n) of a strictly proper system.
    omega : array_like, shape (N,)
        Frequencies (rad/s).

    Returns
    -------
    ndarray, shape (N,)
    """
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    n = A.shape[0]
    M = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    G = C[None] @ np.linalg.solve(M, np.broadcast_to(B, (w.size, *B.shape)))
    return np.linalg.svd(G, compute_uv=False)[:, 0]


def _imaginary_axis_frequencies(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, gamma: float
) -> np.ndarray:
    """Frequencies w >= 0 where gamma is a singular value of G(j w): the imaginary-axis
    eigenvalues j w of the Hamiltonian ``[[A, B B'/gamma], [-C'C/gamma, -A']]``.

    The test is generous (|Re| <= 1e-6 |lambda|): a spurious frequency only adds a midpoint
    where the gain is evaluated (and found below gamma), whereas a missed one would stop the
    bisection early.
    """
    Hm = np.block([[A, (B @ B.T) / gamma], [-(C.T @ C) / gamma, -A.T]])
    ev = np.linalg.eigvals(Hm)
    scale = np.maximum(np.abs(ev), 1e-12 * np.linalg.norm(Hm, 1))
    on_axis = ev[(np.abs(ev.real) <= 1e-6 * scale) & (ev.imag >= 0)]
    return np.unique(np.abs(on_axis.imag))


def hinf_norm(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, *, rtol: float = 1e-10, max_iter: int = 100
) -> tuple[float, float]:
    """H-infinity norm of a strictly proper stable system, without any LMI.

    Boyd-Balakrishnan iteration (Syst. Control Lett. 15, 1990): from a lower bound gamma_lb
    attained at some frequency, test gamma = (1 + 2 rtol) gamma_lb with the Hamiltonian; if it
    has no imaginary-axis eigenvalues the norm is below gamma, otherwise the gain is evaluated
    at the midpoints of the crossing frequencies, which raises gamma_lb (quadratic convergence).

    Parameters
    ----------
    A, B, C : ndarray
        State space (n x n, n x k, q x n); D = 0.
    rtol : float
        Relative width of the final bracket [gamma_lb, (1 + 2 rtol) gamma_lb].
    max_iter : int

    Returns
    -------
    norm : float
        The upper end (1 + 2 rtol) gamma_lb of the bracket (``inf`` if A is not Hurwitz).
    peak_frequency : float
        Frequency (rad/s) where the gain gamma_lb is attained (``nan`` if unstable).

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [-1.0, -0.2]]); B = np.array([[0.0], [1.0]])
    >>> C = np.array([[1.0, 0.0]])
    >>> round(hinf_norm(A, B, C)[0], 6)   # 1 / (2 zeta sqrt(1 - zeta^2)), zeta = 0.1
    5.025189
    """
    A, B, C = (np.asarray(M, dtype=float) for M in (A, B, C))
    eig = np.linalg.eigvals(A)
    if eig.size and eig.real.max() >= 0:
        return float("inf"), float("nan")
    candidates = np.concatenate([[0.0], np.abs(eig), np.abs(eig.imag)])
    gains = sigma_max(A, B, C, candidates)
    k = int(np.argmax(gains))
    lower, peak = float(gains[k]), float(candidates[k])
    if lower == 0.0:
        return 0.0, 0.0
    for _ in range(max_iter):
        crossings = _imaginary_axis_frequencies(A, B, C, (1.0 + 2.0 * rtol) * lower)
        if crossings.size == 0:
            break
        mids = np.concatenate([[crossings[0] / 2.0], (crossings[:-1] + crossings[1:]) / 2.0])
        gains = sigma_max(A, B, C, mids)
        k = int(np.argmax(gains))
        if gains[k] <= lower * (1.0 + rtol):
            break  # the crossings were rounding artefacts near the peak: converged
        lower, peak = float(gains[k]), float(mids[k])
    return (1.0 + 2.0 * rtol) * lower, peak


def frequency_sweep_peak(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, n_points: int = 2000
) -> tuple[float, float]:
    """Largest gain on a dense logarithmic grid (a lower bound of the H-infinity norm).

    The grid spans 1e-2 x the slowest to 1e2 x the fastest pole magnitude, plus each pole's
    magnitude and imaginary part. Returns ``(peak gain, frequency in rad/s)``.

    Parameters
    ----------
    A, B, C : ndarray
        State space (n, n), (n, nw), (nz, n) of a stable system (units the caller's).
    n_points : int
        Points of the logarithmic grid.

    Examples
    --------
    A resonance of damping ratio 0.1 (norm 5.025 at 0.99 rad/s, :func:`hinf_norm`):

    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [-1.0, -0.2]]); B = np.array([[0.0], [1.0]])
    >>> C = np.array([[1.0, 0.0]])
    >>> peak, w = frequency_sweep_peak(A, B, C)
    >>> round(peak, 2), round(w, 2), peak <= hinf_norm(A, B, C)[0]
    (5.02, 0.99, True)
    """
    mags = np.abs(np.linalg.eigvals(A))
    mags = mags[mags > 0]
    lo, hi = (mags.min(), mags.max()) if mags.size else (1.0, 1.0)
    w = np.concatenate([[0.0], np.logspace(np.log10(lo) - 2, np.log10(hi) + 2, n_points), mags])
    gains = sigma_max(A, B, C, w)
    k = int(np.argmax(gains))
    return float(gains[k]), float(w[k])


# -- the LMI blocks of spec Sec. 2, rebuilt from SI data ---------------------------------------


def lmi_blocks(
    request: DesignRequest, scaling: Scaling, X: np.ndarray, Y: np.ndarray, gamma: float
) -> dict[str, np.ndarray]:
    """Every LMI of spec Sec. 2 at the SI point (X, Y, gamma), each congruence-scaled.

    Each block is formed in SI exactly as printed in the spec (5 with the penalty output if
    any, the full (2n+1)-square (6) blocks, the force LMIs, X > 0), then multiplied on both
    sides by the diagonal of the recorded scaling (and 1/y_max, 1/f_max), which is where the
    margin was imposed. All must be negative definite.

    Returns
    -------
    dict
        ``"hinf (5)"``, ``"space (6) i"``, ``"force i"``, ``"X > 0"`` -> symmetric ndarray.
    """
    s = np.asarray(scaling.state)
    Ap, Bp, Bd, Cz, Dz = request.Ap, request.Bp, request.Bd, request.Cz, request.Dz
    Phi = Ap @ X + X @ Ap.T + Bp @ Y + Y.T @ Bp.T
    Z = Cz @ X + Dz @ Y
    nd, nz = Bd.shape[1], Cz.shape[0]
    M = np.block(
        [
            [Phi, Bd, Z.T],
            [Bd.T, -(gamma**2) * np.eye(nd), np.zeros((nd, nz))],
            [Z, np.zeros((nz, nd)), -np.eye(nz)],
        ]
    )
    t = np.concatenate([1.0 / s, np.ones(nd + nz)])
    blocks = {"hinf (5)": M * t[:, None] * t[None, :]}
    root_sigma = np.sqrt(request.sigma)

    def constraint(row: np.ndarray, level: float) -> np.ndarray:
        # [[-1, sqrt(sigma) row], [*, -level^2 X]] with the congruence diag(1, S^-1 / level)
        B = np.block(
            [
                [-np.ones((1, 1)), root_sigma * row[None, :]],
                [root_sigma * row[:, None], -(level**2) * X],
            ]
        )
        tt = np.concatenate([[1.0], 1.0 / (level * s)])
        return B * tt[:, None] * tt[None, :]

    if request.y_max is not None:
        for i, c in enumerate(request.C2):
            blocks[f"space (6) {i + 1}"] = constraint(c @ X, request.y_max)
    if request.force_limit is not None:
        for i in range(request.n_inputs):
            blocks[f"force {i + 1}"] = constraint(Y[i], request.force_limit)
    blocks["X > 0"] = -X / s[:, None] / s[None, :]
    return blocks


def _lambda_max(M: np.ndarray) -> tuple[float, float]:
    """(largest eigenvalue, rounding floor) of a symmetric matrix."""
    Ms = (M + M.T) / 2
    if not np.all(np.isfinite(Ms)):
        return float("nan"), 0.0
    ev = np.linalg.eigvalsh(Ms)
    return float(ev[-1]), _RESIDUAL_FLOOR * float(np.max(np.abs(ev)))


# -- the certificate --------------------------------------------------------------------------


@dataclass(frozen=True)
class Certificate:
    """Results of the independent checks (all SI unless said otherwise).

    Attributes
    ----------
    closed_loop_hinf : float
        H-infinity norm from the disturbance to z of the closed loop (``inf`` if unstable).
    hinf_method : str
    hinf_peak_frequency : float
        Frequency of the peak gain (rad/s).
    sweep_peak : float
        Largest gain of the frequency sweep (a lower bound of the norm).
    max_real_eig : float
        Largest real part of the eigenvalues of Ap + Bp H (1/s).
    lmi_residuals : Mapping[str, float]
        Largest eigenvalue of each congruence-scaled LMI block (must be < 0).
    space_margins : tuple of float
        ``y_max - sqrt(sigma C2_i X C2_i')`` per suspension space (m).
    force_margins : tuple of float
        ``f_max - sqrt(sigma H_i X H_i')`` per actuator (N).
    cond_X, cond_X_scaled : float
        Condition numbers of X in SI and in the scaled coordinates.
    gain_norm : float
        Spectral norm of H in SI (mixed units N/m, N/rad, N s/m).
    h_max : float
        Largest |H_ij| in SI.
    failures : tuple of str
        Why the design is not certified; empty when it is.
    time_s : float
        Wall time of the checks (s) when the design was solved; a design loaded from the
        cache is certified again on load (every number above recomputed) but keeps this
        time, as it keeps its ``solve_time_s``.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.synthesis import load_or_design
    >>> design = load_or_design(load_config("sun2013"))
    >>> cert = design.certificate
    >>> cert.certified, cert.failures, cert.max_real_eig < 0
    (True, (), True)
    >>> all(r < 0 for r in cert.lmi_residuals.values())     # every LMI block negative definite
    True
    """

    closed_loop_hinf: float
    hinf_method: str
    hinf_peak_frequency: float
    sweep_peak: float
    max_real_eig: float
    lmi_residuals: Mapping[str, float]
    space_margins: tuple[float, ...]
    force_margins: tuple[float, ...]
    cond_X: float
    cond_X_scaled: float
    gain_norm: float
    h_max: float
    failures: tuple[str, ...]
    time_s: float

    @property
    def certified(self) -> bool:
        """True when no check failed."""
        return not self.failures


def certify(
    request: DesignRequest,
    scaling: Scaling,
    *,
    X: np.ndarray,
    Y: np.ndarray,
    H: np.ndarray,
    P: np.ndarray,
    X_scaled: np.ndarray,
    gamma: float,
    status: str,
    sweep_peak: float | None = None,
) -> Certificate:
    """Run every check of the module docstring on a solved design.

    Parameters
    ----------
    request, scaling
        What was solved and in which coordinates.
    X, Y, H, P : ndarray
        The SI point (2n x 2n, m x 2n, m x 2n, 2n x 2n).
    X_scaled : ndarray
        X in the scaled coordinates (for its condition number).
    gamma : float
        The LMI bound.
    status : str
        The solver status.
    sweep_peak : float, optional
        The peak of the dense frequency sweep, if it was computed before for this closed
        loop (a cached design's): it is not swept again (the sweep costs 10-100 times the
        Hamiltonian norm), and a peak above the norm computed here fails the design as at
        design time. Default: swept now.
    """
    t0 = time.perf_counter()
    failures: list[str] = []
    if status != "optimal":
        failures.append(f"solver status is {status!r}, not 'optimal'")
    if not request.well_posed:
        failures.append(
            "force_limit=None without a control penalty is the paper's ill-posed problem: "
            "nothing bounds the gain, so minimising gamma drives |H| to infinity "
            f"(here |H|max = {np.max(np.abs(H)):.3g}, cond(X) = {_cond(X):.3g}); set a "
            "force_limit (N) or a control_penalty"
        )
    finite = all(np.all(np.isfinite(M)) for M in (X, Y, H, P))
    if not finite:
        failures.append("the returned X, Y, H or P contains non-finite numbers")
    cond_X, cond_Xs = _cond(X), _cond(X_scaled)
    if not cond_Xs <= MAX_COND_X:
        failures.append(
            f"X is numerically singular: cond(X) = {cond_Xs:.3g} in the scaled coordinates "
            f"(limit {MAX_COND_X:.0e}), so H = Y X^-1 is not reliable"
        )

    Acl = request.Ap + request.Bp @ H if finite else np.full_like(request.Ap, np.nan)
    Cz = request.Cz + request.Dz @ H if finite else request.Cz
    if finite:
        max_re = float(np.linalg.eigvals(Acl).real.max())
    else:
        max_re = float("nan")
    if not max_re < 0:
        failures.append(f"the closed loop Ap + Bp H is not Hurwitz: max Re(eig) = {max_re:.4g} 1/s")
        norm, peak_w, sweep = float("inf"), float("nan"), float("nan")
    else:
        norm, peak_w = hinf_norm(Acl, request.Bd, Cz)
        sweep = frequency_sweep_peak(Acl, request.Bd, Cz)[0] if sweep_peak is None else sweep_peak
        if sweep > norm * (1.0 + HINF_RTOL):
            failures.append(
                f"the Hamiltonian norm {norm:.6g} is below the frequency-sweep peak {sweep:.6g}: "
                "the independent norm computation failed"
            )
            norm = sweep
        if not norm <= gamma * (1.0 + HINF_RTOL):
            failures.append(
                f"the closed-loop H-infinity norm {norm:.6g} exceeds the LMI bound gamma = "
                f"{gamma:.6g}"
            )

    residuals: dict[str, float] = {}
    if finite:
        for name, block in lmi_blocks(request, scaling, X, Y, gamma).items():
            lam, floor = _lambda_max(block)
            residuals[name] = lam
            if not lam < -floor:
                # every block is held in its "< 0" form (X > 0 as -X < 0): say so, and the
                # threshold, rather than call a positivity condition "not negative definite"
                failures.append(
                    f"LMI block {name!r} does not hold: the largest eigenvalue of its '< 0' "
                    f"form is {lam:.3g}, it must be below {-floor:.3g}"
                )

    space_margins = _margins(request.y_max, request.C2, X, request.sigma) if finite else ()
    force_margins = _margins(request.force_limit, H, X, request.sigma) if finite else ()
    for label, margins, unit in (
        ("suspension-space", space_margins, "m"),
        ("force", force_margins, "N"),
    ):
        for i, margin in enumerate(margins):
            if not margin > 0:
                failures.append(f"{label} constraint {i + 1} violated: margin {margin:.3g} {unit}")

    return Certificate(
        closed_loop_hinf=float(norm),
        hinf_method=HINF_METHOD,
        hinf_peak_frequency=float(peak_w),
        sweep_peak=float(sweep),
        max_real_eig=max_re,
        lmi_residuals=MappingProxyType(residuals),
        space_margins=space_margins,
        force_margins=force_margins,
        cond_X=cond_X,
        cond_X_scaled=cond_Xs,
        gain_norm=float(np.linalg.norm(H, 2)) if finite else float("nan"),
        h_max=float(np.max(np.abs(H))) if finite else float("nan"),
        failures=tuple(failures),
        time_s=time.perf_counter() - t0,
    )


def certify_design(
    request: DesignRequest,
    scaling: Scaling,
    *,
    H: np.ndarray,
    P: np.ndarray,
    X: np.ndarray,
    gamma: float,
    status: str,
    sweep_peak: float | None = None,
) -> Certificate:
    """:func:`certify` of a design from what it keeps: its gain H, P, X and gamma (the point
    Y = H X, the scaled X = S^-1 X S^-1 of ``scaling``), so a design solved now and the same
    design loaded from the cache get the same certificate, number for number.

    ``sweep_peak`` is that of :func:`certify` (None: sweep now).
    """
    s = np.asarray(scaling.state, dtype=float)
    return certify(
        request,
        scaling,
        X=X,
        Y=H @ X,  # the returned gain's point: H = Y X^-1 as solved, to rounding
        H=H,
        P=P,
        X_scaled=X / s[:, None] / s[None, :],
        gamma=gamma,
        status=status,
        sweep_peak=sweep_peak,
    )


def _cond(X: np.ndarray) -> float:
    if not np.all(np.isfinite(X)):
        return float("inf")
    return float(np.linalg.cond(X))


def _margins(
    limit: float | None, rows: np.ndarray, X: np.ndarray, sigma: float
) -> tuple[float, ...]:
    """``limit - sqrt(sigma r X r')`` for each row r: the distance of the guaranteed peak of
    r x (under the energy bound x'Px <= sigma) from its limit; empty when there is no limit."""
    if limit is None:
        return ()
    quad = np.einsum("ij,jk,ik->i", rows, X, rows)
    peak = np.sqrt(sigma * np.maximum(quad, 0.0))
    peak = np.where(quad >= 0, peak, np.nan)  # an indefinite X gives no bound at all
    return tuple(float(limit - p) for p in peak)
