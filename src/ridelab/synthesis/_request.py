"""A design request: the validated, resolved inputs of one H-infinity design, and its key.

Everything a design depends on is gathered here once — the model matrices, the constraint
levels, the disturbance and performance channels, the solver options — so that the solve, the
certification and the cache all read the same thing, and the cache key is a hash of exactly
these inputs (spec Sec. 2; issue 3).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Final, Literal, overload

import numpy as np

from ridelab.config import Config
from ridelab.errors import ConfigError, DesignError
from ridelab.vehicles import build_vehicle

__all__ = [
    "DISTURBANCES",
    "FORMAT_VERSION",
    "FROM_CONFIG",
    "LMI_MARGIN",
    "SCALINGS",
    "SOLVERS",
    "SOLVER_OPTIONS",
    "DesignRequest",
    "FromConfig",
    "make_request",
]

FORMAT_VERSION: Final = 1
"""Version of the design formulation and of the cache format; part of every key. Bump it when
the LMIs, margins, certification rules or stored fields change, so stale cache entries miss."""

SOLVERS: Final = ("CLARABEL",)
"""Solvers accepted. Interior-point only: first-order solvers (SCS) at their default tolerances
report a gamma well below the true closed-loop norm, which is what this module exists to avoid."""

SOLVER_OPTIONS: Final = {
    "CLARABEL": {"tol_feas": 1e-10, "tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10}
}
"""Options passed to each solver. Clarabel's default 1e-8 leaves constraint violations of up
to ~1e-6 in the larger blocks (the road-disturbance half car then misses the margin); 1e-10
costs two iterations and keeps them ~1e-8. 1e-12 is beyond reach (``optimal_inaccurate``)."""

LMI_MARGIN: Final = 1e-6
"""Margin eps of the strict LMIs, in the scaled coordinates (see :mod:`ridelab.synthesis._lmi`):
10^4 times the solver tolerance, so the returned point satisfies the strict inequalities despite
solver error, and small against the O(1)-O(100) entries of the scaled blocks (moves gamma by
< 1e-5 relative on the presets)."""

SCALINGS: Final = ("auto", "model", "balance", "none")
"""Coordinate scalings of the solve (:mod:`ridelab.synthesis._scaling`); ``auto`` = ``model``."""

DISTURBANCES: Final = ("lumped", "road")
"""``lumped``: the disturbance enters every state through the identity (the paper's ``P`` block
in (5)); ``road``: the road displacements enter through ``Bw``."""


class FromConfig:
    """Sentinel type: "take this argument from the config" (distinct from an explicit None)."""

    _instance: FromConfig | None = None

    def __new__(cls) -> FromConfig:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "<from config>"

    def __reduce__(self) -> str:
        return "FROM_CONFIG"


FROM_CONFIG: Final = FromConfig()
"""Default of the :func:`~ridelab.synthesis.design_hinf` arguments that come from the config."""


@dataclass(frozen=True, eq=False)
class DesignRequest:
    """Validated inputs of one design, SI units throughout.

    Attributes
    ----------
    model : str
        Vehicle model name (``full``, ``half``, ``quarter``).
    state_labels : tuple of str
        Labels of the 2n states.
    Ap, Bp, Bw, C1, C2 : ndarray
        Plant (2n x 2n), actuator input (2n x m, N), road input (2n x m, m), controlled output
        (p x 2n), suspension spaces (m x 2n), as built by :func:`ridelab.vehicles.build_vehicle`.
    sigma : float
        Disturbance-energy level sigma of the constraint LMIs (6) and the force LMI (-).
    y_max : float or None
        Suspension-space limit (m); None switches the constraints (6) off.
    force_limit : float or None
        Actuator-force limit per actuator (N); None switches the force LMIs off (the paper's
        ill-posed problem unless a control penalty bounds the gain).
    disturbance : {"lumped", "road"}
    control_penalty : float or None
        rho in z = [C1 x; rho F]; None: z = C1 x.
    gamma_relax : float
        delta >= 0 of the gamma relaxation (0 = off).
    solver : str
    scaling : {"model", "balance", "none"}
        Resolved scaling name (``auto`` is stored as ``model``).
    """

    model: str
    state_labels: tuple[str, ...]
    Ap: np.ndarray
    Bp: np.ndarray
    Bw: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    sigma: float
    y_max: float | None
    force_limit: float | None
    disturbance: str
    control_penalty: float | None
    gamma_relax: float
    solver: str
    scaling: str

    # -- sizes ------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states 2n."""
        return self.Ap.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of actuators m."""
        return self.Bp.shape[1]

    # -- the H-infinity channel: disturbance -> performance output ------------------------
    @cached_property
    def Bd(self) -> np.ndarray:
        """Disturbance input matrix (2n x 2n identity for ``lumped``, Bw for ``road``)."""
        if self.disturbance == "lumped":
            return np.eye(self.n_states)
        return self.Bw

    @cached_property
    def Cz(self) -> np.ndarray:
        """State part of the performance output z = Cz x + Dz F: C1, or [C1; 0] with a penalty."""
        if self.control_penalty is None:
            return self.C1
        return np.vstack([self.C1, np.zeros((self.n_inputs, self.n_states))])

    @cached_property
    def Dz(self) -> np.ndarray:
        """Force part of z = Cz x + Dz F: zeros (p x m), or [0; rho I] with a penalty (m/N)."""
        p = self.C1.shape[0]
        if self.control_penalty is None:
            return np.zeros((p, self.n_inputs))
        return np.vstack(
            [np.zeros((p, self.n_inputs)), self.control_penalty * np.eye(self.n_inputs)]
        )

    @property
    def well_posed(self) -> bool:
        """Whether something bounds the gain: a force limit or a control penalty (spec Sec. 2)."""
        return self.force_limit is not None or self.control_penalty is not None

    # -- identity -----------------------------------------------------------------------
    def inputs(self) -> dict[str, Any]:
        """The design inputs as plain data (what the key hashes, minus the matrices)."""
        return {
            "format_version": FORMAT_VERSION,
            "model": self.model,
            "model_digest": _matrix_digest(self.Ap, self.Bp, self.Bw, self.C1, self.C2),
            "sigma": self.sigma,
            "y_max": self.y_max,
            "force_limit": self.force_limit,
            "disturbance": self.disturbance,
            "control_penalty": self.control_penalty,
            "gamma_relax": self.gamma_relax,
            "solver": self.solver,
            "solver_options": SOLVER_OPTIONS[self.solver],
            "lmi_margin": LMI_MARGIN,
            "scaling": self.scaling,
        }

    @cached_property
    def key(self) -> str:
        """Stable hash (32 hex digits) of the design inputs, the solver options and
        :data:`FORMAT_VERSION`. Parameters that do not enter the design (actuator, controller
        gains other than sigma, vehicle speed) do not change it."""
        text = json.dumps(self.inputs(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:32]


def _matrix_digest(*matrices: np.ndarray) -> str:
    """SHA-256 of the model matrices, entries written with 12 significant digits.

    Hashing the matrices rather than the vehicle parameters makes the key follow exactly what
    the design sees (a parameter that does not enter the model, like the speed, leaves it
    unchanged; a change of the model code invalidates old entries). Rounding to 12 digits makes
    the digest practically immune to last-bit differences between BLAS builds.
    """
    h = hashlib.sha256()
    for a in matrices:
        h.update(repr(a.shape).encode())
        h.update(",".join(f"{v:.12e}" for v in np.asarray(a, float).ravel()).encode())
    return h.hexdigest()


# -- argument resolution and validation -----------------------------------------------------


@overload
def _positive(name: str, value: Any, unit: str, *, optional: Literal[False]) -> float: ...


@overload
def _positive(name: str, value: Any, unit: str, *, optional: bool) -> float | None: ...


def _positive(name: str, value: Any, unit: str, *, optional: bool) -> float | None:
    """A finite float > 0, or None where that is allowed; ConfigError otherwise."""
    hint = " or None (off)" if optional else ""
    if value is None:
        if optional:
            return None
        raise ConfigError(f"{name} must be a number > 0 ({unit}), got None")
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ConfigError(f"{name} must be a number > 0 ({unit}){hint}, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise ConfigError(f"{name} must be a finite number > 0 ({unit}){hint}, got {value!r}")
    return v


def _choice(name: str, value: Any, options: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in options:
        raise ConfigError(f"{name} must be one of {', '.join(options)}, got {value!r}")
    return value


def make_request(
    config: Config,
    *,
    force_limit: float | FromConfig | None = FROM_CONFIG,
    disturbance: str | FromConfig = FROM_CONFIG,
    sigma: float | FromConfig = FROM_CONFIG,
    y_max: float | FromConfig | None = FROM_CONFIG,
    control_penalty: float | FromConfig | None = FROM_CONFIG,
    gamma_relax: float | FromConfig = FROM_CONFIG,
    solver: str = "CLARABEL",
    scaling: str = "auto",
) -> DesignRequest:
    """Resolve :data:`FROM_CONFIG` arguments from ``config``, validate everything, build the model.

    Raises
    ------
    ConfigError
        An argument has a wrong type or value (the message names it and what is allowed).
    DesignError
        The model cannot be stabilised by its actuators (no design can exist).
    """
    if not isinstance(config, Config):
        raise ConfigError(
            f"design_hinf needs a ridelab Config (e.g. load_config('sun2013')), "
            f"got {type(config).__name__}"
        )
    d = config.design
    force_limit = d.force_limit if force_limit is FROM_CONFIG else force_limit
    disturbance = d.disturbance if disturbance is FROM_CONFIG else disturbance
    sigma = config.controller.sigma if sigma is FROM_CONFIG else sigma
    y_max = config.vehicle.y_max if y_max is FROM_CONFIG else y_max
    control_penalty = d.control_penalty if control_penalty is FROM_CONFIG else control_penalty
    gamma_relax = d.gamma_relax if gamma_relax is FROM_CONFIG else gamma_relax

    sigma_v = _positive("sigma", sigma, "-, disturbance-energy level of LMI (6)", optional=False)
    y_max_v = _positive("y_max", y_max, "m, suspension-space limit", optional=True)
    force_v = _positive("force_limit", force_limit, "N, per actuator", optional=True)
    rho_v = _positive(
        "control_penalty", control_penalty, "1/N, rho in z = [C1 x; rho F]", optional=True
    )
    if isinstance(gamma_relax, bool) or not isinstance(
        gamma_relax, int | float | np.floating | np.integer
    ):
        raise ConfigError(f"gamma_relax must be a number >= 0 (-), got {gamma_relax!r}")
    if not math.isfinite(float(gamma_relax)) or gamma_relax < 0:
        raise ConfigError(
            f"gamma_relax must be a finite number >= 0 (-, 0 = off), got {gamma_relax!r}"
        )
    disturbance = _choice("disturbance", disturbance, DISTURBANCES)
    if isinstance(solver, str) and solver.upper() == "SCS":
        raise ConfigError(
            "solver SCS is not accepted: at its default tolerances it reports gamma well below "
            f"the true closed-loop norm; use one of {', '.join(SOLVERS)}"
        )
    solver = _choice("solver", solver, SOLVERS)
    scaling = _choice("scaling", scaling, SCALINGS)

    car = build_vehicle(config)
    request = DesignRequest(
        model=config.vehicle.model,
        state_labels=tuple(car.state_labels),
        Ap=_frozen(car.Ap),
        Bp=_frozen(car.Bp),
        Bw=_frozen(car.Bw),
        C1=_frozen(car.C1),
        C2=_frozen(car.C2),
        sigma=sigma_v,
        y_max=y_max_v,
        force_limit=force_v,
        disturbance=disturbance,
        control_penalty=rho_v,
        gamma_relax=float(gamma_relax),
        solver=solver,
        scaling="model" if scaling == "auto" else scaling,
    )
    check_stabilisable(request.Ap, request.Bp)
    return request


def _frozen(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def check_stabilisable(A: np.ndarray, B: np.ndarray, *, rtol: float = 1e-9) -> None:
    """Raise DesignError unless every mode with Re(lambda) >= 0 is controllable (PBH test).

    A model failing this is "unstable by design": no gain H makes A + B H Hurwitz, so the
    LMI (5) is infeasible whatever the constraints. The rank test uses the smallest singular
    value of ``[A - lambda I, B]`` relative to its largest (``rtol``: a few hundred times the
    rounding error of the SVD of these well-scaled small matrices).
    """
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if lam.real < 0:
            continue
        s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        if s[-1] <= rtol * s[0]:
            raise DesignError(
                f"the model is not stabilisable by its actuators: the mode lambda = {lam:.4g} 1/s "
                "(Re >= 0) is not controllable from Bp, so no gain H makes Ap + Bp H Hurwitz; "
                "check the vehicle parameters"
            )
