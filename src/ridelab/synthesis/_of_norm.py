"""The H-infinity norm of a stable proper system ``C (sI - A)^-1 B + D`` without any LMI:
Hamiltonian bisection with a feedthrough (Boyd & Balakrishnan 1990), and a dense frequency
sweep that bounds it from below. The output-feedback certificate uses both.
"""

from __future__ import annotations

import numpy as np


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
