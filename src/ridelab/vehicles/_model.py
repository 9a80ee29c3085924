"""Linear vehicle models behind one interface: full car (7 DOF), half car (4), quarter car (2).

All three are the same construction (spec Sec. 1) with a different corner-geometry matrix L:
body coordinates ``[z, theta, phi][:n_body]``, one unsprung mass per corner, spring and damper
on the suspension deflection ``dy = T q`` with ``T = [L, -I]``, tyre on ``y_i - yo_i``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ridelab.config import Config, VehicleParams
from ridelab.errors import ConfigError

__all__ = ["AXES", "Vehicle", "build_vehicle"]

G_STANDARD = 9.80665
"""Standard gravity (m/s^2): the default of the static loads, as the metrics use."""

AXES = ("ridelab", "iso8855")
"""Sign conventions of the body angles (docs/decisions.md, "Axes"). ``ridelab`` (the
default, the paper's): pitch theta positive nose up, roll phi positive left side down.
``iso8855`` (ISO 8855 right-hand rotations, x forward, y left, z up): both reversed."""

_BODY_LABELS = ("z", "theta", "phi")
_CORNER_NAMES = {4: ("FL", "FR", "RL", "RR"), 2: ("F", "R"), 1: ("C",)}


@dataclass(frozen=True)
class Vehicle:
    """State-space model of a car's body and wheels; matrices are derived, never stored stale.

    State ``x = [q; q_dot]`` with ``q = [body coordinates..., y_1..y_m]`` (m, rad). Inputs:
    road displacements ``w`` (m, one per corner) and actuator forces ``F`` (N, one per corner,
    pushing the body up and the wheel down).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> car = build_vehicle(load_config("sun2013"))
    >>> car.Ap.shape, car.Bp.shape, car.C1.shape
    ((14, 14), (14, 4), (3, 14))
    """

    params: VehicleParams
    axes: str = "ridelab"
    """Sign convention of the body angles, ``"ridelab"`` or ``"iso8855"``: the same car, with
    theta and phi (and their rates) counted the other way in ``iso8855``."""

    def __post_init__(self) -> None:
        if self.axes not in AXES:
            raise ConfigError(f"axes must be one of {', '.join(AXES)}, got {self.axes!r}")

    def in_axes(self, axes: str) -> Vehicle:
        """The same car with its body angles in the sign convention ``axes``, ``"ridelab"`` or
        ``"iso8855"``."""
        if axes not in AXES:
            raise ConfigError(f"axes must be one of {', '.join(AXES)}, got {axes!r}")
        return _vehicle(self.params, axes)

    @cached_property
    def axis_signs(self) -> np.ndarray:
        """(n_body,) sign of each body coordinate against ridelab's: 1, or -1 for theta and
        phi in ``iso8855``. A coordinate of this car is ``axis_signs`` times ridelab's."""
        signs = np.ones(self.n_body)
        if self.axes == "iso8855":
            signs[1:] = -1.0
        return signs

    # -- sizes and labels --------------------------------------------------------------
    @property
    def n_corners(self) -> int:
        """Number of corners m (wheels, actuators, road inputs)."""
        return self.params.n_corners

    @property
    def n_body(self) -> int:
        """Number of body coordinates (3 full, 2 half, 1 quarter)."""
        return {4: 3, 2: 2, 1: 1}[self.n_corners]

    @property
    def n_dof(self) -> int:
        """Degrees of freedom n = n_body + n_corners; the state has 2n entries."""
        return self.n_body + self.n_corners

    @property
    def n_states(self) -> int:
        return 2 * self.n_dof

    @property
    def body_labels(self) -> tuple[str, ...]:
        return _BODY_LABELS[: self.n_body]

    @property
    def corner_names(self) -> tuple[str, ...]:
        return _CORNER_NAMES[self.n_corners]

    @property
    def state_labels(self) -> tuple[str, ...]:
        """Labels of x: ``z, theta, phi, y1..ym, z_dot, ..., ym_dot``."""
        q = (*self.body_labels, *(f"y{i + 1}" for i in range(self.n_corners)))
        return (*q, *(f"{s}_dot" for s in q))

    # -- geometry --------------------------------------------------------------------
    @cached_property
    def L(self) -> np.ndarray:
        """Corner geometry (m x n_body): body displacement at corner i is ``L[i] @ q_body``.

        In ridelab's axes the rows are ``[1, x_i, -y_i]`` (x forward, y left of the CG):
        positive theta raises the front, positive phi lowers the left side. In ``iso8855``
        the angle columns change sign (``[1, -x_i, y_i]``).
        """
        p = self.params
        if self.n_corners == 4:
            L = np.array([[1.0, p.a, -p.c], [1.0, p.a, p.d], [1.0, -p.b, -p.c], [1.0, -p.b, p.d]])
        elif self.n_corners == 2:
            L = np.array([[1.0, p.a], [1.0, -p.b]])
        else:
            L = np.ones((1, 1))
        return L * self.axis_signs

    @cached_property
    def corner_x(self) -> np.ndarray:
        """Longitudinal position of each corner ahead of the CG (m): +a front, -b rear."""
        p = self.params
        return np.array({4: [p.a, p.a, -p.b, -p.b], 2: [p.a, -p.b], 1: [0.0]}[self.n_corners])

    @cached_property
    def corner_track(self) -> np.ndarray:
        """Track index of each corner's wheel: 0 left, 1 right (half/quarter car: 0)."""
        if self.n_corners == 4:
            return np.array([0, 1, 0, 1])
        return np.zeros(self.n_corners, dtype=int)

    @cached_property
    def corner_delay(self) -> np.ndarray:
        """Time (s) by which each wheel meets the road after the front axle: (a - x_i) / V."""
        if self.n_corners == 1:
            return np.zeros(1)
        return (self.params.a - self.corner_x) / self.params.V

    @cached_property
    def T(self) -> np.ndarray:
        """Suspension deflection map (m x n): ``dy = T q = L q_body - y``."""
        return np.hstack([self.L, -np.eye(self.n_corners)])

    # -- second-order form E q'' = G1 q + G2 q' + F1 w + F2 F ---------------------------
    @cached_property
    def E(self) -> np.ndarray:
        """Mass matrix diag(M, Iy, Ix, m_1..m_m) (kg, kg m^2)."""
        p = self.params
        body = (p.M, p.Iy, p.Ix)[: self.n_body]
        return np.diag([*body, *p.m_u])

    @cached_property
    def F1(self) -> np.ndarray:
        """Road input map (n x m): tyre forces on the wheels, ``[0; Kt]``."""
        return np.vstack([np.zeros((self.n_body, self.n_corners)), np.diag(self.params.k_t)])

    @cached_property
    def F2(self) -> np.ndarray:
        """Actuator force map (n x m) = T^T: up on the body at the corner, down on the wheel."""
        return self.T.T.copy()

    @cached_property
    def G1(self) -> np.ndarray:
        """Stiffness part: ``-F2 K T - [0, F1]`` (N/m)."""
        K = np.diag(self.params.k_s)
        tyre = np.hstack([np.zeros((self.n_dof, self.n_body)), self.F1])
        return -self.F2 @ K @ self.T - tyre

    @cached_property
    def G2(self) -> np.ndarray:
        """Damping part: ``-F2 B T`` (N s/m)."""
        return -self.F2 @ np.diag(self.params.b_s) @ self.T

    # -- first-order state space (paper eq. 3) ------------------------------------------
    @cached_property
    def Ap(self) -> np.ndarray:
        """System matrix (2n x 2n)."""
        n = self.n_dof
        Einv = np.diag(1.0 / np.diag(self.E))
        return np.block([[np.zeros((n, n)), np.eye(n)], [Einv @ self.G1, Einv @ self.G2]])

    @cached_property
    def Bw(self) -> np.ndarray:
        """Road input matrix (2n x m), w in m."""
        Einv = np.diag(1.0 / np.diag(self.E))
        return np.vstack([np.zeros((self.n_dof, self.n_corners)), Einv @ self.F1])

    @cached_property
    def Bp(self) -> np.ndarray:
        """Actuator force input matrix (2n x m), F in N."""
        Einv = np.diag(1.0 / np.diag(self.E))
        return np.vstack([np.zeros((self.n_dof, self.n_corners)), Einv @ self.F2])

    @cached_property
    def C1(self) -> np.ndarray:
        """Controlled output z1 = body coordinates (n_body x 2n)."""
        return np.eye(self.n_body, self.n_states)

    @cached_property
    def C2(self) -> np.ndarray:
        """Suspension spaces z2 = T q (m x 2n)."""
        return np.hstack([self.T, np.zeros((self.n_corners, self.n_dof))])

    @cached_property
    def C2dot(self) -> np.ndarray:
        """Suspension deflection rates T q_dot (m x 2n); equals C2 Ap since C2 Bp = C2 Bw = 0."""
        return np.hstack([np.zeros((self.n_corners, self.n_dof)), self.T])

    # -- physical facts -------------------------------------------------------------
    def static_deflections(self, g: float = G_STANDARD) -> np.ndarray:
        """Static coordinates q (m, rad; shape (n,)) of the car at rest on a flat road.

        The equilibrium of ``E q'' = G1 q + G2 q' - g [M, 0, 0, m_u]`` with ``q' = q'' = 0``:
        ``G1 q = g [M, 0, 0, m_1..m_m]`` (body weight at the CG, each wheel's weight at its
        corner), measured from the unloaded springs and tyres. ``g`` in m/s^2.
        """
        q = self._static_memo.get(g)
        if q is None:  # solved once per g: the metrics of every run read the static loads
            p = self.params
            weight = g * np.concatenate([[p.M], np.zeros(self.n_body - 1), np.asarray(p.m_u)])
            q = self._static_memo[g] = np.linalg.solve(self.G1, weight)
        return q.copy()

    @cached_property
    def _static_memo(self) -> dict[float, np.ndarray]:
        return {}

    def static_wheel_loads(self, g: float = G_STANDARD) -> np.ndarray:
        """Static vertical tyre load of each corner (N, shape (m,)), from the model's equilibrium.

        The tyre forces ``-k_t,i y_i`` at :meth:`static_deflections`: the loads with which the
        model's own springs and tyres hold the body and wheels against gravity. They sum to
        the total weight ``(M + sum m_u) g`` and balance the weights' pitch and roll moments.
        A half car (two supports) is statically determinate, so this is the lever rule there;
        a full car is not: its left/right split follows the corners' compliances. ``g`` in
        m/s^2.
        """
        q = self.static_deflections(g)
        loads: np.ndarray = -np.asarray(self.params.k_t, dtype=float) * q[self.n_body :]
        return loads

    def lever_rule_wheel_loads(self, g: float = 9.81) -> np.ndarray:
        """Wheel loads (N, shape (m,)) by the lever rule: a fixed scale for design weights.

        The body weight split front/rear over a, b and left/right over c, d as products, plus
        each wheel's weight. This is not the model's equilibrium (a full car's left/right split
        depends on its springs; :meth:`static_wheel_loads` is 0.7-0.9 % off it on sun2013);
        the lqr/lqg and hinf-of weightings normalise tyre loads by it so that their designs,
        and the replication runs, stay as they were recorded. ``g`` in m/s^2.
        """
        p = self.params
        if self.n_corners == 1:
            body = np.array([p.M])
        elif self.n_corners == 2:
            body = p.M * np.array([p.b, p.a]) / (p.a + p.b)
        else:
            front, rear = p.b / (p.a + p.b), p.a / (p.a + p.b)
            left, right = p.d / (p.c + p.d), p.c / (p.c + p.d)
            body = p.M * np.array([front * left, front * right, rear * left, rear * right])
        loads: np.ndarray = g * (body + np.asarray(p.m_u))
        return loads

    def modal_frequencies(self) -> np.ndarray:
        """Damped natural frequencies (Hz) of the passive car, one per mode, ascending."""
        eig = np.linalg.eigvals(self.Ap)
        return np.sort(np.abs(eig[eig.imag > 0].imag)) / (2 * np.pi)


def build_vehicle(config: Config | VehicleParams) -> Vehicle:
    """The :class:`Vehicle` of a config (or of its ``vehicle`` section), in ridelab's axes.

    Vehicles are immutable, so one instance (with its derived matrices) is shared per
    distinct parameter set.

    Parameters
    ----------
    config
        A :class:`~ridelab.config.Config` or its :class:`~ridelab.config.VehicleParams`
        (SI units: kg, kg m², N/m, N s/m, m, m/s).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> car = build_vehicle(load_config("sun2013"))
    >>> car.n_states, car.corner_names
    (14, ('FL', 'FR', 'RL', 'RR'))
    >>> car.modal_frequencies().round(2).tolist()        # Hz: body modes, then wheel hop
    [1.02, 1.17, 1.21, 11.78, 11.86, 15.45, 15.53]
    >>> build_vehicle(load_config("sun2013")) is car     # shared per parameter set
    True
    """
    params = config.vehicle if isinstance(config, Config) else config
    return _vehicle(params)


@lru_cache(maxsize=256)
def _vehicle(params: VehicleParams, axes: str = "ridelab") -> Vehicle:
    return Vehicle(params, axes)
