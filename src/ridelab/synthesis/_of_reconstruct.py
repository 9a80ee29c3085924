"""The controller from an LMI solution: the change of variables inverted with
``U V' = I - X Y`` (balanced SVD factors), and the loop transformation that maps a controller
designed for D22 = 0 to the plant's true D22.
"""

from __future__ import annotations

import math

import numpy as np

from ridelab.errors import DesignError
from ridelab.synthesis._of_loop import _SINGULAR_RCOND, _rcond


def _reconstruct(
    m: dict[str, np.ndarray], v: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Invert the change of variables (:mod:`ridelab.synthesis._output_feedback`) with
    U V' = I - X Y by SVD."""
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
