"""The fast runner of a force loop (ARC, backstepping) tracking a continuous virtual law:
the kernel ``run_force_loop`` integrates the linear part exactly and the valve residual by
ETD2RK; when the estimate theta_hat has drifted by :data:`RELIN_TOL` from the loop's
linearisation point it stops, the loop is re-formed about the new estimate, and the run
goes on from there."""

from __future__ import annotations

import numpy as np

from ridelab.controllers import LawMatrices
from ridelab.errors import InvariantError
from ridelab.simulation import _kernel as K
from ridelab.simulation._linear import ClosedLoop, closed_loop, discretise
from ridelab.simulation._plant_elements import _element_args, form_missing_pattern
from ridelab.simulation._raw import FastStart, Raw, _apply_maps, state_map

__all__ = ["RELIN_TOL", "fast_force_loop", "law_record"]

RELIN_TOL = 1e-2
"""Relative drift of theta_hat from the linearisation point after which the fast engine
re-forms its matrices. The drift term is integrated explicitly (ETD2); at 1 % its stiffness
is ~1 % of the force loop's, far inside the explicit limit at the default step."""


def fast_force_loop(start: FastStart) -> Raw:
    """Integrate a force loop with a continuous virtual law from ``start`` (linearised at
    ``start.theta``, the loop's theta0)."""
    plant, actuator, controller = start.plant, start.actuator, start.controller
    loop, disc, s0, theta = start.loop, start.disc, start.s0, start.theta
    W, Wd, t_out = start.W, start.Wd, start.t_out
    n_steps, sub, h = start.n_steps, start.sub, start.h
    n_out = len(t_out)
    out = np.empty((n_out, loop.n_states))
    facts = dict(start.facts)
    out_th = np.empty(n_out)
    out_u = np.empty((n_out, loop.n_f))
    out[0], out_th[0] = s0, theta
    s, th = s0.copy(), np.array([theta])
    counters = np.zeros(3, dtype=np.int64)
    outs = K.Outputs(sub, out, out_th, out_u, counters)
    road = K.Road(W, Wd)
    k, n_relin = 0, 0
    el = _element_args(plant, loop, h)
    while True:
        k = K.run_force_loop(
            s, th, k, n_steps, n_steps, 0.0, disc.step(h), road, law_record(loop), el, outs,
            np.zeros(0),
        )  # fmt: skip
        if k >= n_steps:
            break
        if el.miss[0]:  # the next step needs a flight pattern not formed yet
            form_missing_pattern(plant, loop, h, el)
            continue
        # theta_hat drifted: re-form L about the new estimate and go on from step k
        loop = closed_loop(plant, actuator, controller, float(th[0]))
        disc = discretise(loop, h)
        el = _element_args(plant, loop, h)
        n_relin += 1
    nx, m = loop.n_x, loop.n_f
    xv = out[:, loop.v_off :] if loop.n_v else None
    facts["n_relinearised"] = n_relin
    if loop.n_p:
        facts["n_element_steps"] = int(counters[1])
        facts["n_switch_steps"] = int(counters[2])
    Wo = W[::sub]
    H = state_map(loop.Fa, nx)
    Fa = None if H is not None else _apply_maps(loop.Fa, out, Wo, None)
    return Raw(
        t_out, out, out[:, :nx], out[:, nx : nx + m], xv, out_th, out_u, n_steps,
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
