"""``hinf-comfort`` and ``arc-comfort``: output-feedback H-infinity for what passengers feel.

The paper's virtual force is designed on body *displacement*; measured by ISO 2631-1 it gives
a_w at the CG a few per cent *worse* than passive. This design weights what the standard
scores instead (:func:`ridelab.synthesis.weighted_plant`):

* performance ``z = [w_heave Wk(s) z'' ; w_pitch We(s) theta'' ; w_roll We(s) phi'' ;
  w_travel s_i / y_max ; w_tyre k_t (y_i - w_i) / static load_i ; F_i / force_ref]`` -- the
  seat factors of ISO 2631-1 (0.40 m/rad pitch, 0.63 roll) as the rotations' default weights,
  the weightings from the table runs are scored by (ISO 2631-1's,
  :data:`ridelab.metrics.WEIGHTINGS`);
* disturbance: each wheel's road from the ISO 8608 shaping filter of the design road
  (``road_G0`` at the car's speed V, cut-off ``road_cutoff``);
* measurements ``y = [s_1..s_m ; zc_1''..zc_m''] + noise`` (``hinf-comfort``: deflections and
  corner accelerometers, as ``hinf-of``) or ``[s_1..s_m ; s_1'..s_m'] + noise``
  (``arc-comfort``: deflections and their rates -- the virtual law of a force loop may not read
  accelerometers on a car with tyre contact or stops in the fast engine, whose tracking law
  would need the rates of those elements' forces; measured on ``sun2013-real`` the rates cost
  0.4 % of a_w).

Solved by the Riccati path of :func:`ridelab.synthesis.hinf_output_feedback` (the plant is
regular: every measurement is noisy and every force weighted), certified by the independent
norm, and cached on disk and re-certified on load exactly as ``hinf-of``
(:func:`ridelab.controllers._hinf_of.cached_design`). ``hinf-comfort`` commands the force
directly (an ideal actuator); ``arc-comfort`` is ARC tracking the same kind of law through the
valves, ``arc-robust-comfort`` the loop of ``arc-robust`` (certified over the valve tolerance
box ``[arc_robust]``) tracking it.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from ridelab.actuators import ElectroHydraulic, build_actuator
from ridelab.config import Config, HinfComfortParams
from ridelab.controllers._base import Controller
from ridelab.controllers._hinf_of import cached_design, plant_key
from ridelab.controllers._laws import ARC
from ridelab.controllers._linear_law import LinearController
from ridelab.controllers._robust import RobustARC, certified_robust_arc
from ridelab.errors import ConfigError, DesignError, InvariantError
from ridelab.vehicles import Vehicle, build_vehicle

__all__ = [
    "ComfortARC",
    "ComfortRobustARC",
    "arc_comfort",
    "arc_robust_comfort",
    "comfort_plant",
    "hinf_comfort",
    "hinf_comfort_design",
]

MEASUREMENTS = ("accelerometers", "rates")
"""What the design reads besides the deflections: corner accelerometers (``hinf-comfort``) or
deflection rates (``arc-comfort``)."""


def comfort_plant(car: Vehicle, params: HinfComfortParams, measure: str = "accelerometers") -> Any:
    """The :class:`~ridelab.synthesis.WeightedPlant` of the module docstring."""
    from ridelab.synthesis import Weight, weighted_plant

    if measure not in MEASUREMENTS:
        raise InvariantError(f"measure in {MEASUREMENTS}")
    m = car.n_corners
    perf: list[tuple[str, Any]] = []
    rotations = {"theta": ("theta_acc", params.w_pitch), "phi": ("phi_acc", params.w_roll)}
    if params.w_heave > 0:
        perf.append(("z_acc", Weight.iso("Wk") * params.w_heave))
    for label in car.body_labels:
        if label in rotations and rotations[label][1] > 0:
            perf.append((rotations[label][0], Weight.iso("We") * rotations[label][1]))
    perf += [(f"travel{c + 1}", params.w_travel) for c in range(m)]
    perf += [(f"load{c + 1}", params.w_tyre) for c in range(m)]
    perf += [(f"f{c + 1}", 1.0 / params.force_ref) for c in range(m)]
    if measure == "accelerometers":
        second = [(f"zc{c + 1}_acc", params.noise_accel) for c in range(m)]
    else:
        second = [(f"s{c + 1}_dot", params.noise_rate) for c in range(m)]
    meas = [(f"s{c + 1}", params.noise_travel) for c in range(m)] + second
    return weighted_plant(
        car, perf, measurements=meas, road_G0=params.road_G0, road_cutoff=params.road_cutoff
    )


@lru_cache(maxsize=16)
def _design(
    car: Vehicle, params: HinfComfortParams, measure: str, use_cache: bool
) -> tuple[tuple[tuple[str, np.ndarray], ...], tuple[str, ...]]:
    from ridelab.synthesis import hinf_output_feedback

    wp = comfort_plant(car, params, measure)
    p = wp.plant

    def solve() -> Any:
        return hinf_output_feedback(p, p.n_y, p.n_u)

    key = plant_key(p, b"ridelab-hinf-comfort-v1")
    arrays = cached_design(p, key, "hinf_comfort", solve, use_cache)
    return tuple(sorted(arrays.items())), wp.y_names


def hinf_comfort_design(
    config: Config, *, measure: str = "accelerometers", use_cache: bool = True
) -> tuple[dict[str, np.ndarray], tuple[str, ...]]:
    """The certified controller arrays (``Ak, Bk, Ck, Dk, gamma, closed_loop_hinf``) and the
    measured signals, solved or loaded and re-certified.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> d, sensors = hinf_comfort_design(load_config("sun2013-quarter"), use_cache=False)
    >>> sensors, d["Ak"].shape              # 4 car + 1 road + 8 Wk states
    (('s1', 'zc1_acc'), (13, 13))
    >>> bool(d["closed_loop_hinf"] <= d["gamma"] * (1 + 1e-6))
    True
    """
    try:
        arrays, names = _design(build_vehicle(config), config.hinf_comfort, measure, use_cache)
    except DesignError as exc:
        raise DesignError(f"hinf-comfort: {exc}") from None
    return dict(arrays), names


def _law(config: Config, measure: str, use_cache: bool, name: str) -> LinearController:
    d, sensors = hinf_comfort_design(config, measure=measure, use_cache=use_cache)
    info = {"gamma": float(d["gamma"]), "closed_loop_hinf": float(d["closed_loop_hinf"])}
    return LinearController(d["Ak"], d["Bk"], d["Ck"], d["Dk"], list(sensors), name=name,
                            info=info)  # fmt: skip


def hinf_comfort(config: Config, *, design: Any = None, use_cache: bool = True) -> Controller:
    """The registered ``hinf-comfort`` controller: the force commanded directly (an ideal
    actuator) by the design on deflections and corner accelerometers."""
    return _law(config, "accelerometers", use_cache, "hinf-comfort")


def _valves(config: Config, name: str) -> ElectroHydraulic:
    actuator = build_actuator(config)
    if actuator.is_ideal:
        raise ConfigError(
            f"controller {name!r} commands hydraulic valves; it needs actuator.kind = "
            f"electrohydraulic, got {config.actuator.kind!r} (hinf-comfort is the same design "
            "on an ideal actuator)"
        )
    if not isinstance(actuator, ElectroHydraulic):
        raise InvariantError("the only non-ideal actuator")
    return actuator


def arc_comfort(config: Config, *, design: Any = None, use_cache: bool = True) -> Controller:
    """The registered ``arc-comfort`` controller: ARC tracking the comfort design on
    deflections and their rates through the electrohydraulic actuators."""
    actuator = _valves(config, "arc-comfort")
    law = _law(config, "rates", use_cache, "hinf-comfort-rates")
    return ComfortARC(build_vehicle(config), actuator, config.controller, law)


def arc_robust_comfort(config: Config, *, design: Any = None, use_cache: bool = True) -> Controller:
    """The registered ``arc-robust-comfort`` controller: ``arc-robust``'s loop (partial
    stiffness cancellation kappa, integral force action ki, certified over the tolerance box
    ``[arc_robust]``) tracking the comfort design on deflections and their rates."""
    actuator = _valves(config, "arc-robust-comfort")
    law = _law(config, "rates", use_cache, "hinf-comfort-rates")
    base = ComfortRobustARC(build_vehicle(config), actuator, config.controller, law)
    key = ("hinf-comfort-rates", law.A.tobytes(), law.B.tobytes(), law.C.tobytes(),
           law.D.tobytes())  # fmt: skip
    return certified_robust_arc(base, config, key, "arc-robust-comfort")


class ComfortRobustARC(RobustARC):
    """``arc-robust``'s loop tracking the comfort design (named so in tables)."""

    loop_name = "arc-robust-comfort"

    @property
    def name(self) -> str:  # type: ignore[override]  # derived, where the base has an attribute
        return self.loop_name


class ComfortARC(ARC):
    """ARC tracking the comfort design: the registered ``arc-comfort`` (named so in tables;
    its virtual law is ``hinf-comfort-rates``)."""

    loop_name = "arc-comfort"

    @property
    def name(self) -> str:  # type: ignore[override]  # derived, where the base has an attribute
        return self.loop_name
