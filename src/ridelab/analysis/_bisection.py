"""One parameter's stable interval around its nominal value: a scan over the ratio range,
then bisection of each side's first sign change nearest to 1, to ``tol`` on the ratio
(the method is described in :mod:`ridelab.analysis._margins`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ridelab.analysis._margin_loop import LoopAtPoint
from ridelab.analysis._margin_records import Crossing, ParamMargin

SCAN_POINTS = 41
"""Points of the bracketing scan over the ratio range (1 is added)."""


def _bisect(
    ev: LoopAtPoint, key: str, r_stable: float, r_unstable: float, tol: float
) -> tuple[float, float, list[tuple[float, float]]]:
    """Shrink a (stable, unstable) bracket to ``tol``; the points visited."""
    seen: list[tuple[float, float]] = []
    while abs(r_unstable - r_stable) > tol:
        mid = 0.5 * (r_stable + r_unstable)
        v, bad, _ = ev.value({key: mid})
        seen.append((mid, v))
        if bad:
            r_unstable = mid
        else:
            r_stable = mid
    return r_stable, r_unstable, seen


def _param_margin(
    ev: LoopAtPoint, key: str, ratio_range: tuple[float, float], tol: float
) -> ParamMargin:
    p = ev.param(key)
    lo, hi = ratio_range
    scan = np.unique(np.append(np.linspace(lo, hi, SCAN_POINTS), 1.0))
    vals = [ev.value({key: float(r)}) for r in scan]
    curve = {float(r): v[0] for r, v in zip(scan, vals, strict=True)}
    i1 = int(np.flatnonzero(scan == 1.0)[0])
    if vals[i1][1]:
        return ParamMargin(key, p.nominal, math.nan, math.nan, "nominal unstable",
                           "nominal unstable", None, None, *_curve(curve))  # fmt: skip
    bounds: dict[str, tuple[float, str, Crossing | None]] = {}
    for side, step, end in (("lower", -1, -1), ("upper", 1, len(scan))):
        i = i1
        while i + step != end and not vals[i + step][1]:
            i += step
        if i + step == end:
            bounds[side] = (float(scan[i]), "range", None)
            continue
        r_s, r_u, seen = _bisect(ev, key, float(scan[i]), float(scan[i + step]), tol)
        curve.update(seen)
        bounds[side] = (r_s, "instability", ev.mode({key: r_u}, r_u))
    (lower, lb, lc), (upper, ub, uc) = bounds["lower"], bounds["upper"]
    note = (
        ""
        if p.enters
        else (f"does not enter the loop: {ev.ctrl.name!r} acts through an ideal force actuator")
    )
    return ParamMargin(key, p.nominal, lower, upper, lb, ub, lc, uc, *_curve(curve), note=note)


def _curve(curve: Mapping[float, float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    rs = sorted(curve)
    return tuple(rs), tuple(float(curve[r]) for r in rs)
