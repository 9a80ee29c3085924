"""The fast runner of a sampled law, alone or as the virtual force of a force loop: the
driver (``drive_sampled``, or ``drive_sampled_py`` for a Python ``step``) measures, calls
the law at each sample, holds its output (with the computation delay) and advances the
linear or force-loop kernel in between."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ridelab.controllers import SampledCapable
from ridelab.controllers._gain_step import gain_step
from ridelab.controllers._user import short_repr
from ridelab.errors import ControllerError, InvariantError, SimulationError
from ridelab.sensors import sensor_set
from ridelab.simulation import _kernel as K
from ridelab.simulation._fast_force_loop import law_record
from ridelab.simulation._linear import closed_loop, discretise
from ridelab.simulation._plant_elements import _element_args
from ridelab.simulation._raw import FastStart, Raw
from ridelab.simulation._sampled_law import (
    _check_compiled_step,
    _PyStep,
    _rngs,
    _state_array,
    preview_table,
    sample_noise,
    user_reset,
)

__all__ = ["fast_sampled"]


def _event_steps(what: str, value: float, h: float) -> int:
    n = value / h
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise SimulationError(
            f"the {what} ({value:g} s) must be a whole number of steps of {h:g} s"
        )
    return round(n)


def fast_sampled(start: FastStart, law: SampledCapable) -> Raw:
    """A sampled law (alone, or as the virtual force of a force loop) on the fast engine."""
    plant, actuator, controller = start.plant, start.actuator, start.controller
    loop, disc, s0, theta = start.loop, start.disc, start.s0, start.theta
    W, Wd, t_out = start.W, start.Wd, start.t_out
    n_steps, sub, h, seed = start.n_steps, start.sub, start.h, start.seed
    facts = dict(start.facts)
    valve = loop.n_f > 0  # a force loop: the hydraulic forces are states
    sens = sensor_set(plant, law.sensors)
    sps = _event_steps("sample period", law.period, h)
    d_steps = _event_steps("computation delay", law.delay, h)
    n_samples = n_steps // sps + 1
    ctrl_rng, noise_rng = _rngs(seed)
    std, bias, noise = sample_noise(law, sens, n_samples, noise_rng)
    state0 = user_reset(law, ctrl_rng)
    PV, pv_rows, pv_cols, pv_facts = preview_table(
        law, plant, start.road, np.arange(n_samples) * law.period, seed
    )
    facts.update(pv_facts)
    n_y = sens.size + len(pv_rows)
    compiled = type(law).compiled_step
    n_rec = len(law.state_names)
    step_fn: Callable[..., None]
    # a static gain (controllers.gain_step) runs on the driver compiled once into the cache
    gain = compiled is gain_step
    if compiled is not None:
        st = _state_array(law, state0)
        _check_compiled_step(law, compiled, st, n_y, plant.n_corners)
        step_fn, driver = compiled, K.drive_sampled
    else:
        st = np.zeros(n_rec)
        step_fn, driver = _PyStep(law, state0, st), K.drive_sampled_py
    if n_rec > st.size:
        raise SimulationError(
            f"{law.name} declares {n_rec} state_names but its state has {st.size} entries"
        )
    m = plant.n_corners
    n_out = len(t_out)
    out = np.empty((n_out, loop.n_states))
    out[0] = s0
    out_h = np.zeros((n_out, m))
    out_st = np.zeros((n_out, n_rec))  # the state_names columns: the rest is never read
    out_th = np.full(n_out, theta)
    out_u = np.zeros((n_out, m))
    s, th = s0.copy(), np.array([theta])
    if not valve and loop.n_p:  # no hydraulics: run_force_loop with no_law for the elements
        th[0] = 1.0
    ist = np.array([0, 0, -1, 0], dtype=np.int64)
    ss = K.SampledState(st, ist, np.zeros(m), np.zeros(m), np.zeros(n_y), np.zeros(m),
                        np.zeros(2 * m), out_h, out_st)  # fmt: skip
    counters = np.zeros(3, dtype=np.int64)
    outs = K.Outputs(sub, out, out_th, out_u if valve else np.zeros((n_out, 0)), counters)
    if loop.Y is None:
        raise InvariantError("a sampled law's ClosedLoop carries its sensor read-out")
    Ys, Yw, Yh = loop.Y
    YsT, YwT, YhT = (np.ascontiguousarray(M.T) for M in (Ys, Yw, Yh))
    YqT = (
        np.ascontiguousarray(loop.Yq.T)
        if loop.Yq is not None and np.any(loop.Yq)
        else np.zeros((0, sens.size))
    )
    # plant elements need run_force_loop's residual
    smp = K.Sampling(sps, d_steps, valve or loop.n_p > 0, YsT, YwT, YhT, YqT, bias, std, noise,
                     PV, pv_rows, pv_cols)  # fmt: skip
    road = K.Road(W, Wd)
    n_relin = 0
    while True:
        law_rec = law_record(loop) if valve else K.no_law()
        # every flight pattern formed: the driver is not stopped and resumed between the
        # samples of a law's step for a missing one (see _element_args)
        args = (smp, ss, s, th, n_steps, disc.step(h), road, law_rec,
                _element_args(plant, loop, h, lazy=False), outs)  # fmt: skip
        k = K.drive_sampled_gain(*args) if gain else driver(step_fn, *args)
        if k < 0:
            raise ControllerError(
                f"controller {law.name!r}: compiled_step(t={(-k - 1) * h:.6g} s, y, state, u) "
                f"wrote non-finite forces {short_repr(ss.ucmd)}; the force must be finite (N)"
            )
        if k >= n_steps:
            break
        loop = closed_loop(plant, actuator, controller, float(th[0]))
        disc = discretise(loop, h)
        n_relin += 1
    facts.update(n_samples=int(ss.ist[3]), compiled_step=compiled is not None)
    if loop.n_p:
        facts["n_element_steps"] = int(counters[1])
        facts["n_switch_steps"] = int(counters[2])
    Wo = W[::sub]
    nx = loop.n_x
    if valve:
        facts["n_relinearised"] = n_relin
        xv = out[:, loop.v_off :] if loop.n_v else None
        f = out[:, nx : nx + m]
        return Raw(t_out, out, out[:, :nx], f, xv, out_th, out_u, n_steps, int(counters[0]),
                   facts, Wo, F=f, Fa=out_h.copy(), held_state=out_st)  # fmt: skip
    return Raw(t_out, out, out[:, :nx], None, None, None, None, n_steps, 0, facts, Wo,
               F=out_h.copy(), Fa=out_h.copy(), held_state=out_st)  # fmt: skip
