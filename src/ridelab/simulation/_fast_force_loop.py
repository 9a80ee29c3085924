"""The fast runner of a force loop (ARC, backstepping) tracking a continuous virtual law:
the kernel ``run_force_loop`` integrates the linear part exactly and the valve residual by
ETD2RK; when the estimate theta_hat has drifted by :data:`RELIN_TOL` from the loop's
linearisation point it stops, the loop is re-formed about the new estimate, and the run
goes on from there."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridelab.controllers import LawMatrices
from ridelab.errors import InvariantError
from ridelab.simulation import _kernel as K
from ridelab.simulation._linear import ClosedLoop, Discrete, closed_loop, discretise
from ridelab.simulation._plant_elements import _element_args, form_missing_pattern
from ridelab.simulation._raw import FastStart, Raw, RunRows, _apply_maps, state_map

__all__ = [
    "RELIN_TOL",
    "ForceLoopRun",
    "begin_force_loop",
    "drive_force_loop",
    "fast_force_loop",
    "force_loop_raw",
    "law_record",
]

RELIN_TOL = 1e-2
"""Relative drift of theta_hat from the linearisation point after which the fast engine
re-forms its matrices. The drift term is integrated explicitly (ETD2); at 1 % its stiffness
is ~1 % of the force loop's, far inside the explicit limit at the default step."""


def fast_force_loop(start: FastStart) -> Raw:
    """Integrate a force loop with a continuous virtual law from ``start`` (linearised at
    ``start.theta``, the loop's theta0)."""
    run = begin_force_loop(start)
    drive_force_loop(run)
    return force_loop_raw(run)


@dataclass(eq=False)
class ForceLoopRun:
    """A force-loop run under way: ``start``, the closed ``loop`` and its ``disc`` now (each
    re-formed as theta_hat drifts), the state ``s`` and theta_hat ``th`` (advanced in place),
    the records ``outs``, the plant elements ``el``, the step ``k`` reached and the number of
    re-linearisations so far."""

    start: FastStart
    loop: ClosedLoop
    disc: Discrete
    s: np.ndarray
    th: np.ndarray
    outs: K.Outputs
    el: K.Elements
    k: int = 0
    n_relin: int = 0


def begin_force_loop(start: FastStart, rows: RunRows | None = None) -> ForceLoopRun:
    """A force-loop run at step 0: its records allocated (or ``rows``', a batch's), the
    first output row set to the initial state."""
    loop = start.loop
    rows = rows if rows is not None else RunRows.empty(len(start.t_out), loop.n_states, loop.n_f)
    rows.out[0], rows.out_th[0] = start.s0, start.theta
    rows.s[:] = start.s0
    rows.th[0] = start.theta
    outs = K.Outputs(start.sub, rows.out, rows.out_th, rows.out_u, rows.counters)
    el = _element_args(start.plant, loop, start.h)
    return ForceLoopRun(start, loop, start.disc, rows.s, rows.th, outs, el)


def drive_force_loop(run: ForceLoopRun, *, called: bool = False) -> None:
    """Integrate ``run`` to its last step. ``called``: the kernel has been called once
    already (by a batch) and returned ``run.k``; whatever stopped it is seen to first."""
    start = run.start
    n_steps, h = start.n_steps, start.h
    while True:
        if called:
            if run.k >= n_steps:
                return
            if run.el.miss[0]:  # the next step needs a flight pattern not formed yet
                form_missing_pattern(start.plant, run.loop, h, run.el)
            else:  # theta_hat drifted: re-form L about the new estimate, on from step k
                run.loop = closed_loop(start.plant, start.actuator, start.controller,
                                       float(run.th[0]))  # fmt: skip
                run.disc = discretise(run.loop, h)
                run.el = _element_args(start.plant, run.loop, h)
                run.n_relin += 1
        run.k = K.run_force_loop(
            run.s, run.th, run.k, n_steps, n_steps, 0.0, run.disc.step(h),
            K.Road(start.W, start.Wd), law_record(run.loop), run.el, run.outs, np.zeros(0),
        )  # fmt: skip
        called = True


def force_loop_raw(run: ForceLoopRun) -> Raw:
    """The :class:`Raw` of a finished force-loop run."""
    start, loop = run.start, run.loop
    out, out_th, out_u, counters = run.outs.out, run.outs.out_th, run.outs.out_u, run.outs.counters
    facts = dict(start.facts)
    nx, m = loop.n_x, loop.n_f
    xv = out[:, loop.v_off :] if loop.n_v else None
    facts["n_relinearised"] = run.n_relin
    if loop.n_p:
        facts["n_element_steps"] = int(counters[1])
        facts["n_switch_steps"] = int(counters[2])
    Wo = start.W[:: start.sub]
    H = state_map(loop.Fa, nx)
    Fa = None if H is not None else _apply_maps(loop.Fa, out, Wo, None)
    return Raw(
        start.t_out, out, out[:, :nx], out[:, nx : nx + m], xv, out_th, out_u, start.n_steps,
        int(counters[0]), facts, Wo, F=out[:, nx : nx + m], Fa=Fa,
        xc=out[:, nx + m : loop.n_read], Fa_state=H,
    )  # fmt: skip


def law_record(loop: ClosedLoop) -> K.Law:
    """The kernels' :class:`~ridelab.simulation._kernel.Law` of a force loop's closed loop
    (re-linearised at :data:`RELIN_TOL`)."""
    law = loop.law
    if law is None or loop.prm is None:
        raise InvariantError("a force loop's ClosedLoop carries its law and parameters")
    KT, KET = _law_arrays(law)
    return K.Law(loop.n_f, loop.n_read, KT, KET, law.n_road, loop.prm, loop.n_x, loop.v_off,
                 RELIN_TOL)  # fmt: skip


def _law_arrays(law: LawMatrices | None) -> tuple[np.ndarray, np.ndarray]:
    """``KT = [K0; K1; E1]^T`` and ``KET`` (the exogenous inputs' rows) as the kernel reads."""
    if law is None:
        raise InvariantError("a force loop's ClosedLoop carries its law")
    KT = np.ascontiguousarray(np.vstack([law.K0, law.K1, law.E1]).T)
    m3 = KT.shape[1]
    if law.n_e:
        if law.K0e is None or law.K1e is None or law.E1e is None:
            raise InvariantError(
                "law.K0e is not None and law.K1e is not None and law.E1e is not None"
            )
        KET = np.ascontiguousarray(np.vstack([law.K0e, law.K1e, law.E1e]).T)
    else:
        KET = np.zeros((0, m3))
    return KT, KET
