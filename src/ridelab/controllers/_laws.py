"""The force loops of the paper: ARC and backstepping, tracking any virtual controller.

The paper's virtual force is the H-infinity state feedback ``Fa = H x`` (the static case,
kept bit for bit); any :class:`LinearController` or :class:`SampledController` may stand in
for it (``ForceLoop(..., virtual=ctrl)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ridelab.actuators import ElectroHydraulic
from ridelab.config import ControllerParams
from ridelab.controllers._base import Controller, offered
from ridelab.controllers._linear_law import Ideal, LinearController
from ridelab.controllers._user import real_array
from ridelab.errors import ConfigError, InvariantError
from ridelab.sensors import SensorSet
from ridelab.vehicles import Vehicle

__all__ = ["ARC", "Backstepping", "ForceLoop", "ForceLoopCapable", "LawMatrices"]


@dataclass(frozen=True)
class LawMatrices:
    """The force-loop law in matrix form on ``s = [x; f]`` (what the compiled engine runs).

    ``s = [x; f; xc]`` (xc: the state of a dynamic linear virtual controller). With the
    exogenous inputs ``e = [w; Fa_held]`` of a general virtual force (road feedthrough of its
    sensors; the held force of a sampled one): ``eta = K0 s + K0e e + (K1 s + K1e e) /
    theta_hat``; the regressor term ``phi = -Ctp f - A^2 T q' + eta = (K1 s + K1e e) /
    theta_hat + Ks s + Kse e``; the tracking error ``e1 = E1 s + E1e e``; ``tau = e1 . phi``.
    The ``*e`` blocks have 0 columns for the paper's ``Fa = H x``.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> law = make_controller("arc", load_config("sun2013-quarter")).law_matrices()
    >>> law.K0.shape, law.E1.shape, law.n_e     # s = [x (4); f (1)]
    ((1, 5), (1, 5), 0)
    """

    K0: np.ndarray
    K1: np.ndarray
    Ks: np.ndarray
    E1: np.ndarray
    K0e: np.ndarray | None = None
    K1e: np.ndarray | None = None
    Kse: np.ndarray | None = None
    E1e: np.ndarray | None = None
    n_road: int = 0
    n_held: int = 0

    @property
    def n_e(self) -> int:
        return self.n_road + self.n_held


def _lyapunov_matrix(P: Any, n: int) -> np.ndarray:
    """``P`` as the paper's Lyapunov matrix: a finite, real, symmetric, positive definite
    n x n array (the ARC law's cross term ``Bp' P x`` is only the paper's law for such)."""
    Pm = real_array(P)
    if Pm is None:
        raise ConfigError(f"P must be a real {n} x {n} matrix, got {type(P).__name__}")
    if Pm.shape != (n, n):
        raise ConfigError(f"P must be {n} x {n}, got shape {Pm.shape}")
    if not np.all(np.isfinite(Pm)):
        raise ConfigError("P has non-finite entries (NaN or inf)")
    scale = float(np.max(np.abs(Pm))) or 1.0
    if np.max(np.abs(Pm - Pm.T)) > 1e-8 * scale:
        raise ConfigError("P must be symmetric (a Lyapunov matrix)")
    try:
        np.linalg.cholesky(0.5 * (Pm + Pm.T))
    except np.linalg.LinAlgError:
        raise ConfigError("P must be positive definite (a Lyapunov matrix)") from None
    return Pm


@dataclass(frozen=True, eq=False)
class ForceLoop(Controller):
    """Two-step design: H-infinity virtual force, then a force loop for the hydraulics.

    Implements spec Sec. 3, eqs. (8)-(12), on the *design* model (vehicle, actuator and
    gains the controller believes in; the simulated plant may differ)::

        e1    = f - Fa                                        (Fa = H x in the paper)
        eta_a = Ctp f + A^2 T q' + (Fa' - 2 Bp' P x - eps1 e1) / theta_hat
        eta_s = -h e1 / (4 theta_min)                        (robust part, ARC only)
        tau   = e1 . (-Ctp f - A^2 T q' + eta)
        theta_hat' = Proj(r tau)                              (ARC only)
        u     = eta / (A kv sqrt(Ps - sgn(eta) f / A))       (eq. 12, saturated safely)

    ``T q'`` is ``C2 (Ap x + Bp f)`` exactly (C2 Bp = 0), so no derivative is estimated; the
    road term ``H Bw w`` of ``Fa'`` is unknown to the controller and left to robustness.

    The virtual force ``Fa`` is the output of ``virtual``: a :class:`LinearController`
    (``Fa = C xc + D y``) or a :class:`SampledController` (held between samples). Its rate
    ``Fa'`` is the controller's own: ``C (A xc + B y) + D y'`` with the sensors' model
    derivative ``y' = Cx (Ap x + Bp f)`` on the design car (the rates of f and of the road
    are unknown to the controller, as ``H Bw w`` is in the paper), and 0 between the samples
    of a sampled one. The cross term ``2 Bp' P x`` belongs to an H-infinity design with
    Lyapunov matrix ``P``; with ``P = None`` it is left out.

    Parameters
    ----------
    vehicle
        The design car.
    actuator
        The design electrohydraulic actuator (its valve law is inverted, eq. 12).
    gains
        The loop's gains and the bounds and initial value of theta1 (N/m^5)
        (:class:`~ridelab.config.ControllerParams`).
    virtual
        The controller whose force (N) the loop tracks, of ``actuation == "force"``.
    P
        The H-infinity Lyapunov matrix (2n, 2n) of the cross term, or None.

    Examples
    --------
    ARC around a skyhook damper (N per m/s of body velocity) instead of ``H x``:

    >>> import numpy as np
    >>> import ridelab
    >>> from ridelab.actuators import build_actuator
    >>> from ridelab.controllers import ARC, LinearController
    >>> cfg = ridelab.load_config("sun2013-quarter")
    >>> sky = LinearController([], np.zeros((0, 1)), np.zeros((1, 0)), [[-2000.0]],
    ...                        ["zc1_dot"], name="sky")
    >>> loop = ARC(ridelab.build_vehicle(cfg), build_actuator(cfg), cfg.controller, sky)
    >>> loop.name, loop.actuation, loop.init_state().tolist()    # theta_hat(0) = theta0
    ('arc[sky]', 'valve', [1675000000000.0])
    >>> float(ridelab.simulate(cfg, loop, "bump", t_end=0.2).t[-1])    # s
    0.2
    """

    vehicle: Vehicle
    actuator: ElectroHydraulic
    gains: ControllerParams
    virtual: Controller
    P: np.ndarray | None = None
    robust: ClassVar[bool] = True
    adaptive: ClassVar[bool] = True
    actuation: ClassVar[str] = "valve"
    law_methods: ClassVar[tuple[str, ...]] = (
        "command", "eta", "eta_from", "theta_rate", "virtual_force", "law_matrices",
    )  # fmt: skip

    def __post_init__(self) -> None:
        for field, want in (("vehicle", Vehicle), ("actuator", ElectroHydraulic),
                            ("gains", ControllerParams), ("virtual", Controller)):  # fmt: skip
            value = getattr(self, field)
            if not isinstance(value, want):
                raise ConfigError(
                    f"{type(self).__name__}: {field} must be a {want.__name__}, got "
                    f"{type(value).__name__} {value!r:.60}"
                )
        cap = offered(self.virtual)
        if cap not in ("linear_law", "step") or self.virtual.actuation != "force":
            raise ConfigError(
                f"the virtual force of a force loop must be a force controller with "
                f"linear_law() or step(); {getattr(self.virtual, 'name', self.virtual)!r} "
                f"offers {f'{cap}()' if cap else 'only command()'} with actuation "
                f"{self.virtual.actuation!r}"
            )
        if self.virtual.n_corners != self.vehicle.n_corners:
            raise ConfigError(
                f"the virtual controller has {self.virtual.n_corners} outputs, the car "
                f"{self.vehicle.n_corners} actuators"
            )
        if self.P is not None:
            object.__setattr__(self, "P", _lyapunov_matrix(self.P, self.vehicle.n_states))

    @classmethod
    def from_design(
        cls, vehicle: Vehicle, actuator: ElectroHydraulic, gains: ControllerParams,
        H: np.ndarray, P: np.ndarray,
    ) -> ForceLoop:  # fmt: skip
        """The paper's loop: virtual force ``H x`` with the cross term of Lyapunov matrix P."""
        return cls(vehicle, actuator, gains, Ideal(vehicle, H), P)

    @property
    def name(self) -> str:  # type: ignore[override]  # derived, where the base has an attribute
        base = type(self).loop_name
        v = self.virtual
        return base if self.H is not None else f"{base}[{v.name}]"

    loop_name: ClassVar[str] = "forceloop"

    @property
    def n_corners(self) -> int:
        return self.vehicle.n_corners

    @property
    def H(self) -> np.ndarray | None:
        """The gain of a static full-state virtual force ``Fa = H x`` (the paper's), else None."""
        v = self.virtual
        if isinstance(v, LinearController) and v.sensors == ("x",) and v.n_states == 0:
            return v.D
        return None

    def force_loop(self) -> ForceLoop:
        """The capability: this loop (its ``virtual`` controller, gains and actuator)."""
        return self

    @property
    def adaptation_gain(self) -> float:
        """r of theta_hat' = Proj(r tau) (0 if not adaptive), see ControllerParams."""
        return self.gains.adaptation_gain if self.adaptive else 0.0

    @property
    def robust_gain(self) -> float:
        """c = h / (4 theta_min) of eta_s = -c e1 (1/s per (N/m^5)); 0 if not robust."""
        return self.gains.h / (4.0 * self.gains.theta_min) if self.robust else 0.0

    def init_state(self) -> np.ndarray:
        """``[theta_hat, xc]``: the estimate, then a dynamic linear virtual law's state."""
        v = self.virtual
        n_c = v.n_states if isinstance(v, LinearController) else 0
        return np.concatenate([[self.gains.theta0], np.zeros(n_c)])

    def theta_hat(self, state: np.ndarray) -> np.ndarray:
        return np.asarray(state)[..., 0]

    def virtual_force(self, x: np.ndarray) -> np.ndarray:
        if self.H is None:
            return super().virtual_force(x)
        return np.asarray(x) @ self.H.T

    def eta(
        self, x: ArrayLike, f: ArrayLike, theta_hat: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Commanded valve term ``eta`` (m^5/s), tracking error ``e1`` (N), regressor ``phi``
        for the paper's ``Fa = H x`` (``Fa' = H (Ap x + Bp f)``)."""
        H = self.H
        if H is None:
            raise InvariantError("eta() is the law of the paper's Fa = H x")
        car = self.vehicle
        x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
        x_dot_model = x @ car.Ap.T + f @ car.Bp.T
        return self.eta_from(x, f, theta_hat, x @ H.T, x_dot_model @ H.T)

    def eta_from(
        self, x: ArrayLike, f: ArrayLike, theta_hat: ArrayLike, Fa: np.ndarray, Fa_dot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eqs. (8), (10)-(11) for a virtual force ``Fa`` (N) and its model rate ``Fa_dot``."""
        car, p = self.vehicle, self.actuator.params
        x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
        th = np.asarray(theta_hat, dtype=float)[..., None]
        e1 = f - Fa
        cross = 0.0 if self.P is None else x @ (2.0 * car.Bp.T @ self.P).T
        phi = (Fa_dot - cross - self.gains.eps1 * e1) / th
        phi = phi - self.robust_gain * e1
        eta = p.Ctp * f + p.A**2 * (x @ car.C2dot.T) + phi
        return eta, e1, phi

    def virtual_rate(
        self, x: ArrayLike, f: ArrayLike, y: np.ndarray, xc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Fa, Fa', xc')`` of a linear virtual law for measured sensors ``y``."""
        v = self.virtual
        if not isinstance(v, LinearController):
            raise InvariantError("isinstance(v, LinearController)")
        car = self.vehicle
        Fa = v.output(y, xc)
        xc_dot = v.state_rate(y, xc)
        s_design = v.sensor_set(car)
        y_dot = (np.asarray(x) @ car.Ap.T + np.asarray(f) @ car.Bp.T) @ s_design.Cx.T
        return Fa, xc_dot @ v.C.T + y_dot @ v.D.T, xc_dot

    def theta_rate(self, theta_hat: ArrayLike, e1: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Projected adaptation law (9): keeps theta_hat in [theta_min, theta_max]."""
        r = self.adaptation_gain
        raw = r * np.sum(e1 * phi, axis=-1)
        th = np.asarray(theta_hat)
        blocked = ((th >= self.gains.theta_max) & (raw > 0)) | (
            (th <= self.gains.theta_min) & (raw < 0)
        )
        return np.where(blocked, 0.0, raw)

    def command(
        self, t: float, x: np.ndarray, f: np.ndarray, state: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The paper's law for ``Fa = H x`` (continuous, full state)."""
        if self.H is None:
            return super().command(t, x, f, state)
        th = self.theta_hat(state)
        eta, e1, phi = self.eta(x, f, th)
        u, _ = self.actuator.valve_command(eta, f)
        return u, self.theta_rate(th, e1, phi)[..., None]

    def law_matrices(self, sensors: SensorSet | None = None) -> LawMatrices:
        """The law as matrices on ``s = [x; f; xc]`` (see :class:`LawMatrices`), for any
        virtual law: the paper's ``Fa = H x`` is the static linear one on the sensors
        ``("x",)`` (its matrices are those of eqs. (8)-(11) exactly, to the bit).

        ``sensors`` are the virtual controller's sensors measured on the *plant* (default:
        on the design car). Memoised per sensor matrices: the engine asks for the law of the
        same plant at every run and re-linearisation.
        """
        key = (
            b""
            if sensors is None
            else b"|".join(
                np.ascontiguousarray(a).tobytes() + repr(a.shape).encode()
                for a in (sensors.Cx, sensors.DF, sensors.Dw)
            )
        )
        law = self._laws.get(key)
        if law is None:
            if len(self._laws) >= 64:  # plants of a tolerance study: keep the newest
                self._laws.pop(next(iter(self._laws)))
            law = self._laws[key] = self._general_law(sensors)
        return law

    @cached_property
    def _laws(self) -> dict[bytes, LawMatrices]:
        return {}

    def _general_law(self, plant_sensors: SensorSet | None) -> LawMatrices:
        car, p, g = self.vehicle, self.actuator.params, self.gains
        m, nx = car.n_corners, car.n_states
        I = np.eye(m)
        v = self.virtual
        c = self.robust_gain
        K2 = np.zeros((m, nx)) if self.P is None else 2.0 * car.Bp.T @ self.P
        if isinstance(v, LinearController):
            sp = plant_sensors if plant_sensors is not None else v.sensor_set(car)
            sd = v.sensor_set(car)
            k = v.n_states
            # Fa = [D Cx, D DF, C] s + D Dw w ; Fa' = C (A xc + B y) + D Cx_d (Ap x + Bp f)
            Fa = np.hstack([v.D @ sp.Cx, v.D @ sp.DF, v.C])
            Fa_w = v.D @ sp.Dw
            CB = v.C @ v.B
            Fa_dot = np.hstack([CB @ sp.Cx + v.D @ sd.Cx @ car.Ap,
                                CB @ sp.DF + v.D @ sd.Cx @ car.Bp, v.C @ v.A])  # fmt: skip
            Fa_dot_w = CB @ sp.Dw
            E1 = np.hstack([np.zeros((m, nx)), I, np.zeros((m, k))]) - Fa
            K1 = Fa_dot - np.hstack([K2, np.zeros((m, m + k))]) - g.eps1 * E1
            Ks = -c * E1
            K0 = np.hstack([p.A**2 * car.C2dot, p.Ctp * I, np.zeros((m, k))]) + Ks
            n_road = m if sp.uses_road else 0
            E1e = -Fa_w[:, :n_road]
            K1e = Fa_dot_w[:, :n_road] - g.eps1 * E1e
            Kse = -c * E1e
            return LawMatrices(K0, K1, Ks, E1, K0e=Kse.copy(), K1e=K1e, Kse=Kse, E1e=E1e,
                               n_road=n_road)  # fmt: skip
        # sampled: Fa held (input e = Fa_held), Fa' = 0 between samples
        E1 = np.hstack([np.zeros((m, nx)), I])
        K1 = -np.hstack([K2, np.zeros((m, m))]) - g.eps1 * E1
        Ks = -c * E1
        K0 = np.hstack([p.A**2 * car.C2dot, p.Ctp * I]) + Ks
        E1e = -I
        K1e = g.eps1 * I
        Kse = c * I
        return LawMatrices(K0, K1, Ks, E1, K0e=Kse.copy(), K1e=K1e, Kse=Kse, E1e=E1e, n_held=m)

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "virtual": self.virtual.describe(),
            "robust": self.robust,
            "adaptive": self.adaptive,
            "adaptation": self.gains.adaptation if self.adaptive else "frozen",
            "adaptation_gain": self.adaptation_gain,
            "theta0": self.gains.theta0,
        }


@runtime_checkable
class ForceLoopCapable(Protocol):
    """A controller that is a hydraulic force loop (``kind == "force_loop"``).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> arc = make_controller("arc", load_config("sun2013"))
    >>> isinstance(arc, ForceLoopCapable), arc.force_loop().virtual.name
    (True, 'ideal')
    """

    def force_loop(self) -> ForceLoop:
        """The loop: its virtual controller, gains and design actuator."""
        ...


@dataclass(frozen=True, eq=False)
class Backstepping(ForceLoop):
    """The paper's comparison baseline as decided in spec Sec. 3: the same two-step design
    with exact-model backstepping in step 2 — ``eta = eta_a`` with theta_hat frozen at
    ``controller.theta0``, no adaptation and no robust term.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> bs = make_controller("backstepping", load_config("sun2013"))
    >>> bs.name, bs.adaptive, bs.robust
    ('backstepping', False, False)
    """

    loop_name: ClassVar[str] = "backstepping"
    robust: ClassVar[bool] = False
    adaptive: ClassVar[bool] = False


@dataclass(frozen=True, eq=False)
class ARC(ForceLoop):
    """Adaptive robust control (paper eqs. 8-12) with projection adaptation of theta1.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> arc = make_controller("arc", load_config("sun2013"))
    >>> arc.name, arc.adaptive, arc.robust, arc.H.shape
    ('arc', True, True, (4, 14))
    """

    loop_name: ClassVar[str] = "arc"
