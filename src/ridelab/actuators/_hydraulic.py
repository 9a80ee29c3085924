"""Electrohydraulic actuator (paper eqs. 1-2) and an ideal force source.

Force dynamics of actuator i (spec Sec. 1)::

    f_i' = theta1 (-Ctp f_i - A^2 dy_i' + eta_i) + d_i
    eta_i = A kv x_v sqrt(Ps - sgn(x_v) f_i / A)

When ``Ps - sgn(x_v) f/A <= 0`` the valve can pass no flow in the commanded direction: the
flow is 0 there (never the root of a negative number) and the event is reported.

The scalar ``*_scalar`` functions are compiled with numba and are the ones the fast engine
inlines; the array methods of :class:`ElectroHydraulic` are the readable reference used by the
scipy path and by tests. Both are tested against each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ridelab.config import ActuatorParams, Config

__all__ = [
    "ElectroHydraulic",
    "IdealForce",
    "build_actuator",
    "disturbance",
    "hydraulic_natural_frequency",
]

G_MIN_REL = 1e-9
"""Pressure margin (relative to Ps) below which the valve command (eq. 12) is saturated."""


@njit(cache=True)
def valve_flow_scalar(u: float, f: float, A: float, kv: float, Ps: float) -> tuple[float, bool]:
    """eta = A kv u sqrt(Ps - sgn(u) f/A) and whether the pressure drop was <= 0 (no flow).

    Parameters
    ----------
    u
        Spool opening (m).
    f
        Actuator force (N).
    A
        Ram area (m^2).
    kv
        Valve constant (m^3/(s m sqrt(Pa))).
    Ps
        Supply pressure (Pa).

    Examples
    --------
    >>> eta, no_flow = valve_flow_scalar(1e-3, 0.0, 0.006, 1e-4, 5e6)
    >>> round(eta, 10), no_flow
    (1.3416e-06, False)
    >>> valve_flow_scalar(1e-3, 4e4, 0.006, 1e-4, 5e6)     # f/A > Ps: no flow
    (0.0, True)
    """
    if u == 0.0:
        return 0.0, False
    g = Ps - f / A if u > 0.0 else Ps + f / A
    if g <= 0.0:
        return 0.0, True
    return A * kv * u * math.sqrt(g), False


@njit(cache=True)
def valve_command_scalar(
    eta: float, f: float, A: float, kv: float, Ps: float, xv_max: float
) -> tuple[float, bool]:
    """Spool opening u that delivers eta (eq. 12), clipped to |u| <= xv_max (inf = no limit).

    Where the pressure drop in the direction of ``eta`` is (nearly) gone no opening delivers
    it; the command then goes to the travel limit in that direction (or to the opening that
    would deliver eta at a drop of 1e-9 Ps when there is no limit) and is flagged.

    Parameters
    ----------
    eta
        Valve term to deliver, ``A Q`` (m^5/s).
    f
        Actuator force (N).
    A
        Ram area (m^2).
    kv
        Valve constant (m^3/(s m sqrt(Pa))).
    Ps
        Supply pressure (Pa).
    xv_max
        Spool travel limit (m); ``math.inf`` for none.

    Examples
    --------
    The inverse of :func:`valve_flow_scalar`:

    >>> eta, _ = valve_flow_scalar(1e-3, 500.0, 0.006, 1e-4, 5e6)
    >>> u, saturated = valve_command_scalar(eta, 500.0, 0.006, 1e-4, 5e6, math.inf)
    >>> round(u, 12), saturated      # m
    (0.001, False)
    """
    if eta == 0.0:
        return 0.0, False
    g = Ps - f / A if eta > 0.0 else Ps + f / A
    saturated = g <= G_MIN_REL * Ps
    if saturated:
        g = G_MIN_REL * Ps
    u = eta / (A * kv * math.sqrt(g))
    if u > xv_max:
        u = xv_max
    elif u < -xv_max:
        u = -xv_max
    return u, saturated


@njit(cache=True)
def disturbance_scalar(t: float, d_amp: float) -> float:
    """d(t) = d_amp (-1)^round(t), rounding halves up (switches at t = 0.5, 1.5, ...).

    Parameters
    ----------
    t
        Time (s).
    d_amp
        Amplitude (N/s).

    Examples
    --------
    >>> disturbance_scalar(0.4, 1.0), disturbance_scalar(0.5, 1.0)
    (1.0, -1.0)
    """
    k = math.floor(t + 0.5)
    return d_amp if k % 2 == 0 else -d_amp


@njit(cache=True)
def disturbance_mean_scalar(t0: float, t1: float, d_amp: float) -> float:
    """Mean of d over [t0, t1] (N/s), exact across the sign switches at k + 1/2.

    Parameters
    ----------
    t0, t1
        The interval (s).
    d_amp
        Amplitude (N/s).

    Examples
    --------
    >>> disturbance_mean_scalar(0.0, 1.0, 1.0)      # +1 for 0.5 s, then -1 for 0.5 s
    0.0
    >>> disturbance_mean_scalar(0.25, 0.75, 2.0)
    0.0
    >>> disturbance_mean_scalar(0.0, 0.5, 2.0)
    2.0
    """
    if t1 <= t0:
        return disturbance_scalar(t0, d_amp)
    total = 0.0
    a = t0
    while a < t1:
        b = min(t1, math.floor(a + 0.5) + 0.5)  # next switch after a, or the end
        if b <= a:  # a sits exactly on a switch
            b = min(t1, a + 1.0)
        total += disturbance_scalar(0.5 * (a + b), d_amp) * (b - a)
        a = b
    return total / (t1 - t0)


def disturbance(t: np.ndarray | float, d_amp: float) -> np.ndarray:
    """Vectorised :func:`disturbance_scalar` (N/s) at times ``t`` (s), any shape.

    Parameters
    ----------
    t
        Times (s), any shape.
    d_amp
        Amplitude (N/s).

    Examples
    --------
    >>> disturbance(np.array([0.0, 0.6, 1.6]), 1.0).tolist()
    [1.0, -1.0, 1.0]
    """
    k = np.floor(np.asarray(t, dtype=float) + 0.5)
    return np.where(np.mod(k, 2.0) == 0.0, d_amp, -d_amp)


@dataclass(frozen=True)
class ElectroHydraulic:
    """The electrohydraulic actuator of one corner (all corners share parameters).

    Parameters
    ----------
    params
        Ram area A (m^2), leakage Ctp (m^5/(N s)), supply Ps (Pa), mu, true theta1 = alpha
        (N/m^5), disturbance amplitude d_amp (N/s), optional spool limit and lag.

    Examples
    --------
    >>> from ridelab.config import ActuatorParams
    >>> act = ElectroHydraulic(ActuatorParams())
    >>> eta, no_flow = act.flow(np.array([1e-3, -1e-3]), np.array([0.0, 0.0]))   # m, N
    >>> (eta / act.params.A).round(6).tolist(), no_flow.tolist()       # flow Q, m³/s
    ([0.000226, -0.000226], [False, False])
    >>> act.valve_command(eta, np.zeros(2))[0].round(6).tolist()       # back to u, m
    [0.001, -0.001]
    """

    params: ActuatorParams

    @property
    def is_ideal(self) -> bool:
        return False

    @property
    def kv(self) -> float:
        return self.params.kv

    @property
    def xv_limit(self) -> float:
        """Spool travel limit (m); inf when there is none."""
        return math.inf if self.params.xv_max is None else self.params.xv_max

    def flow(self, u: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Valve term eta = A Q (m^5/s; Q the valve flow, m^3/s) for opening u (m) at force f (N).

        Returns ``(eta, no_flow)`` where ``no_flow`` marks entries whose pressure drop
        ``Ps - sgn(u) f/A`` is <= 0 (flow forced to 0).
        """
        p = self.params
        u = np.asarray(u, dtype=float)
        f = np.asarray(f, dtype=float)
        g = p.Ps - np.sign(u) * f / p.A
        no_flow = (g <= 0.0) & (u != 0.0)
        eta = p.A * self.kv * u * np.sqrt(np.where(no_flow, 0.0, np.maximum(g, 0.0)))
        return eta, no_flow

    def valve_command(self, eta: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Opening u (m) that delivers eta at force f (paper eq. 12); ``(u, saturated)``."""
        p = self.params
        eta = np.asarray(eta, dtype=float)
        f = np.asarray(f, dtype=float)
        g = p.Ps - np.sign(eta) * f / p.A
        saturated = (g <= G_MIN_REL * p.Ps) & (eta != 0.0)
        g = np.maximum(g, G_MIN_REL * p.Ps)
        u = np.clip(eta / (p.A * self.kv * np.sqrt(g)), -self.xv_limit, self.xv_limit)
        return u, saturated

    def force_rate(
        self,
        f: np.ndarray,
        u: np.ndarray,
        deflection_rate: np.ndarray,
        d: np.ndarray | float = 0.0,
    ) -> np.ndarray:
        """f' (N/s) of eq. (1) for force f (N), opening u (m), suspension rate dy' (m/s)."""
        p = self.params
        u = np.clip(np.asarray(u, dtype=float), -self.xv_limit, self.xv_limit)
        eta, _ = self.flow(u, f)
        return p.alpha * (-p.Ctp * np.asarray(f) - p.A**2 * np.asarray(deflection_rate) + eta) + d


@dataclass(frozen=True)
class IdealForce:
    """An ideal force source: the commanded force is applied at once.

    Parameters
    ----------
    params
        The actuator section (only ``kind`` matters to an ideal source).

    Examples
    --------
    >>> from ridelab.config import ActuatorParams
    >>> IdealForce(ActuatorParams(kind="ideal")).is_ideal
    True
    """

    params: ActuatorParams

    @property
    def is_ideal(self) -> bool:
        return True


def build_actuator(config: Config | ActuatorParams) -> ElectroHydraulic | IdealForce:
    """The actuator model of a config (``actuator.kind``).

    Parameters
    ----------
    config
        A :class:`~ridelab.config.Config` or its :class:`~ridelab.config.ActuatorParams`.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> cfg = load_config("sun2013")
    >>> type(build_actuator(cfg)).__name__
    'ElectroHydraulic'
    >>> type(build_actuator(load_config("sun2013", {"actuator.kind": "ideal"}))).__name__
    'IdealForce'
    """
    params = config.actuator if isinstance(config, Config) else config
    return IdealForce(params) if params.kind == "ideal" else ElectroHydraulic(params)


def hydraulic_natural_frequency(A: float, M: float, beta_e: float, Vt: float) -> float:
    """Open-loop hydraulic natural frequency (Hz): sqrt((4 beta_e / Vt) A^2 / M) / (2 pi).

    Parameters
    ----------
    A
        Ram area (m^2).
    M
        Moving mass (kg).
    beta_e
        Effective bulk modulus (Pa).
    Vt
        Total actuator volume (m^3).

    Examples
    --------
    >>> round(hydraulic_natural_frequency(0.006, 1200.0, 700e6, 1.2e-3), 1)
    42.1
    """
    return math.sqrt(4.0 * beta_e / Vt * A**2 / M) / (2.0 * math.pi)
