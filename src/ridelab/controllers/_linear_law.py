"""Continuous linear output feedback on named sensors: the exact-discretisation kind."""

from __future__ import annotations

import math
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ridelab.controllers._base import ACTUATIONS, Controller
from ridelab.errors import ConfigError, SimulationError
from ridelab.sensors import SensorSet, sensor_set
from ridelab.vehicles import Vehicle

__all__ = ["Ideal", "LinearController", "LinearLawCapable", "Passive", "check_output_names"]

_CONTRACT = frozenset(
    ["t", "z", "theta", "phi", "theta_hat"]
    + [f"{p}{i}" for p in ("y", "s", "road", "f", "fa", "u") for i in range(1, 5)]
    + [f"{n}_{d}" for n in ("z", "theta", "phi") for d in ("dot", "acc")]
)


def check_output_names(names: tuple[str, ...], what: str) -> None:
    """Extra output columns must be distinct identifiers that no contract column uses."""
    seen: set[str] = set()
    for n in names:
        if not isinstance(n, str) or not n.isidentifier():
            raise ConfigError(f"{what}: an output column name must be an identifier, got {n!r}")
        if n in _CONTRACT or n in seen:
            raise ConfigError(f"{what}: output column {n!r} is a contract column or repeated")
        seen.add(n)


def _matrix(name: str, value: Any, shape: tuple[int | None, int | None]) -> np.ndarray:
    try:
        raw = np.asarray(value)
        complex_ = np.iscomplexobj(raw)
        arr = np.array(raw, dtype=float, copy=True) if not complex_ else raw
    except (TypeError, ValueError):
        raise ConfigError(
            f"LinearController: {name} must be a matrix of numbers, got "
            f"{type(value).__name__} {value!r:.60}"
        ) from None
    if complex_:
        raise ConfigError(f"LinearController: {name} must be real, got complex entries")
    full = tuple(want for want in shape if want is not None)
    if len(full) == len(shape) and arr.size == math.prod(full) and arr.shape != full:
        arr = arr.reshape(full)  # a flat row (or column) of the right size
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 0)
    if arr.ndim != 2:
        raise ConfigError(f"LinearController: {name} must be a 2-D matrix, got shape {arr.shape}")
    for axis, want in enumerate(shape):
        if want is not None and arr.shape[axis] != want:
            raise ConfigError(
                f"LinearController: {name} has shape {arr.shape}, axis {axis} must be {want}"
            )
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"LinearController: {name} has non-finite entries")
    arr.setflags(write=False)
    return arr


class LinearController(Controller):
    """Continuous linear output feedback ``xc' = A xc + B y``, ``u = C xc + D y``.

    ``y`` are the named ``sensors`` (see :func:`ridelab.sensors.sensor_set`) measured on the
    plant, ``u`` (m,) the actuator forces (N). Static feedback has an empty ``A`` (0 x 0).
    On the fast engine the car and the controller are integrated together exactly (one
    matrix exponential per run); a sensor that depends on the applied force (an
    accelerometer) makes an algebraic loop ``u = ... + D DF u`` that is solved exactly
    (refused if ``I - D DF`` is singular).

    Parameters
    ----------
    A, B, C, D
        (k, k), (k, p), (m, k), (m, p) with p the number of sensor signals (``"x"`` counts 2n).
    sensors
        Signal names, in the order of the columns of B and D.
    name
        Display / registry name (default ``"linear"``).
    actuation
        ``"force"`` (default) or ``"none"`` (the empty controller: the passive car).
    info
        Facts about the design (gamma, weights ...) reported in ``SimResult.info``.
    extra_outputs
        Extra output columns: ``{name: row}`` with ``row`` (k,) a combination of the
        controller state (e.g. an observer's estimate), written after the contract columns.

    Examples
    --------
    A skyhook damper, ``u_i = -c zc_i'`` on a quarter car:

    >>> ctrl = LinearController([], np.zeros((0, 1)), np.zeros((1, 0)), [[-2000.0]],
    ...                         ["zc1_dot"], name="skyhook")
    >>> ctrl.n_corners, ctrl.n_states
    (1, 0)
    """

    law_methods: ClassVar[tuple[str, ...]] = ("command", "output", "state_rate")

    def __init__(
        self,
        A: Any,
        B: Any,
        C: Any,
        D: Any,
        sensors: tuple[str, ...] | list[str],
        *,
        name: str | None = None,
        actuation: str = "force",
        info: dict[str, Any] | None = None,
        extra_outputs: dict[str, Any] | None = None,
    ) -> None:
        Dm = _matrix("D", D, (None, None))
        m, p = Dm.shape
        Am = _matrix("A", A, (None, None))
        k = Am.shape[0]
        if Am.shape != (k, k):
            raise ConfigError(f"LinearController: A must be square, got shape {Am.shape}")
        self.A = Am
        self.B = _matrix("B", B, (k, p))
        self.C = _matrix("C", C, (m, k))
        self.D = Dm
        if isinstance(sensors, str):
            sensors = (sensors,)
        self.sensors = tuple(sensors)
        if not all(isinstance(s, str) for s in self.sensors):
            raise ConfigError(f"LinearController: sensors must be names, got {sensors!r}")
        if actuation not in ACTUATIONS or actuation == "valve":
            raise ConfigError(
                f"LinearController: actuation must be 'force' or 'none', got {actuation!r}"
            )
        self._actuation = actuation
        self.name = name or "linear"
        self.info = dict(info or {})
        outs = dict(extra_outputs or {})
        check_output_names(tuple(outs), f"LinearController {self.name!r} extra_outputs")
        self.extra_outputs = {
            n: _matrix(f"extra_outputs[{n!r}]", r, (1, k))[0] for n, r in outs.items()
        }

    @property
    def actuation(self) -> str:  # type: ignore[override]  # per instance, a ClassVar in the base
        return self._actuation

    @property
    def n_corners(self) -> int:
        return self.D.shape[0]

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def linear_law(self) -> LinearController:
        """The capability: this object's own matrices."""
        return self

    def sensor_set(self, car: Vehicle) -> SensorSet:
        """The sensors on ``car``, checked against the width of B and D."""
        s = sensor_set(car, self.sensors)
        if s.size != self.D.shape[1]:
            raise SimulationError(
                f"controller {self.name!r}: its sensors {self.sensors} are {s.size} signals on "
                f"this car, but B and D have {self.D.shape[1]} columns"
            )
        if self.n_corners != car.n_corners:
            raise SimulationError(
                f"controller {self.name!r} has {self.n_corners} outputs, the car "
                f"{car.n_corners} actuators"
            )
        return s

    def output(self, y: np.ndarray, xc: np.ndarray) -> np.ndarray:
        """``u = C xc + D y`` (N), any leading batch axes."""
        return np.asarray(xc) @ self.C.T + np.asarray(y) @ self.D.T

    def state_rate(self, y: np.ndarray, xc: np.ndarray) -> np.ndarray:
        """``xc' = A xc + B y``."""
        return np.asarray(xc) @ self.A.T + np.asarray(y) @ self.B.T

    def init_state(self) -> np.ndarray:
        return np.zeros(self.n_states)

    def command(
        self, t: float, x: np.ndarray, f: np.ndarray, state: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Full-state form, defined only when the sensors are the full state ``"x"``."""
        if self.sensors != ("x",):
            raise SimulationError(
                f"controller {self.name!r} reads sensors {self.sensors}; command(t, x, f, "
                "state) only exists for full-state feedback (the engine measures the others)"
            )
        return self.output(x, state), self.state_rate(x, state)

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "sensors": list(self.sensors),
            "n_states": self.n_states,
            **self.info,
        }


@runtime_checkable
class LinearLawCapable(Protocol):
    """A controller whose law is continuous linear output feedback (``kind == "linear"``).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> isinstance(make_controller("skyhook", load_config("sun2013")), LinearLawCapable)
    True
    """

    def linear_law(self) -> LinearController:
        """The law's matrices and sensors (a :class:`LinearController`)."""
        ...


class Passive(LinearController):
    """No actuator force: the passive car (springs and dampers only); the empty controller.

    Parameters
    ----------
    vehicle
        The car (its corner count).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> p = Passive(build_vehicle(load_config("sun2013")))
    >>> p.name, p.actuation, p.n_corners, p.n_states
    ('passive', 'none', 4, 0)
    """

    def __init__(self, vehicle: Vehicle) -> None:
        m = vehicle.n_corners
        super().__init__(
            np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((m, 0)), np.zeros((m, 0)), (),
            name="passive", actuation="none",
        )  # fmt: skip
        self.vehicle = vehicle


class Ideal(LinearController):
    """The H-infinity virtual force ``Fa = H x`` applied by an ideal force actuator: the
    static case ``D = H`` on the full state.

    Parameters
    ----------
    vehicle
        The car; the state ``x`` (2n,) is its state.
    H
        The gain (m, 2n), N per unit of each state (m, rad, m/s, rad/s).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013-quarter"))
    >>> ideal = Ideal(car, np.array([[0.0, 0.0, -2000.0, 0.0]]))     # skyhook on zc'
    >>> ideal.virtual_force(np.array([0.0, 0.0, 0.1, 0.0])).tolist()  # N
    [-200.0]
    """

    def __init__(self, vehicle: Vehicle, H: np.ndarray) -> None:
        m = vehicle.n_corners
        super().__init__(np.zeros((0, 0)), np.zeros((0, vehicle.n_states)), np.zeros((m, 0)),
                         H, ("x",), name="ideal")  # fmt: skip
        self.vehicle = vehicle

    @property
    def H(self) -> np.ndarray:
        return self.D

    def virtual_force(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x) @ self.H.T
