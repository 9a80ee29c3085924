"""The fast runner of a continuous law without hydraulics (passive, ideal force, a linear
law's own force): the closed loop is linear, so ``run_lti`` steps it exactly; with plant
elements, ``run_force_loop`` without hydraulic channels adds their residual."""

from __future__ import annotations

import numpy as np

from ridelab.simulation import _kernel as K
from ridelab.simulation._plant_elements import (
    _element_args,
    element_forces,
    form_missing_pattern,
)
from ridelab.simulation._raw import FastStart, Raw, _apply_maps

__all__ = ["fast_linear"]


def fast_linear(start: FastStart) -> Raw:
    """Integrate a continuous law with no hydraulics from ``start``; the force applied is
    the law's own (``Fa = F``)."""
    plant, loop, disc, s0 = start.plant, start.loop, start.disc, start.s0
    W, Wd, t_out = start.W, start.Wd, start.t_out
    n_steps, sub, h = start.n_steps, start.sub, start.h
    n_out = len(t_out)
    out = np.empty((n_out, loop.n_states))
    facts = dict(start.facts)
    Wo = W[::sub]
    if loop.n_p:
        counters = np.zeros(3, dtype=np.int64)
        out[0] = s0
        outs = K.Outputs(sub, out, np.empty(n_out), np.zeros((n_out, 0)), counters)
        el = _element_args(plant, loop, h)
        s, th, k = s0.copy(), np.ones(1), 0
        while True:
            k = K.run_force_loop(
                s, th, k, n_steps, n_steps, 0.0, disc.step(h), K.Road(W, Wd), K.no_law(),
                el, outs, np.zeros(0),
            )  # fmt: skip
            if k >= n_steps:
                break
            form_missing_pattern(plant, loop, h, el)  # then on from step k
        facts["n_element_steps"] = int(counters[1])
        facts["n_switch_steps"] = int(counters[2])
    else:
        K.run_lti(s0, n_steps, sub, disc.step(h), K.Road(W, Wd), out)
    F = _apply_maps(loop.F, out, Wo, None)
    if loop.n_p and loop.Fq is not None and np.any(loop.Fq):
        F = F + element_forces(plant, out[:, : loop.n_x], Wo) @ loop.Fq.T
    xc = out[:, loop.n_x : loop.n_x + loop.n_c]
    return Raw(t_out, out, out[:, : loop.n_x], None, None, None, None, n_steps, 0, facts,
               Wo, F=F, Fa=F, xc=xc)  # fmt: skip
