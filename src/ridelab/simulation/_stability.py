"""Is the linearised closed loop of a run stable? Eigenvalues of the same matrix the engine
integrates (:func:`~ridelab.controllers._linear_loop.linear_loop`, which the engine's
:func:`~ridelab.simulation._linear.closed_loop` extends), and what to blame when not."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab.controllers import (
    Controller,
    ForceLoopLaw,
    LinearLaw,
    SampledLaw,
    fast_refusal,
    law_of,
)
from ridelab.controllers._linear_loop import LinearLoop, linear_loop
from ridelab.vehicles import Vehicle

__all__ = [
    "Stability",
    "loop_stability",
    "most_responsible",
    "sampled_gain_stability",
    "stability_of",
    "state_labels",
]

STABILITY_RTOL = 1e-9
"""A mode counts as unstable when its real part exceeds this fraction of the spectral
radius (a pure integrator of a controller sits at 0 up to rounding)."""


@dataclass(frozen=True)
class Stability:
    """The linearised loop's verdict.

    Attributes
    ----------
    assessed : False where there is no linear loop to assess (a sampled law without a
        static gain, a force loop over a sampled law, a bare law).
    stable : None when not assessed.
    max_real : largest real part of the eigenvalues (1/s).
    frequency_hz : |imag| / 2 pi of that mode (Hz).
    states : the three states that dominate that mode (largest eigenvector entries).
    theta_hat : estimate at which a force loop was linearised (N/m^5), else None.
    reason : why it was not assessed.
    """

    assessed: bool
    stable: bool | None
    max_real: float = float("nan")
    frequency_hz: float = float("nan")
    states: tuple[str, ...] = ()
    theta_hat: float | None = None
    reason: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {
            "assessed": self.assessed, "stable": self.stable, "max_real": self.max_real,
            "frequency_hz": self.frequency_hz, "states": list(self.states),
            "theta_hat": self.theta_hat, "reason": self.reason,
        }  # fmt: skip

    def describe(self) -> str:
        if not self.assessed:
            return f"not assessed ({self.reason})"
        mode = f"max Re eig {self.max_real:+.4g} 1/s at {self.frequency_hz:.3g} Hz"
        return f"{'stable' if self.stable else 'UNSTABLE'}: {mode} ({', '.join(self.states)})"


def state_labels(car: Vehicle, loop: LinearLoop) -> list[str]:
    """Names of ``s = [x; f; xc; l; x_v]``."""
    labels = list(car.state_labels)
    labels += [f"f{i + 1}" for i in range(loop.n_f)]
    labels += [f"xc{i + 1}" for i in range(loop.n_c)]
    labels += [f"lag{i + 1}" for i in range(loop.n_l)]
    labels += [f"xv{i + 1}" for i in range(loop.n_v)]
    return labels


def _scales(car: Vehicle, loop: LinearLoop) -> np.ndarray:
    """Typical magnitudes of the states (m, rad: 1e-2; their rates 1e-1; forces 1e3 N;
    spool 1e-3 m; controller and lag states 1), so 'dominant' does not mean 'largest unit'."""
    n = car.n_dof
    return np.concatenate([np.full(n, 1e-2), np.full(n, 1e-1), np.full(loop.n_f, 1e3),
                           np.ones(loop.n_c + loop.n_l), np.full(loop.n_v, 1e-3)])  # fmt: skip


_EIG: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}


def eigen(L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.linalg.eig(L)``, memoised on the matrix (the one memo of a loop's spectrum: the
    stability verdict and the fast engine's step limit, ``_bounds._loop_limit``, are cheap
    to derive from it, so neither keeps a memo of its own)."""
    key = L.tobytes() + np.int64(L.shape[0]).tobytes()
    hit = _EIG.get(key)
    if hit is None:
        if len(_EIG) >= 64:
            _EIG.pop(next(iter(_EIG)))
        hit = _EIG[key] = np.linalg.eig(L)
    return hit


def _eig_summary(L: np.ndarray, scale: np.ndarray) -> tuple[float, float, tuple[int, ...]]:
    w, V = eigen(L)
    k = int(np.argmax(w.real))
    vec = np.abs(V[:, k]) / scale
    top = tuple(int(i) for i in np.argsort(vec)[::-1][:3])
    return float(w[k].real), float(abs(w[k].imag)) / (2 * np.pi), top


def loop_stability(
    car: Vehicle, actuator: Any, controller: Controller, theta_hat: float | None = None
) -> Stability:
    """Stability of the closed loop linearised at ``theta_hat`` (force loops; default the
    controller's initial estimate), or ``assessed=False`` with the reason."""
    offer = law_of(controller)
    if isinstance(offer, SampledLaw) and getattr(offer.law, "gain", None) is not None:
        return sampled_gain_stability(car, offer.law)
    if fast_refusal(controller) is not None or not isinstance(offer, LinearLaw | ForceLoopLaw):
        return Stability(False, None, reason=f"{offer.label} law: no continuous linear loop")
    th = None
    if isinstance(offer, ForceLoopLaw):
        if not isinstance(offer.virtual, LinearLaw):
            return Stability(False, None, reason="sampled virtual law: no continuous loop")
        th = float(offer.loop.gains.theta0 if theta_hat is None else theta_hat)
    loop = linear_loop(car, actuator, controller, th if th is not None else 0.0)
    return stability_of(car, loop, th)


def stability_of(car: Vehicle, loop: LinearLoop, theta_hat: float | None) -> Stability:
    """The verdict on ``loop`` (the continuous loop of a linear law or of a force loop over
    one, linearised at ``theta_hat``), from the eigenvalues of its ``L``."""
    th = theta_hat
    max_real, freq, top = _eig_summary(loop.L, _scales(car, loop))
    radius = float(np.max(np.abs(np.linalg.eigvals(loop.L)))) if max_real > 0 else 1.0
    stable = not (max_real > STABILITY_RTOL * max(1.0, radius))
    labels = state_labels(car, loop)
    return Stability(True, stable, max_real, freq, tuple(labels[i] for i in top), th)


def sampled_gain_stability(car: Vehicle, law: Any) -> Stability:
    """The stability of a static sampled gain ``u_k = D y_k`` (a law with a ``gain``
    matrix: :class:`~ridelab.controllers.SampledLinear`, e.g. ``lq-preview``) on ``car``,
    exactly: the discrete loop at the sample instants, the force held, applied ``delay``
    after its sample, the sensors read before the new command (an accelerometer sees the
    force held from the previous sample), the preview exogenous. On ``z_k = [x_k;
    u_{k-1}]``:

        x_{k+1} = Phi x_k + Ga u_{k-1} + Gb u_k,   u_k = Dy (Cx x_k + DF u_{k-1}),

    with ``Phi = e^{Ap T}``, ``Gb = int_0^{T-d} e^{Ap s} ds Bp`` and ``Ga = e^{Ap (T-d)}
    int_0^d e^{Ap s} ds Bp``. The verdict is on its spectral radius; ``max_real`` is the
    continuous equivalent ``ln |lambda| / T``. Not assessed where a sensor lags (its state
    is the sensor model's) or the law has no gain."""
    from ridelab.sensors import sensor_set

    gain = getattr(law, "gain", None)
    if not isinstance(gain, np.ndarray) or gain.ndim != 2:
        return Stability(False, None, reason="sampled law: no linear gain to assess")
    sens = sensor_set(car, law.sensors)
    _, _, tau = law.noise.resolve(sens.names)
    if np.any(tau > 0):
        return Stability(False, None, reason="sampled law with lagged sensors: not assessed")
    Dy = np.ascontiguousarray(gain[:, : sens.size])  # the preview's columns: exogenous
    key = (Dy.tobytes(), Dy.shape, tuple(law.sensors), float(law.period), float(law.delay))
    return _sampled_gain_verdict(car, key)


@functools.lru_cache(maxsize=128)
def _sampled_gain_verdict(car: Vehicle, key: tuple) -> Stability:
    """:func:`sampled_gain_stability` for one (car, gain, sensors, period, delay): a run of
    the same law on the same car asks again (three matrix exponentials, ~6 ms)."""
    import scipy.linalg

    from ridelab.sensors import sensor_set

    raw, shape, sensors, T, d = key
    Dy = np.frombuffer(raw).reshape(shape)
    sens = sensor_set(car, sensors)
    A, B = car.Ap, car.Bp
    n, m = B.shape

    def held(t: float) -> tuple[np.ndarray, np.ndarray]:
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = A, B
        E = scipy.linalg.expm(M * t)
        return E[:n, :n], E[:n, n:]  # e^{A t}, int_0^t e^{A s} ds B

    Phi, _ = held(T)
    _, Gd = held(d)
    Erest, Gb = held(T - d)
    Ga = Erest @ Gd
    Kx, Ku = Dy @ sens.Cx, Dy @ sens.DF
    Z = np.block([[Phi + Gb @ Kx, Ga + Gb @ Ku], [Kx, Ku]])
    w, V = np.linalg.eig(Z)
    k = int(np.argmax(np.abs(w)))
    rho = float(abs(w[k]))
    max_real = math.log(rho) / T if rho > 0 else -math.inf
    freq = abs(float(np.angle(w[k]))) / (2 * math.pi * T)
    scale = np.concatenate([np.full(car.n_dof, 1e-2), np.full(car.n_dof, 1e-1), np.full(m, 1e3)])
    top = np.argsort(np.abs(V[:, k]) / scale)[::-1][:3]
    labels = [*car.state_labels, *(f"u{i + 1}_held" for i in range(m))]
    stable = rho < 1.0 - STABILITY_RTOL
    return Stability(True, stable, max_real, freq, tuple(labels[i] for i in top))


def most_responsible(design_cfg: Any, plant_cfg: Any, controller: Controller) -> str | None:
    """The plant parameter (of those that differ from the design model) whose design value
    restores stability best, described in one phrase; None if the plant is the design."""
    from ridelab.actuators import build_actuator
    from ridelab.config import apply_overrides, config_to_dict
    from ridelab.vehicles import build_vehicle

    d, p = config_to_dict(design_cfg), config_to_dict(plant_cfg)
    best: tuple[float, str] | None = None
    hydraulic = law_of(controller).hydraulic
    for section in ("vehicle", "actuator"):
        for key, pv in p[section].items():
            dv = d[section][key]
            if pv == dv:
                continue
            dotted = f"{section}.{key}"
            try:
                trial = apply_overrides(plant_cfg, {dotted: dv})
            except Exception:  # a value that only fits with others: not a single culprit
                continue
            act = build_actuator(trial) if hydraulic else None
            st = loop_stability(build_vehicle(trial), act, controller)
            if st.assessed and (best is None or st.max_real < best[0]):
                best = (st.max_real, f"{dotted} (plant {pv} vs design {dv}; with the design's "
                        f"value max Re eig {st.max_real:+.3g} 1/s)")  # fmt: skip
    return None if best is None else best[1]
