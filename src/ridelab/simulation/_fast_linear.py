"""The fast runner of a continuous law without hydraulics (passive, ideal force, a linear
law's own force): the closed loop is linear, so ``run_lti`` steps it exactly; with plant
elements, ``run_force_loop`` without hydraulic channels adds their residual."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridelab.simulation import _kernel as K
from ridelab.simulation._plant_elements import (
    _element_args,
    element_forces,
    form_missing_pattern,
)
from ridelab.simulation._raw import FastStart, Raw, RunRows, _apply_maps

__all__ = ["LinearRun", "begin_linear", "drive_linear", "fast_linear", "linear_raw"]


def fast_linear(start: FastStart) -> Raw:
    """Integrate a continuous law with no hydraulics from ``start``; the force applied is
    the law's own (``Fa = F``)."""
    run = begin_linear(start)
    drive_linear(run)
    return linear_raw(run)


@dataclass(eq=False)
class LinearRun:
    """A run of a linear loop under way: ``start``, the state ``s`` (advanced in place),
    the records ``outs``, the plant elements ``el`` (none: ``run_lti`` steps the loop) and
    the step ``k`` reached."""

    start: FastStart
    s: np.ndarray
    th: np.ndarray
    outs: K.Outputs
    el: K.Elements
    k: int = 0


def begin_linear(start: FastStart, rows: RunRows | None = None) -> LinearRun:
    """A linear run at step 0: its records allocated (or ``rows``', a batch's), the first
    output row set to the initial state."""
    loop = start.loop
    rows = rows if rows is not None else RunRows.empty(len(start.t_out), loop.n_states, 0)
    rows.out[0] = start.s0
    rows.s[:] = start.s0
    rows.th[0] = 1.0
    outs = K.Outputs(start.sub, rows.out, rows.out_th, rows.out_u, rows.counters)
    el = _element_args(start.plant, loop, start.h) if loop.n_p else K.no_elements(0, 0)
    return LinearRun(start, rows.s, rows.th, outs, el)


def drive_linear(run: LinearRun, *, called: bool = False) -> None:
    """Integrate ``run`` to its last step. ``called``: a batch has called the kernel once
    already and it returned ``run.k``; a missing flight pattern is formed first."""
    start = run.start
    loop, n_steps, h = start.loop, start.n_steps, start.h
    if not loop.n_p:
        if not called:
            K.run_lti(start.s0, n_steps, start.sub, start.disc.step(h),
                      K.Road(start.W, start.Wd), run.outs.out)  # fmt: skip
        run.k = n_steps
        return
    while True:
        if called:
            if run.k >= n_steps:
                return
            form_missing_pattern(start.plant, loop, h, run.el)  # then on from step k
        run.k = K.run_force_loop(
            run.s, run.th, run.k, n_steps, n_steps, 0.0, start.disc.step(h),
            K.Road(start.W, start.Wd), K.no_law(), run.el, run.outs, np.zeros(0),
        )  # fmt: skip
        called = True


def linear_raw(run: LinearRun) -> Raw:
    """The :class:`Raw` of a finished linear run."""
    start = run.start
    plant, loop, t_out, sub = start.plant, start.loop, start.t_out, start.sub
    out, counters = run.outs.out, run.outs.counters
    facts = dict(start.facts)
    if loop.n_p:
        facts["n_element_steps"] = int(counters[1])
        facts["n_switch_steps"] = int(counters[2])
    Wo = start.W[::sub]
    F = _apply_maps(loop.F, out, Wo, None)
    if loop.n_p and loop.Fq is not None and np.any(loop.Fq):
        F = F + element_forces(plant, out[:, : loop.n_x], Wo) @ loop.Fq.T
    xc = out[:, loop.n_x : loop.n_x + loop.n_c]
    return Raw(t_out, out, out[:, : loop.n_x], None, None, None, None, start.n_steps, 0, facts,
               Wo, F=F, Fa=F, xc=xc)  # fmt: skip
