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

Where the parts live: ``_margin_keys`` resolves the keys; the loop at a point is
``_Evaluator`` (here), which the searches see only through the contract of
``_margin_loop``; the searches are ``_bisection`` (one parameter's interval), ``_box`` (the
worst case over a box), ``_maps`` (two-parameter maps) and ``_confirm`` (time-domain checks);
``_margin_records`` and ``_margin_result`` hold what they return.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ridelab.analysis._bisection import _param_margin
from ridelab.analysis._box import BOX_SAMPLES, BOX_SEED, _box, _check_box
from ridelab.analysis._confirm import _confirm
from ridelab.analysis._maps import _map
from ridelab.analysis._margin_keys import DERIVED_KEYS, _Param, _resolve
from ridelab.analysis._margin_records import (
    BoxResult,
    Confirmation,
    Crossing,
    ParamMargin,
    StabilityMap,
)
from ridelab.analysis._margin_result import StabilityMargins
from ridelab.errors import ConfigError, RidelabError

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

MAX_THETA_POINTS = 1000
"""Most estimates theta_hat over [theta_min, theta_max] at which an adaptive loop is checked
(each is an eigenvalue problem at every point of a scan; 1000 resolve the range to 0.1 %)."""

MIN_TOL = 1e-9
"""Finest bisection tolerance (a ratio) of a margin: the eigenvalues that decide stability
are themselves accurate only to about 1e-12 relative, and a tolerance of 1e-300 would never
end."""


# The loop lives here, not in a module of its own: it is what imports controllers,
# actuators and vehicles, and pyproject's analysis-row contract lists those imports
# under this module's name.
class _Evaluator:
    """Builds the plant for a point (key -> ratio) and evaluates the loop's eigenvalues.

    The controller is built once; per point only the vehicle / actuator parameters are
    replaced (validated dataclasses) and the vehicle rebuilt (memoised)."""

    def __init__(self, setup: Any, theta_points: int) -> None:
        from ridelab.controllers import ForceLoopLaw, law_of
        from ridelab.simulation._stability import loop_stability

        self.setup = setup
        self.ctrl = setup.controller
        self.plant_cfg = setup.plant_config
        self.design_cfg = setup.design_config
        offer = law_of(self.ctrl)
        self.valve = offer.hydraulic
        st = loop_stability(setup.vehicle, setup.hydraulics, self.ctrl)
        if not st.assessed:
            raise RidelabError(
                f"controller {self.ctrl.name!r}: {st.reason}, so it has no stability margins "
                "by eigenvalues; simulate it over the box instead"
            )
        self.thetas: tuple[float, ...] = ()
        if isinstance(offer, ForceLoopLaw):
            loop = offer.loop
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
        from ridelab.simulation._linear import closed_loops
        from ridelab.simulation._stability import STABILITY_RTOL

        key = tuple(sorted((k, float(v)) for k, v in point.items()))
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        car, hyd = self.parts(point)
        worst, worst_th, unstable = -math.inf, None, False
        thetas = self.thetas or (None,)
        loops = closed_loops(car, hyd, self.ctrl, [0.0 if th is None else th for th in thetas])
        for th, loop in zip(thetas, loops, strict=True):
            ev = np.linalg.eigvals(loop.L)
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


def _evaluator(
    config: Any, controller: Any, plant: Any, design: Any, theta_points: int, use_cache: bool
) -> _Evaluator:
    from ridelab.simulation._prepared import PreparedLoop, check_no_loop_parts
    from ridelab.simulation._setup import setup_loop

    if isinstance(config, PreparedLoop):
        given = None if controller is None or controller is config.controller else controller
        check_no_loop_parts(config, controller=given, plant=plant, design=design)
        return _Evaluator(config.setup, theta_points)
    setup = setup_loop(config, controller, plant=plant, design=design, use_cache=use_cache)
    return _Evaluator(setup, theta_points)


def _precheck(config: Any, plant: Any, keys: Sequence[str]) -> None:
    """Every key checked on the plant before the controller is built (a design may take
    seconds to solve)."""
    from ridelab.simulation._prepared import PreparedLoop
    from ridelab.simulation._setup import resolve_configs

    if isinstance(config, PreparedLoop):
        plant_cfg = config.plant_config
    else:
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
        Design model (Config, preset name or TOML path): the controller is designed on it;
        or a :class:`~ridelab.simulation.PreparedLoop` (:func:`ridelab.prepare`), with
        ``controller`` None (or its own controller) and no ``plant`` or ``design``.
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
