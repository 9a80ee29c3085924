"""The records the stability-margin searches return: the mode that crosses at a boundary
(:class:`Crossing`), a time-domain check of a boundary (:class:`Confirmation`), one
parameter's stable interval (:class:`ParamMargin`), the worst case over a box
(:class:`BoxResult`) and a two-parameter map (:class:`StabilityMap`). Frozen data, no
computation; :class:`~ridelab.analysis.StabilityMargins` gathers them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Crossing:
    """The mode that goes unstable at a boundary, at the unstable end of the final bracket.

    Attributes
    ----------
    ratio : where it was evaluated (just outside the stable interval).
    max_real : its real part (1/s).
    frequency_hz : |imag| / 2 pi (Hz); 0 for a real (static) mode.
    states : the three states that dominate it.
    theta_hat : the estimate at which it is the worst (N/m^5), None for linear laws.

    Examples
    --------
    >>> from ridelab.analysis import stability_margins
    >>> m = stability_margins("sun2013", "arc", ["actuator.Ps", "vehicle.M"])
    >>> c = m.param("actuator.Ps").upper_crossing     # ARC's loop at a higher supply
    >>> round(c.frequency_hz), c.theta_hat            # Hz, N/m^5 (the largest estimate)
    (16, 2680000000000.0)
    >>> c.describe()
    '16.3 Hz mode (y1_dot, y2_dot, f1) at theta_hat 2.68e+12'
    """

    ratio: float
    max_real: float
    frequency_hz: float
    states: tuple[str, ...]
    theta_hat: float | None

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["states"] = list(self.states)
        return d

    def describe(self) -> str:
        kind = "static (real)" if self.frequency_hz == 0.0 else f"{self.frequency_hz:.3g} Hz"
        th = "" if self.theta_hat is None else f" at theta_hat {self.theta_hat:.4g}"
        return f"{kind} mode ({', '.join(self.states)}){th}"


@dataclass(frozen=True)
class Confirmation:
    """Time-domain check of one boundary: the bump (``CONFIRM_T_END`` s) just inside and
    just outside.

    Inside: the boundary moved toward nominal by ``CONFIRM_STEP`` in ratio (at most half
    the way to 1); outside: ``CONFIRM_STEP`` away from nominal. Expected: inside accepted by
    ``simulate`` and flagged stable; outside refused by ``simulate`` (which checks the loop
    at theta0 only) and, run with ``allow_unstable=True``, flagged unstable or diverging
    (``simulate`` raises); ``message`` keeps the errors.

    Examples
    --------
    >>> from ridelab.analysis import stability_margins
    >>> m = stability_margins("sun2013", "arc", ["actuator.Ps"], confirm=True)
    >>> [(c.side, c.inside_accepted, c.outside_refused, c.agrees)
    ...  for c in m.param("actuator.Ps").confirmations]
    [('upper', True, True, True)]
    """

    side: str
    inside_ratio: float
    outside_ratio: float
    inside_accepted: bool
    inside_stable: bool | None
    outside_refused: bool
    outside_stable: bool | None
    outside_diverged: bool
    outside_limits: tuple[str, ...]
    message: str = ""

    @property
    def agrees(self) -> bool:
        """Whether the time domain agrees with the linear boundary."""
        outside_flagged = self.outside_diverged or self.outside_stable is False
        return bool(
            self.inside_accepted and self.inside_stable and self.outside_refused and outside_flagged
        )

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["outside_limits"] = list(self.outside_limits)
        d["agrees"] = self.agrees
        return d


@dataclass(frozen=True)
class ParamMargin:
    """The stable interval of one parameter (ratios to nominal) and its margin curve.

    Attributes
    ----------
    key : the parameter (a config key or a derived key).
    nominal : its nominal plant value (a tuple for per-corner lists).
    lower, upper : the stable interval ``[lower, upper]`` (ratios); NaN when the nominal
        loop is unstable.
    lower_bound, upper_bound : ``"instability"`` (a boundary found by bisection),
        ``"range"`` (stable up to the end of the ratio range) or ``"nominal unstable"``.
    lower_crossing, upper_crossing : the mode that crosses at a boundary, else None.
    ratios, max_real : the margin curve (scan and bisection points): the largest max Re
        eig (1/s, over the estimates) at each ratio.
    confirmations : time-domain checks of the finite boundaries (``confirm=True``).
    note : e.g. that the parameter does not enter the loop (an actuator key of a controller
        on an ideal force actuator: its interval is the whole range).

    Examples
    --------
    >>> from ridelab.analysis import stability_margins
    >>> m = stability_margins("sun2013", "arc", ["actuator.Ps", "vehicle.M"])
    >>> ps = m.param("actuator.Ps")
    >>> ps.nominal, [round(r, 2) for r in ps.interval], ps.upper_bound     # Pa; ratios
    (5000000.0, [0.5, 1.04], 'instability')
    >>> m.param("vehicle.M").interval, m.param("vehicle.M").lower_bound    # stable over all
    ((0.5, 1.5), 'range')
    """

    key: str
    nominal: float | tuple[float, ...]
    lower: float
    upper: float
    lower_bound: str
    upper_bound: str
    lower_crossing: Crossing | None
    upper_crossing: Crossing | None
    ratios: tuple[float, ...]
    max_real: tuple[float, ...]
    confirmations: tuple[Confirmation, ...] = ()
    note: str = ""

    @property
    def nominal_stable(self) -> bool:
        return self.lower_bound != "nominal unstable"

    @property
    def interval(self) -> tuple[float, float]:
        return (self.lower, self.upper)

    @property
    def width(self) -> float:
        return self.upper - self.lower if self.nominal_stable else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "nominal": list(self.nominal) if isinstance(self.nominal, tuple) else self.nominal,
            "lower": _finite_or_none(self.lower),
            "upper": _finite_or_none(self.upper),
            "lower_bound": self.lower_bound,
            "upper_bound": self.upper_bound,
            "nominal_stable": self.nominal_stable,
            "lower_crossing": None
            if self.lower_crossing is None
            else self.lower_crossing.to_dict(),
            "upper_crossing": None
            if self.upper_crossing is None
            else self.upper_crossing.to_dict(),
            "curve": {"ratio": list(self.ratios), "max_real": list(self.max_real)},
            "confirmations": [c.to_dict() for c in self.confirmations],
            "note": self.note,
        }


@dataclass(frozen=True)
class BoxResult:
    """Worst case over a box of parameter ratios.

    Attributes
    ----------
    box : key -> (lo, hi) ratios.
    stable : whether every evaluated point (vertices, the Latin hypercube, the refinement)
        is stable: a sampled claim, not a proof.
    worst_point : key -> ratio of the largest max Re eig found.
    worst_max_real : that value (1/s).
    worst_mode : the mode at the worst point.
    vertices : (point, max Re) of every vertex.
    n_evaluated : distinct points evaluated.
    seed : of the Latin hypercube.

    Examples
    --------
    >>> from ridelab.analysis import stability_margins
    >>> m = stability_margins("sun2013", "passive", [],
    ...                       box={"vehicle.M": (0.8, 1.2), "vehicle.k_s": (0.8, 1.2)})
    >>> m.box.stable, len(m.box.vertices), sorted(m.box.worst_point)    # 2^2 vertices
    (True, 4, ['vehicle.M', 'vehicle.k_s'])
    """

    box: dict[str, tuple[float, float]]
    stable: bool
    worst_point: dict[str, float]
    worst_max_real: float
    worst_mode: Crossing
    vertices: tuple[tuple[dict[str, float], float], ...]
    n_evaluated: int
    seed: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "box": {k: list(v) for k, v in self.box.items()},
            "stable": self.stable,
            "worst_point": dict(self.worst_point),
            "worst_max_real": self.worst_max_real,
            "worst_mode": self.worst_mode.to_dict(),
            "vertices": [{"point": dict(p), "max_real": v} for p, v in self.vertices],
            "n_evaluated": self.n_evaluated,
            "seed": self.seed,
        }


@dataclass(frozen=True)
class StabilityMap:
    """Largest max Re eig over a grid of two parameter ratios: ``max_real[i, j]`` at
    ``(ratios_x[j], ratios_y[i])``.

    Examples
    --------
    >>> from ridelab.analysis import stability_margins
    >>> m = stability_margins("sun2013", "arc", ["actuator.Ps"],
    ...                       map_params=["actuator.Ps", "vehicle.M"], map_points=5)
    >>> m.map.ratios_x, m.map.max_real.shape                   # 0.5 ... 1.5 of nominal
    ((0.5, 0.75, 1.0, 1.25, 1.5), (5, 5))
    >>> bool((m.map.max_real[:, 2] < 0).all())                # nominal Ps: stable at any M
    True
    """

    param_x: str
    param_y: str
    ratios_x: tuple[float, ...]
    ratios_y: tuple[float, ...]
    max_real: np.ndarray = field(repr=False)

    def grids(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        X, Y = np.meshgrid(np.asarray(self.ratios_x), np.asarray(self.ratios_y))
        return X, Y, np.array(self.max_real)

    def to_dict(self) -> dict[str, Any]:
        return {
            "param_x": self.param_x,
            "param_y": self.param_y,
            "ratios_x": list(self.ratios_x),
            "ratios_y": list(self.ratios_y),
            "max_real": np.asarray(self.max_real).tolist(),
        }


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None
