"""The scipy reference path's sampler: a sampled law (the controller itself, or a force
loop's virtual law) measured, stepped and held at its sample instants (:class:`Sampler`),
with its lagged sensors' states and their derivative. Without a sampled law it holds zeros
and does nothing."""

from __future__ import annotations

from typing import Any, cast

import numpy as np

from ridelab.controllers import SampledCapable
from ridelab.errors import InvariantError
from ridelab.roads import Road
from ridelab.sensors import SensorSet, sensor_set
from ridelab.simulation._sampled_law import (
    _rngs,
    preview_row,
    preview_table,
    sample_noise,
    user_record,
    user_reset,
    user_step,
)
from ridelab.simulation._scipy_events import sample_instants
from ridelab.vehicles import PlantElements, Vehicle

__all__ = ["Sampler"]


class Sampler:
    """A sampled law ``law`` (or None) on ``plant``: its sensors (``sens``, None without a
    law) and the lagged ones among them (``lagged``, their time constants ``tau``), the
    output it holds (``hv`` (m,), zeros until its first sample) and the one a delay keeps
    pending until it applies. :meth:`start` draws the run's noise and resets the law;
    :meth:`at_edge` applies and samples at a segment's start."""

    def __init__(
        self, plant: Vehicle, law: SampledCapable | None, road: Road, pe: PlantElements
    ) -> None:
        self.law, self.road, self.pe, self.m = law, road, pe, plant.n_corners
        self.plant = plant
        self.preview: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.preview_facts: dict[str, Any] = {}
        self.sens: SensorSet | None
        if law is not None:
            self.sens = sensor_set(plant, law.sensors)
            _, _, self.tau = law.noise.resolve(self.sens.names)
            self.lagged = np.nonzero(self.tau > 0)[0]
        else:
            self.sens, self.lagged = None, np.zeros(0, dtype=int)
        self.n_l = len(self.lagged)
        self.n_rec = len(law.state_names) if law is not None else 0
        self.hv = np.zeros(self.m)
        self.pending: np.ndarray | None = None
        self.samples: dict[float, int] = {}  # sample instant -> sample index
        self.applies: set[float] = set()  # where a delayed output applies

    def _sensors(self) -> SensorSet:
        if self.sens is None:
            raise InvariantError("sens is not None")
        return self.sens

    def settled_lags(self, x0: np.ndarray, F0: np.ndarray) -> np.ndarray:
        """The lagged sensors' initial states: settled on their signal at t = 0."""
        w0 = self.road(0.0)
        p0 = self.pe.residual(x0, w0) if self.pe.active else None
        return self._sensors().measure(x0, F0, w0, p0)[self.lagged]

    def lag_rate(
        self,
        x: np.ndarray,
        force: np.ndarray,
        w: np.ndarray,
        p: np.ndarray | None,
        lags: np.ndarray,
    ) -> np.ndarray:
        """The lagged sensors' states' derivative: first-order lags on their true signal."""
        if self.sens is None:
            raise InvariantError("lagged sensors are a sampled law's")
        y_true = self.sens.measure(x, force, w, p)
        return (y_true[self.lagged] - lags) / self.tau[self.lagged]

    def start(self, t_end: float, seed: int | None) -> set[float]:
        """Draw the run's sensor noise from ``seed``, reset the law and return its sample
        and application instants before ``t_end`` (none without a law)."""
        law = self.law
        if law is None:
            return set()
        sens = self._sensors()
        T, delay = law.period, law.delay
        n_samp = int(np.floor(t_end / T * (1 + 1e-12))) + 1
        ctrl_rng, noise_rng = _rngs(seed)
        self.std, self.bias, self.noise = sample_noise(law, sens, n_samp, noise_rng)
        self.state: Any = user_reset(law, ctrl_rng)
        self.samples, self.applies = sample_instants(n_samp, T, delay, t_end)
        R, rows, cols, self.preview_facts = preview_table(
            law, self.plant, self.road, np.arange(n_samp) * T, seed
        )
        self.preview = (R, rows, cols) if len(rows) else None
        return set(self.samples) | self.applies

    def at_edge(self, t: float, x: np.ndarray, f: np.ndarray | None, lags: np.ndarray) -> None:
        """At a segment's start ``t``: apply a pending output whose delay ends here, then,
        at a sample instant, measure (``x``; the hydraulic forces ``f``, or None where the
        held output is the force; the lagged sensors' states ``lags``), step the law and
        hold (or, with a delay, keep pending) its output."""
        key = round(t, 12)
        if key in self.applies and self.pending is not None:
            self.hv, self.pending = self.pending, None
        if self.law is not None and key in self.samples:
            F = self.hv if f is None else f
            self._sample(self.law, t, self.samples[key], x, F, lags)

    def _sample(
        self,
        law: SampledCapable,
        t: float,
        n: int,
        x: np.ndarray,
        F: np.ndarray,
        lags: np.ndarray,
    ) -> None:
        """Measure, step the law through the user-code boundary and hold its output."""
        sens = self._sensors()
        w_a = self.road(t)
        meas = sens.measure(x, F, w_a, self.pe.residual(x, w_a) if self.pe.active else None)
        if self.n_l:
            meas[self.lagged] = lags
        meas = meas + self.bias + self.std * self.noise[n]
        if self.preview is not None:
            meas = np.concatenate([meas, preview_row(*self.preview, n)])
        u_new, self.state = user_step(law, t, meas, self.state, (self.m,))
        if law.delay > 0:
            self.pending = u_new
        else:
            self.hv = u_new

    def record(self, t: float) -> np.ndarray:
        """The law's recorded state (its ``state_names`` columns) after the last sample."""
        return user_record(cast(SampledCapable, self.law), t, self.state, self.n_rec)
