"""Linear-quadratic control with road preview (``lq-preview``), and the sampled model it and
the MPC baselines predict with.

**The model.** The car ``x' = Ap x + Bp F + Bw w`` is written in its deviation from the
static equilibrium on the current road, ``x~ = x + G w`` with ``G = Ap^-1 Bw``
(``x_eq(w) = -G w``; the coordinates :func:`~ridelab.controllers.kalman_gain` uses):
``x~' = Ap x~ + Bp F + G w'``. The road enters by its velocity, so a road that stays where
the preview last saw it costs nothing, and the road beyond the preview window, unknown, is
predicted by its expectation for a road of white velocity (ISO 8608's ``n^-2``): it stays
where it was last seen. Sampled every ``T = 1 / rate`` under zero-order hold of the force
and with the road linear between preview samples (so ``w'`` is constant over a sample),
the model is exact: ``x~_{k+1} = Ad x~_k + Bd F_k + Ed d_k`` with the road increment
``d_k = w_{k+1} - w_k`` (m, per wheel), ``Ad = e^{Ap T}``, ``Bd = int_0^T e^{Ap s} ds Bp``,
``Ed = int_0^T e^{Ap s} ds G / T`` (one matrix exponential, Van Loan's block form).

**The cost** is ``lqr``'s (:func:`~ridelab.controllers.lqr_cost`, the weights of
``[lqr]``) on the deviation: body accelerations, suspension travel from static over
``y_max``, dynamic tyre load over the static load, and force. Its integral over a sample
under the held force is the exact quadratic form ``[x~; F]' [[Qd, Nd], [Nd', Rd]] [x~; F]``
(Van Loan, 1978), the road's motion inside the sample left out of the cost.

**The law** minimises the sampled cost over an infinite horizon with the road increments
``d_k .. d_{k+N-1}`` known (the preview of ``N + 1`` heights per wheel, ``N T`` s ahead)
and the later ones at their expectation 0. Dynamic programming gives the value
``x'P x + 2 x's_k + c`` with ``P`` the discrete Riccati solution, ``K = (Rd + Bd'P Bd)^-1
(Bd'P Ad + Nd')``, and ``s_k = Ac'(P Ed d_k + s_{k+1})`` with ``Ac = Ad - Bd K`` (the cross
term cancels: ``Nd - K'Rd + Ac'P Bd = Nd + Ad'P Bd - K'(Rd + Bd'P Bd) = 0``), so

    F_k = -K x~_k - sum_{j=0}^{N-1} Kd_j d_{k+j},   Kd_j = (Rd + Bd'P Bd)^-1 Bd' (Ac')^j P Ed.

Written on what the car measures, ``x~_k = x_k + G w_k`` and ``d_{k+j} = w_{k+j+1} -
w_{k+j}``, it is one static gain on ``[x; previewed heights]``
(:func:`lq_preview_gain`), run as a compiled sampled law (:class:`SampledLinear`). Without
preview (``[preview] horizon = 0``) it is ``F_k = -K x_k``: the sampled-data LQR of
``lqr``'s weights, which tends to ``lqr`` as the rate grows.

Tomizuka (1976), "Optimum linear preview control with application to vehicle suspension
-- revisited", ASME J. Dyn. Syst. Meas. Control 98(3); Hac (1992), "Optimal linear preview
control of active vehicle suspension", Vehicle System Dynamics 21(3); Van Loan (1978),
"Computing integrals involving the matrix exponential", IEEE TAC 23(3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from ridelab.config import Config
from ridelab.config._schema import LQRParams
from ridelab.controllers._baselines import lqr_cost
from ridelab.controllers._gain_step import gain_step
from ridelab.controllers._sampled import SampledController
from ridelab.errors import ConfigError
from ridelab.sensors import RoadPreview
from ridelab.vehicles import Vehicle, build_vehicle

__all__ = [
    "PreviewModel",
    "SampledLinear",
    "lq_preview",
    "lq_preview_gain",
    "preview_gains",
    "preview_model",
    "preview_sensor",
]


@dataclass(frozen=True, eq=False)
class PreviewModel:
    """The sampled deviation model and cost of a car (see the module docstring).

    Attributes
    ----------
    T : sample period (s).
    Ad, Bd, Ed : ``x~_{k+1} = Ad x~_k + Bd F_k + Ed d_k`` (d: road increments, m).
    G : ``x~ = x + G w`` (``Ap^-1 Bw``).
    Qd, Rd, Nd : the sampled cost ``x~'Qd x~ + 2 x~'Nd F + F'Rd F``.
    K, P : the sampled-data LQR gain (``F = -K x~``) and the discrete Riccati solution.
    """

    T: float
    Ad: np.ndarray
    Bd: np.ndarray
    Ed: np.ndarray
    G: np.ndarray
    Qd: np.ndarray
    Rd: np.ndarray
    Nd: np.ndarray
    K: np.ndarray
    P: np.ndarray


def preview_model(vehicle: Vehicle, params: LQRParams, rate: float) -> PreviewModel:
    """The sampled model and ``lqr``-weighted cost of ``vehicle`` at ``rate`` (Hz).

    Raises
    ------
    ConfigError
        If the rate is not positive or the discrete Riccati equation has no stabilising
        solution for these weights.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> car = build_vehicle(load_config("sun2013-quarter"))
    >>> mdl = preview_model(car, load_config("sun2013-quarter").lqr, rate=200.0)
    >>> rho = np.max(abs(np.linalg.eigvals(mdl.Ad - mdl.Bd @ mdl.K)))   # spectral radius
    >>> mdl.Ad.shape, mdl.Ed.shape, bool(rho < 1)
    ((4, 4), (4, 1), True)
    """
    if not (np.isfinite(rate) and rate > 0):
        raise ConfigError(f"the preview model's rate must be > 0 Hz, got {rate!r}")
    T = 1.0 / float(rate)
    A, B = vehicle.Ap, vehicle.Bp
    G = np.linalg.solve(A, vehicle.Bw)
    n, m = A.shape[0], B.shape[1]
    Cz, Dz = lqr_cost(vehicle, params)
    # exp of [[A, B, G/T], [0, 0, 0], [0, 0, 0]] T: Ad, the held force's and the road ramp's
    # responses over one sample
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n], M[:n, n : n + m], M[:n, n + m :] = A, B, G / T
    E = scipy.linalg.expm(M * T)
    Ad, Bd, Ed = E[:n, :n], E[:n, n : n + m], E[:n, n + m :]
    # the cost over a sample (Van Loan): F = [[A, B], [0, 0]] on xi = [x; u]
    Fm = np.zeros((n + m, n + m))
    Fm[:n, :n], Fm[:n, n:] = A, B
    Wc = np.hstack([Cz, Dz]).T @ np.hstack([Cz, Dz])
    V = np.zeros((2 * (n + m), 2 * (n + m)))
    V[: n + m, : n + m], V[: n + m, n + m :], V[n + m :, n + m :] = -Fm.T, Wc, Fm
    EV = scipy.linalg.expm(V * T)
    Wd = EV[n + m :, n + m :].T @ EV[: n + m, n + m :]
    Wd = 0.5 * (Wd + Wd.T)
    Qd, Nd, Rd = Wd[:n, :n], Wd[:n, n:], Wd[n:, n:]
    try:
        P = scipy.linalg.solve_discrete_are(Ad, Bd, Qd, Rd, s=Nd)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(
            f"lq-preview: the discrete Riccati equation failed ({exc}); check [lqr] and the rate"
        ) from None
    K = np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T @ P @ Ad + Nd.T)
    if not np.all(np.isfinite(K)) or np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))) >= 1.0:
        raise ConfigError("lq-preview: the Riccati solution does not stabilise the sampled car")
    return PreviewModel(T, Ad, Bd, Ed, G, Qd, Rd, Nd, K, P)


def preview_gains(model: PreviewModel, n: int) -> np.ndarray:
    """The feedforward gains ``Kd_j`` (n, m, m) on the previewed road increments
    ``d_{k+j}``, j = 0 .. n-1 (see the module docstring)."""
    Ac = model.Ad - model.Bd @ model.K
    Minv_Bt = np.linalg.solve(model.Rd + model.Bd.T @ model.P @ model.Bd, model.Bd.T)
    out = np.empty((n, model.Bd.shape[1], model.Bd.shape[1]))
    v = model.P @ model.Ed
    for j in range(n):
        out[j] = Minv_Bt @ v
        v = Ac.T @ v
    return out


def lq_preview_gain(model: PreviewModel, n: int) -> np.ndarray:
    """The law ``F = D [x; previewed heights]`` (m, 2n_dof + m (n + 1)): the heights of
    corner c at ``0, T, .., n T`` ahead (a :class:`RoadPreview` window's order: corner by
    corner), ``x`` the car state. ``n = 0``: ``D = -K`` on ``x`` alone (no preview)."""
    K = model.K
    m = K.shape[0]
    if n == 0:
        return -K.copy()
    Kd = preview_gains(model, n)  # (n, m, m): output, wheel
    Dw = np.zeros((m, m, n + 1))  # output, wheel, sample
    Dw[:, :, 0] -= K @ model.G  # -K x~ = -K x - K G w_0
    for j in range(n):  # -Kd_j (w_{j+1} - w_j)
        Dw[:, :, j + 1] -= Kd[j]
        Dw[:, :, j] += Kd[j]
    return np.hstack([-K, Dw.reshape(m, m * (n + 1))])


class SampledLinear(SampledController):
    """A static linear sampled law ``F_k = D y_k``, inside the compiled loop.

    ``y`` is the ``sensors`` then, with a ``preview``, its road-preview signals; ``D`` is
    ``(n_corners, len(y))``. The gain travels in the law's state vector (read, never
    written), so one compiled function serves every gain, and the engine runs it on a
    driver compiled once into numba's cache.

    Parameters
    ----------
    D
        The gain (N per unit of each signal).
    rate, sensors, delay, noise, name, preview
        As for :class:`~ridelab.controllers.SampledController`.

    Examples
    --------
    >>> law = SampledLinear([[-2500.0]], rate=500.0, sensors=["zc1_dot"])
    >>> law.step(0.0, np.array([0.1]), law.reset(None))[0]        # N
    array([-250.])
    """

    compiled_step = gain_step

    def __init__(
        self,
        D: Any,
        *,
        rate: float,
        sensors: tuple[str, ...] | list[str],
        delay: float = 0.0,
        noise: Any = None,
        name: str = "sampled-linear",
        preview: RoadPreview | None = None,
    ) -> None:
        try:
            gain = np.array(D, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(
                f"SampledLinear: D must be a matrix of numbers, got {D!r:.60}"
            ) from None
        if gain.ndim != 2 or not np.all(np.isfinite(gain)):
            raise ConfigError(
                f"SampledLinear: D must be a finite 2-D matrix, got shape {gain.shape}"
            )
        super().__init__(rate, sensors, gain.shape[0], delay=delay, noise=noise, name=name,
                         preview=preview)  # fmt: skip
        gain.setflags(write=False)
        self.D = gain

    @property
    def gain(self) -> np.ndarray:
        """The gain ``D``: what the engine's stability check reads of a static sampled law."""
        return self.D

    def reset(self, rng: np.random.Generator | None) -> np.ndarray:
        return self.D.ravel().copy()

    def step(self, t: float, y: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y = np.asarray(y, dtype=float)
        if y.shape != (self.D.shape[1],):
            raise ConfigError(
                f"{self.name}: y has {y.size} signals, the gain reads {self.D.shape[1]}"
            )
        return self.D @ y, state

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "gain_shape": list(self.D.shape)}


def preview_sensor(config: Config, rate: float) -> RoadPreview | None:
    """The road preview of ``[preview]``: heights every ``1 / rate`` s up to ``horizon``
    ahead of each wheel (None for ``horizon = 0``), with its noise, bias and range, checked
    against ``config``'s car (a sample beyond the range is refused)."""
    p = config.preview
    if p.horizon == 0:
        return None
    try:
        pv = RoadPreview.window(p.horizon, 1.0 / rate, std=p.std, bias=p.bias, range=p.range)
        pv.check(build_vehicle(config))
    except ConfigError as exc:
        raise ConfigError(f"[preview]: {exc}; a shorter preview.horizon or a longer "
                          "preview.range") from None  # fmt: skip
    return pv


def lq_preview(config: Config, *, design: Any = None, use_cache: bool = True) -> SampledLinear:
    """``lq-preview``: the LQ-optimal sampled law with road preview (module docstring) at
    ``[preview] rate``, on ``[lqr]``'s weights and the full state ``"x"`` (privileged, as
    ``lqr``'s) plus the road ahead of each wheel over ``[preview] horizon``.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> law = lq_preview(load_config("sun2013-quarter"))
    >>> law.rate, len(law.preview.times), law.D.shape        # Hz, heights per wheel, (m, p)
    (200.0, 41, (1, 45))
    """
    car = build_vehicle(config)
    rate = config.preview.rate
    pv = preview_sensor(config, rate)
    model = preview_model(car, config.lqr, rate)
    n = 0 if pv is None else len(pv.times) - 1
    D = lq_preview_gain(model, n)
    return SampledLinear(D, rate=rate, sensors=["x"], name="lq-preview", preview=pv)
