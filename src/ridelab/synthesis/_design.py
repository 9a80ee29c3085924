"""The result type of a synthesis: :class:`Design`, its JSON contract and its human summary.

A design is three records: its :class:`~ridelab.synthesis._request.DesignRequest` (what was
asked: the model matrices and the resolved :class:`~ridelab.synthesis.DesignOptions`), its
:class:`Solution` (what the solver found) and its
:class:`~ridelab.synthesis._certify.Certificate` (the independent checks). The attributes
people read (``design.H``, ``design.gamma``, ``design.certified``, ``design.force_limit``
...) are read-only views of those parts; nothing is stored twice.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab.synthesis._certify import Certificate
from ridelab.synthesis._request import DesignOptions, DesignRequest
from ridelab.synthesis._scaling import Scaling
from ridelab.synthesis._views import View

__all__ = ["JSON_CONTRACT_KEYS", "Design", "Solution"]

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


def _json_float(v: float | None) -> float | None:
    """JSON has no inf/nan: they become null (the summary still shows them)."""
    if v is None or not math.isfinite(v):
        return None
    return float(v)


@dataclass(frozen=True, eq=False)
class Solution:
    """What the solver found, in SI (x as in :attr:`ridelab.vehicles.Vehicle.state_labels`,
    forces in N). Arrays are read-only.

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
    status : str
        Solver status of the (last) solve.
    solve_time_s : float
        Wall time of building and solving the LMI problem(s) (s).
    iterations : int
        Interior-point iterations of all solves.
    scaling : Scaling
        The coordinate scaling the solve used.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.synthesis import load_or_design
    >>> design = load_or_design(load_config("sun2013"))
    >>> sol = design.solution
    >>> sol.status, sol.H.shape, sol.P.shape, sol.H.flags.writeable
    ('optimal', (4, 14), (14, 14), False)
    """

    H: np.ndarray
    P: np.ndarray
    X: np.ndarray
    gamma: float
    gamma_min: float
    status: str
    solve_time_s: float
    iterations: int
    scaling: Scaling

    ARRAYS = ("H", "P", "X")

    def __post_init__(self) -> None:
        for name in self.ARRAYS:
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)


@dataclass(frozen=True, eq=False)
class Design:
    """A state-feedback virtual-force design ``Fa = H x``: its request, its solution and
    its certificate.

    Made by :func:`~ridelab.synthesis.design_hinf` / :func:`~ridelab.synthesis.load_or_design`
    from one :class:`~ridelab.synthesis.DesignOptions`. All quantities SI.

    Attributes
    ----------
    request : DesignRequest
        What was asked: the model matrices and the resolved options (``design.options``).
    solution : Solution
        What the solver found.
    certificate : Certificate
        The independent checks; the design is ``certified`` when none failed.
    from_cache : bool
        True when loaded from the disk cache rather than solved now.

    The flat attributes are views of the parts:

    * of the request: ``key`` (hash of the design inputs), ``model``, ``state_labels``,
      ``lmi_margin`` and the options ``force_limit`` (N or None), ``disturbance``, ``sigma``,
      ``y_max`` (m or None), ``control_penalty``, ``gamma_relax``, ``solver``;
    * of the solution: ``H``, ``P``, ``X``, ``gamma``, ``gamma_min``, ``status``,
      ``solve_time_s``, ``scaling``;
    * of the certificate: ``certified``, ``failures``, ``closed_loop_hinf`` (computed
      independently, ``hinf_method``), ``hinf_peak_frequency`` (rad/s), ``max_real_eig``
      (of Ap + Bp H, 1/s), ``lmi_residuals`` (largest eigenvalue of each congruence-scaled
      LMI block: all < 0 when certified), ``space_margins`` (m), ``force_margins`` (N),
      ``cond_X``, ``cond_X_scaled``, ``gain_norm`` and ``certify_time_s`` (its ``time_s``).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.synthesis import load_or_design
    >>> design = load_or_design(load_config("sun2013"))
    >>> design.certified, design.model, design.n_actuators, design.n_states
    (True, 'full', 4, 14)
    >>> design.H is design.solution.H, design.force_limit     # views of the parts; N
    (True, 2000.0)
    >>> bool(design.closed_loop_hinf <= design.gamma)        # the LMI bound holds
    True
    """

    request: DesignRequest
    solution: Solution
    certificate: Certificate
    from_cache: bool = False

    # -- views of the request: what was asked ----------------------------------------------
    options = View[DesignOptions]("request")
    key = View[str]("request")
    model = View[str]("request")
    state_labels = View[tuple[str, ...]]("request")
    lmi_margin = View[float]("request")
    force_limit = View[float | None]("request")
    disturbance = View[str]("request")
    sigma = View[float]("request")
    y_max = View[float | None]("request")
    control_penalty = View[float | None]("request")
    gamma_relax = View[float]("request")
    solver = View[str]("request")
    # -- of the solution: what was found ---------------------------------------------------
    H = View[np.ndarray]("solution")
    P = View[np.ndarray]("solution")
    X = View[np.ndarray]("solution")
    gamma = View[float]("solution")
    gamma_min = View[float]("solution")
    status = View[str]("solution")
    solve_time_s = View[float]("solution")
    scaling = View[Scaling]("solution")
    # -- of the certificate: the independent checks ----------------------------------------
    certified = View[bool]("certificate")
    failures = View[tuple[str, ...]]("certificate")
    closed_loop_hinf = View[float]("certificate")
    hinf_method = View[str]("certificate")
    hinf_peak_frequency = View[float]("certificate")
    max_real_eig = View[float]("certificate")
    lmi_residuals = View[Mapping[str, float]]("certificate")
    space_margins = View[tuple[float, ...]]("certificate")
    force_margins = View[tuple[float, ...]]("certificate")
    cond_X = View[float]("certificate")
    cond_X_scaled = View[float]("certificate")
    gain_norm = View[float]("certificate")
    certify_time_s = View[float]("certificate", "time_s")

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


def _margin_text(values: tuple[float, ...], unit: str, limit: float | None, label: str) -> str:
    """``min <margin> <unit> (<label>)``; "active" when the optimum sits on the limit (the
    margin is then just the LMI margin's share, ~1e-6 of the limit)."""
    if not values:
        return f"-   ({label})"
    active = ", active" if limit is not None and min(values) <= 1e-4 * limit else ""
    return f"min {min(values):.4g} {unit}   ({label}{active})"
