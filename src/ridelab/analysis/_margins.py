"""Stability margins: how far each plant parameter may move from its nominal value before
the linearised closed loop loses stability, the worst case over a box of parameters, and
two-parameter stability maps.

The loop is the one the fast engine integrates (:func:`ridelab.simulation._linear.closed_loop`),
built for a *plant* that differs from the controller's design model; the controller is
built once, on the design model, and only the plant's vehicle and actuator are rebuilt per
trial. A parameter is given as a ratio to its nominal (plant) value.

Stability of a trial is ``max Re eig(L) <= 1e-9 max(1, spectral radius)`` (the criterion of
:func:`ridelab.simulation._stability.loop_stability`). For an adaptive force loop (ARC) the
estimate theta_hat wanders over ``[theta_min, theta_max]`` during a run, so a plant counts as
stable only if the loop linearised at every one of ``theta_points`` evenly spaced estimates
(both bounds and theta0 included) is stable; the reported value is the largest max Re over
them. A non-adaptive force loop (backstepping) holds theta_hat at theta0 and is linearised
there only; linear laws have no estimate.

Per parameter: the stable ratios around 1 are found by a scan (41 points over the ratio
range, plus 1), then bisection on each side's first sign change nearest to 1, to ``tol`` on
the ratio. The reported bound is the stable end of the final bracket; the crossing mode is
described at its unstable end. A scan cannot see an unstable island narrower than its
spacing ((hi - lo) / 40) between stable points.

Parameters (``params``, ``box`` keys):

* any numeric key of ``[vehicle]`` or ``[actuator]`` (``vehicle.M``, ``actuator.Ps``, ...);
  per-corner lists (``vehicle.k_s``) scale every entry;
* ``theta1``: the true hydraulic parameter ``alpha = 4 beta_e / V_t`` at a fixed valve
  (``alpha`` and ``mu`` together, :func:`ridelab.config.theta1_overrides`);
* ``actuator.kv``: the valve constant ``kv = mu / alpha`` (``mu`` at fixed ``alpha``).

Design keys (``controller.*``, ``design.*``) would change the controller, not the plant,
and are refused.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ridelab.errors import ConfigError, RidelabError

if TYPE_CHECKING:
    from ridelab.simulation import SimResult

__all__ = [
    "DERIVED_KEYS",
    "BoxResult",
    "Confirmation",
    "Crossing",
    "ParamMargin",
    "StabilityMap",
    "StabilityMargins",
    "stability_map",
    "stability_margins",
]

DERIVED_KEYS: dict[str, str] = {
    "theta1": "true theta1 = alpha at a fixed valve (alpha and mu together)",
    "actuator.kv": "valve constant kv = mu / alpha (mu at fixed alpha)",
}
"""Parameter keys that are not config fields, and what they vary."""

SCAN_POINTS = 41
"""Points of the bracketing scan over the ratio range (1 is added)."""

BOX_SAMPLES = 256
"""Latin-hypercube points inside a box (after its vertices)."""

BOX_SEED = 2013
"""Seed of the box's Latin hypercube (results are reproducible)."""

MAX_THETA_POINTS = 1000
"""Most estimates theta_hat over [theta_min, theta_max] at which an adaptive loop is checked
(each is an eigenvalue problem at every point of a scan; 1000 resolve the range to 0.1 %)."""

MIN_TOL = 1e-9
"""Finest bisection tolerance (a ratio) of a margin: the eigenvalues that decide stability
are themselves accurate only to about 1e-12 relative, and a tolerance of 1e-300 would never
end."""

MAX_BOX_DIMS = 10
"""At most this many box keys (2^10 vertices)."""

CONFIRM_STEP = 0.02
"""Confirmation runs sit this far (in ratio) inside and outside each boundary."""

CONFIRM_T_END = 3.0
"""Length (s) of the confirmation runs on the bump."""

_SECTIONS = ("vehicle", "actuator")
_RATIO_FMT = "{:.4f}"


# -- results ----------------------------------------------------------------------------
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


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _jsonable(obj: Any) -> Any:
    """NaN / inf -> None (strict JSON), tuples -> lists, recursively."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    return obj


# -- parameters -------------------------------------------------------------------------
@dataclass(frozen=True)
class _Param:
    key: str
    section: str  # "vehicle" | "actuator" | "derived"
    name: str
    nominal: float | tuple[float, ...]
    enters: bool  # False: an actuator key where the loop has no actuator dynamics


def _numeric_fields(params_obj: Any) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(params_obj):
        v = getattr(params_obj, f.name)
        out[f.name] = v
    return out


def _unknown(key: str, plant_cfg: Any) -> ConfigError:
    veh = ", ".join(f.name for f in dataclasses.fields(plant_cfg.vehicle))
    act = ", ".join(f.name for f in dataclasses.fields(plant_cfg.actuator))
    return ConfigError(
        f"unknown stability-margin parameter {key!r}: give a plant key vehicle.<{veh}> or "
        f"actuator.<{act}>, or a derived key ({', '.join(DERIVED_KEYS)})"
    )


def _resolve(key: str, plant_cfg: Any, valve: bool) -> _Param:
    if not isinstance(key, str):
        raise ConfigError(f"a stability-margin parameter must be a dotted key, got {key!r}")
    act = plant_cfg.actuator
    if key == "theta1":
        return _Param(key, "derived", "theta1", float(act.alpha), valve)
    if key == "actuator.kv":
        return _Param(key, "derived", "kv", float(act.kv), valve)
    section, _, name = key.partition(".")
    if section in ("controller", "design") or (
        section not in _SECTIONS and hasattr(plant_cfg, section) and section != "name"
    ):
        raise ConfigError(
            f"{key!r} is a design key (it changes the controller, not the plant); stability "
            f"margins vary plant keys vehicle.* and actuator.*, or the derived keys "
            f"{', '.join(DERIVED_KEYS)}"
        )
    if section not in _SECTIONS or not name:
        raise _unknown(key, plant_cfg)
    values = _numeric_fields(getattr(plant_cfg, section))
    if name not in values:
        raise _unknown(key, plant_cfg)
    v = values[name]
    if isinstance(v, tuple):
        per_corner = tuple(float(x) for x in v)
        nominal: float | tuple[float, ...] = per_corner
        zero = all(x == 0.0 for x in per_corner)
    elif isinstance(v, int | float) and not isinstance(v, bool):
        nominal = float(v)
        zero = nominal == 0.0
    else:
        raise ConfigError(
            f"{key} is {v!r}, not a number: a stability margin varies a number by a ratio"
        )
    if zero:
        raise ConfigError(f"{key} is 0 on the plant: a ratio to nominal cannot vary it")
    return _Param(key, section, name, nominal, section == "vehicle" or valve)


# -- evaluation -------------------------------------------------------------------------
class _Evaluator:
    """Builds the plant for a point (key -> ratio) and evaluates the loop's eigenvalues.

    The controller is built once; per point only the vehicle / actuator parameters are
    replaced (validated dataclasses) and the vehicle rebuilt (memoised)."""

    def __init__(self, setup: Any, theta_points: int) -> None:
        from ridelab.controllers import controller_kind
        from ridelab.simulation._stability import loop_stability

        self.setup = setup
        self.ctrl = setup.controller
        self.plant_cfg = setup.plant_config
        self.design_cfg = setup.design_config
        self.valve = self.ctrl.actuation == "valve"
        st = loop_stability(setup.vehicle, setup.hydraulics, self.ctrl)
        if not st.assessed:
            raise RidelabError(
                f"controller {self.ctrl.name!r}: {st.reason}, so it has no stability margins "
                "by eigenvalues; simulate it over the box instead"
            )
        self.thetas: tuple[float, ...] = ()
        if controller_kind(self.ctrl) == "force_loop":
            loop = self.ctrl.force_loop()
            g = loop.gains
            if loop.adaptation_gain > 0.0:
                n = int(theta_points)
                if not 2 <= n <= MAX_THETA_POINTS:
                    raise RidelabError(
                        f"theta_points must be in [2, {MAX_THETA_POINTS}] (both bounds of "
                        f"theta_hat, and each point is an eigenvalue check), got {theta_points}"
                    )
                grid = np.linspace(g.theta_min, g.theta_max, n)
                self.thetas = tuple(sorted({float(t) for t in grid} | {float(g.theta0)}))
            else:  # theta_hat stays at theta0
                self.thetas = (float(g.theta0),)
        self._params: dict[str, _Param] = {}
        self._memo: dict[tuple, tuple[float, bool, float | None]] = {}
        self.n_eval = 0

    def param(self, key: str) -> _Param:
        p = self._params.get(key)
        if p is None:
            p = _resolve(key, self.plant_cfg, self.valve)
            self._params[key] = p
        return p

    def plant_params(self, point: Mapping[str, float]) -> tuple[Any, Any]:
        """(VehicleParams, ActuatorParams) of the plant at ``point``."""
        veh, act = self.plant_cfg.vehicle, self.plant_cfg.actuator
        vch: dict[str, Any] = {}
        ach: dict[str, Any] = {}
        derived: dict[str, float] = {}
        for key, r in point.items():
            p = self.param(key)
            r = float(r)
            if p.section == "derived":
                derived[p.name] = r
                continue
            nominal = p.nominal
            value = tuple(x * r for x in nominal) if isinstance(nominal, tuple) else nominal * r
            (vch if p.section == "vehicle" else ach)[p.name] = value
        if derived:
            clash = {"alpha", "mu"} & set(ach)
            if clash:
                raise ConfigError(
                    f"actuator.{'/'.join(sorted(clash))} together with "
                    f"{'/'.join(sorted(derived))}: vary either the raw keys or the derived ones"
                )
            alpha = act.alpha * derived.get("theta1", 1.0)
            kv = act.kv * derived.get("kv", 1.0)
            ach["alpha"] = alpha
            ach["mu"] = alpha * kv
        if vch:
            veh = dataclasses.replace(veh, **vch)
        if ach:
            act = dataclasses.replace(act, **ach)
        return veh, act

    def plant_config(self, point: Mapping[str, float]) -> Any:
        veh, act = self.plant_params(point)
        return dataclasses.replace(self.plant_cfg, vehicle=veh, actuator=act)

    def parts(self, point: Mapping[str, float]) -> tuple[Any, Any]:
        from ridelab.actuators import build_actuator
        from ridelab.vehicles import build_vehicle

        veh, act = self.plant_params(point)
        car = build_vehicle(veh)
        hyd = build_actuator(act) if self.valve else None
        return car, hyd

    def value(self, point: Mapping[str, float]) -> tuple[float, bool, float | None]:
        """(largest max Re eig over the estimates, unstable?, the worst estimate)."""
        from ridelab.simulation._linear import closed_loop
        from ridelab.simulation._stability import STABILITY_RTOL

        key = tuple(sorted((k, float(v)) for k, v in point.items()))
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        car, hyd = self.parts(point)
        worst, worst_th, unstable = -math.inf, None, False
        for th in self.thetas or (None,):
            L = closed_loop(car, hyd, self.ctrl, 0.0 if th is None else th).L
            ev = np.linalg.eigvals(L)
            mr = float(np.max(ev.real))
            if mr > STABILITY_RTOL * max(1.0, float(np.max(np.abs(ev)))):
                unstable = True
            if mr > worst:
                worst, worst_th = mr, th
        self.n_eval += 1
        out = (worst, unstable, worst_th)
        self._memo[key] = out
        return out

    def mode(self, point: Mapping[str, float], ratio: float) -> Crossing:
        from ridelab.simulation._stability import loop_stability

        _, _, th = self.value(point)
        car, hyd = self.parts(point)
        st = loop_stability(car, hyd, self.ctrl, th)
        return Crossing(float(ratio), st.max_real, st.frequency_hz, st.states, th)


# -- per-parameter intervals ------------------------------------------------------------
def _bisect(
    ev: _Evaluator, key: str, r_stable: float, r_unstable: float, tol: float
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
    ev: _Evaluator, key: str, ratio_range: tuple[float, float], tol: float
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


# -- confirmation -----------------------------------------------------------------------
def _confirm(ev: _Evaluator, key: str, side: str, boundary: float) -> Confirmation:
    from ridelab.errors import SimulationError
    from ridelab.simulation import simulate

    toward = 1.0 if boundary < 1.0 else -1.0
    step = min(CONFIRM_STEP, 0.5 * abs(1.0 - boundary))
    inside, outside = boundary + toward * step, boundary - toward * CONFIRM_STEP
    if outside <= 0.0:
        outside = 0.5 * boundary
    notes = []

    def run(ratio: float, allow: bool) -> SimResult:
        return simulate(
            ev.design_cfg, ev.ctrl, "bump", t_end=CONFIRM_T_END,
            plant=ev.plant_config({key: ratio}), allow_unstable=allow,
        )  # fmt: skip

    try:
        res = run(inside, False)
        in_ok, in_stable = True, res.metrics["sim"]["stable"]
    except SimulationError as exc:
        in_ok, in_stable = False, None
        notes.append(f"inside: {exc}")
    try:
        run(outside, False)
        refused = False
    except SimulationError:
        refused = True
    out_stable: bool | None = None
    diverged, limits = False, ()
    try:
        res = run(outside, True)
        sim = res.metrics["sim"]
        out_stable = sim["stable"]
        limits = tuple(k for k, v in sim["limits"].items() if v["exceeded"])
    except SimulationError as exc:
        diverged = True
        notes.append(f"outside: {exc}")
    return Confirmation(side, inside, outside, in_ok, in_stable, refused, out_stable,
                        diverged, limits, "; ".join(notes))  # fmt: skip


# -- box --------------------------------------------------------------------------------
def _check_box(
    box: Mapping[str, Sequence[float]], ev: _Evaluator
) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    if not box:
        raise RidelabError("the box is empty: give at least one key -> (lo, hi) ratio")
    if len(box) > MAX_BOX_DIMS:
        raise RidelabError(f"a box has at most {MAX_BOX_DIMS} keys, got {len(box)}")
    for key, bounds in box.items():
        ev.param(key)
        try:
            lo, hi = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise RidelabError(
                f"box[{key!r}] must be (lo, hi) ratios to nominal, got {bounds!r}"
            ) from None
        if not (0.0 < lo <= hi and math.isfinite(hi)):
            raise RidelabError(f"box[{key!r}] must satisfy 0 < lo <= hi, got ({lo}, {hi})")
        out[key] = (lo, hi)
    return out


def _box(ev: _Evaluator, box: dict[str, tuple[float, float]], samples: int, seed: int) -> BoxResult:
    keys = list(box)
    lo = np.array([box[k][0] for k in keys])
    hi = np.array([box[k][1] for k in keys])
    seen: dict[tuple[float, ...], float] = {}
    any_unstable = False

    def f(x: np.ndarray) -> float:
        nonlocal any_unstable
        x = np.clip(x, lo, hi)
        t = tuple(float(v) for v in x)
        if t not in seen:
            v, bad, _ = ev.value(dict(zip(keys, t, strict=True)))
            seen[t] = v
            any_unstable |= bad
        return seen[t]

    vertices = []
    for corner in itertools.product(
        *[(a, b) if a != b else (a,) for a, b in zip(lo, hi, strict=True)]
    ):
        x = np.array(corner)
        vertices.append((dict(zip(keys, (float(c) for c in corner), strict=True)), f(x)))
    rng = np.random.default_rng(seed)
    d = len(keys)
    n = max(int(samples), 0)
    if n:
        # Latin hypercube: one point per stratum on every axis, strata shuffled per axis
        u = (rng.permuted(np.tile(np.arange(n), (d, 1)), axis=1).T + rng.random((n, d))) / n
        for row in lo + u * (hi - lo):
            f(row)
    best = np.array(max(seen, key=lambda t: seen[t]))
    # local refinement: compass search from the worst point, steps halved to 1e-3 of the box
    step = 0.25 * (hi - lo)
    fbest = f(best)
    while np.any(step > 1e-3 * (hi - lo)) and len(seen) < len(vertices) + n + 400:
        improved = False
        for j in range(d):
            if step[j] == 0.0:
                continue
            for sgn in (1.0, -1.0):
                trial = best.copy()
                trial[j] += sgn * step[j]
                trial = np.clip(trial, lo, hi)
                ft = f(trial)
                if ft > fbest:
                    best, fbest, improved = trial, ft, True
        if not improved:
            step = step / 2.0
    worst_point = dict(zip(keys, (float(v) for v in best), strict=True))
    mode = ev.mode(worst_point, math.nan)
    return BoxResult(
        box=dict(box), stable=not any_unstable, worst_point=worst_point,
        worst_max_real=float(fbest), worst_mode=mode, vertices=tuple(vertices),
        n_evaluated=len(seen), seed=int(seed),
    )  # fmt: skip


# -- maps -------------------------------------------------------------------------------
def _ratios(name: str, values: Sequence[float] | np.ndarray) -> tuple[float, ...]:
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size < 2 or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise RidelabError(f"{name} must be at least 2 finite ratios > 0")
    return tuple(float(v) for v in arr)


def _map(
    ev: _Evaluator,
    kx: str,
    ky: str,
    ratios_x: Sequence[float] | np.ndarray,
    ratios_y: Sequence[float] | np.ndarray,
) -> StabilityMap:
    if kx == ky:
        raise RidelabError(f"a stability map needs two different parameters, got {kx!r} twice")
    ev.param(kx)
    ev.param(ky)
    rx, ry = _ratios("ratios_x", ratios_x), _ratios("ratios_y", ratios_y)
    Z = np.empty((len(ry), len(rx)))
    for i, y in enumerate(ry):
        for j, x in enumerate(rx):
            Z[i, j] = ev.value({kx: x, ky: y})[0]
    Z.setflags(write=False)
    return StabilityMap(kx, ky, rx, ry, Z)


# -- entry points -----------------------------------------------------------------------
def _evaluator(
    config: Any, controller: Any, plant: Any, design: Any, theta_points: int, use_cache: bool
) -> _Evaluator:
    from ridelab.simulation._setup import setup_loop

    setup = setup_loop(config, controller, plant=plant, design=design, use_cache=use_cache)
    return _Evaluator(setup, theta_points)


def _precheck(config: Any, plant: Any, keys: Sequence[str]) -> None:
    """Every key checked on the plant before the controller is built (a design may take
    seconds to solve)."""
    from ridelab.simulation._setup import resolve_configs

    _, plant_cfg = resolve_configs(config, plant)
    for k in keys:
        _resolve(k, plant_cfg, True)


def _check_range(ratio_range: Sequence[float]) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in ratio_range)
    except (TypeError, ValueError):
        raise RidelabError(f"ratio_range must be (lo, hi), got {ratio_range!r}") from None
    if not (0.0 < lo < 1.0 < hi and math.isfinite(hi)):
        raise RidelabError(
            f"ratio_range must satisfy 0 < lo < 1 < hi (ratios to nominal), got ({lo:g}, {hi:g})"
        )
    return lo, hi


def stability_margins(
    config: Any,
    controller: Any,
    params: Sequence[str],
    *,
    box: Mapping[str, Sequence[float]] | None = None,
    plant: Any = None,
    design: Any = None,
    ratio_range: Sequence[float] = (0.5, 1.5),
    tol: float = 1e-4,
    theta_points: int = 3,
    confirm: bool = False,
    use_cache: bool = True,
    map_params: Sequence[str] | None = None,
    map_points: int = 31,
    box_samples: int = BOX_SAMPLES,
    seed: int = BOX_SEED,
) -> StabilityMargins:
    """How far each plant parameter may move before the linearised closed loop is unstable.

    Parameters
    ----------
    config
        Design model (Config, preset name or TOML path): the controller is designed on it.
    controller
        A name or a :class:`~ridelab.controllers.Controller` with a continuous linear loop
        (linear laws, force loops with a linear virtual law); a sampled or bare law raises
        :class:`~ridelab.errors.RidelabError`.
    params
        Parameter keys (see the module docstring), one interval each.
    box
        key -> (lo, hi) ratios: the worst case over the box (vertices, ``box_samples``
        Latin-hypercube points with ``seed``, then a compass search from the worst point).
    plant
        Nominal plant if it differs from the design model (Config or dotted overrides);
        ratios are to its values.
    design
        An H-infinity design to build the controller with.
    ratio_range
        (lo, hi) with ``0 < lo < 1 < hi``: the ratios searched.
    tol
        Bisection tolerance on the ratio.
    theta_points
        Estimates (evenly spaced over [theta_min, theta_max], plus theta0) at which an
        adaptive force loop must be stable.
    confirm
        Simulate the bump just inside and just outside each boundary found (see
        :class:`Confirmation`).
    use_cache
        Whether a needed design may come from the disk cache.
    map_params, map_points
        Two keys: also compute a ``map_points`` x ``map_points`` :class:`StabilityMap` over
        ``ratio_range``.
    box_samples
        Latin-hypercube points of the box search.
    seed
        Seed of the Latin hypercube (the same seed gives the same worst case).

    Returns
    -------
    StabilityMargins

    Examples
    --------
    ARC (designed at the nominal car) stays stable down to half the supply pressure but
    only 4 % above it; the body mass may vary by 50 % either way:

    >>> from ridelab.analysis import stability_margins
    >>> m = stability_margins("sun2013", "arc", ["actuator.Ps", "vehicle.M"])
    >>> [(p.key, [round(r, 2) for r in p.interval]) for p in m.params]
    [('actuator.Ps', [0.5, 1.04]), ('vehicle.M', [0.5, 1.5])]
    """
    t0 = time.perf_counter()
    lo_hi = _check_range(ratio_range)
    tol = float(tol)
    if not (MIN_TOL <= tol < 0.1):
        raise RidelabError(
            f"tol must be in [{MIN_TOL:g}, 0.1) (a ratio; finer than {MIN_TOL:g} only "
            f"repeats the bisection on rounding), got {tol}"
        )
    keys = list(params)
    if len(set(keys)) != len(keys):
        raise RidelabError(f"a parameter is repeated in {keys}")
    if not keys and box is None:
        raise RidelabError("stability_margins needs at least one parameter or a box")
    _precheck(config, plant, [*keys, *(box or {}), *(map_params or ())])
    ev = _evaluator(config, controller, plant, design, theta_points, use_cache)
    for k in keys:
        ev.param(k)
    box_spec = _check_box(box, ev) if box is not None else None
    if map_params is not None:
        if len(map_params) != 2:
            raise RidelabError(f"map_params must be two keys, got {list(map_params)}")
        for k in map_params:
            ev.param(k)
    nominal, nominal_bad, _ = ev.value({})
    margins = []
    for k in keys:
        m = _param_margin(ev, k, lo_hi, tol)
        if confirm:
            checks = tuple(
                _confirm(ev, k, side, b)
                for side, b, how in (
                    ("lower", m.lower, m.lower_bound),
                    ("upper", m.upper, m.upper_bound),
                )
                if how == "instability"
            )
            m = dataclasses.replace(m, confirmations=checks)
        margins.append(m)
    closest: dict[str, Any] | None = None
    for m in margins:
        for side, b, how in (("lower", m.lower, m.lower_bound), ("upper", m.upper, m.upper_bound)):
            if how == "instability" and (closest is None or abs(b - 1.0) < closest["distance"]):
                closest = {"key": m.key, "side": side, "ratio": b, "distance": abs(b - 1.0)}
    box_res = _box(ev, box_spec, box_samples, seed) if box_spec is not None else None
    smap = None
    if map_params is not None:
        grid = np.linspace(lo_hi[0], lo_hi[1], int(map_points))
        smap = _map(ev, map_params[0], map_params[1], grid, grid)
    return StabilityMargins(
        controller=ev.ctrl.name, config=ev.design_cfg.name, nominal_max_real=nominal,
        nominal_stable=not nominal_bad, theta_hats=ev.thetas, ratio_range=lo_hi, tol=tol,
        params=tuple(margins), box=box_res, closest=closest, map=smap,
        elapsed_s=time.perf_counter() - t0, _evaluator=ev,
    )  # fmt: skip


def stability_map(
    config: Any,
    controller: Any,
    param_x: str,
    param_y: str,
    *,
    ratios_x: Sequence[float] | np.ndarray,
    ratios_y: Sequence[float] | np.ndarray,
    plant: Any = None,
    design: Any = None,
    theta_points: int = 3,
    use_cache: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, Y, Z)``: meshgrids of the two ratios and the largest max Re eig (1/s, over the
    estimates, as in :func:`stability_margins`) at each, ``Z[i, j]`` at
    ``(ratios_x[j], ratios_y[i])``; stable where ``Z <= 0`` (up to 1e-9 of the spectral
    radius).

    Parameters
    ----------
    config, controller, plant, design, theta_points, use_cache
        As for :func:`stability_margins`.
    param_x, param_y
        The two parameter keys (see :func:`stability_margins`).
    ratios_x, ratios_y
        Ratios to the nominal plant value at which the loop is evaluated.

    Examples
    --------
    >>> X, Y, Z = stability_map("sun2013", "arc", "actuator.Ps", "vehicle.M",
    ...                         ratios_x=[0.5, 1.0, 1.5], ratios_y=[0.8, 1.2])
    >>> X.shape, (Z <= 0).tolist()            # unstable at 1.5 x Ps whatever the mass
    ((2, 3), [[True, True, False], [True, True, False]])
    """
    ev = _evaluator(config, controller, plant, design, theta_points, use_cache)
    return _map(ev, param_x, param_y, ratios_x, ratios_y).grids()
