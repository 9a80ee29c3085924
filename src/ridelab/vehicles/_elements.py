"""Plant elements beyond the linear model: unilateral tyre contact and bump/rebound stops.

The linear model's coordinates are deviations from static equilibrium, so its tyre force on
wheel i is ``-k_t (y_i - w_i)`` about the static load ``N0_i``. The real contact force is
``N_i = max(0, N0_i - k_t (y_i - w_i))``: it cannot pull. The difference is the **tyre
correction** ``p_t,i = max(0, k_t (y_i - w_i) - N0_i)``, an upward force on the wheel that
is zero while the tyre touches the road and cancels the spring's pull while it flies.

A stop acts across the suspension, like the actuator (up on the body, down on the wheel),
on the deflection ``dy_i = T_i q`` (positive in extension). With penetration ``p`` past the
stop's travel (bump: ``p = -bump_stop - dy``; rebound: ``p = dy - rebound_stop``) and its
rate ``p'``, the stop pushes back with

    f = max(0, k p + k3 p^3 + c min(p / ramp, 1) p')

(progressive stiffness; damping that builds up over the first ``ramp`` of penetration, so
the force starts from zero; never pulling). The bump stop's force is ``+f`` in the actuator
direction, the rebound stop's ``-f``.

Both enter the equations of motion as the residual ``p = [p_t; p_s]`` (2m) through
``Bq = [E^-1 e_wheel_i; Bp]``: ``x' = Ap x + Bp F + Bw w + Bq p``. The fast engine
integrates ``p`` as an explicit residual and refines the steps where an element switches;
the scipy reference locates every switch as an event (see ``switching``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ridelab.vehicles._model import G_STANDARD, Vehicle

__all__ = ["PlantElements", "plant_elements"]


# columns of PlantElements.table, one row per corner (the compiled kernels read it)
E_KT, E_N0, E_BUMP, E_REB, E_K, E_K3, E_C, E_RAMP, E_TYRE = range(9)
N_E = 9


@dataclass(frozen=True, eq=False)
class PlantElements:
    """The nonlinear elements of a vehicle's plant (tyre contact, stops) and their forces.

    Parameters
    ----------
    car
        The vehicle whose tyre and stop parameters are read.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> cfg = load_config("sun2013", {"vehicle.tyre": "unilateral", "vehicle.bump_stop": 0.08})
    >>> el = PlantElements(build_vehicle(cfg))
    >>> el.active, el.tyre, el.table.shape       # one row per corner
    (True, True, (4, 9))
    >>> el.static_loads.round().tolist()        # N
    [3598.0, 3229.0, 3365.0, 2949.0]
    """

    car: Vehicle

    @property
    def tyre(self) -> bool:
        """Whether the tyres are unilateral."""
        return self.car.params.tyre == "unilateral"

    @property
    def active(self) -> bool:
        """Whether any element is modelled (else the plant is the linear model)."""
        return self.car.params.nonlinear

    @cached_property
    def static_loads(self) -> np.ndarray:
        """Static tyre loads N0 (N) about which the model's coordinates are measured."""
        return np.asarray(self.car.static_wheel_loads(G_STANDARD), dtype=float)

    @cached_property
    def table(self) -> np.ndarray:
        """Per-corner parameters (m x N_E) in the layout the kernels read (inf: no stop)."""
        p = self.car.params
        m = self.car.n_corners
        t = np.zeros((m, N_E))
        t[:, E_KT] = p.k_t
        t[:, E_N0] = self.static_loads
        t[:, E_BUMP] = math.inf if p.bump_stop is None else p.bump_stop
        t[:, E_REB] = math.inf if p.rebound_stop is None else p.rebound_stop
        t[:, E_K], t[:, E_K3], t[:, E_C], t[:, E_RAMP] = p.stop_k, p.stop_k3, p.stop_c, p.stop_ramp
        t[:, E_TYRE] = 1.0 if self.tyre else 0.0
        return t

    @cached_property
    def Bq(self) -> np.ndarray:
        """Input map (2n x 2m) of the residual ``[p_t; p_s]``: unit upward forces on the wheels,
        then forces in the actuator direction."""
        car = self.car
        B = np.zeros((car.n_states, 2 * car.n_corners))
        B[:, : car.n_corners] = car.Bw / np.asarray(car.params.k_t)
        B[:, car.n_corners :] = car.Bp
        return B

    def stop_force(self, x: np.ndarray) -> np.ndarray:
        """Stop forces (N, actuator direction) at states ``x`` (..., 2n) -> (..., m)."""
        car, p = self.car, self.car.params
        n = car.n_dof
        x = np.asarray(x, dtype=float)
        dy = x[..., :n] @ car.T.T
        dyd = x[..., n:] @ car.T.T
        out = np.zeros(dy.shape)
        for travel, sign in ((p.bump_stop, -1.0), (p.rebound_stop, 1.0)):
            if travel is None:
                continue
            pen = sign * dy - travel
            pen_d = sign * dyd
            on = pen > 0.0
            ramp = np.minimum(pen / p.stop_ramp, 1.0)
            f = p.stop_k * pen + p.stop_k3 * pen**3 + p.stop_c * ramp * pen_d
            out -= sign * np.where(on, np.maximum(f, 0.0), 0.0)
        return out

    def tyre_correction(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Tyre corrections p_t (N, up on each wheel) at states ``x`` and roads ``w``."""
        if not self.tyre:
            return np.zeros(np.shape(w))
        car = self.car
        y = np.asarray(x, dtype=float)[..., car.n_body : car.n_dof]
        kt = np.asarray(car.params.k_t)
        return np.maximum(kt * (y - np.asarray(w)) - self.static_loads, 0.0)

    def residual(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``p = [p_t; p_s]`` (..., 2m) at states ``x`` and roads ``w``."""
        return np.concatenate([self.tyre_correction(x, w), self.stop_force(x)], axis=-1)

    def contact_force(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Total vertical tyre load (N) of each wheel: ``N0 - k_t (y - w) + p_t`` (>= 0 for
        unilateral tyres; the linear tyre's may be negative: it pulls)."""
        car = self.car
        y = np.asarray(x, dtype=float)[..., car.n_body : car.n_dof]
        kt = np.asarray(car.params.k_t)
        return self.static_loads - kt * (y - np.asarray(w)) + self.tyre_correction(x, w)

    def switching(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Functions whose zeros are the elements' switches (the scipy path's events): per
        corner, the tyre's ``N0 - k_t (y - w)``; per stop, the penetration, the penetration
        minus the ramp, and the unclamped stop force where penetrating. Only the modelled
        elements' functions are returned."""
        car, p = self.car, self.car.params
        n = car.n_dof
        x = np.asarray(x, dtype=float)
        parts = []
        if self.tyre:
            y = x[n - car.n_corners : n]
            parts.append(self.static_loads - np.asarray(p.k_t) * (y - np.asarray(w)))
        dy = car.T @ x[:n]
        dyd = car.T @ x[n:]
        for travel, sign in ((p.bump_stop, -1.0), (p.rebound_stop, 1.0)):
            if travel is None:
                continue
            pen = sign * dy - travel
            ramp = np.minimum(pen / p.stop_ramp, 1.0)
            f = p.stop_k * pen + p.stop_k3 * pen**3 + p.stop_c * ramp * sign * dyd
            parts += [pen, pen - p.stop_ramp, np.where(pen > 0.0, f, 1.0)]
        return np.concatenate(parts) if parts else np.zeros(0)


def plant_elements(car: Vehicle) -> PlantElements:
    """The :class:`PlantElements` of ``car`` (shared per vehicle).

    Parameters
    ----------
    car
        The vehicle.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013"))
    >>> plant_elements(car).active             # the paper's linear car
    False
    >>> plant_elements(car) is plant_elements(car)
    True
    """
    return _elements(car)


@lru_cache(maxsize=64)
def _elements(car: Vehicle) -> PlantElements:
    return PlantElements(car)
