"""The scaled coordinates of the output-feedback solve: a diagonal state similarity balancing
the plant's rows and columns, unit-norm control and measurement channels, one common factor on
w and one on z (powers of two, so none of them changes the problem or rounds).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridelab.synthesis._of_plant import GeneralisedPlant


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
