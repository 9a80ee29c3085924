"""Named measured signals of a car: ``y = Cx x + DF F + Dw w``.

Every signal a controller may read is a linear function of the car state ``x = [q; q_dot]``
(2n), the actuator forces actually applied ``F`` (m, N) and the road displacements ``w``
(m, m). Accelerations depend on ``F`` and (at the wheels) on ``w``; the tyre deflection on
``w``. The matrices are built from a :class:`~ridelab.vehicles.Vehicle`, so they are right for
the full, half and quarter car alike.

Signals marked *privileged* cannot be measured on a real car (absolute positions and
velocities need an inertial reference; tyre deflection a road-height sensor under the tyre).
They are there for full-information designs and for studies that want to separate the law
from the estimator; realistic designs (``lqg``, ``hinf-of``) use the measurable ones only:
suspension deflections and their rates, accelerometers and actuator forces.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from ridelab.errors import ConfigError
from ridelab.vehicles import Vehicle, plant_elements

__all__ = ["SensorSet", "available_sensors", "sensor_set"]


@dataclass(frozen=True, eq=False)
class SensorSet:
    """The measurement map of a list of named signals on one vehicle.

    Attributes
    ----------
    names : (p,) signal names, groups (``"x"``) expanded to their members.
    Cx : (p, 2n) state map.
    DF : (p, m) map of the applied actuator forces (N); non-zero for accelerations and ``f*``.
    Dw : (p, m) map of the road displacements (m); non-zero for wheel accelerations and tyre
        deflections.
    Dq : (p, 2m) map of the plant elements' residual forces ``[p_t; p_s]`` (N; see
        :class:`ridelab.vehicles.PlantElements`): what accelerometers feel of tyre lift-off
        and stop forces. Zero while the plant is the linear model (the residual is zero).
    units : (p,) SI unit of each signal.
    privileged : (p,) True where the signal cannot be measured on a real car.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> s = sensor_set(build_vehicle(load_config("sun2013-quarter")), ["s1", "zc1_dot"])
    >>> s.names, s.units, s.privileged          # a deflection and the body velocity
    (('s1', 'zc1_dot'), ('m', 'm/s'), (False, True))
    >>> s.size, s.Cx.shape, s.DF.shape
    (2, (2, 4), (2, 1))
    """

    names: tuple[str, ...]
    Cx: np.ndarray
    DF: np.ndarray
    Dw: np.ndarray
    units: tuple[str, ...]
    privileged: tuple[bool, ...]
    Dq: np.ndarray

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def uses_force(self) -> bool:
        """Whether some signal depends on the applied force (accelerations, ``f*``)."""
        return bool(np.any(self.DF))

    @property
    def uses_road(self) -> bool:
        return bool(np.any(self.Dw))

    @property
    def uses_residual(self) -> bool:
        """Whether some signal feels the plant elements' forces (accelerations)."""
        return bool(np.any(self.Dq))

    def measure(
        self, x: np.ndarray, F: np.ndarray, w: np.ndarray, p: np.ndarray | None = None
    ) -> np.ndarray:
        """``y = Cx x + DF F + Dw w (+ Dq p)`` for arrays with any leading batch axes; ``p``
        the plant elements' residual forces, where the plant has any."""
        y = np.asarray(x) @ self.Cx.T + np.asarray(F) @ self.DF.T + np.asarray(w) @ self.Dw.T
        if p is not None:
            y = y + np.asarray(p) @ self.Dq.T
        return y


_Row = tuple[np.ndarray, np.ndarray, np.ndarray, str, bool, np.ndarray]


def _catalogue(car: Vehicle) -> dict[str, _Row]:
    """Every single signal of ``car``: name -> (cx, dF, dw, unit, privileged, dq)."""
    n, m, nb, ns = car.n_dof, car.n_corners, car.n_body, car.n_states
    acc_x, acc_F, acc_w = car.Ap[n:], car.Bp[n:], car.Bw[n:]
    acc_q = plant_elements(car).Bq[n:]
    zero_m = np.zeros(m)
    out: dict[str, _Row] = {}
    q_units = [*("m", "rad", "rad")[:nb], *("m",) * m]

    def add(
        name: str,
        cx: ArrayLike,
        dF: ArrayLike = zero_m,
        dw: ArrayLike = zero_m,
        unit: str = "m",
        privileged: bool = True,
        dq: ArrayLike | None = None,
    ) -> None:
        dq_ = np.zeros(2 * m) if dq is None else np.asarray(dq, dtype=float)
        out[name] = (np.asarray(cx, dtype=float), np.asarray(dF, dtype=float),
                     np.asarray(dw, dtype=float), unit, privileged, dq_)  # fmt: skip

    labels = car.state_labels
    eye = np.eye(ns)
    for k, lab in enumerate(labels):  # z, theta, phi, y1..ym and their _dot
        unit = q_units[k % n] + ("/s" if k >= n else "")
        add(lab, eye[k], unit=unit)
    for k in range(n):  # accelerations of every coordinate (accelerometers)
        unit = q_units[k] + "/s^2"
        add(f"{labels[k]}_acc", acc_x[k], acc_F[k], acc_w[k], unit, False, acc_q[k])
    T = car.T
    for i in range(m):
        c = i + 1
        add(f"s{c}", np.concatenate([T[i], np.zeros(n)]), unit="m", privileged=False)
        add(f"s{c}_dot", np.concatenate([np.zeros(n), T[i]]), unit="m/s", privileged=False)
        body = np.zeros(n)
        body[:nb] = car.L[i]
        add(f"zc{c}", np.concatenate([body, np.zeros(n)]), unit="m")
        add(f"zc{c}_dot", np.concatenate([np.zeros(n), body]), unit="m/s")
        add(f"zc{c}_acc", body @ acc_x, body @ acc_F, body @ acc_w, "m/s^2", False, body @ acc_q)
        tyre_w = np.zeros(m)
        tyre_w[i] = -1.0
        add(f"tyre{c}", eye[nb + i], dw=tyre_w, unit="m")
        f = np.zeros(m)
        f[i] = 1.0
        add(f"f{c}", np.zeros(ns), dF=f, unit="N", privileged=False)
    return out


GROUPS = {"x": "the full state (privileged)"}
"""Names that stand for several signals."""


def _expand(car: Vehicle, names: tuple[str, ...]) -> list[str]:
    out: list[str] = []
    for name in names:
        out.extend(car.state_labels if name == "x" else [name])
    return out


def available_sensors(car: Vehicle) -> tuple[str, ...]:
    """Names of every single signal of ``car`` (plus the group ``"x"``).

    Parameters
    ----------
    car
        The vehicle whose signals are listed.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> available_sensors(build_vehicle(load_config("sun2013-quarter")))
    ('z', 'y1', 'z_dot', 'y1_dot', 'z_acc', 'y1_acc', 's1', 's1_dot', 'zc1', 'zc1_dot', ...)
    """
    return (*_catalogue_cached(car), *GROUPS)


@lru_cache(maxsize=64)
def _catalogue_cached(car: Vehicle) -> dict[str, _Row]:
    return _catalogue(car)


def sensor_set(car: Vehicle, names: tuple[str, ...] | list[str] | str) -> SensorSet:
    """The :class:`SensorSet` of ``names`` on ``car``.

    Parameters
    ----------
    car
        The vehicle whose signals are measured.
    names
        Signal names: states (``z, theta, phi, y1.., z_dot, .., y1_dot..``), suspension
        deflections and rates (``s1.., s1_dot..``), accelerations (``z_acc, theta_acc,
        phi_acc, y1_acc..``), body motion above each corner (``zc1.., zc1_dot.., zc1_acc..``),
        tyre deflections (``tyre1..``), applied forces (``f1..``) or ``"x"`` (the full state).

    Raises
    ------
    ConfigError
        For an unknown name (the message lists the known ones).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013-quarter"))
    >>> s = sensor_set(car, ["s1", "z_acc"])
    >>> s.Cx.shape, s.uses_force, s.privileged
    ((2, 4), True, (False, False))
    """
    if isinstance(names, str):
        names = (names,)
    try:
        return _sensor_set(car, tuple(names))
    except TypeError:  # an unhashable entry: let the checks below say what is wrong
        return _build_sensor_set(car, tuple(names))


@lru_cache(maxsize=256)
def _sensor_set(car: Vehicle, names: tuple) -> SensorSet:
    return _build_sensor_set(car, names)


def _build_sensor_set(car: Vehicle, names: tuple) -> SensorSet:
    cat = _catalogue_cached(car)
    expanded = _expand(car, names)
    for name in expanded:
        if not isinstance(name, str) or name not in cat:
            known = ", ".join(available_sensors(car))
            raise ConfigError(f"unknown sensor {name!r} for this car; known sensors: {known}")
    rows = [cat[nm] for nm in expanded]
    m, ns = car.n_corners, car.n_states
    out = SensorSet(
        names=tuple(expanded),
        Cx=np.array([r[0] for r in rows]).reshape(len(rows), ns),
        DF=np.array([r[1] for r in rows]).reshape(len(rows), m),
        Dw=np.array([r[2] for r in rows]).reshape(len(rows), m),
        units=tuple(r[3] for r in rows),
        privileged=tuple(r[4] for r in rows),
        Dq=np.array([r[5] for r in rows]).reshape(len(rows), 2 * m),
    )
    for arr in (out.Cx, out.DF, out.Dw, out.Dq):
        arr.setflags(write=False)  # shared between callers through the cache
    return out
