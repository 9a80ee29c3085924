"""A design request: the validated, resolved inputs of one H-infinity design, and its key.

Everything a design depends on is gathered here once — the model matrices and the
:class:`DesignOptions` (constraint levels, disturbance and performance channels, solver and
scaling) — so that the solve, the certification and the cache all read the same thing, and
the cache key is a hash of exactly these inputs (spec Sec. 2; issue 3).

:class:`DesignOptions` is the one place a design option is declared: its field (with the
config key it defaults to), its check in :meth:`DesignOptions.resolve`, and from there it
reaches :func:`~ridelab.synthesis.design_hinf`, :func:`~ridelab.synthesis.load_or_design`,
the request, its key and the cache, and ``Design.options``.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import Any, Final, Literal, overload

import numpy as np

from ridelab.config import Config, VehicleParams
from ridelab.errors import ConfigError, DesignError, InvariantError
from ridelab.synthesis._views import View
from ridelab.vehicles import build_vehicle

__all__ = [
    "DISTURBANCES",
    "FORMAT_VERSION",
    "FROM_CONFIG",
    "LMI_MARGIN",
    "SCALINGS",
    "SOLVERS",
    "SOLVER_OPTIONS",
    "DesignOptions",
    "DesignRequest",
    "FromConfig",
    "make_request",
    "model_mismatch",
]

FORMAT_VERSION: Final = 2
"""Version of the design formulation and of the cache format; part of every key. Bump it when
the LMIs, margins, certification rules or stored fields change, so stale cache entries miss.

2: an entry holds the design's solution and certificate as their own records (the composed
:class:`~ridelab.synthesis.Design`). Entries of version 1 have other keys, so they are never
read: each design is solved again on first use and cached under its new key (the old files
stay until ``DesignCache().clear()``)."""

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
"""Coordinate scalings of the solve; ``auto`` = ``model``."""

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


@dataclass(frozen=True)
class DesignOptions:
    """The choices of one design beyond the car: what :func:`~ridelab.synthesis.design_hinf`
    and :func:`~ridelab.synthesis.load_or_design` take as keywords, as one object.

    A field left at :data:`FROM_CONFIG` takes the config key named below (and in the field's
    ``metadata["config"]``) when the options are resolved against a config (:meth:`resolve`);
    an explicit ``None`` switches a constraint off. Units SI.

    Attributes
    ----------
    force_limit : float or None
        Actuator-force limit per actuator (N); ``design.force_limit``. None switches the force
        LMIs off (the paper's ill-posed problem unless a control penalty bounds the gain).
    disturbance : {"lumped", "road"}
        ``design.disturbance``.
    sigma : float
        Disturbance-energy level sigma of the constraint LMIs (6) and the force LMI (-);
        ``controller.sigma``.
    y_max : float or None
        Suspension-space limit (m); ``vehicle.y_max``. None switches the constraints (6) off.
    control_penalty : float or None
        rho in z = [C1 x; rho F] (m/N); ``design.control_penalty``.
    gamma_relax : float
        delta >= 0 of the gamma relaxation (0 = off); ``design.gamma_relax``.
    solver : str
        ``"CLARABEL"``.
    scaling : {"auto", "model", "balance", "none"}
        Coordinates of the solve; resolved, ``auto`` is ``model``.

    Examples
    --------
    >>> DesignOptions().replace(force_limit=1500.0).force_limit
    1500.0
    """

    force_limit: float | FromConfig | None = field(
        default=FROM_CONFIG, metadata={"config": "design.force_limit"}
    )
    disturbance: str | FromConfig = field(
        default=FROM_CONFIG, metadata={"config": "design.disturbance"}
    )
    sigma: float | FromConfig = field(default=FROM_CONFIG, metadata={"config": "controller.sigma"})
    y_max: float | FromConfig | None = field(
        default=FROM_CONFIG, metadata={"config": "vehicle.y_max"}
    )
    control_penalty: float | FromConfig | None = field(
        default=FROM_CONFIG, metadata={"config": "design.control_penalty"}
    )
    gamma_relax: float | FromConfig = field(
        default=FROM_CONFIG, metadata={"config": "design.gamma_relax"}
    )
    solver: str = "CLARABEL"
    scaling: str = "auto"

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names, in declaration order."""
        return tuple(f.name for f in fields(cls))

    def replace(self, **changes: Any) -> DesignOptions:
        """A copy with ``changes`` (option names as keywords); an unknown name is a
        ConfigError naming the options, so a misspelt keyword is never ignored."""
        unknown = sorted(set(changes) - set(self.names()))
        if unknown:
            raise ConfigError(
                f"unknown design option {unknown[0]!r}; the options are {', '.join(self.names())}"
            )
        return replace(self, **changes) if changes else self

    @classmethod
    def make(cls, options: DesignOptions | None, changes: Mapping[str, Any]) -> DesignOptions:
        """``options`` (default: all from the config) with keyword ``changes`` applied."""
        if options is not None and not isinstance(options, DesignOptions):
            raise ConfigError(f"options must be a DesignOptions, got {type(options).__name__}")
        return (options or cls()).replace(**changes)

    def resolve(self, config: Config) -> DesignOptions:
        """Every option taken from ``config`` where it is :data:`FROM_CONFIG`, and checked.

        Raises
        ------
        ConfigError
            A wrong type or value (the message names the option and what is allowed).
        """
        values = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is FROM_CONFIG:
                section, _, name = f.metadata["config"].partition(".")
                v = getattr(getattr(config, section), name)
            values[f.name] = v
        sigma = _positive(
            "sigma", values["sigma"], "-, disturbance-energy level of LMI (6)", optional=False
        )
        y_max = _positive("y_max", values["y_max"], "m, suspension-space limit", optional=True)
        force = _positive("force_limit", values["force_limit"], "N, per actuator", optional=True)
        rho = _positive(
            "control_penalty",
            values["control_penalty"],
            "1/N, rho in z = [C1 x; rho F]",
            optional=True,
        )
        gamma_relax = values["gamma_relax"]
        if isinstance(gamma_relax, bool) or not isinstance(
            gamma_relax, int | float | np.floating | np.integer
        ):
            raise ConfigError(f"gamma_relax must be a number >= 0 (-), got {gamma_relax!r}")
        if not math.isfinite(float(gamma_relax)) or gamma_relax < 0:
            raise ConfigError(
                f"gamma_relax must be a finite number >= 0 (-, 0 = off), got {gamma_relax!r}"
            )
        disturbance = _choice("disturbance", values["disturbance"], DISTURBANCES)
        solver = values["solver"]
        if isinstance(solver, str) and solver.upper() == "SCS":
            raise ConfigError(
                "solver SCS is not accepted: at its default tolerances it reports gamma well "
                f"below the true closed-loop norm; use one of {', '.join(SOLVERS)}"
            )
        solver = _choice("solver", solver, SOLVERS)
        scaling = _choice("scaling", values["scaling"], SCALINGS)
        return DesignOptions(
            force_limit=force,
            disturbance=disturbance,
            sigma=sigma,
            y_max=y_max,
            control_penalty=rho,
            gamma_relax=float(gamma_relax),
            solver=solver,
            scaling="model" if scaling == "auto" else scaling,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data of resolved options (what the key hashes and the cache records)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        if any(v is FROM_CONFIG for v in out.values()):
            raise InvariantError("to_dict() is for resolved options (DesignOptions.resolve)")
        return out


@dataclass(frozen=True, eq=False)
class DesignRequest:
    """What one design asks for: the model matrices and the resolved options, SI units.

    Attributes
    ----------
    model : str
        Vehicle model name (``full``, ``half``, ``quarter``).
    state_labels : tuple of str
        Labels of the 2n states.
    Ap, Bp, Bw, C1, C2 : ndarray
        Plant (2n x 2n), actuator input (2n x m, N), road input (2n x m, m), controlled output
        (p x 2n), suspension spaces (m x 2n), as built by :func:`ridelab.vehicles.build_vehicle`.
    options : DesignOptions
        Resolved (:meth:`DesignOptions.resolve`): no :data:`FROM_CONFIG` left, ``scaling``
        not ``auto``.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.synthesis import load_or_design
    >>> req = load_or_design(load_config("sun2013")).request
    >>> req.model, req.n_states, req.n_inputs, req.Ap.shape
    ('full', 14, 4, (14, 14))
    >>> req.force_limit, req.disturbance, req.projected_from        # N
    (2000.0, 'lumped', None)
    """

    model: str
    state_labels: tuple[str, ...]
    Ap: np.ndarray
    Bp: np.ndarray
    Bw: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    options: DesignOptions
    projected_from: str | None = None
    """Key of the full-car design this request's design is the pitch-plane projection of
    (``design.source = "full-car"``); None for a design solved for this model itself."""
    vehicle: VehicleParams | None = field(default=None, repr=False)
    """The vehicle parameters the model matrices were built from (a record, not part of the
    key: the matrices are), so that a design used for another car can name what differs
    (:func:`model_mismatch`); None where unknown."""

    # The resolved options, typed, as the solve and the checks read them.
    force_limit = View[float | None]("options")
    disturbance = View[str]("options")
    sigma = View[float]("options")
    y_max = View[float | None]("options")
    control_penalty = View[float | None]("options")
    gamma_relax = View[float]("options")
    solver = View[str]("options")
    scaling = View[str]("options")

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

    @property
    def lmi_margin(self) -> float:
        """Margin eps of the strict LMIs (scaled units): :data:`LMI_MARGIN`."""
        return LMI_MARGIN

    # -- identity -----------------------------------------------------------------------
    def inputs(self) -> dict[str, Any]:
        """The design inputs as plain data (what the key hashes, minus the matrices): every
        option, the solver's settings, the LMI margin and the format version."""
        return {
            "format_version": FORMAT_VERSION,
            "model": self.model,
            "model_digest": _matrix_digest(self.Ap, self.Bp, self.Bw, self.C1, self.C2),
            **self.options.to_dict(),
            "solver_options": SOLVER_OPTIONS[self.solver],
            "lmi_margin": self.lmi_margin,
            # a projected design is another design of the same model: its own key
            **({"projected_from": self.projected_from} if self.projected_from else {}),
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
    config: Config, options: DesignOptions | None = None, **changes: Any
) -> DesignRequest:
    """The request of a design of ``config``'s car with ``options`` (default: all from the
    config) and keyword ``changes`` of them (:class:`DesignOptions` names), resolved and
    checked, with the model built.

    Raises
    ------
    ConfigError
        An option has a wrong type or value, or is not an option (the message names it and
        what is allowed).
    DesignError
        The model cannot be stabilised by its actuators (no design can exist).
    """
    if not isinstance(config, Config):
        raise ConfigError(
            f"design_hinf needs a ridelab Config (e.g. load_config('sun2013')), "
            f"got {type(config).__name__}"
        )
    resolved = DesignOptions.make(options, changes).resolve(config)
    request = _model_request(config, resolved)
    check_stabilisable(request.Ap, request.Bp)
    return request


def _model_request(
    config: Config, options: DesignOptions, projected_from: str | None = None
) -> DesignRequest:
    """The request of ``config``'s car with resolved ``options``: the model built, no check."""
    car = build_vehicle(config)
    return DesignRequest(
        model=config.vehicle.model,
        state_labels=tuple(car.state_labels),
        Ap=_frozen(car.Ap),
        Bp=_frozen(car.Bp),
        Bw=_frozen(car.Bw),
        C1=_frozen(car.C1),
        C2=_frozen(car.C2),
        options=options,
        projected_from=projected_from,
        vehicle=config.vehicle,
    )


_MODEL_MATRICES: Final = ("Ap", "Bp", "Bw", "C1", "C2")
_MAX_LISTED: Final = 4
"""At most this many differing parameters are named in a mismatch message."""


def model_mismatch(request: DesignRequest, config: Config) -> tuple[str, dict[str, Any]] | None:
    """Whether ``request`` (a design's) was made for the model ``config`` builds.

    The request ``config``'s car would make with ``request``'s own options (and projection)
    is formed; if its key is ``request``'s, the model is the same (the key hashes the model
    matrices: parameters that do not enter the model, like the speed, do not count) and None
    is returned. Otherwise ``(what differs, overrides)``: the differing vehicle parameters,
    each with the design's value and ``config``'s (or, where the request does not record its
    vehicle, the names of the differing model matrices), and ``config``'s values of those
    parameters as dotted overrides (empty when unknown), for a message.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> req = make_request(load_config("sun2013-quarter"))
    >>> model_mismatch(req, load_config("sun2013-quarter", {"vehicle.V": 10.0})) is None
    True
    >>> model_mismatch(req, load_config("sun2013-quarter", {"vehicle.M": 400.0}))
    ("vehicle.M = 300 in the design's model, 400 in config", {'vehicle.M': 400.0})
    """
    if not isinstance(request, DesignRequest):
        raise InvariantError(f"model_mismatch needs a DesignRequest, got {type(request)}")
    mine = _model_request(config, request.options, request.projected_from)
    if mine.key == request.key:
        return None
    if request.vehicle is not None and mine.vehicle is not None:
        ours, theirs = request.vehicle, mine.vehicle
        names = [f.name for f in fields(ours) if getattr(ours, f.name) != getattr(theirs, f.name)]
        if "model" in names:  # another kind of car: its per-corner lists differ anyway
            names = ["model"]
        if names:
            said = [
                f"vehicle.{n} = {_shown(getattr(ours, n))} in the design's model, "
                f"{_shown(getattr(theirs, n))} in config"
                for n in names[:_MAX_LISTED]
            ]
            if len(names) > _MAX_LISTED:
                said.append(f"and {len(names) - _MAX_LISTED} more")
            # another kind of car is no plant override of the design's model
            overrides = (
                {}
                if names == ["model"]
                else {f"vehicle.{n}": _plain(getattr(theirs, n)) for n in names}
            )
            return "; ".join(said), overrides
    differ = [
        name
        for name in _MODEL_MATRICES
        if _matrix_digest(getattr(request, name)) != _matrix_digest(getattr(mine, name))
    ]
    if request.model != mine.model:
        what = f"the design is a {request.model} car's, config a {mine.model} car's"
    elif differ:
        what = f"its model matrices {', '.join(differ)} differ from config's"
    else:
        what = "its design inputs differ from config's"
    return what, {}


def _shown(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.12g}"
    if isinstance(value, tuple):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    return "none" if value is None else str(value)


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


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
