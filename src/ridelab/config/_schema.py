"""The parameter layer: frozen dataclasses validated where they are made.

Every numeric field carries its SI unit and its constraint in ``metadata``; validation,
error messages and the docs are driven from that one table. Derived quantities are
properties, never stored copies. Vary parameters with :func:`dataclasses.replace` or
:func:`ridelab.config.apply_overrides`, never by mutation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from ridelab.errors import ConfigError

__all__ = [
    "ActuatorParams",
    "ArcRobustParams",
    "Config",
    "ControllerParams",
    "DesignParams",
    "GroundhookParams",
    "HinfComfortParams",
    "HinfOFParams",
    "HybridParams",
    "LQGParams",
    "LQRParams",
    "MPCParams",
    "PreviewParams",
    "SkyhookParams",
    "ValidityParams",
    "VehicleParams",
]

VEHICLE_MODELS = {"full": 4, "half": 2, "quarter": 1}
"""Vehicle model name -> number of corners (actuators, unsprung masses, road inputs)."""


def _num(
    unit: str, check: str = "positive", *, corners: bool = False, optional: bool = False
) -> dict[str, Any]:
    """Field metadata: unit, constraint (positive | nonneg | any), per-corner list, may be None."""
    return {"unit": unit, "check": check, "corners": corners, "optional": optional}


def _choice(*options: str) -> dict[str, Any]:
    return {"choices": options}


def _describe(meta: dict[str, Any]) -> str:
    return f" ({meta['unit']})" if meta.get("unit") else ""


def _coerce_number(section: str, name: str, value: Any, meta: dict[str, Any]) -> float | None:
    where = f"{section}.{name}"
    if value is None or (isinstance(value, str) and value.strip().lower() == "none"):
        if meta["optional"]:
            return None
        raise ConfigError(f"{where} must be a number{_describe(meta)}, got none")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where} must be a number{_describe(meta)}, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{where} must be finite{_describe(meta)}, got {v}")
    check = meta["check"]
    if check == "positive" and v <= 0:
        raise ConfigError(f"{where} must be > 0{_describe(meta)}, got {value!r}")
    if check == "nonneg" and v < 0:
        raise ConfigError(f"{where} must be >= 0{_describe(meta)}, got {value!r}")
    return v


def _validate(obj: Any, section: str, n_corners: int | None = None) -> None:
    """Coerce and check every field of a frozen dataclass in place (via object.__setattr__)."""
    for f in fields(obj):
        meta = dict(f.metadata)
        value = getattr(obj, f.name)
        if "choices" in meta:
            if not isinstance(value, str) or value not in meta["choices"]:
                opts = ", ".join(meta["choices"])
                raise ConfigError(f"{section}.{f.name} must be one of {opts}, got {value!r}")
            continue
        if meta.get("corners"):
            if isinstance(value, int | float) and not isinstance(value, bool):
                value = [value] * (n_corners or 1)
            if not isinstance(value, list | tuple):
                raise ConfigError(
                    f"{section}.{f.name} must be a list of {n_corners} numbers{_describe(meta)} "
                    f"(order FL FR RL RR), got {value!r}"
                )
            if n_corners is not None and len(value) != n_corners:
                raise ConfigError(
                    f"{section}.{f.name} must have {n_corners} entries, one per corner, "
                    f"got {len(value)}: {list(value)!r}"
                )
            coerced = tuple(
                _coerce_number(section, f"{f.name}[{i}]", v, meta) for i, v in enumerate(value)
            )
            object.__setattr__(obj, f.name, coerced)
        else:
            object.__setattr__(obj, f.name, _coerce_number(section, f.name, value, meta))


@dataclass(frozen=True)
class VehicleParams:
    """Body, wheels, suspension and geometry. Per-corner lists are in the order FL FR RL RR
    (full car), front rear (half car) or one corner (quarter car).

    Examples
    --------
    >>> v = VehicleParams()                    # the sun2013 car
    >>> v.M, v.n_corners, round(v.wheelbase_delay, 3)     # kg, -, s: (a + b) / V
    (1200.0, 4, 0.13)
    >>> VehicleParams(M=-5.0)
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: vehicle.M must be > 0 (kg), got -5.0
    """

    model: str = field(default="full", metadata=_choice(*VEHICLE_MODELS))
    """Which car: ``full`` (7 DOF: heave, pitch, roll and four wheels FL FR RL RR), ``half``
    (4 DOF, the pitch plane: heave, pitch, front and rear wheel) or ``quarter`` (2 DOF: one
    corner's body mass and wheel). It fixes the length of the per-corner lists."""
    M: float = field(default=1200.0, metadata=_num("kg"))
    Ix: float = field(default=550.0, metadata=_num("kg m^2"))
    Iy: float = field(default=1848.0, metadata=_num("kg m^2"))
    m_u: tuple[float, ...] = field(
        default=(25.0, 25.0, 45.0, 45.0), metadata=_num("kg", corners=True)
    )
    k_s: tuple[float, ...] = field(
        default=(15000.0, 15000.0, 17000.0, 17000.0), metadata=_num("N/m", corners=True)
    )
    b_s: tuple[float, ...] = field(default=(1500.0,) * 4, metadata=_num("N s/m", corners=True))
    k_t: tuple[float, ...] = field(default=(250000.0,) * 4, metadata=_num("N/m", corners=True))
    a: float = field(default=1.2, metadata=_num("m"))
    b: float = field(default=1.4, metadata=_num("m"))
    c: float = field(default=0.7, metadata=_num("m"))
    d: float = field(default=0.8, metadata=_num("m"))
    y_max: float = field(default=0.1, metadata=_num("m"))
    V: float = field(default=20.0, metadata=_num("m/s"))
    # -- plant elements beyond the paper's linear model (all off in sun2013) -------------
    tyre: str = field(default="linear", metadata=_choice("linear", "unilateral"))
    """Tyre contact: ``linear`` (the paper: a bilateral spring that pulls the wheel down when
    the dynamic load exceeds the static load) or ``unilateral`` (no tension: the wheel
    flies when its load would go negative and lands again)."""
    bump_stop: float | None = field(default=None, metadata=_num("m", optional=True))
    """Compression travel (from static equilibrium) at which the bump stop engages; none:
    no stop."""
    rebound_stop: float | None = field(default=None, metadata=_num("m", optional=True))
    """Extension travel (from static equilibrium) at which the rebound stop engages; none:
    no stop."""
    stop_k: float = field(default=5e4, metadata=_num("N/m", "nonneg"))
    """Stop stiffness at first contact: force k p + k3 p^3 at penetration p."""
    stop_k3: float = field(default=5e8, metadata=_num("N/m^3", "nonneg"))
    """Progressive (cubic) stiffness of the stops."""
    stop_c: float = field(default=2000.0, metadata=_num("N s/m", "nonneg"))
    """Stop damping, c min(p / stop_ramp, 1) p': it builds up over the first ``stop_ramp``
    of penetration, so the stop force starts from zero (no impulse at contact)."""
    stop_ramp: float = field(default=0.005, metadata=_num("m"))
    """Penetration over which the stop damping builds up to ``stop_c``."""

    def __post_init__(self) -> None:
        if self.model not in VEHICLE_MODELS:
            _validate(self, "vehicle")  # raises the choice error
        _validate(self, "vehicle", VEHICLE_MODELS[self.model])
        for name in ("bump_stop", "rebound_stop"):
            v = getattr(self, name)
            if v is not None and v <= 0:
                raise ConfigError(f"vehicle.{name} must be > 0 (m) or none, got {v!r}")

    @property
    def has_stops(self) -> bool:
        """Whether a bump or rebound stop is modelled."""
        return self.bump_stop is not None or self.rebound_stop is not None

    @property
    def nonlinear(self) -> bool:
        """Whether the plant has an element beyond the linear model (contact or stops)."""
        return self.tyre != "linear" or self.has_stops

    @property
    def n_corners(self) -> int:
        """Number of corners (actuators, wheels, road inputs)."""
        return VEHICLE_MODELS[self.model]

    @property
    def wheelbase_delay(self) -> float:
        """Time (s) by which the rear wheels follow the front ones: (a + b) / V."""
        return (self.a + self.b) / self.V


@dataclass(frozen=True)
class ActuatorParams:
    """Electrohydraulic actuator (paper eqs. 1-2), one per corner, or an ideal force source.

    Examples
    --------
    >>> act = ActuatorParams()                 # the paper's actuator
    >>> act.max_force, act.theta1              # N (Ps A), N/m^5
    (30000.0, 2300000000000.0)
    >>> ActuatorParams(kind="ideal").kind
    'ideal'
    """

    kind: str = field(default="electrohydraulic", metadata=_choice("electrohydraulic", "ideal"))
    """``electrohydraulic``: the paper's valve-controlled cylinder (the force is a state,
    driven by the spool opening; ``arc`` and ``backstepping`` need it). ``ideal``: a force
    source that applies the commanded force at once (no valve, no force dynamics)."""
    A: float = field(default=0.006, metadata=_num("m^2"))
    Ctp: float = field(default=4e-13, metadata=_num("m^5/(N s)", "nonneg"))
    Ps: float = field(default=5e6, metadata=_num("Pa"))
    mu: float = field(default=2.32e8, metadata=_num("N/(m^(5/2) kg^(1/2))"))
    alpha: float = field(default=2.3e12, metadata=_num("N/m^5"))
    d_amp: float = field(default=1.0, metadata=_num("N/s", "nonneg"))
    xv_max: float | None = field(default=None, metadata=_num("m", optional=True))
    spool_tau: float = field(default=0.0, metadata=_num("s", "nonneg"))

    def __post_init__(self) -> None:
        _validate(self, "actuator")

    @property
    def kv(self) -> float:
        """Valve constant Cd w sqrt(1/rho) = mu / alpha (m^3/(s m sqrt(Pa)))."""
        return self.mu / self.alpha

    @property
    def theta1(self) -> float:
        """True hydraulic parameter theta1 = alpha = 4 beta_e / V_t (N/m^5)."""
        return self.alpha

    @property
    def max_force(self) -> float:
        """Largest static force the cylinder can hold, Ps A (N)."""
        return self.Ps * self.A


@dataclass(frozen=True)
class ControllerParams:
    """Force-loop (ARC / backstepping) gains and the adaptation bounds (paper Sec. IV).

    Examples
    --------
    >>> gains = ControllerParams()
    >>> gains.theta0, gains.adaptation_gain        # N/m^5, m^-10 (paper: r as given)
    (1675000000000.0, 10.0)
    >>> ControllerParams(theta0=1e13)
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: controller.theta0 must lie in [theta_min, theta_max] = ...
    """

    r: float = field(default=10.0, metadata=_num("m^-10"))
    sigma: float = field(default=1.0, metadata=_num("-"))
    eps1: float = field(default=100.0, metadata=_num("1/s"))
    h: float = field(default=1000.0, metadata=_num("1/s"))
    theta_min: float = field(default=0.67e12, metadata=_num("N/m^5"))
    theta_max: float = field(default=2.68e12, metadata=_num("N/m^5"))
    theta0: float = field(default=1.675e12, metadata=_num("N/m^5"))
    adaptation: str = field(default="paper", metadata=_choice("paper", "normalised"))
    r_norm: float = field(default=50.0, metadata=_num("-"))
    force_ref: float = field(default=1000.0, metadata=_num("N"))

    def __post_init__(self) -> None:
        _validate(self, "controller")
        if self.theta_min >= self.theta_max:
            raise ConfigError(
                f"controller.theta_min must be < controller.theta_max, "
                f"got {self.theta_min} >= {self.theta_max}"
            )
        if not self.theta_min <= self.theta0 <= self.theta_max:
            raise ConfigError(
                f"controller.theta0 must lie in [theta_min, theta_max] = "
                f"[{self.theta_min}, {self.theta_max}], got {self.theta0}"
            )

    @property
    def adaptation_gain(self) -> float:
        """The gain r actually used in theta_hat' = Proj(r tau).

        ``paper``: r as given. ``normalised``: r = r_norm theta0^2 / force_ref^2, so that the
        relative estimate theta_hat/theta0 changes at the rate
        r_norm (e1/force_ref)(theta0 q/force_ref) (1/s; q the regressor of tau), instead of
        the ~1e-14 per second that the paper's r = 10 gives.
        """
        if self.adaptation == "paper":
            return self.r
        return self.r_norm * self.theta0**2 / self.force_ref**2


@dataclass(frozen=True)
class DesignParams:
    """Options of the H-infinity virtual-force synthesis (spec Sec. 2).

    Examples
    --------
    >>> DesignParams().force_limit, DesignParams().disturbance      # N
    (2000.0, 'lumped')
    """

    force_limit: float | None = field(default=2000.0, metadata=_num("N", optional=True))
    disturbance: str = field(default="lumped", metadata=_choice("lumped", "road"))
    control_penalty: float | None = field(default=None, metadata=_num("m/N", optional=True))
    gamma_relax: float = field(default=0.0, metadata=_num("-", "nonneg"))
    source: str = field(default="own", metadata=_choice("own", "full-car"))
    """``own``: the LMIs are solved on this model. ``full-car`` (a half car only): solved on
    the full car whose pitch-plane projection the half car is (each axle split into two
    equal corners at -c and +d, half the force limit each), and H, P projected onto the
    half car (:func:`ridelab.synthesis.project_to_half_car`)."""

    def __post_init__(self) -> None:
        _validate(self, "design")


# -- classical baselines (ridelab.controllers._baselines) ---------------------------------
# Defaults are chosen for the sun2013 car (about 300 kg of body and 25-45 kg of wheel per
# corner, k_s 15-17 kN/m, b_s 1500 N s/m, k_t 250 kN/m): see each field's comment.


@dataclass(frozen=True)
class SkyhookParams:
    """Active skyhook damper ``u_i = -c_sky zc_i'`` (Karnopp, Crosby & Harwood 1974).

    Examples
    --------
    >>> from ridelab.config import apply_overrides, load_config
    >>> apply_overrides(load_config("sun2013"), {"skyhook.c_sky": 2000.0}).skyhook
    SkyhookParams(c_sky=2000.0)
    """

    c_sky: float = field(default=3000.0, metadata=_num("N s/m", "nonneg"))
    """Damper to the sky at each corner; 3000 N s/m is 0.7 of critical damping of a 300 kg
    corner of body on its 15 kN/m spring, 2 sqrt(k_s M/4) = 4240 N s/m."""

    def __post_init__(self) -> None:
        _validate(self, "skyhook")


@dataclass(frozen=True)
class GroundhookParams:
    """Active groundhook damper ``u_i = +c_ground y_i'`` (Valasek et al. 1997).

    Examples
    --------
    >>> GroundhookParams().c_ground          # N s/m
    1500.0
    """

    c_ground: float = field(default=1500.0, metadata=_num("N s/m", "nonneg"))
    """Damper from each wheel to the ground; 1500 N s/m is 0.3 of critical damping of a
    25 kg wheel on k_s + k_t = 265 kN/m, 2 sqrt((k_s + k_t) m_u) = 5150 N s/m."""

    def __post_init__(self) -> None:
        _validate(self, "groundhook")


@dataclass(frozen=True)
class HybridParams:
    """Hybrid skyhook-groundhook ``u_i = -alpha c_sky zc_i' + (1 - alpha) c_ground y_i'``
    (Ahmadian & Pare 2000; Goncalves & Ahmadian 2003).

    Examples
    --------
    >>> HybridParams(alpha=1.0)              # pure skyhook; c in N s/m
    HybridParams(c_sky=3000.0, c_ground=1500.0, alpha=1.0)
    >>> HybridParams(alpha=1.5)
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: hybrid.alpha must lie in [0, 1] (-), got 1.5
    """

    c_sky: float = field(default=3000.0, metadata=_num("N s/m", "nonneg"))
    c_ground: float = field(default=1500.0, metadata=_num("N s/m", "nonneg"))
    alpha: float = field(default=0.5, metadata=_num("-", "nonneg"))
    """Share of skyhook, in [0, 1]: 1 is pure skyhook, 0 pure groundhook."""

    def __post_init__(self) -> None:
        _validate(self, "hybrid")
        if self.alpha > 1.0:
            raise ConfigError(f"hybrid.alpha must lie in [0, 1] (-), got {self.alpha!r}")


@dataclass(frozen=True)
class LQRParams:
    """Weights of the LQR cost ``J = integral of |z|^2 dt`` with
    ``z = [sqrt(q_comfort) body accelerations; sqrt(q_travel) s / y_max;
    sqrt(q_tyre) k_t y_i / static wheel load; sqrt(r_force) F]`` (also the regulator of
    ``lqg``).

    Examples
    --------
    >>> LQRParams(q_comfort=10.0).q_comfort, LQRParams().r_force     # s^4/m^2, 1/N^2
    (10.0, 1e-07)
    """

    q_comfort: float = field(default=1.0, metadata=_num("s^4/m^2", "nonneg"))
    """Weight of the body accelerations z'', theta'', phi'' (m/s^2, rad/s^2) squared."""
    q_travel: float = field(default=1.0, metadata=_num("-", "nonneg"))
    """Weight of (suspension deflection / y_max)^2 at each corner."""
    q_tyre: float = field(default=1.0, metadata=_num("-", "nonneg"))
    """Weight of (dynamic tyre load k_t (y_i - w_i) / static wheel load)^2 at each corner."""
    r_force: float = field(default=1e-7, metadata=_num("1/N^2"))
    """Weight of each actuator force squared: 1e-7 prices 1000 N like 0.3 m/s^2."""

    def __post_init__(self) -> None:
        _validate(self, "lqr")


@dataclass(frozen=True)
class LQGParams:
    """Kalman filter of ``lqg`` (regulator weights from ``[lqr]``): the road velocity is
    white noise of intensity ``2 pi^2 n0^2 road_G0 V`` (an ISO 8608 road, ``n0 = 0.1``/m),
    the sensors (deflections, corner accelerometers, forces) have white noise of the given
    standard deviation over ``bandwidth``.

    Examples
    --------
    >>> kf = LQGParams()
    >>> kf.road_G0, kf.acc_std, kf.bandwidth     # m^3, m/s^2, Hz
    (0.000256, 0.1, 500.0)
    """

    road_G0: float = field(default=256e-6, metadata=_num("m^3"))
    """Road roughness Gd(n0) the filter is designed for: 256e-6 m^3, ISO 8608 class C (the
    random road of the paper)."""
    s_std: float = field(default=1e-3, metadata=_num("m"))
    """Noise of each suspension deflection sensor."""
    acc_std: float = field(default=0.1, metadata=_num("m/s^2"))
    """Noise of each corner accelerometer."""
    f_std: float = field(default=10.0, metadata=_num("N"))
    """Noise of each force sensor."""
    bandwidth: float = field(default=500.0, metadata=_num("Hz"))
    """Band over which the standard deviations hold: intensity = std^2 / (2 bandwidth)."""

    def __post_init__(self) -> None:
        _validate(self, "lqg")


@dataclass(frozen=True)
class HinfOFParams:
    """Weights of ``hinf-of``, the dynamic output-feedback H-infinity design on suspension
    deflections and corner accelerometers.

    Examples
    --------
    >>> w = HinfOFParams()
    >>> w.road_scale, w.noise_accel, w.force_ref     # m, m/s^2, N
    (0.01, 0.05, 1000.0)
    """

    road_scale: float = field(default=0.01, metadata=_num("m"))
    """Road displacement per unit of the exogenous road input."""
    noise_travel: float = field(default=1e-3, metadata=_num("m"))
    """Deflection-sensor noise per unit of its exogenous input."""
    noise_accel: float = field(default=0.05, metadata=_num("m/s^2"))
    """Accelerometer noise per unit of its exogenous input."""
    w_acc: float = field(default=1.0, metadata=_num("s^2/m"))
    """Weight of the body accelerations (m/s^2, rad/s^2)."""
    w_travel: float = field(default=1.0, metadata=_num("-"))
    """Weight of suspension deflection / y_max."""
    w_tyre: float = field(default=1.0, metadata=_num("-"))
    """Weight of dynamic tyre load / static wheel load."""
    force_ref: float = field(default=1000.0, metadata=_num("N"))
    """Force that costs as much as one unit of the other outputs."""
    gamma_relax: float = field(default=0.05, metadata=_num("-", "nonneg"))
    """Re-solve at (1 + gamma_relax) gamma_min for a well-conditioned controller."""
    method: str = field(default="lmi", metadata=_choice("lmi", "riccati"))
    """Synthesis path: ``lmi`` (the controller of every shipped table and bench suite) or
    ``riccati`` (Glover-Doyle's central controller at the same back-off; milliseconds)."""

    def __post_init__(self) -> None:
        _validate(self, "hinf_of")


@dataclass(frozen=True)
class HinfComfortParams:
    """Weights of ``hinf-comfort`` / ``arc-comfort``, the output-feedback H-infinity design
    for what passengers feel: ISO 2631-1 weighted body accelerations, travel and tyre load
    bounded.

    Examples
    --------
    >>> w = HinfComfortParams()
    >>> w.w_heave, w.w_pitch, w.w_roll     # Wk on heave, We on pitch and roll (seat factors)
    (1.0, 0.4, 0.63)
    """

    w_heave: float = field(default=1.0, metadata=_num("s^2/m", "nonneg"))
    """Weight of the Wk-weighted heave acceleration at the CG."""
    w_pitch: float = field(default=0.40, metadata=_num("m", "nonneg"))
    """Weight of the We-weighted pitch acceleration (ISO 2631-1's seat factor 0.40 m/rad)."""
    w_roll: float = field(default=0.63, metadata=_num("m", "nonneg"))
    """Weight of the We-weighted roll acceleration (ISO 2631-1's seat factor 0.63 m/rad)."""
    w_travel: float = field(default=1.0, metadata=_num("-"))
    """Weight of suspension deflection / y_max, each corner."""
    w_tyre: float = field(default=1.0, metadata=_num("-"))
    """Weight of dynamic tyre load / static wheel load, each corner."""
    force_ref: float = field(default=1000.0, metadata=_num("N"))
    """Force that costs as much as one unit of the other outputs."""
    noise_travel: float = field(default=1e-3, metadata=_num("m"))
    """Deflection-sensor noise per unit of its exogenous input."""
    noise_accel: float = field(default=0.05, metadata=_num("m/s^2"))
    """Corner-accelerometer noise per unit input (``hinf-comfort``)."""
    noise_rate: float = field(default=0.01, metadata=_num("m/s"))
    """Deflection-rate sensor noise per unit input (``arc-comfort``, which reads rates)."""
    road_G0: float = field(default=256e-6, metadata=_num("m^3"))
    """ISO 8608 Gd(n0) of the design road's shaping filter (class C, the paper's)."""
    road_cutoff: float = field(default=0.011, metadata=_num("1/m"))
    """Low cut-off spatial frequency of the shaping filter (the ISO 8608 band's lower edge)."""

    def __post_init__(self) -> None:
        _validate(self, "hinf_comfort")


@dataclass(frozen=True)
class ArcRobustParams:
    """Tolerance box and design knobs of ``arc-robust``: the loop is certified stable, with
    damping ratio at least ``zeta_min``, for every plant with Ps, kv = mu/alpha and A within
    the given relative half-widths of the design values, true theta1 in [controller.theta_min,
    controller.theta_max] and the estimate anywhere in the same interval.

    Examples
    --------
    >>> box = ArcRobustParams(Ps_tol=0.1)
    >>> box.Ps_tol, box.kv_tol, box.A_tol        # relative half-widths (-)
    (0.1, 0.1, 0.05)
    >>> ArcRobustParams(Ps_tol=1.0)
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: arc_robust.Ps_tol must be < 1 (a relative half-width), got 1.0
    """

    Ps_tol: float = field(default=0.2, metadata=_num("-", "nonneg"))
    """Relative half-width of the supply pressure Ps (0.2: +-20 %)."""
    kv_tol: float = field(default=0.1, metadata=_num("-", "nonneg"))
    """Relative half-width of the valve constant kv = mu/alpha (mu varied at fixed alpha)."""
    A_tol: float = field(default=0.05, metadata=_num("-", "nonneg"))
    """Relative half-width of the ram area A."""
    kappa: float | None = field(default=None, metadata=_num("-", optional=True))
    """Share of the hydraulic stiffness A^2 T q' the law cancels, in (0, 1]; none: chosen at
    construction, maximising the smallest damping ratio over the box."""
    ki: float = field(default=1000.0, metadata=_num("1/s", "nonneg"))
    """Integral gain on the force-tracking error (Fa = H x - ki int(f - H x) dt); 0: none."""
    zeta_min: float = field(default=0.05, metadata=_num("-"))
    """Smallest damping ratio -Re/|lambda| of the linearised loop required at every point."""
    n_random: float = field(default=16.0, metadata=_num("-", "nonneg"))
    """Interior points of the box checked besides its vertices (drawn with ``seed``)."""
    seed: float = field(default=0.0, metadata=_num("-", "nonneg"))
    """Seed of the interior points."""

    def __post_init__(self) -> None:
        _validate(self, "arc_robust")
        for name in ("Ps_tol", "kv_tol", "A_tol"):
            if getattr(self, name) >= 1.0:
                raise ConfigError(
                    f"arc_robust.{name} must be < 1 (a relative half-width), "
                    f"got {getattr(self, name)!r}"
                )
        if self.kappa is not None and self.kappa > 1.0:
            raise ConfigError(f"arc_robust.kappa must lie in (0, 1] or be none, got {self.kappa!r}")
        if self.zeta_min >= 1.0:
            raise ConfigError(f"arc_robust.zeta_min must lie in (0, 1), got {self.zeta_min!r}")
        for name in ("n_random", "seed"):
            v = getattr(self, name)
            if v != int(v):
                raise ConfigError(f"arc_robust.{name} must be a whole number, got {v!r}")


@dataclass(frozen=True)
class PreviewParams:
    """The road-preview sensor of ``lq-preview`` and ``mpc-preview``
    (:class:`ridelab.sensors.RoadPreview`) and the rate of ``lq-preview``.

    Examples
    --------
    >>> p = PreviewParams()
    >>> p.rate, p.horizon, p.range          # Hz, s, m
    (200.0, 0.2, 10.0)
    """

    rate: float = field(default=200.0, metadata=_num("Hz"))
    """Sample rate of ``lq-preview`` (and the spacing 1/rate of its preview samples)."""
    horizon: float = field(default=0.2, metadata=_num("s", "nonneg"))
    """How far ahead of each wheel the road is previewed; 0: no preview."""
    range: float = field(default=10.0, metadata=_num("m"))
    """Farthest distance ahead of the front axle the sensor sees."""
    std: float = field(default=0.0, metadata=_num("m", "nonneg"))
    """White noise on each previewed height."""
    bias: float = field(default=0.0, metadata=_num("m", "any"))
    """Fixed offset of each previewed height."""

    def __post_init__(self) -> None:
        _validate(self, "preview")


@dataclass(frozen=True)
class MPCParams:
    """Constrained model predictive control, ``mpc`` and ``mpc-preview``: the cost is
    ``[lqr]``'s, the forces are bounded by ``[design] force_limit``, the suspension travel by
    ``vehicle.y_max``.

    Examples
    --------
    >>> p = MPCParams()
    >>> p.rate, p.horizon, p.tyre_load_max          # Hz, s, - (none: no tyre-load bound)
    (100.0, 0.2, None)
    """

    rate: float = field(default=100.0, metadata=_num("Hz"))
    """Rate of the solves (the force is held between them)."""
    horizon: float = field(default=0.2, metadata=_num("s"))
    """Prediction horizon (a whole number of samples 1 / rate)."""
    travel_margin: float = field(default=0.9, metadata=_num("-"))
    """The predicted travel is kept within travel_margin y_max (the margin absorbs the
    road between samples and the model's error)."""
    tyre_load_max: float | None = field(default=None, metadata=_num("-", optional=True))
    """Bound on the dynamic tyre load over the static wheel load (1: no predicted lift-off);
    none: unbounded."""
    eps: float = field(default=1e-6, metadata=_num("-"))
    """OSQP's absolute and relative tolerance."""
    max_iter: float = field(default=4000.0, metadata=_num("-"))
    """OSQP's iteration limit per solve."""
    time_limit: float = field(default=0.0, metadata=_num("s", "nonneg"))
    """OSQP's wall-time limit per solve; 0: none (the iteration limit bounds it)."""

    def __post_init__(self) -> None:
        _validate(self, "mpc")
        if self.travel_margin > 1.0:
            raise ConfigError(f"mpc.travel_margin must lie in (0, 1], got {self.travel_margin!r}")
        if self.max_iter != int(self.max_iter):
            raise ConfigError(f"mpc.max_iter must be a whole number, got {self.max_iter!r}")
        n = self.horizon * self.rate
        if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
            raise ConfigError(
                f"mpc.horizon ({self.horizon:g} s) must be a whole number (>= 1) of samples "
                f"1 / rate = {1.0 / self.rate:g} s"
            )


@dataclass(frozen=True)
class ValidityParams:
    """Thresholds of a run's validity verdict (:func:`ridelab.metrics.run_verdict`).

    A strained assumption below its threshold makes a run ``caution``; above it,
    ``invalid``. Fractions are of the run's output samples; each threshold's measured
    justification is in ``docs/decisions.md`` ("Validity verdict").

    Examples
    --------
    >>> ValidityParams().flight_max                 # 5 % of the run with a wheel in the air
    0.05
    >>> ValidityParams(flight_max=1.5)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: validity.flight_max must lie in [0, 1] (a fraction of the ...
    """

    tyre_pull_max: float = field(default=0.05, metadata=_num("-", "nonneg"))
    """Linear tyre: fraction of the run in which it pulls a wheel down (a load below zero)."""
    flight_max: float = field(default=0.05, metadata=_num("-", "nonneg"))
    """Unilateral tyre: fraction of the run with a wheel in the air (the controllers were
    designed on a car in contact)."""
    stop_contact_max: float = field(default=0.05, metadata=_num("-", "nonneg"))
    """Fraction of the run with a suspension on a bump or rebound stop."""
    valve_saturation_max: float = field(default=0.05, metadata=_num("-", "nonneg"))
    """Fraction of the run with a valve saturated: no pressure drop left in the commanded
    direction, or the spool at its travel limit."""
    law_fallback_max: float = field(default=0.05, metadata=_num("-", "nonneg"))
    """Fraction of the run in which the controller's own fallback gave the force (an MPC
    whose solve failed or whose bounds could not be met): the law did not run as defined."""
    limit_cycle_window: float = field(default=2.0, metadata=_num("s"))
    """Length of the final window searched for a sustained oscillation (assessed where the
    road is still over it: after a bump, not on a random road)."""
    limit_cycle_floor: float = field(default=0.01, metadata=_num("m/s^2"))
    """Smallest RMS body acceleration (at the CG or a corner) counted as an oscillation:
    about the threshold of human perception of vertical vibration."""

    def __post_init__(self) -> None:
        _validate(self, "validity")
        for name in ("tyre_pull_max", "flight_max", "stop_contact_max", "valve_saturation_max",
                     "law_fallback_max"):  # fmt: skip
            if getattr(self, name) > 1.0:
                raise ConfigError(
                    f"validity.{name} must lie in [0, 1] (a fraction of the run), "
                    f"got {getattr(self, name)!r}"
                )


@dataclass(frozen=True)
class Config:
    """A whole parameter set: vehicle, actuator, controller gains and design options, and
    the parameters of the classical baselines (skyhook, groundhook, hybrid, lqr, lqg).

    Frozen: vary one with :func:`~ridelab.config.apply_overrides` (dotted keys, re-validated)
    rather than by mutation.

    Examples
    --------
    >>> cfg = Config(vehicle=VehicleParams(M=1100.0), name="light")
    >>> cfg.vehicle.M, cfg.actuator.kind, cfg.name
    (1100.0, 'electrohydraulic', 'light')
    >>> from ridelab.config import load_config
    >>> load_config("sun2013") == Config(name="sun2013")     # the defaults are the paper's
    True
    """

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    design: DesignParams = field(default_factory=DesignParams)
    skyhook: SkyhookParams = field(default_factory=SkyhookParams)
    groundhook: GroundhookParams = field(default_factory=GroundhookParams)
    hybrid: HybridParams = field(default_factory=HybridParams)
    lqr: LQRParams = field(default_factory=LQRParams)
    lqg: LQGParams = field(default_factory=LQGParams)
    hinf_of: HinfOFParams = field(default_factory=HinfOFParams)
    hinf_comfort: HinfComfortParams = field(default_factory=HinfComfortParams)
    arc_robust: ArcRobustParams = field(default_factory=ArcRobustParams)
    preview: PreviewParams = field(default_factory=PreviewParams)
    mpc: MPCParams = field(default_factory=MPCParams)
    validity: ValidityParams = field(default_factory=ValidityParams)
    name: str = "custom"

    SECTIONS = (
        "vehicle", "actuator", "controller", "design",
        "skyhook", "groundhook", "hybrid", "lqr", "lqg", "hinf_of", "hinf_comfort",
        "arc_robust", "preview", "mpc", "validity",
    )  # fmt: skip
