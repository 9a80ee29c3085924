"""Coordinate scalings of the LMI solve: x = diag(s) x_s, F = f F_s.

The SI problem mixes metres, radians, metres per second and newtons; its LMI blocks span many
orders of magnitude, which interior-point solvers handle badly. The solve therefore runs in
scaled coordinates; results are mapped back to SI before anything leaves the solver layer.
The disturbance and the performance output stay in SI, so gamma is the same in every scaling.

Scalings
--------
``model`` (the default, ``auto``)
    From the model: each position coordinate in the amount that moves its farthest corner by
    one length unit l (l for translations, l / lever arm for pitch and roll), each velocity in
    that position scale times the uncoupled natural frequency ``sqrt(|Ap[v_j, q_j]|)`` of the
    coordinate (so a coordinate's position and velocity parts weigh alike), forces in kN.

    The length unit is chosen so that X comes out of order 1 to 100: X's size is set by the
    stroke limit when the constraints (6) are on (X ~ y_max^2 / sigma), so l = y_max / 10,
    clipped to [1 cm, 1 m]; without (6) it is set by the H-infinity channel, whose output z1
    is in metres, and l = 1 m. The lower clip makes the LMI margin stand for a fixed physical
    resolution: stroke guarantees below about 1e-5 m are refused rather than solved with
    a meaningless gamma. (With l = 1 cm fixed, the unconstrained quarter car gives X_s ~ 1e4
    and Clarabel stops at "optimal_inaccurate" with gamma 15 % above the Riccati optimum.)
``balance``
    The shape of ``scipy.linalg.matrix_balance`` of Ap (a diagonal similarity that equalises
    row and column norms), multiplied by the one factor that makes the geometric mean of its
    position entries the length unit l of ``model`` (balancing fixes the shape only; the
    overall size must still suit X); forces in units of the force limit (1 kN without one).
``none``
    SI, no scaling (for comparison and tests).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab.errors import InvariantError
from ridelab.synthesis._request import DesignRequest

__all__ = ["FORCE_UNIT", "LENGTH_UNIT_RANGE", "Scaling", "length_unit", "make_scaling"]

LENGTH_UNIT_RANGE = (0.01, 1.0)
"""Smallest and largest length unit l (m) of the ``model`` scaling (see the module docstring)."""

FORCE_UNIT = 1000.0
"""One scaled force unit (N) in the ``model`` scaling."""


@dataclass(frozen=True)
class Scaling:
    """Record of the scaling used: ``x = diag(state) @ x_s`` and ``F = force * F_s``.

    Attributes
    ----------
    name : str
        ``model``, ``balance`` or ``none``.
    state : tuple of float
        SI size of one scaled unit of each state (m, rad, m/s, rad/s), length 2n.
    force : float
        SI size of one scaled force unit (N).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.synthesis import load_or_design
    >>> sc = load_or_design(load_config("sun2013")).scaling
    >>> sc.name, len(sc.state), sc.force, sc.S.shape
    ('model', 14, 1000.0, (14, 14))
    """

    name: str
    state: tuple[float, ...]
    force: float

    @property
    def S(self) -> np.ndarray:
        """The state scaling matrix diag(state) (2n x 2n)."""
        return np.diag(self.state)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (for JSON)."""
        return {"name": self.name, "state": list(self.state), "force": self.force}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scaling:
        """Inverse of :meth:`to_dict`."""
        return cls(str(data["name"]), tuple(float(v) for v in data["state"]), float(data["force"]))


def make_scaling(request: DesignRequest) -> Scaling:
    """The :class:`Scaling` named by ``request.scaling``, derived from the request's model."""
    n = request.n_states
    if request.scaling == "none":
        return Scaling("none", (1.0,) * n, 1.0)
    if request.scaling == "balance":
        from scipy.linalg import matrix_balance

        _, (shape, _) = matrix_balance(request.Ap, permute=False, separate=True)
        nq = n // 2
        scale = shape * length_unit(request) / np.exp(np.mean(np.log(shape[:nq])))
        force = request.force_limit if request.force_limit is not None else FORCE_UNIT
        return Scaling("balance", tuple(float(v) for v in scale), float(force))
    if request.scaling == "model":
        return _model_scaling(request)
    raise InvariantError(f"unresolved scaling {request.scaling!r}")  # make_request validates


def length_unit(request: DesignRequest) -> float:
    """Length unit l (m) of the ``model`` scaling: y_max / 10 in [1 cm, 1 m], or 1 m without (6)."""
    lo, hi = LENGTH_UNIT_RANGE
    if request.y_max is None:
        return hi
    return float(min(max(request.y_max / 10.0, lo), hi))


def _model_scaling(request: DesignRequest) -> Scaling:
    nq = request.n_states // 2
    # C2 = [T, 0] with T = [L, -I]: the largest |T_ij| of a position column is the lever arm
    # of that coordinate (1 for heave and the wheels, the largest of a, b or c, d for angles).
    lever = np.max(np.abs(request.C2[:, :nq]), axis=0)
    lever = np.where(lever > 0, lever, 1.0)
    s_q = length_unit(request) / lever
    # The diagonal of Ap's stiffness block is -k_jj / E_jj: its root is the coordinate's
    # uncoupled natural frequency (rad/s); velocities are scaled by it.
    omega = np.sqrt(np.abs(np.diag(request.Ap[nq:, :nq])))
    omega = np.where(omega > 0, omega, 1.0)
    state = np.concatenate([s_q, s_q * omega])
    return Scaling("model", tuple(float(v) for v in state), FORCE_UNIT)
