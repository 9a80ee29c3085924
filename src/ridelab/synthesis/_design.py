"""The result type of a synthesis: :class:`Design`, its JSON contract and its human summary."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

import numpy as np

from ridelab.synthesis._scaling import Scaling

__all__ = ["JSON_CONTRACT_KEYS", "Design"]

JSON_CONTRACT_KEYS = (
    "status",
    "certified",
    "gamma",
    "closed_loop_hinf",
    "max_real_eig",
    "force_limit",
    "disturbance",
    "solver",
    "solve_time_s",
    "H",
    "P",
)
"""Keys that ``ridelab design --json`` promises (issue 3, item 7); :meth:`Design.to_json_dict`
returns these and more."""

_ARRAYS = ("H", "P", "X")


def _json_float(v: float | None) -> float | None:
    """JSON has no inf/nan: they become null (the summary still shows them)."""
    if v is None or not math.isfinite(v):
        return None
    return float(v)


@dataclass(frozen=True, eq=False)
class Design:
    """A state-feedback virtual-force design ``Fa = H x`` with its certificate.

    Arrays are read-only; all quantities SI (x as in
    :attr:`ridelab.vehicles.Vehicle.state_labels`, forces in N).

    Attributes
    ----------
    H : ndarray, shape (m, 2n)
        Gain, ``Fa = H @ x`` (N per state unit).
    P : ndarray, shape (2n, 2n)
        Lyapunov matrix, ``P = X^-1``.
    X : ndarray, shape (2n, 2n)
        The LMI variable X (its unit is the state unit squared).
    gamma : float
        The LMI bound on the H-infinity norm from the disturbance to z (for the ``lumped``
        disturbance: per unit of state derivative; for ``road``: per metre of road).
    gamma_min : float
        The minimum gamma; differs from ``gamma`` only under a gamma relaxation.
    closed_loop_hinf : float
        The closed loop's H-infinity norm computed independently (``hinf_method``).
    hinf_method : str
    hinf_peak_frequency : float
        Frequency (rad/s) of the peak closed-loop gain.
    max_real_eig : float
        Largest real part of the eigenvalues of Ap + Bp H (1/s); < 0 when Hurwitz.
    status : str
        Solver status of the (last) solve.
    certified : bool
        True only when every independent check passed (see ``failures``).
    failures : tuple of str
        Reasons the design is not certified; empty when certified.
    solver : str
    solve_time_s : float
        Wall time of building and solving the LMI problem(s) (s).
    certify_time_s : float
        Wall time of the independent checks (s).
    force_limit : float or None
        Force limit per actuator (N); None: no force constraint.
    disturbance : str
        ``lumped`` or ``road``.
    sigma : float
        Disturbance-energy level of the constraints.
    y_max : float or None
        Suspension-space limit (m); None: constraints (6) off.
    control_penalty : float or None
        rho of z = [C1 x; rho F].
    gamma_relax : float
        delta of the gamma relaxation (0: off).
    scaling : Scaling
        The coordinate scaling the solve used.
    lmi_margin : float
        Margin eps of the strict LMIs (scaled units).
    lmi_residuals : Mapping[str, float]
        Largest eigenvalue of each LMI block of spec Sec. 2 at the returned point, after the
        congruence with the recorded scaling (:func:`ridelab.synthesis._certify.lmi_blocks`):
        all < 0 when certified; its magnitude is the block's margin.
    space_margins : tuple of float
        ``y_max - sqrt(sigma C2_i X C2_i')`` per suspension space (m).
    force_margins : tuple of float
        ``force_limit - sqrt(sigma H_i X H_i')`` per actuator (N).
    cond_X, cond_X_scaled : float
        Condition number of X in SI and in the scaled coordinates.
    gain_norm : float
        Spectral norm of H (SI, mixed units).
    key : str
        Hash of the design inputs (see :class:`ridelab.synthesis.DesignRequest`).
    model : str
        Vehicle model (``full``, ``half``, ``quarter``).
    state_labels : tuple of str
    from_cache : bool
        True when loaded from the disk cache rather than solved now.
    """

    H: np.ndarray
    P: np.ndarray
    X: np.ndarray
    gamma: float
    gamma_min: float
    closed_loop_hinf: float
    hinf_method: str
    hinf_peak_frequency: float
    max_real_eig: float
    status: str
    certified: bool
    failures: tuple[str, ...]
    solver: str
    solve_time_s: float
    certify_time_s: float
    force_limit: float | None
    disturbance: str
    sigma: float
    y_max: float | None
    control_penalty: float | None
    gamma_relax: float
    scaling: Scaling
    lmi_margin: float
    lmi_residuals: Mapping[str, float]
    space_margins: tuple[float, ...]
    force_margins: tuple[float, ...]
    cond_X: float
    cond_X_scaled: float
    gain_norm: float
    key: str
    model: str
    state_labels: tuple[str, ...]
    from_cache: bool = False

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "lmi_residuals", MappingProxyType(dict(self.lmi_residuals)))

    # -- derived ----------------------------------------------------------------------
    @property
    def h_max(self) -> float:
        """Largest |H_ij| (SI)."""
        return float(np.max(np.abs(self.H)))

    @property
    def conservatism(self) -> float:
        """gamma / closed_loop_hinf: how far the LMI bound is above the achieved norm."""
        if self.closed_loop_hinf > 0 and math.isfinite(self.closed_loop_hinf):
            return self.gamma / self.closed_loop_hinf
        return float("nan")

    @property
    def n_states(self) -> int:
        return self.H.shape[1]

    @property
    def n_actuators(self) -> int:
        return self.H.shape[0]

    # -- output -----------------------------------------------------------------------
    def to_json_dict(self) -> dict[str, Any]:
        """Plain-data form: the CLI contract keys (:data:`JSON_CONTRACT_KEYS`) first, then the
        full certificate and the inputs. H and P are nested lists; inf/nan become null."""
        out: dict[str, Any] = {
            "status": self.status,
            "certified": bool(self.certified),
            "gamma": _json_float(self.gamma),
            "closed_loop_hinf": _json_float(self.closed_loop_hinf),
            "max_real_eig": _json_float(self.max_real_eig),
            "force_limit": self.force_limit,
            "disturbance": self.disturbance,
            "solver": self.solver,
            "solve_time_s": float(self.solve_time_s),
            "H": self.H.tolist(),
            "P": self.P.tolist(),
        }
        out.update(
            {
                "key": self.key,
                "model": self.model,
                "state_labels": list(self.state_labels),
                "gamma_min": _json_float(self.gamma_min),
                "conservatism": _json_float(self.conservatism),
                "hinf_method": self.hinf_method,
                "hinf_peak_frequency": _json_float(self.hinf_peak_frequency),
                "failures": list(self.failures),
                "certify_time_s": float(self.certify_time_s),
                "sigma": self.sigma,
                "y_max": self.y_max,
                "control_penalty": self.control_penalty,
                "gamma_relax": self.gamma_relax,
                "scaling": self.scaling.to_dict(),
                "lmi_margin": self.lmi_margin,
                "lmi_residuals": {k: _json_float(v) for k, v in self.lmi_residuals.items()},
                "space_margins": [_json_float(v) for v in self.space_margins],
                "force_margins": [_json_float(v) for v in self.force_margins],
                "h_max": _json_float(self.h_max),
                "cond_X": _json_float(self.cond_X),
                "cond_X_scaled": _json_float(self.cond_X_scaled),
                "gain_norm": _json_float(self.gain_norm),
                "from_cache": self.from_cache,
            }
        )
        return out

    def summary(self) -> str:
        """A short human summary (what ``ridelab design`` prints without ``--json``)."""
        verdict = "CERTIFIED" if self.certified else "NOT CERTIFIED"
        force = "none" if self.force_limit is None else f"{self.force_limit:g} N"
        y_max = "off" if self.y_max is None else f"{self.y_max:g} m"
        worst = max(self.lmi_residuals.values()) if self.lmi_residuals else float("nan")
        relaxed = (
            f"   (gamma_min {self.gamma_min:.6g}, relaxed by {self.gamma_relax:g})"
            if self.gamma_relax > 0
            else ""
        )
        cached = " (loaded from cache)" if self.from_cache else ""
        rows = [
            ("gamma (LMI bound)", f"{self.gamma:.6g}{relaxed}"),
            (
                "closed-loop H-inf norm",
                f"{self.closed_loop_hinf:.6g}   (independent: Hamiltonian bisection, "
                f"peak at {self.hinf_peak_frequency:.3g} rad/s)",
            ),
            ("gamma / norm", f"{self.conservatism:.3g}   (conservatism of the LMI bound)"),
            ("|H|max", f"{self.h_max:.4g}   (SI; spectral norm {self.gain_norm:.4g})"),
            ("cond(X)", f"{self.cond_X:.3g}   (scaled: {self.cond_X_scaled:.3g})"),
            ("max Re eig(Ap + Bp H)", f"{self.max_real_eig:.4g} 1/s"),
            (
                "suspension-space margin",
                _margin_text(self.space_margins, "m", self.y_max, f"y_max {y_max}"),
            ),
            (
                "force margin",
                _margin_text(self.force_margins, "N", self.force_limit, f"force_limit {force}"),
            ),
            (
                "worst LMI residual",
                f"{worst:.3g}   (largest eigenvalue of all blocks; must be < 0)",
            ),
            ("solver", f"{self.solver}, status {self.status}, {self.solve_time_s:.3f} s{cached}"),
            ("scaling", f"{self.scaling.name}; key {self.key}"),
        ]
        lines = [
            f"H-infinity virtual-force design: {self.model} car, {self.disturbance} disturbance "
            f"-- {verdict}"
        ]
        lines += [f"  {label:<25} {value}" for label, value in rows]
        lines += [f"  failed: {reason}" for reason in self.failures]
        return "\n".join(lines)

    # -- storage (used by the cache; no pickle) --------------------------------------------
    def _storage(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """(arrays, JSON-able metadata) that :meth:`_from_storage` inverts exactly."""
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        meta: dict[str, Any] = {}
        for f in fields(self):
            if f.name in _ARRAYS or f.name == "from_cache":
                continue
            v = getattr(self, f.name)
            if isinstance(v, Scaling):
                v = v.to_dict()
            elif isinstance(v, Mapping):
                v = {k: _encode(x) for k, x in v.items()}
            elif isinstance(v, tuple):
                v = [_encode(x) for x in v]
            else:
                v = _encode(v)
            meta[f.name] = v
        return arrays, meta

    @classmethod
    def _from_storage(cls, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> Design:
        kwargs: dict[str, Any] = {name: np.asarray(arrays[name], dtype=float) for name in _ARRAYS}
        for f in fields(cls):
            if f.name in _ARRAYS or f.name == "from_cache":
                continue
            v = meta[f.name]
            if f.name == "scaling":
                v = Scaling.from_dict(v)
            elif f.name == "lmi_residuals":
                v = {str(k): _decode(x) for k, x in v.items()}
            elif f.name in ("failures", "state_labels"):
                v = tuple(str(x) for x in v)
            elif f.name in ("space_margins", "force_margins"):
                v = tuple(_decode(x) for x in v)
            else:
                v = _decode(v)
            kwargs[f.name] = v
        return cls(**kwargs, from_cache=True)


def _encode(v: Any) -> Any:
    """Floats that JSON cannot hold exactly (inf, nan) as strings; everything else as is."""
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)  # 'inf', '-inf', 'nan'
    return v


def _decode(v: Any) -> Any:
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        return float(v)
    return v


def _margin_text(values: tuple[float, ...], unit: str, limit: float | None, label: str) -> str:
    """``min <margin> <unit> (<label>)``; "active" when the optimum sits on the limit (the
    margin is then just the LMI margin's share, ~1e-6 of the limit)."""
    if not values:
        return f"-   ({label})"
    active = ", active" if limit is not None and min(values) <= 1e-4 * limit else ""
    return f"min {min(values):.4g} {unit}   ({label}{active})"
