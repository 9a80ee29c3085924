"""What :func:`~ridelab.analysis.stability_margins` returns for one controller
(:class:`StabilityMargins`): the records of every search, with a lookup by key, a map from
the loop kept, the JSON form and the text table.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ridelab.analysis._maps import _map
from ridelab.analysis._margin_records import BoxResult, Confirmation, ParamMargin, StabilityMap
from ridelab.errors import RidelabError

_RATIO_FMT = "{:.4f}"


@dataclass(frozen=True)
class StabilityMargins:
    """What :func:`stability_margins` found for one controller.

    Attributes
    ----------
    controller : its name.
    config : the design model's name.
    nominal_max_real : largest max Re eig of the nominal plant (1/s, over the estimates).
    nominal_stable : whether the nominal loop is stable (if not, every interval is empty).
    theta_hats : the estimates each trial is linearised at (empty for linear laws).
    ratio_range, tol : of the per-parameter search.
    params : one :class:`ParamMargin` per parameter, in the order asked.
    box : the worst case over ``box``, or None.
    closest : the boundary nearest to nominal among the parameters (``key``, ``side``,
        ``ratio``, ``distance``), None if every interval reaches the ratio range.
    map : a two-parameter :class:`StabilityMap` if one was asked for.
    elapsed_s : wall time of the analysis (s), confirmation runs included.

    Examples
    --------
    >>> from ridelab.analysis import stability_margins
    >>> m = stability_margins("sun2013", "arc", ["actuator.Ps", "vehicle.M"])
    >>> m.nominal_stable, m.theta_hats               # N/m^5: theta_min, theta0, theta_max
    (True, (670000000000.0, 1675000000000.0, 2680000000000.0))
    >>> m.closest["key"], m.closest["side"], round(m.closest["ratio"], 2)
    ('actuator.Ps', 'upper', 1.04)
    """

    controller: str
    config: str
    nominal_max_real: float
    nominal_stable: bool
    theta_hats: tuple[float, ...]
    ratio_range: tuple[float, float]
    tol: float
    params: tuple[ParamMargin, ...]
    box: BoxResult | None = None
    closest: dict[str, Any] | None = None
    map: StabilityMap | None = None
    elapsed_s: float = 0.0
    _evaluator: Any = field(default=None, repr=False, compare=False)

    def param(self, key: str) -> ParamMargin:
        for p in self.params:
            if p.key == key:
                return p
        raise KeyError(key)

    def stability_map(
        self,
        param_x: str,
        param_y: str,
        ratios_x: Sequence[float] | np.ndarray,
        ratios_y: Sequence[float] | np.ndarray,
    ) -> StabilityMap:
        """A map for this controller and plant (the loop kept from the analysis)."""
        if self._evaluator is None:
            raise RidelabError("this result keeps no loop to map; use stability_map()")
        return _map(self._evaluator, param_x, param_y, ratios_x, ratios_y)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (NaN and inf become None)."""
        return _jsonable(
            {
                "controller": self.controller,
                "config": self.config,
                "nominal_max_real": self.nominal_max_real,
                "nominal_stable": self.nominal_stable,
                "theta_hats": list(self.theta_hats),
                "ratio_range": list(self.ratio_range),
                "tol": self.tol,
                "params": [p.to_dict() for p in self.params],
                "box": None if self.box is None else self.box.to_dict(),
                "closest": self.closest,
                "map": None if self.map is None else self.map.to_dict(),
                "elapsed_s": self.elapsed_s,
            }
        )

    def summary(self) -> str:
        """A plain-text table: one row per parameter, then the box and the closest boundary."""
        head = (
            f"{self.controller} on {self.config}: nominal max Re eig "
            f"{self.nominal_max_real:+.4g} 1/s ({'stable' if self.nominal_stable else 'UNSTABLE'})"
        )
        if self.theta_hats:
            head += (
                f", linearised at theta_hat in {{{', '.join(f'{t:.4g}' for t in self.theta_hats)}}}"
            )
        lines = [head]
        kw = max([len("parameter"), *(len(p.key) for p in self.params)])
        lines.append(
            f"{'parameter':<{kw}}  {'lower':>8}  {'upper':>8}  bounded by (lower / upper)  "
            "crossing mode at a boundary"
        )
        for p in self.params:
            modes = []
            for side, x in (("lower", p.lower_crossing), ("upper", p.upper_crossing)):
                if x is not None:
                    modes.append(f"{side}: {x.describe()}")
            lo = "-" if not math.isfinite(p.lower) else _RATIO_FMT.format(p.lower)
            hi = "-" if not math.isfinite(p.upper) else _RATIO_FMT.format(p.upper)
            bounds = f"{p.lower_bound} / {p.upper_bound}"
            lines.append(
                f"{p.key:<{kw}}  {lo:>8}  {hi:>8}  {bounds:<26}  {'; '.join(modes) or '-'}"
            )
            for check in p.confirmations:
                lines.append(f"{'':<{kw}}  confirm {check.side}: {_describe_confirmation(check)}")
        if self.closest is not None:
            near = self.closest
            lines.append(
                f"closest boundary: {near['key']} {near['side']} at ratio {near['ratio']:.4f} "
                f"({near['distance']:.1%} from nominal)"
            )
        elif self.params:
            lines.append("closest boundary: none inside the ratio range")
        if self.box is not None:
            b = self.box
            spec = ", ".join(f"{k} {a:g}:{z:g}" for k, (a, z) in b.box.items())
            worst = ", ".join(f"{k}={v:.4g}" for k, v in b.worst_point.items())
            state = "STABLE at every point" if b.stable else "UNSTABLE somewhere"
            lines.append(
                f"box [{spec}]: {state} ({b.n_evaluated} points evaluated); worst max Re eig "
                f"{b.worst_max_real:+.4g} 1/s at {worst} ({b.worst_mode.describe()})"
            )
        return "\n".join(lines)


def _describe_confirmation(c: Confirmation) -> str:
    inside = "accepted" if c.inside_accepted else "REFUSED"
    inside += f", stable={c.inside_stable}"
    outside = "refused" if c.outside_refused else "NOT refused"
    if c.outside_diverged:
        outside += ", diverged"
    else:
        outside += f", stable={c.outside_stable}"
    if c.outside_limits:
        outside += f", limits exceeded: {', '.join(c.outside_limits)}"
    verdict = "agrees" if c.agrees else "DISAGREES"
    return (
        f"inside {c.inside_ratio:.4f} {inside}; outside {c.outside_ratio:.4f} {outside} ({verdict})"
    )


def _jsonable(obj: Any) -> Any:
    """NaN / inf -> None (strict JSON), tuples -> lists, recursively."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    return obj
