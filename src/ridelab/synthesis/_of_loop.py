"""The loop closed by a dynamic output-feedback controller ``xk' = Ak xk + Bk y``,
``u = Ck xk + Dk y`` around a generalised plant, with the D22 term handled exactly, and the
test for an ill-posed (singular) loop.
"""

from __future__ import annotations

import numpy as np

from ridelab.errors import DesignError
from ridelab.synthesis._of_plant import GeneralisedPlant

_SINGULAR_RCOND = 1e-12
"""A matrix (I + D22 Dk, I - Dk D22, I - X Y) counts as singular below this reciprocal
condition number: past it fewer than four digits would survive the inverse."""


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


def _rcond(M: np.ndarray) -> float:
    if M.size == 0:
        return 1.0
    s = np.linalg.svd(M, compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0
