"""The four controllers of the paper's comparison: passive, ideal, backstepping, ARC."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from ridelab.actuators import ElectroHydraulic
from ridelab.config import ControllerParams
from ridelab.controllers._base import Controller
from ridelab.vehicles import Vehicle

__all__ = ["ARC", "Backstepping", "ForceLoop", "Ideal", "LawMatrices", "Passive"]


@dataclass(frozen=True, eq=False)
class Passive(Controller):
    """No actuator force: the passive car (springs and dampers only)."""

    vehicle: Vehicle
    name: ClassVar[str] = "passive"
    actuation: ClassVar[str] = "none"

    @property
    def n_corners(self) -> int:
        return self.vehicle.n_corners

    def command(self, t, x, f, state):
        return np.zeros((*np.shape(x)[:-1], self.n_corners)), np.zeros(np.shape(state))


@dataclass(frozen=True, eq=False)
class Ideal(Controller):
    """The H-infinity virtual force ``Fa = H x`` applied by an ideal force actuator."""

    vehicle: Vehicle
    H: np.ndarray
    name: ClassVar[str] = "ideal"
    actuation: ClassVar[str] = "force"

    @property
    def n_corners(self) -> int:
        return self.vehicle.n_corners

    def virtual_force(self, x):
        return np.asarray(x) @ self.H.T

    def command(self, t, x, f, state):
        return self.virtual_force(x), np.zeros(np.shape(state))


@dataclass(frozen=True)
class LawMatrices:
    """The force-loop law in matrix form on ``s = [x; f]`` (what the compiled engine runs).

    ``eta = K0 s + (K1 s) / theta_hat``; the regressor term ``phi = -Ctp f - A^2 T q' + eta
    = (K1 s) / theta_hat + Ks s``; the tracking error ``e1 = E1 s``; ``tau = e1 . phi``.
    """

    K0: np.ndarray
    K1: np.ndarray
    Ks: np.ndarray
    E1: np.ndarray


@dataclass(frozen=True, eq=False)
class ForceLoop(Controller):
    """Two-step design: H-infinity virtual force, then a force loop for the hydraulics.

    Implements spec Sec. 3, eqs. (8)-(12), on the *design* model (vehicle, actuator and
    gains the controller believes in; the simulated plant may differ)::

        e1    = f - H x
        eta_a = Ctp f + A^2 T q' + (H (Ap x + Bp f) - 2 Bp' P x - eps1 e1) / theta_hat
        eta_s = -h e1 / (4 theta_min)                        (robust part, ARC only)
        tau   = e1 . (-Ctp f - A^2 T q' + eta)
        theta_hat' = Proj(r tau)                              (ARC only)
        u     = eta / (A kv sqrt(Ps - sgn(eta) f / A))       (eq. 12, saturated safely)

    ``T q'`` is ``C2 (Ap x + Bp f)`` exactly (C2 Bp = 0), so no derivative is estimated; the
    road term ``H Bw w`` of ``Fa'`` is unknown to the controller and left to robustness.
    """

    vehicle: Vehicle
    actuator: ElectroHydraulic
    gains: ControllerParams
    H: np.ndarray
    P: np.ndarray
    robust: ClassVar[bool] = True
    adaptive: ClassVar[bool] = True
    actuation: ClassVar[str] = "valve"

    @property
    def n_corners(self) -> int:
        return self.vehicle.n_corners

    @property
    def adaptation_gain(self) -> float:
        """r of theta_hat' = Proj(r tau) (0 if not adaptive), see ControllerParams."""
        return self.gains.adaptation_gain if self.adaptive else 0.0

    @property
    def robust_gain(self) -> float:
        """c = h / (4 theta_min) of eta_s = -c e1 (1/s per (N/m^5)); 0 if not robust."""
        return self.gains.h / (4.0 * self.gains.theta_min) if self.robust else 0.0

    def init_state(self) -> np.ndarray:
        return np.array([self.gains.theta0])

    def theta_hat(self, state):
        return np.asarray(state)[..., 0]

    def virtual_force(self, x):
        return np.asarray(x) @ self.H.T

    def eta(self, x, f, theta_hat) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Commanded valve term ``eta`` (m^5/s), tracking error ``e1`` (N), regressor ``phi``."""
        car, p = self.vehicle, self.actuator.params
        x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
        th = np.asarray(theta_hat, dtype=float)[..., None]
        e1 = f - x @ self.H.T
        x_dot_model = x @ car.Ap.T + f @ car.Bp.T
        K2 = 2.0 * car.Bp.T @ self.P
        phi = (x_dot_model @ self.H.T - x @ K2.T - self.gains.eps1 * e1) / th
        phi = phi - self.robust_gain * e1
        eta = p.Ctp * f + p.A**2 * (x @ car.C2dot.T) + phi
        return eta, e1, phi

    def theta_rate(self, theta_hat, e1, phi) -> np.ndarray:
        """Projected adaptation law (9): keeps theta_hat in [theta_min, theta_max]."""
        r = self.adaptation_gain
        raw = r * np.sum(e1 * phi, axis=-1)
        th = np.asarray(theta_hat)
        blocked = ((th >= self.gains.theta_max) & (raw > 0)) | (
            (th <= self.gains.theta_min) & (raw < 0)
        )
        return np.where(blocked, 0.0, raw)

    def command(self, t, x, f, state):
        th = self.theta_hat(state)
        eta, e1, phi = self.eta(x, f, th)
        u, _ = self.actuator.valve_command(eta, f)
        return u, self.theta_rate(th, e1, phi)[..., None]

    def law_matrices(self) -> LawMatrices:
        """The law as matrices on ``s = [x; f]`` (see :class:`LawMatrices`)."""
        return self._law

    @cached_property
    def _law(self) -> LawMatrices:
        car, p, g = self.vehicle, self.actuator.params, self.gains
        m = car.n_corners
        I = np.eye(m)
        K2 = 2.0 * car.Bp.T @ self.P
        c = self.robust_gain
        K1 = np.hstack([self.H @ car.Ap - K2 + g.eps1 * self.H, self.H @ car.Bp - g.eps1 * I])
        Ks = np.hstack([c * self.H, -c * I])
        K0 = np.hstack([p.A**2 * car.C2dot, p.Ctp * I]) + Ks
        E1 = np.hstack([-self.H, I])
        return LawMatrices(K0=K0, K1=K1, Ks=Ks, E1=E1)

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "robust": self.robust,
            "adaptive": self.adaptive,
            "adaptation": self.gains.adaptation if self.adaptive else "frozen",
            "adaptation_gain": self.adaptation_gain,
            "theta0": self.gains.theta0,
        }


@dataclass(frozen=True, eq=False)
class Backstepping(ForceLoop):
    """The paper's comparison baseline as decided in spec Sec. 3: the same two-step design
    with exact-model backstepping in step 2 — ``eta = eta_a`` with theta_hat frozen at
    ``controller.theta0``, no adaptation and no robust term."""

    name: ClassVar[str] = "backstepping"
    robust: ClassVar[bool] = False
    adaptive: ClassVar[bool] = False


@dataclass(frozen=True, eq=False)
class ARC(ForceLoop):
    """Adaptive robust control (paper eqs. 8-12) with projection adaptation of theta1."""

    name: ClassVar[str] = "arc"
