"""A sampled law (``step`` at a ``rate``) as both integration paths call it: found on a
controller (:func:`sampled_law_of`: itself, or a force loop's virtual law), reset, stepped
and recorded through the user-code boundary (:func:`user_reset`, :func:`user_step`,
:func:`user_record`), its ``compiled_step`` checked before a driver calls it, and the run's
seeded streams and sensor-noise draws."""

from __future__ import annotations

from typing import Any

import numpy as np

from ridelab.controllers import Controller, ForceLoopLaw, SampledCapable, SampledLaw, law_of
from ridelab.controllers._user import (
    call_user,
    is_builtin,
    real_array,
    short_repr,
    user_force,
    user_pair,
)
from ridelab.errors import ControllerError
from ridelab.roads import Road
from ridelab.sensors import RoadPreview, SensorSet
from ridelab.vehicles import Vehicle

__all__ = [
    "preview_of",
    "preview_table",
    "sample_noise",
    "sampled_law_of",
    "user_record",
    "user_reset",
    "user_step",
]


def sampled_law_of(controller: Controller) -> SampledCapable | None:
    """The sampled law of a controller (itself, or a force loop's virtual law), or None."""
    offer = law_of(controller)
    law = offer.virtual if isinstance(offer, ForceLoopLaw) else offer
    return law.law if isinstance(law, SampledLaw) else None


def _rngs(seed: int | None) -> tuple[np.random.Generator, np.random.Generator]:
    """(controller stream, sensor-noise stream) of a run, both from ``seed``."""
    children = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(children[0]), np.random.default_rng(children[1])


def preview_of(law: SampledCapable) -> RoadPreview | None:
    """A sampled law's road-preview sensor (its ``preview`` attribute), or None."""
    pv = getattr(law, "preview", None)
    if pv is not None and not isinstance(pv, RoadPreview):
        raise ControllerError(
            f"controller {getattr(law, 'name', type(law).__name__)!r}: preview must be a "
            f"ridelab.sensors.RoadPreview or None, got {type(pv).__name__}"
        )
    return pv


def preview_table(
    law: SampledCapable, plant: Vehicle, road: Road, t_samples: np.ndarray, seed: int | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
    """The road-preview signals of every sample, as both integration paths read them:
    ``(R, rows, cols)`` with signal e of sample n ``R[n + rows[e], cols[e]]``
    (:meth:`ridelab.sensors.RoadPreview.readout`; no signals without a preview sensor),
    and the run facts they add. The preview's noise is the run's third seeded stream
    (after the controller's and the sensors'), so adding a preview changes neither of
    theirs."""
    pv = preview_of(law)
    n = len(t_samples)
    if pv is None:
        none = np.zeros(0, dtype=np.int64)
        return np.zeros((max(n, 1), 0)), none, none, {}
    pv.check(plant)  # a sample beyond the sensor's range is refused, never cut
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2]) if pv.std else None
    cover = getattr(road, "t_end", None)  # a sampled road's span; analytic roads: none
    R, rows, cols = pv.readout(plant, road, t_samples, rng, None if cover is None else float(cover))
    t_end = float(t_samples[-1]) if n else 0.0
    facts = {
        "preview": pv.describe(),
        "preview_beyond_road_s": pv.beyond(None if cover is None else float(cover), t_end),
    }
    return R, rows, cols, facts


def preview_row(R: np.ndarray, rows: np.ndarray, cols: np.ndarray, n: int) -> np.ndarray:
    """The preview signals of sample ``n`` from :func:`preview_table`'s readout."""
    return R[n + rows, cols]


class _PyStep:
    """Adapts ``step(t, y, state) -> (u, state)`` to the in-place form of the driver; the
    first ``record.size`` entries of the state (its ``state_names``) are copied to
    ``record`` for the output."""

    def __init__(self, ctrl: SampledCapable, state: np.ndarray, record: np.ndarray) -> None:
        self.ctrl, self.state, self.record = ctrl, state, record

    def __call__(self, t: float, y: np.ndarray, _st: np.ndarray, u: np.ndarray) -> None:
        new_u, self.state = user_step(self.ctrl, t, y.copy(), self.state, u.shape)
        if self.record.size:
            self.record[:] = user_record(self.ctrl, t, self.state, self.record.size)
        u[:] = new_u


def user_step(
    law: SampledCapable, t: float, y: np.ndarray, state: Any, shape: tuple[int, ...]
) -> tuple[np.ndarray, Any]:
    """``law.step(t, y, state)`` through the user-code boundary: any failure, or a result
    that is not ``(finite real force of shape, state)``, is one ControllerError."""
    name = getattr(law, "name", type(law).__name__)
    call = f"step(t={t:.6g} s, y, state)"
    if is_builtin(law):
        out = law.step(t, y, state)
    else:
        out = call_user(name, call, law.step, t, y, state)
    u, new_state = user_pair(name, call, out)
    return user_force(name, call, u, shape), new_state


def user_record(law: SampledCapable, t: float, state: Any, n: int) -> np.ndarray:
    """The first ``n`` entries of a sampled law's state (its ``state_names`` columns)."""
    name = getattr(law, "name", type(law).__name__)
    arr = real_array(state)
    flat = arr.reshape(-1) if arr is not None else np.zeros(0)
    if flat.size < n:
        raise ControllerError(
            f"controller {name!r}: step(t={t:.6g} s, y, state) returned a state that is not "
            f"an array of at least {n} real numbers (its state_names need them), got "
            f"{type(state).__name__}"
        )
    return flat[:n]


def _state_array(law: SampledCapable, state: Any) -> np.ndarray:
    """A compiled law's initial state from ``reset``: a real float vector."""
    arr = real_array(state)
    if arr is None:
        raise ControllerError(
            f"controller {law.name!r}: reset(rng) returned {type(state).__name__} "
            f"{short_repr(state)}; a compiled law's state must be an array of real numbers"
        )
    return arr.reshape(-1)


def _check_compiled_step(law: SampledCapable, fn: Any, state: np.ndarray, p: int, m: int) -> None:
    """Compile and call ``compiled_step`` once, on copies, with the driver's argument types
    (float, y (p,), state, u (m,)), so a function that is not numba-compiled or has another
    signature is one ControllerError here, not a numba TypingError from inside the driver."""
    sig = "compiled_step(t: float, y: float64[:], state: float64[:], u: float64[:]) -> None"
    if not hasattr(fn, "py_func") or not callable(getattr(fn, "compile", None)):
        raise ControllerError(
            f"controller {law.name!r}: compiled_step must be a numba @njit function with "
            f"the signature {sig}, got {type(fn).__name__} {getattr(fn, '__name__', '')!r}"
        )
    try:
        fn(0.0, np.zeros(p), state.copy(), np.zeros(m))
    except Exception as exc:
        first = " ".join(str(exc).split())[:200]
        raise ControllerError(
            f"controller {law.name!r}: compiled_step does not run as {sig}: "
            f"{type(exc).__name__}: {first}"
        ) from exc


def user_reset(law: SampledCapable, rng: np.random.Generator) -> Any:
    """``law.reset(rng)`` through the user-code boundary."""
    if is_builtin(law):
        return law.reset(rng)
    return call_user(getattr(law, "name", type(law).__name__), "reset(rng)", law.reset, rng)


def sample_noise(
    law: SampledCapable, sensors: SensorSet, n_samples: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(std, bias, standard-normal draws (n_samples, p)) of a sampled law's sensors."""
    std, bias, _ = law.noise.resolve(sensors.names)
    draws = (
        rng.standard_normal((n_samples, sensors.size))
        if np.any(std > 0)
        else np.zeros((n_samples, sensors.size))
    )
    return std, bias, draws
