"""The scipy reference path: ``scipy.integrate.solve_ivp`` (LSODA) on the readable numpy
model (:func:`run_scipy`), with the law it integrates (:func:`_scipy_law`), restarts at
every kink, sample and plant-element switch (:func:`_solve_segment`) and its evaluation
budget. It is what the tests hold the fast path to."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any, cast

import numpy as np

from ridelab.actuators import ElectroHydraulic, disturbance
from ridelab.controllers import (
    Controller,
    ForceLoopCapable,
    LinearController,
    LinearLawCapable,
    SampledCapable,
    controller_kind,
    fast_refusal,
)
from ridelab.controllers._user import (
    call_user,
    is_builtin,
    real_array,
    short_repr,
    user_force,
    user_pair,
)
from ridelab.errors import ControllerError, InvariantError, SimulationError
from ridelab.roads import Road
from ridelab.sensors import SensorSet, sensor_set
from ridelab.simulation._bounds import DIVERGENCE_FACTOR, divergence_message
from ridelab.simulation._raw import Raw
from ridelab.simulation._sampled_law import (
    _rngs,
    sample_noise,
    sampled_law_of,
    user_record,
    user_reset,
    user_step,
)
from ridelab.vehicles import Vehicle, plant_elements

__all__ = ["SCIPY_EVALUATIONS_PER_RESTART", "SCIPY_EVALUATIONS_PER_S", "run_scipy"]

SCIPY_EVALUATIONS_PER_S = 20_000
"""Right-hand-side evaluations per simulated second (at least 100 000) after which the scipy
path gives up: a 5 s bump run needs 3 000-16 000 at rtol 1e-10; an unstable or chattering
loop needs millions."""


SCIPY_EVALUATIONS_PER_RESTART = 100
"""Evaluations added to the scipy path's budget per restart (LSODA restarts cost ~40)."""


class _Budget(Exception):
    """Raised inside the scipy right-hand side when its evaluation budget is used up."""


ScipyLaw = Callable[
    [float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None],
    tuple[np.ndarray, np.ndarray, np.ndarray],
]
"""``law(t, x, f, cs, w, hv, p) -> (command, cs_dot, Fa)`` (see :func:`_scipy_law`); ``p``
the plant elements' residual forces (None without elements), which accelerometers feel."""


def _scipy_law(controller: Controller, plant: Vehicle) -> ScipyLaw:
    """The readable numpy law the scipy path integrates: a function
    ``law(t, x, f, cs, w, hv, p) -> (command (m,), cs_dot, Fa (m,))`` where ``command`` is
    the force applied (ideal actuation) or the valve opening (force loops), ``cs`` the
    continuous controller state, ``hv`` the held output of a sampled law and ``p`` the plant
    elements' forces its accelerometers feel (None without elements)."""
    kind = controller_kind(controller)
    m = plant.n_corners
    if kind == "sampled":

        def sampled(
            t: float,
            x: np.ndarray,
            f: np.ndarray,
            cs: np.ndarray,
            w: np.ndarray,
            hv: np.ndarray,
            p: np.ndarray | None,
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return hv, cs[:0], hv

        return sampled
    if kind == "force_loop" and fast_refusal(controller) is None:
        fl = cast(ForceLoopCapable, controller).force_loop()
        vkind = controller_kind(fl.virtual)
        if fl.H is not None:
            pass  # the paper's law: command() below, as it always was
        elif vkind == "linear":
            sens = sensor_set(plant, cast(LinearController, fl.virtual).sensors)

            def tracking_linear(
                t: float,
                x: np.ndarray,
                f: np.ndarray,
                cs: np.ndarray,
                w: np.ndarray,
                hv: np.ndarray,
                p: np.ndarray | None,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
                ys = sens.measure(x, f, w, p)
                Fa, Fa_dot, xc_dot = fl.virtual_rate(x, f, ys, cs[1:])
                th = cs[0]
                eta, e1, phi = fl.eta_from(x, f, th, Fa, Fa_dot)
                u, _ = fl.actuator.valve_command(eta, f)
                return u, np.concatenate([[fl.theta_rate(th, e1, phi)], xc_dot]), Fa

            return tracking_linear
        else:

            def tracking_sampled(
                t: float,
                x: np.ndarray,
                f: np.ndarray,
                cs: np.ndarray,
                w: np.ndarray,
                hv: np.ndarray,
                p: np.ndarray | None,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
                th = cs[0]
                eta, e1, phi = fl.eta_from(x, f, th, hv, np.zeros(m))
                u, _ = fl.actuator.valve_command(eta, f)
                return u, np.array([fl.theta_rate(th, e1, phi)]), hv

            return tracking_sampled
    if kind == "linear" and fast_refusal(controller) is None:
        lin = cast(LinearLawCapable, controller).linear_law()
        sens = lin.sensor_set(plant)
        algebraic = sens.uses_force and controller.actuation == "force"

        def linear(
            t: float,
            x: np.ndarray,
            f: np.ndarray,
            cs: np.ndarray,
            w: np.ndarray,
            hv: np.ndarray,
            p: np.ndarray | None,
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            if controller.actuation == "none":
                return np.zeros(m), cs[:0], np.zeros(m)
            y_no_force = x @ sens.Cx.T + w @ sens.Dw.T
            if p is not None:
                y_no_force = y_no_force + p @ sens.Dq.T
            if algebraic:  # u = C xc + D (y0 + DF u): solve the loop through the sensors
                M = np.eye(m) - lin.D @ sens.DF
                u = np.linalg.solve(M, lin.output(y_no_force, cs))
            else:
                u = lin.output(y_no_force, cs)
            y = y_no_force + u @ sens.DF.T
            return u, lin.state_rate(y, cs), u

        return linear

    def continuous(
        t: float,
        x: np.ndarray,
        f: np.ndarray,
        cs: np.ndarray,
        w: np.ndarray,
        hv: np.ndarray,
        p: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cmd, cs_dot = command(t, x, f, cs)
        return cmd, cs_dot, controller.virtual_force(x) if controller.actuation == "valve" else cmd

    name, m = controller.name, controller.n_corners

    def checked(
        t: float, x: np.ndarray, f: np.ndarray, cs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """A user's command() through the user-code boundary, checked at every call."""
        call = f"command(t={t:.6g} s, x, f, state)"
        u, cs_dot = user_pair(name, call, call_user(name, call, controller.command, t, x, f, cs))
        return user_force(name, call, u, (m,)), _state_rate(name, call, cs_dot, cs.shape)

    command = controller.command if is_builtin(controller) else checked

    return continuous


def _state_rate(name: str, call: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A user ``command``'s state derivative: a finite real array of the state's shape."""
    arr = real_array(value)
    if arr is None or arr.shape != shape or not np.all(np.isfinite(arr)):
        raise ControllerError(
            f"controller {name!r}: {call} returned a state derivative {short_repr(value)}; it "
            f"must be a finite real array of the state's shape {shape}"
        )
    return arr


def _solve_segment(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    ta: float,
    tb: float,
    y: np.ndarray,
    t_eval: np.ndarray,
    rtol: float,
    atol: np.ndarray,
    diverged: Callable[[float, np.ndarray], float],
    switching: Callable[[float, np.ndarray], np.ndarray] | None,
) -> Any:
    """LSODA over ``[ta, tb]``; with plant elements (``switching`` the functions whose zeros
    are their switches), stopped at every switch and restarted there, so that no step
    straddles a kink of the tyre or stop forces. Returns a solve_ivp-like result over all of
    ``t_eval`` (``status`` 1 only for the divergence event)."""
    from types import SimpleNamespace

    from scipy.integrate import solve_ivp

    if switching is None:
        return solve_ivp(
            rhs, (ta, tb), y, method="LSODA", t_eval=t_eval, rtol=rtol, atol=atol, events=diverged
        )
    memo: dict[str, Any] = {"key": None, "g": None}

    def g_all(t: float, y_: np.ndarray) -> np.ndarray:
        key = (t, y_.tobytes())
        if memo["key"] != key:
            memo["key"], memo["g"] = key, switching(t, y_)
        return cast(np.ndarray, memo["g"])

    n_g = len(switching(ta, y))
    Y = np.empty((len(y), len(t_eval)))
    t_cur, y_cur, nfev = ta, y, 0
    masked: dict[int, float] = {}
    while True:

        def make(
            j: int, start: float, after: dict[int, float]
        ) -> Callable[[float, np.ndarray], float]:
            def event(t: float, y_: np.ndarray) -> float:
                if j in after and t <= start:
                    return after[j]  # the switch just located: its sign after the kink
                return float(g_all(t, y_)[j])

            event.terminal = True  # type: ignore[attr-defined]  # the flag solve_ivp reads
            return event

        todo = np.nonzero(t_eval >= t_cur)[0]
        sol = solve_ivp(
            rhs, (t_cur, tb), y_cur, method="LSODA", t_eval=t_eval[todo], rtol=rtol, atol=atol,
            events=[diverged, *(make(j, t_cur, masked) for j in range(n_g))],
        )  # fmt: skip
        nfev += sol.nfev
        got = np.asarray(sol.y, dtype=float).reshape(len(y), -1)
        Y[:, todo[: got.shape[1]]] = got
        if sol.status != 1 or len(sol.t_events[0]):
            sol.t, sol.y, sol.nfev = t_eval, Y, nfev
            return sol
        t_cur = min(float(te[0]) for te in sol.t_events[1:] if len(te))
        j_hit = [
            j for j in range(n_g) if len(sol.t_events[1 + j]) and sol.t_events[1 + j][0] == t_cur
        ]
        y_cur = sol.y_events[1 + j_hit[0]][0]
        if t_cur >= tb:
            break
        # the sign of each switching function just before and after the kink, from short
        # Euler probes: every function that changes sign here (several may at once, e.g. a
        # stop's penetration and its clamp) starts the next segment on its new side
        delta = 1e-9 * max(1.0, abs(t_cur))
        slope = rhs(t_cur, y_cur)
        g_before = np.sign(switching(t_cur - delta, y_cur - delta * slope))
        g_after = np.sign(switching(t_cur + delta, y_cur + delta * slope))
        masked = {
            j: float(g_after[j] or 1.0)
            for j in range(n_g)
            if j in j_hit or g_after[j] != g_before[j]
        }
    sol_end = SimpleNamespace(t=t_eval, y=Y, status=0, success=True, nfev=nfev, message="")
    Y[:, t_eval >= t_cur] = y_cur[:, None]
    return sol_end


def run_scipy(
    plant: Vehicle,
    actuator: ElectroHydraulic | None,
    controller: Controller,
    road: Road,
    *,
    t_out: np.ndarray,
    x0: np.ndarray,
    f0: np.ndarray,
    rtol: float = 1e-9,
    seed: int | None = None,
) -> Raw:
    """Reference path: ``scipy.integrate.solve_ivp`` (LSODA) on the readable numpy model.

    The right-hand side uses the controllers' and actuator's numpy methods (not the compiled
    kernels or the closed-loop matrices), so agreement with the fast path checks both the
    integrator and the compiled laws. Integration restarts at every road breakpoint,
    disturbance switch and, for sampled laws, every sample and actuation instant, so that no
    step straddles a kink. A controller whose class overrides the law its fast capability
    compiles runs its own ``command`` here (the fast path refuses it).
    """
    n_x, m = plant.n_states, plant.n_corners
    valve = controller.actuation == "valve"
    if valve:
        if actuator is None:
            raise InvariantError("setup_loop gives a valve controller the plant's hydraulics")
    # read only where `valve`
    hyd = cast(ElectroHydraulic, actuator)
    lag = valve and hyd.params.spool_tau > 0.0
    n_f = m if valve else 0
    n_v = m if lag else 0
    law = _scipy_law(controller, plant)
    sampled = sampled_law_of(controller)
    if controller_kind(controller) == "sampled" and fast_refusal(controller) is None:
        sampled = cast(SampledCapable, controller)
    c0 = np.zeros(0) if controller_kind(controller) == "sampled" else controller.init_state()
    # a sampled law's sensors, lag and noise
    sens: SensorSet | None
    if sampled is not None:
        sens = sensor_set(plant, sampled.sensors)
        std, bias, tau = sampled.noise.resolve(sens.names)
        lagged = np.nonzero(tau > 0)[0]
    else:
        sens, lagged = None, np.zeros(0, dtype=int)
    n_l = len(lagged)
    Ap, Bp, Bw, C2dot = plant.Ap, plant.Bp, plant.Bw, plant.C2dot
    pe = plant_elements(plant)
    nl = pe.active
    d_amp = hyd.params.d_amp if valve else 0.0
    counts = {"saturated": 0, "evaluations": 0}
    budget = max(100_000, int(SCIPY_EVALUATIONS_PER_S * float(t_out[-1])))
    held = {"hv": np.zeros(m)}
    o_l = n_x + n_f + n_v  # lag states, then the controller's continuous state
    o_c = o_l + n_l

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        counts["evaluations"] += 1
        if counts["evaluations"] > budget:
            raise _Budget
        x = y[:n_x]
        f = y[n_x : n_x + n_f] if valve else np.zeros(m)
        cs = y[o_c:]
        w = road(t)
        p = pe.residual(x, w) if nl else None
        cmd, cs_dot, _ = law(t, x, f, cs, w, held["hv"], p)
        force = f if valve else cmd
        x_dot = Ap @ x + Bp @ force + Bw @ w
        if p is not None:
            x_dot = x_dot + pe.Bq @ p
        parts = [x_dot]
        if valve:
            d = disturbance(t, d_amp)
            if lag:
                xv = y[n_x + n_f : n_x + n_f + n_v]
                xv_dot = (cmd - xv) / hyd.params.spool_tau
                opening = xv
            else:
                xv_dot = np.zeros(0)
                opening = cmd
            if np.any(hyd.flow(opening, f)[1]):
                counts["saturated"] += 1
            parts += [hyd.force_rate(f, opening, C2dot @ x, d), xv_dot]
        if n_l:
            if sens is None:
                raise InvariantError("lagged sensors are a sampled law's")
            y_true = sens.measure(x, force, w, p)
            parts.append((y_true[lagged] - y[o_l:o_c]) / tau[lagged])
        parts.append(cs_dot)
        return np.concatenate(parts)

    f_bound = DIVERGENCE_FACTOR * hyd.params.Ps * hyd.params.A if valve else np.inf

    def diverged(t: float, y: np.ndarray) -> float:
        """Zero when a force leaves the divergence bound: stops LSODA before it grinds."""
        return f_bound - np.max(np.abs(y[n_x : n_x + n_f])) if valve else 1.0

    diverged.terminal = True  # type: ignore[attr-defined]  # the flag solve_ivp reads

    y0 = np.concatenate([x0, f0[:n_f], np.zeros(n_v), np.zeros(n_l), c0])
    if n_l:
        if sens is None:
            raise InvariantError("sens is not None")
        F0 = f0 if valve else np.zeros(m)
        w0 = road(0.0)
        y0[o_l:o_c] = sens.measure(x0, F0, w0, pe.residual(x0, w0) if nl else None)[lagged]
    scale = np.concatenate(
        [
            np.full(plant.n_dof, 1e-2),
            np.full(plant.n_dof, 1e-1),
            np.full(n_f, 1e2),
            np.full(n_v, 1e-5),
            np.full(n_l, 1e-2),
            np.abs(c0) + 1.0,
        ]
    )
    t_end = float(t_out[-1])
    cuts = {0.0, t_end, *(b for b in road.breakpoints if 0.0 < b < t_end)}
    if valve and d_amp > 0:
        cuts |= {k + 0.5 for k in range(int(t_end + 1)) if k + 0.5 < t_end}
    samples: dict[float, int] = {}
    applies: set[float] = set()
    if sampled is not None:
        if sens is None:
            raise InvariantError("sens is not None")
        T, delay = sampled.period, sampled.delay
        n_samp = int(np.floor(t_end / T * (1 + 1e-12))) + 1
        ctrl_rng, noise_rng = _rngs(seed)
        std, bias, noise = sample_noise(sampled, sens, n_samp, noise_rng)
        c_state = user_reset(sampled, ctrl_rng)
        for n in range(n_samp):
            tn = round(n * T, 12)
            if tn < t_end:
                samples[tn] = n
                if delay > 0 and tn + delay < t_end:
                    applies.add(round(tn + delay, 12))
        cuts |= set(samples) | applies
    edges = sorted(cuts)
    # every restart costs LSODA a fresh start-up (~40 evaluations on this model): a road
    # with a kink at every grid node needs that much more than a smooth one
    budget += SCIPY_EVALUATIONS_PER_RESTART * (len(edges) - 1)
    ys = np.empty((len(t_out), len(y0)))
    hv_out = np.zeros((len(t_out), m))
    n_rec = len(sampled.state_names) if sampled is not None else 0
    st_out = np.zeros((len(t_out), n_rec))
    y, n_fev = y0, 0
    pending = None
    for ta, tb in itertools.pairwise(edges):
        if round(ta, 12) in applies and pending is not None:
            held["hv"], pending = pending, None
        if sampled is not None and round(ta, 12) in samples:
            if sens is None:
                raise InvariantError("sens is not None")
            n = samples[round(ta, 12)]
            x = y[:n_x]
            F = y[n_x : n_x + m] if valve else held["hv"]
            w_a = road(ta)
            meas = sens.measure(x, F, w_a, pe.residual(x, w_a) if nl else None)
            if n_l:
                meas[lagged] = y[o_l:o_c]
            meas = meas + bias + std * noise[n]
            u_new, c_state = user_step(sampled, ta, meas, c_state, (m,))
            if sampled.delay > 0:
                pending = u_new
            else:
                held["hv"] = u_new
        sel = (t_out >= ta) & ((t_out < tb) | (tb == t_end))
        t_eval = np.unique(np.concatenate([t_out[sel], [tb]]))
        try:
            sol = _solve_segment(
                rhs, ta, tb, y, t_eval, rtol, rtol * scale, diverged,
                (lambda t, y_: pe.switching(y_[:n_x], road(t))) if nl else None,
            )  # fmt: skip
        except _Budget:
            raise SimulationError(
                f"the scipy reference gave up at t = {ta:g}..{tb:g} s after {budget} "
                f"right-hand-side evaluations over {len(edges) - 1} integration segments: "
                f"{counts['saturated']} evaluations saw a saturated valve; the loop chatters "
                "or is too stiff for LSODA here (method='fast' integrates it exactly)"
            ) from None
        if sol.status == 1:  # the divergence event fired
            peak = float(np.max(np.abs(sol.y_events[0][-1][n_x : n_x + n_f])))
            raise SimulationError(divergence_message(controller, plant, hyd, peak))
        if not sol.success:
            raise SimulationError(f"scipy reference failed on [{ta}, {tb}] s: {sol.message}")
        ys[sel] = sol.y.T[np.searchsorted(t_eval, t_out[sel])]
        hv_out[sel] = held["hv"]
        if n_rec:
            st_out[sel] = user_record(cast(SampledCapable, sampled), ta, c_state, n_rec)
        y, n_fev = sol.y[:, -1], n_fev + sol.nfev
    # what the law applied at the output instants, from the readable law itself
    x_o = ys[:, :n_x]
    f_o = ys[:, n_x : n_x + n_f] if valve else np.zeros((len(t_out), m))
    w_o = road.displacement(t_out)
    cmds, Fas = [], []
    for j in range(len(t_out)):
        p_j = pe.residual(x_o[j], w_o[j]) if nl else None
        cmd, _, fa = law(t_out[j], x_o[j], f_o[j], ys[j, o_c:], w_o[j], hv_out[j], p_j)
        cmds.append(cmd)
        Fas.append(fa)
    cmd_o, Fa_o = np.array(cmds).reshape(-1, m), np.array(Fas).reshape(-1, m)
    if valve:
        F_o = f_o
    elif controller.actuation == "none":
        F_o = np.zeros((len(t_out), m))
    else:
        F_o = cmd_o
    th = controller.theta_hat(ys[:, o_c:]) if valve else None
    states = np.ascontiguousarray(ys[:, :o_l])
    extra = {"rtol": rtol, "n_fev": n_fev}
    if sampled is not None:
        extra["n_samples"] = len(samples)
    kind = controller_kind(controller)
    xc = None
    if fast_refusal(controller) is None and kind in ("linear", "force_loop"):
        xc = ys[:, o_c + 1 :] if kind == "force_loop" else ys[:, o_c:]
    return Raw(
        t_out,
        states,
        ys[:, :n_x],
        f_o if valve else None,
        ys[:, n_x + n_f : n_x + n_f + n_v] if lag else None,
        th,
        cmd_o if valve else None,
        n_fev,
        counts["saturated"],
        extra,
        w_o,
        F=F_o,
        Fa=None if valve and kind == "continuous" else Fa_o,
        xc=xc,
        held_state=st_out if sampled is not None else None,
    )
