"""Compiled stepping kernels of the fast engine (numba, ``cache=True``, allocation-free loops).

The state is ``s = [x; f; x_v]`` (x_v only with spool lag). Over one step of length h::

    s' = L s + Bw_s w(t) + Bn nu(t, s, theta_hat)

``L`` is the closed loop linearised at ``theta_ref`` (exact when the valve law is unsaturated
and ``theta_hat = theta_ref``), ``w`` the road, ``nu`` the actuator residual (valve
nonlinearity, saturation, theta_hat drift, disturbance d). The linear part and the road are
integrated exactly (``Phi = e^{hL}``; the road as a cubic Hermite polynomial through the
node values and slopes, via phi-functions); ``nu`` by the ETD2RK corrector of Cox & Matthews
(2002). theta_hat follows Heun's rule with the projection applied at every stage.

With plant elements (unilateral tyres, bump/rebound stops) ``nu`` also carries their forces
(:func:`plant_residual`); :func:`run_force_loop` integrates each step with the matrices of
its flight pattern (flight exact) and sub-steps the steps over which an element switches or
on which a stop is engaged.
"""

from __future__ import annotations

import math
import types
from collections import namedtuple
from collections.abc import Callable
from typing import cast

import numpy as np
from numba import njit

from ridelab.actuators import disturbance_mean_scalar, valve_command_scalar, valve_flow_scalar
from ridelab.actuators._hydraulic import G_MIN_REL
from ridelab.controllers._gain_step import gain_step
from ridelab.vehicles._elements import (  # the plant-element table's columns
    E_BUMP,
    E_C,
    E_K,
    E_K3,
    E_KT,
    E_N0,
    E_RAMP,
    E_REB,
    E_TYRE,
    N_E,
)

# Layout of the scalar parameter vector ``prm`` of the actuator kernels.
P_THETA1 = 0  # plant theta1 (N/m^5)
P_A_D, P_KV_D, P_PS_D = 1, 2, 3  # design actuator: A (m^2), kv, Ps (Pa)
P_XV_MAX = 4  # spool travel limit (m), inf = none
P_A_P, P_KV_P, P_PS_P = 5, 6, 7  # plant actuator
P_RHO = 8  # linearised valve gain ratio c_p c_d (no lag) or c_p (lag)
P_CD = 9  # linearised command gain c_d = 1 / (A_d kv_d sqrt(Ps_d))
P_TAU = 10  # spool lag (s), 0 = none
P_DAMP = 11  # disturbance amplitude (N/s)
P_R = 12  # adaptation gain r
P_TH_MIN, P_TH_MAX = 13, 14
P_TH_REF = 15  # theta_hat at which L was formed
P_CROB = 16  # robust gain c = h / (4 theta_min) of eta_s = -c e1 (0: none)
P_MATCHED = 17  # 1: design and plant valve identical, no lag, no travel limit
N_PRM = 18

# The kernels' arguments, grouped into records (module-level namedtuples: numba types them
# field by field, and its cache finds them by name). Each is built in one place: ``Step``
# by ``Discrete.step``, ``Law`` by ``_fast_force_loop.law_record`` (none: :func:`no_law`),
# ``Elements`` by ``_plant_elements._element_args`` (none: :func:`no_elements`), ``Sampling``
# and ``SampledState`` by ``_fast_sampled``; ``Scratch`` inside :func:`run_force_loop`.

Step = namedtuple("Step", ["h", "PhiT", "GT", "Gn1T", "Gn2T", "GhT"])
Step.__doc__ = """The exact discretisation of one step of length ``h`` (s), transposed as the
kernels read it (``simulation._linear.Discrete``): ``PhiT = e^{hL}^T`` (ns x ns); ``GT``
(m x 4 x ns) the road's response, ``GT[i, j] = j! phi_{j+1}(hL) h Bw[:, i]``; ``Gn1T``,
``Gn2T`` (na x ns) the residual's ``(phi_1 h Bn)^T`` and ``(phi_2 h Bn)^T``; ``GhT``
(n_h x ns) the response to an input held over the step."""

Road = namedtuple("Road", ["W", "Wd"])
Road.__doc__ = """The road under the wheels at the step nodes: ``W`` (n_nodes x m) its values,
``Wd`` its slopes (same shape; zero rows: linear between nodes)."""

Law = namedtuple(
    "Law", ["m", "n_read", "KT", "KET", "n_road", "prm", "f_off", "v_off", "relin_tol"]
)
Law.__doc__ = """A force loop's law as :func:`_residual` reads it: ``m`` hydraulic channels (0:
none, :func:`no_law`); ``KT = [K0; K1; E1]^T`` (n_read x 3m) on the first ``n_read`` states
(x, f and a linear virtual law's state); ``KET`` (n_e x 3m) on the exogenous inputs, the
first ``n_road`` of which are the road under the wheels and the rest the held input;
``prm`` the scalar parameters (``P_*``, ``N_PRM``); ``f_off``, ``v_off`` the offsets of the
forces and the spool states in ``s``; ``relin_tol`` the relative drift of theta_hat from
``prm[P_TH_REF]`` at which :func:`run_force_loop` returns to be re-linearised."""

Elements = namedtuple(
    "Elements",
    ["PE", "TT", "nb", "p_off", "PhiA", "GA", "Gn1A", "Gn2A", "GhA", "n1", "n2", "have", "miss"],
)
Elements.__doc__ = """The plant elements (:func:`plant_residual`): ``PE`` the table, one row
per corner (none: zero rows, :func:`no_elements`); ``TT`` (m x n) the deflection map; ``nb``
the body coordinates; ``p_off`` the offset of their residual channels; ``PhiA``, ``GA``,
``Gn1A``, ``Gn2A``, ``GhA`` the :class:`Step` matrices per level (3: ``h``, ``h / n1``,
``h / (n1 n2)``) and flight pattern (``2^m`` with unilateral tyres, else 1); ``n1``, ``n2``
the sub-steps of a step and of a sub-step over which an element switches; ``have`` (int64,
``(3, n_pat)``): which of those matrices are formed (the others are zeros, formed when
first needed); ``miss`` (int64, 1): set by :func:`run_force_loop` to ``1 + P`` when it
stopped before a step that needs flight pattern ``P``, not yet formed."""

Outputs = namedtuple("Outputs", ["sub", "out", "out_th", "out_u", "counters"])
Outputs.__doc__ = """What a run records every ``sub`` steps: the state ``out``, theta_hat
``out_th``, the valve command ``out_u`` (m columns; none without hydraulics); ``counters``
(int64, 3): steps with a saturated valve, steps redone in sub-steps, sub-steps redone over
a switch."""

Sampling = namedtuple(
    "Sampling",
    [
        "sps", "d_steps", "force_loop", "YsT", "YwT", "YhT", "YqT", "bias", "std", "noise",
        "PV", "PVr", "PVc",
    ],
)  # fmt: skip
Sampling.__doc__ = """A sampled law's events and sensors (:func:`drive_sampled`): a sample every
``sps`` steps, applied ``d_steps`` later; ``force_loop``: the plant is advanced by
:func:`run_force_loop` (a force loop, or plant elements) instead of :func:`run_lti_held`;
the read-out ``y = Ys s + Yw w + Yh hv + Yq p + bias + std * noise[n]`` (maps transposed;
``YqT`` zero rows where the sensors do not feel the plant elements' forces ``p``), then the
road-preview signals of sample ``n``: signal e is ``PV[n + PVr[e], PVc[e]]`` (noise
included; ``PVr`` empty: none; ``simulation._sampled_law.preview_table``)."""

SampledState = namedtuple(
    "SampledState", ["st", "ist", "hv", "pending", "y", "ucmd", "pq", "out_h", "out_st"]
)
SampledState.__doc__ = """What a sampled run carries between calls and samples: the law's state
``st``; ``ist`` (int64) = [k, next sample step, step at which ``pending`` applies (-1:
none), sample count]; the held input ``hv`` and the command ``pending`` until it applies;
scratch for the measurement ``y``, the command ``ucmd`` and the elements' forces ``pq``
(2m); the records of the held input ``out_h`` and of the law's state ``out_st``."""

Scratch = namedtuple(
    "Scratch",
    ["nu0", "nu1", "dnu", "u", "acc", "a", "corr", "ev", "gh", "ghA", "C", "D", "wab"],
)
Scratch.__doc__ = """Per-run work arrays of :func:`run_force_loop`: the residuals at the two
stages and their difference (na); the valve command ``u`` (m); ``acc`` (3m); the state after
the step and a correction (ns); the law's exogenous inputs ``ev``; the held input's response
``gh`` (ns) and per element level and pattern ``ghA``; the road polynomials ``C``, ``D``
(m x 4) and their end values ``wab`` (2 x m)."""


@njit(cache=True, nogil=True)
def _residual(
    d: float, s: np.ndarray, th: float, law: Law, nu: np.ndarray, scr: Scratch, want_u: bool
) -> tuple[float, bool]:
    """Actuator residual nu (written in place) and theta_hat rate; returns (rate, saturated).

    The three products of ``law.KT`` are one pass of axpys over its contiguous rows, then
    ``law.KET`` on the exogenous inputs ``scr.ev``. nu[:m] is the force channel, nu[m:2m]
    the spool channel (spool lag only); the valve command is written to ``scr.u`` (if
    ``want_u``). ``d`` is the disturbance (N/s), passed as its mean over the step: both ETD2
    stages see the same value, so it is integrated exactly as a constant and the corrector
    cancels it.
    """
    m, KT, KET, prm = law.m, law.KT, law.KET, law.prm
    f_off, v_off = law.f_off, law.v_off
    ev, acc, u_out = scr.ev, scr.acc, scr.u
    theta1 = prm[P_THETA1]
    inv_th, inv_ref = 1.0 / th, 1.0 / prm[P_TH_REF]
    c_rob = prm[P_CROB]
    lag = prm[P_TAU] > 0.0
    matched = prm[P_MATCHED] != 0.0
    acc[:] = 0.0
    for j in range(law.n_read):
        sj = s[j]
        for i in range(3 * m):
            acc[i] += KT[j, i] * sj
    for j in range(KET.shape[0]):
        ej = ev[j]
        for i in range(3 * m):
            acc[i] += KET[j, i] * ej
    tau = 0.0
    saturated = False
    for i in range(m):
        a0, a1, e1 = acc[i], acc[m + i], acc[2 * m + i]
        eta = a0 + a1 * inv_th
        eta_ref = a0 + a1 * inv_ref
        tau += e1 * (a1 * inv_th - c_rob * e1)
        f = s[f_off + i]
        if matched:
            # design and plant valves agree and travel is unlimited: where the pressure
            # drop is positive the plant delivers exactly the commanded eta, so the square
            # roots of eq. (12) and of the valve law cancel and need not be taken.
            g = prm[P_PS_D] - f / prm[P_A_D] if eta > 0.0 else prm[P_PS_D] + f / prm[P_A_D]
            if g > G_MIN_REL * prm[P_PS_D]:
                if want_u:
                    u_out[i] = eta / (prm[P_A_D] * prm[P_KV_D] * math.sqrt(g))
                nu[i] = theta1 * (eta - prm[P_RHO] * eta_ref) + d
                continue
        u, sat_c = valve_command_scalar(eta, f, prm[P_A_D], prm[P_KV_D], prm[P_PS_D], prm[P_XV_MAX])
        u_out[i] = u
        if lag:
            xv = s[v_off + i]
            nu[m + i] = (u - prm[P_CD] * eta_ref) / prm[P_TAU]
            flow, sat_f = valve_flow_scalar(xv, f, prm[P_A_P], prm[P_KV_P], prm[P_PS_P])
            nu[i] = theta1 * (flow - prm[P_RHO] * xv) + d
        else:
            flow, sat_f = valve_flow_scalar(u, f, prm[P_A_P], prm[P_KV_P], prm[P_PS_P])
            nu[i] = theta1 * (flow - prm[P_RHO] * eta_ref) + d
        saturated = saturated or sat_c or sat_f
    rate = prm[P_R] * tau
    if (th >= prm[P_TH_MAX] and rate > 0.0) or (th <= prm[P_TH_MIN] and rate < 0.0):
        rate = 0.0
    return rate, saturated


@njit(cache=True, nogil=True)
def _clip(th: float, lo: float, hi: float) -> float:
    return min(max(th, lo), hi)


@njit(cache=True, nogil=True)
def _matvec_t(AT: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """out = A v for A given transposed (AT = A^T, C order): axpys over contiguous rows,
    which vectorise without reassociating any sum."""
    out[:] = 0.0
    for c in range(AT.shape[0]):
        vc = v[c]
        if vc != 0.0:
            for r in range(AT.shape[1]):
                out[r] += AT[c, r] * vc


@njit(cache=True, nogil=True)
def _road_step(
    k: int, h: float, W: np.ndarray, Wd: np.ndarray, GT: np.ndarray, s_out: np.ndarray
) -> None:
    """Add the exact response to the road on step k to s_out (in place).

    ``GT[i, j]`` (m x 4 x ns) holds ``j! phi_{j+1}(hL) h Bw[:, i]``, the exact response to
    wheel i's input ``r^j`` on ``r in [0, 1]``. A road without slopes (``Wd`` empty) is
    linear between nodes: the two cubic terms, exact zeros there, are not summed.
    """
    m = W.shape[1]
    ns = s_out.shape[0]
    if Wd.shape[0] == 0:
        for i in range(m):
            c0 = W[k, i]
            c1 = W[k + 1, i] - c0
            if c0 == 0.0 and c1 == 0.0:
                continue
            for r in range(ns):
                s_out[r] += GT[i, 0, r] * c0 + GT[i, 1, r] * c1
        return
    for i in range(m):
        w0, w1 = W[k, i], W[k + 1, i]
        # w(t_k + h r) = c0 + c1 r + c2 r^2 + c3 r^3: cubic Hermite through values and slopes
        c0 = w0
        v0, v1 = Wd[k, i], Wd[k + 1, i]
        c1 = h * v0
        c2 = 3.0 * (w1 - w0) - h * (2.0 * v0 + v1)
        c3 = h * (v0 + v1) - 2.0 * (w1 - w0)
        if c0 == 0.0 and c1 == 0.0 and c2 == 0.0 and c3 == 0.0:
            continue  # the road is flat here (most of a bump run): nothing to add
        for r in range(ns):
            s_out[r] += GT[i, 0, r] * c0 + GT[i, 1, r] * c1 + GT[i, 2, r] * c2 + GT[i, 3, r] * c3


@njit(cache=True, nogil=True)
def _stop(pen: float, pen_d: float, PE: np.ndarray, i: int) -> tuple[float, int]:
    """Force (>= 0) of a stop at penetration ``pen`` > 0 and its regime (1 damping ramp,
    2 full damping, 3 clamped at zero: the damping would pull)."""
    ramp = pen / PE[i, E_RAMP]
    regime = 1
    if ramp >= 1.0:
        ramp = 1.0
        regime = 2
    f = PE[i, E_K] * pen + PE[i, E_K3] * pen * pen * pen + PE[i, E_C] * ramp * pen_d
    if f < 0.0:
        return 0.0, 3
    return f, regime


@njit(cache=True, nogil=True, inline="always")
def plant_residual(
    s: np.ndarray, W: np.ndarray, row: int, PE: np.ndarray, TT: np.ndarray, nb: int,
    nu: np.ndarray, p_off: int, P: int,
) -> tuple[int, bool]:  # fmt: skip
    """The plant elements' residual forces (see ``ridelab.vehicles._elements``) at state
    ``s`` and road ``W[row]``, written to
    ``nu[p_off : p_off + 2m]``: the tyre corrections ``max(0, k_t (y - w) - N0)``, then the
    stop forces in the actuator direction. ``TT`` (m x n) is the deflection map ``dy = T q``;
    ``nb`` the number of body coordinates. ``P`` is the flight pattern whose matrices the
    caller integrates with (bit i: wheel i flies; see :func:`flight_mask`): there the flying
    wheel's ``k_t (y - w)`` is in the linear part, so its residual is what remains, ``-N0``
    while it flies (``P = 0``: the whole correction). Returns a code of every element's
    regime (in contact or flying; each stop off, in its damping ramp, full, or clamped),
    which changes exactly when an element switches, and whether a stop is engaged."""
    mc = PE.shape[0]
    n = TT.shape[1]
    code = 0
    stop_on = False
    for i in range(mc):
        pt = 0.0
        reg_t = 0
        if PE[i, E_TYRE] != 0.0:
            z = PE[i, E_KT] * (s[nb + i] - W[row, i]) - PE[i, E_N0]
            if z > 0.0:
                pt = z
                reg_t = 1
            if (P >> i) & 1:
                pt -= z + PE[i, E_N0]
        dy = 0.0
        dyd = 0.0
        for j in range(n):
            dy += TT[i, j] * s[j]
            dyd += TT[i, j] * s[n + j]
        ps = 0.0
        reg_b = 0
        pen = -dy - PE[i, E_BUMP]
        if pen > 0.0:
            f, reg_b = _stop(pen, -dyd, PE, i)
            ps += f
        reg_r = 0
        pen = dy - PE[i, E_REB]
        if pen > 0.0:
            f, reg_r = _stop(pen, dyd, PE, i)
            ps -= f
        nu[p_off + i] = pt
        nu[p_off + mc + i] = ps
        code = code * 32 + reg_t * 16 + reg_b * 4 + reg_r
        stop_on = stop_on or reg_b != 0 or reg_r != 0
    return code, stop_on


@njit(cache=True, nogil=True, inline="always")
def flight_mask(s: np.ndarray, W: np.ndarray, row: int, PE: np.ndarray, nb: int) -> int:
    """Flight pattern at state ``s`` and road ``W[row]``: bit i set where wheel i's
    unilateral tyre is off the road, ``k_t (y - w) > N0``."""
    P = 0
    for i in range(PE.shape[0]):
        if PE[i, E_TYRE] != 0.0:
            if PE[i, E_KT] * (s[nb + i] - W[row, i]) - PE[i, E_N0] > 0.0:
                P |= 1 << i
    return P


@njit(cache=True, nogil=True)
def plant_residual_rows(
    X: np.ndarray, W: np.ndarray, PE: np.ndarray, TT: np.ndarray, nb: int, out: np.ndarray,
    BqA: np.ndarray, x_dot: np.ndarray,
) -> None:  # fmt: skip
    """:func:`plant_residual` of every row: ``out[k]`` (2m) at state ``X[k]``, road
    ``W[k]``; and, where ``BqA`` (n x 2m, the acceleration rows of ``Bq``) has rows, their
    accelerations added to the lower half of ``x_dot[k]`` (a plain loop: these products are
    small, where a threaded BLAS wakes its threads for nothing)."""
    na, nq = BqA.shape
    for k in range(X.shape[0]):
        p = out[k]
        plant_residual(X[k], W, k, PE, TT, nb, p, 0, 0)
        for j in range(na):
            acc = 0.0
            for c in range(nq):
                acc += BqA[j, c] * p[c]
            x_dot[k, na + j] += acc


@njit(cache=True, nogil=True)
def _road_coeffs(k: int, h: float, W: np.ndarray, Wd: np.ndarray, C: np.ndarray) -> None:
    """Coefficients ``C[i] = (c0, c1, c2, c3)`` of wheel i's road on step k,
    ``w(t_k + h r) = c0 + c1 r + c2 r^2 + c3 r^3`` (as :func:`_road_step` builds them)."""
    for i in range(W.shape[1]):
        w0, w1 = W[k, i], W[k + 1, i]
        C[i, 0] = w0
        if Wd.shape[0] == 0:
            C[i, 1] = w1 - w0
            C[i, 2] = 0.0
            C[i, 3] = 0.0
        else:
            v0, v1 = Wd[k, i], Wd[k + 1, i]
            C[i, 1] = h * v0
            C[i, 2] = 3.0 * (w1 - w0) - h * (2.0 * v0 + v1)
            C[i, 3] = h * (v0 + v1) - 2.0 * (w1 - w0)


@njit(cache=True, nogil=True)
def _road_sub(C: np.ndarray, r0: float, dr: float, D: np.ndarray, wab: np.ndarray) -> None:
    """The same cubic on the sub-interval ``r in [r0, r0 + dr]`` re-parametrised over
    ``[0, 1]`` (coefficients ``D``), and its values at the two ends (``wab``, 2 x m)."""
    for i in range(C.shape[0]):
        c0, c1, c2, c3 = C[i, 0], C[i, 1], C[i, 2], C[i, 3]
        D[i, 0] = c0 + r0 * (c1 + r0 * (c2 + r0 * c3))
        D[i, 1] = dr * (c1 + r0 * (2.0 * c2 + 3.0 * r0 * c3))
        D[i, 2] = dr * dr * (c2 + 3.0 * r0 * c3)
        D[i, 3] = dr * dr * dr * c3
        wab[0, i] = D[i, 0]
        wab[1, i] = D[i, 0] + D[i, 1] + D[i, 2] + D[i, 3]


@njit(cache=True, nogil=True)
def _road_poly(GT: np.ndarray, D: np.ndarray, s_out: np.ndarray) -> None:
    """Add the exact response to the road polynomials ``D`` (m x 4) over one step."""
    ns = s_out.shape[0]
    for i in range(D.shape[0]):
        d0, d1, d2, d3 = D[i, 0], D[i, 1], D[i, 2], D[i, 3]
        if d0 == 0.0 and d1 == 0.0 and d2 == 0.0 and d3 == 0.0:
            continue
        for r in range(ns):
            s_out[r] += GT[i, 0, r] * d0 + GT[i, 1, r] * d1 + GT[i, 2, r] * d2 + GT[i, 3, r] * d3


@njit(cache=True, nogil=True)
def run_lti(s0: np.ndarray, n_steps: int, sub: int, step: Step, road: Road, out: np.ndarray) -> int:
    """Linear closed loop (passive, ideal): s_{k+1} = Phi s_k + road term. Stores every
    ``sub`` steps into ``out`` (row 0 = s0)."""
    s = s0.copy()
    nxt = np.empty_like(s)
    out[0, :] = s
    for k in range(n_steps):
        _matvec_t(step.PhiT, s, nxt)
        _road_step(k, step.h, road.W, road.Wd, step.GT, nxt)
        s[:] = nxt
        if (k + 1) % sub == 0:
            out[(k + 1) // sub, :] = s
    return n_steps


@njit(cache=True, nogil=True, inline="always")
def run_lti_held(
    s: np.ndarray, k_start: int, k_stop: int, sub: int, step: Step, road: Road, hv: np.ndarray,
    out: np.ndarray, nxt: np.ndarray, gh: np.ndarray,
) -> int:  # fmt: skip
    """Linear closed loop with a held input ``hv`` (exact response ``step.GhT``) from step
    ``k_start`` to ``k_stop``; ``s`` advanced in place, outputs every ``sub`` steps. ``nxt``
    and ``gh`` are scratch vectors (ns,), so a call per sample allocates nothing."""
    _matvec_t(step.GhT, hv, gh)
    # the records' arrays taken out once: a call per step with the records themselves costs
    # more than the step (their arrays' reference counts), a third of a sampled run
    PhiT, GT, W, Wd, h = step.PhiT, step.GT, road.W, road.Wd, step.h
    for k in range(k_start, k_stop):
        _held(s, k, h, PhiT, GT, W, Wd, gh, nxt)
        if (k + 1) % sub == 0:
            out[(k + 1) // sub, :] = s
    return k_stop


@njit(cache=True, nogil=True)
def _held(
    s: np.ndarray, k: int, h: float, PhiT: np.ndarray, GT: np.ndarray, W: np.ndarray,
    Wd: np.ndarray, gh: np.ndarray, nxt: np.ndarray,
) -> None:  # fmt: skip
    """Step ``k`` of the linear closed loop under a held input whose exact response over
    the step is ``gh`` (ns): ``s <- Phi s + road term + gh`` in place (``nxt``: scratch,
    ns). The one copy of this step: :func:`run_lti_held` and the environments' cars take
    it (on arrays, not records: a call per step with records costs more than the step)."""
    _matvec_t(PhiT, s, nxt)
    _road_step(k, h, W, Wd, GT, nxt)
    for r in range(s.shape[0]):
        s[r] = nxt[r] + gh[r]


@njit(cache=True, nogil=True, inline="always")
def measure(
    s: np.ndarray, w: np.ndarray, hv: np.ndarray, YsT: np.ndarray, YwT: np.ndarray,
    YhT: np.ndarray, bias: np.ndarray, std: np.ndarray, noise: np.ndarray, y: np.ndarray,
) -> None:  # fmt: skip
    """Sampled sensors ``y = Ys s + Yw w + Yh hv + bias + std * noise`` (maps transposed)
    into the first ``len(bias)`` entries of ``y``."""
    p = bias.shape[0]
    for i in range(p):
        y[i] = bias[i] + std[i] * noise[i]
    for c in range(YsT.shape[0]):
        sc = s[c]
        if sc != 0.0:
            for i in range(p):
                y[i] += YsT[c, i] * sc
    for c in range(YwT.shape[0]):
        for i in range(p):
            y[i] += YwT[c, i] * w[c]
    for c in range(YhT.shape[0]):
        for i in range(p):
            y[i] += YhT[c, i] * hv[c]


@njit(cache=True, nogil=True, inline="always")
def _record(
    out_h: np.ndarray, out_st: np.ndarray, row: int, hv: np.ndarray, st: np.ndarray
) -> None:
    for i in range(hv.shape[0]):
        out_h[row, i] = hv[i]
    for i in range(out_st.shape[1]):
        out_st[row, i] = st[i]


def drive_sampled(
    step_fn: Callable[[float, np.ndarray, np.ndarray, np.ndarray], None], smp: Sampling,
    ss: SampledState, s: np.ndarray, th: np.ndarray, n_steps: int, step: Step, road: Road,
    law: Law, el: Elements, outs: Outputs,
) -> int:  # fmt: skip
    """Sampled law under zero-order hold, from step ``ss.ist[0]`` to ``n_steps``.

    Every ``smp.sps`` steps the sensors are measured and ``step_fn(t, y, st, ucmd)`` writes
    a new command, which becomes the held input ``hv`` ``smp.d_steps`` steps later
    (``pending`` holds it meanwhile). Between events the plant is advanced by
    :func:`run_lti_held` or, for a force loop tracking the held force (or a plant with
    elements, ``law`` then :func:`no_law`), :func:`run_force_loop`. ``ss.ist`` makes the
    run resumable when the force loop returns early to be re-linearised; returns the step
    reached, or ``-(k + 1)`` if the law wrote a non-finite force at step ``k``. The law's
    state is recorded at the output rows, like the held input. The same source runs
    compiled (``step_fn`` a numba function) or as plain Python (``drive_sampled_py``:
    ``step_fn`` any Python callable).
    """
    ist, hv, pending, y, ucmd = ss.ist, ss.hv, ss.pending, ss.y, ss.ucmd
    out_h, out_st, st = ss.out_h, ss.out_st, ss.st
    sub, sps, d_steps, h, W = outs.sub, smp.sps, smp.d_steps, step.h, road.W
    YqT = smp.YqT
    k, next_sample, next_apply, n = ist[0], ist[1], ist[2], ist[3]
    nxt = np.empty(s.shape[0])
    gh = np.empty(s.shape[0])
    while k < n_steps:
        if k == next_apply:
            for i in range(hv.shape[0]):
                hv[i] = pending[i]
            next_apply = -1
        if k == next_sample:
            measure(s, W[k], hv, smp.YsT, smp.YwT, smp.YhT, smp.bias, smp.std, smp.noise[n], y)
            if YqT.shape[0] > 0:
                plant_residual(s, W, k, el.PE, el.TT, el.nb, ss.pq, 0, 0)
                for c in range(YqT.shape[0]):
                    for i in range(YqT.shape[1]):
                        y[i] += YqT[c, i] * ss.pq[c]
            p0 = smp.bias.shape[0]
            for e in range(smp.PVr.shape[0]):  # the road preview, after the sensors
                y[p0 + e] = smp.PV[n + smp.PVr[e], smp.PVc[e]]
            step_fn(k * h, y, st, ucmd)
            for i in range(ucmd.shape[0]):
                if not np.isfinite(ucmd[i]):  # the law's bug: stop here, the caller says so
                    ist[0], ist[1], ist[2], ist[3] = k, next_sample, next_apply, n
                    return -(k + 1)
            n += 1
            if d_steps == 0:
                for i in range(hv.shape[0]):
                    hv[i] = ucmd[i]
            else:
                for i in range(hv.shape[0]):
                    pending[i] = ucmd[i]
                next_apply = k + d_steps
            next_sample += sps
        if k % sub == 0:
            _record(out_h, out_st, k // sub, hv, st)
        k_stop = min(next_sample, n_steps)
        if next_apply >= 0:
            k_stop = min(k_stop, next_apply)
        if smp.force_loop:
            k_new = run_force_loop(s, th, k, k_stop, n_steps, 0.0, step, road, law, el, outs, hv)
        else:
            k_new = run_lti_held(s, k, k_stop, sub, step, road, hv, outs.out, nxt, gh)
        # outputs strictly inside (k, k_new] were written by the advance; record the held
        # input for those output rows too
        for kk in range(k + 1, k_new):
            if kk % sub == 0:
                _record(out_h, out_st, kk // sub, hv, st)
        k = k_new
        if k < k_stop:  # the force loop asks to be re-linearised
            break
    if k == n_steps:
        _record(out_h, out_st, k // sub, hv, st)
    ist[0], ist[1], ist[2], ist[3] = k, next_sample, next_apply, n
    return k


drive_sampled_py = drive_sampled
drive_sampled = njit(nogil=True)(drive_sampled)
# the same source inlined where its law is a known function (its callers' IR holds the law
# itself, not a pointer to it, so that caller can be cached)
_drive_sampled_inline = njit(nogil=True, inline="always")(drive_sampled_py)


@njit(cache=True, nogil=True)
def drive_sampled_gain(
    smp: Sampling, ss: SampledState, s: np.ndarray, th: np.ndarray, n_steps: int, step: Step,
    road: Road, law: Law, el: Elements, outs: Outputs,
) -> int:  # fmt: skip
    """:func:`drive_sampled` of a static gain law (``controllers._gain_step.gain_step``),
    compiled once into numba's cache: ``drive_sampled`` itself takes the law's function as
    an argument, which numba compiles again in every process."""
    return _drive_sampled_inline(gain_step, smp, ss, s, th, n_steps, step, road, law, el, outs)


@njit(cache=True, nogil=True)
def _etd2(
    s: np.ndarray, theta: float, hs: float, ds: float, lv: int, P: int, law: Law, el: Elements,
    scr: Scratch,
) -> tuple[float, int, int, bool]:  # fmt: skip
    """One ETD2RK step of length ``hs`` from ``s`` into ``scr.a`` (``s`` unchanged), with the
    matrices of element level ``lv`` and flight pattern ``P``, the road polynomial
    ``scr.D`` (values ``scr.wab`` at the ends), the held input's response and the actuator
    and plant-element residuals. Returns (theta_hat after the step, the elements' regime
    codes at both stages, saturated); when pattern ``P`` is not formed, sets ``el.miss``
    and returns at once (``scr.a`` undefined)."""
    if el.have[lv, P] == 0:
        el.miss[0] = 1 + P
        return theta, 0, 0, False
    PhiT, GT, Gn1T, Gn2T = el.PhiA[lv, P], el.GA[lv, P], el.Gn1A[lv, P], el.Gn2A[lv, P]
    gh, wab, a, corr = scr.ghA[lv, P], scr.wab, scr.a, scr.corr
    nu0, nu1, dnu, ev = scr.nu0, scr.nu1, scr.dnu, scr.ev
    ns = s.shape[0]
    na = Gn1T.shape[0]
    prm = law.prm
    lo, hi = prm[P_TH_MIN], prm[P_TH_MAX]
    for c in range(law.n_road):
        ev[c] = wab[0, c]
    r0, sa = _residual(ds, s, theta, law, nu0, scr, False)
    code0, _ = plant_residual(s, wab, 0, el.PE, el.TT, el.nb, nu0, el.p_off, P)
    _matvec_t(PhiT, s, a)
    _matvec_t(Gn1T, nu0, corr)
    for r in range(ns):
        a[r] += corr[r] + gh[r]
    _road_poly(GT, scr.D, a)
    th_a = _clip(theta + hs * r0, lo, hi)
    for c in range(law.n_road):
        ev[c] = wab[1, c]
    r1, sb = _residual(ds, a, th_a, law, nu1, scr, False)
    code1, _ = plant_residual(a, wab, 1, el.PE, el.TT, el.nb, nu1, el.p_off, P)
    for c in range(na):
        dnu[c] = nu1[c] - nu0[c]
    _matvec_t(Gn2T, dnu, corr)
    for r in range(ns):
        a[r] += corr[r]
    return _clip(theta + 0.5 * hs * (r0 + r1), lo, hi), code0, code1, sa or sb


@njit(cache=True, nogil=True)
def run_force_loop(
    s: np.ndarray, th: np.ndarray, k_start: int, n_steps: int, k_final: int, t0: float,
    step: Step, road: Road, law: Law, el: Elements, outs: Outputs, hv: np.ndarray,
) -> int:  # fmt: skip
    """Valve-controlled closed loop from step ``k_start``; state ``s`` and the one-element
    ``th`` are advanced in place. Returns the step index reached: ``n_steps`` when done, or
    earlier when theta_hat drifted more than ``law.relin_tol`` (relative) from the theta_ref
    of ``L`` (the caller re-forms the matrices and calls again). Outputs every ``outs.sub``
    steps: state, theta_hat and the valve command at that state; ``t0`` is the time of step
    0 (the disturbance's clock).

    General virtual forces: ``law.KET`` with ``n_road`` road rows then the rows of the held
    input ``hv`` (the force of a sampled virtual law), whose exact response is
    ``step.GhT``. The run stops at ``n_steps`` (a sample instant, say); ``k_final`` is the
    last step of the whole run, where the command at the final state is stored.

    Plant elements (``el``; none: :func:`no_elements`): their residual forces
    (:func:`plant_residual`) are the residual channels from ``el.p_off`` on. Each step uses
    the matrices of its flight pattern (the wheels off the road at its start) at level 0,
    in which a flying wheel's tyre is removed exactly, so the residual is zero (in contact,
    off the stops) or constant (``-N0`` of a flying wheel) and the step exact. A step over
    which an element switches, or on which a stop is engaged (an explicit residual), is
    redone as ``el.n1`` sub-steps, and a sub-step over which one switches as ``el.n2``
    finer ones, the road re-parametrised on each (:func:`_element_step`). With
    ``law.m = 0`` (:func:`no_law`) the loop has no hydraulics (a linear law or a passive
    car with elements).

    A step that needs a flight pattern whose matrices are not formed yet (``el.have``) is
    not taken: the run stops before it, with ``s``, ``th`` and the counters as they were at
    its start and ``el.miss`` set to ``1 + P``; the caller forms pattern ``P``
    (:func:`~ridelab.simulation._plant_elements.form_missing_pattern`) and calls again from
    the step returned, which then runs exactly as with every pattern formed beforehand.
    """
    h, W, Wd, sub = step.h, road.W, road.Wd, outs.sub
    out, out_th, out_u, counters = outs.out, outs.out_th, outs.out_u, outs.counters
    prm, m, n_road = law.prm, law.m, law.n_road
    PE, nb = el.PE, el.nb
    ns = s.shape[0]
    na = step.Gn1T.shape[0]
    ne = law.KET.shape[0]
    nh = step.GhT.shape[0]
    npe = PE.shape[0]
    mw = W.shape[1]
    n_pat = el.PhiA.shape[1]
    scr = Scratch(
        np.zeros(na), np.zeros(na), np.zeros(na), np.zeros(m), np.zeros(3 * m), np.empty(ns),
        np.empty(ns), np.zeros(ne), np.zeros(ns), np.zeros((3, n_pat, ns)), np.zeros((mw, 4)),
        np.zeros((mw, 4)), np.zeros((2, mw)),
    )  # fmt: skip
    ev, gh, ghA, a, corr = scr.ev, scr.gh, scr.ghA, scr.a, scr.corr
    nu0, nu1, dnu = scr.nu0, scr.nu1, scr.dnu
    for c in range(ne - n_road):
        ev[n_road + c] = hv[c]
    if nh > 0:
        _matvec_t(step.GhT, hv, gh)
    lo, hi = prm[P_TH_MIN], prm[P_TH_MAX]
    th_ref = prm[P_TH_REF]
    theta = th[0]
    if npe > 0 and nh > 0:
        for lv in range(3):
            for q in range(n_pat):
                _matvec_t(el.GhA[lv, q], hv, ghA[lv, q])
    s_keep = np.empty(ns if npe > 0 else 0)  # a step's start, kept while elements act
    k = k_start
    while k < n_steps:
        t = t0 + k * h
        Phi_u, GT_u, Gn1_u, Gn2_u, gh_u = step.PhiT, step.GT, step.Gn1T, step.Gn2T, gh
        P = 0
        if npe > 0:
            P = flight_mask(s, W, k, PE, nb)
            if el.have[0, P] == 0:
                el.miss[0] = 1 + P
                break
            Phi_u, GT_u, Gn1_u, Gn2_u = el.PhiA[0, P], el.GA[0, P], el.Gn1A[0, P], el.Gn2A[0, P]
            gh_u = ghA[0, P]
        d = disturbance_mean_scalar(t, t + h, prm[P_DAMP])
        for c in range(n_road):
            ev[c] = W[k, c]
        rate0, sat0 = _residual(d, s, theta, law, nu0, scr, True)
        code0, stop0, code1, stop1 = 0, False, 0, False
        if npe > 0:
            code0, stop0 = plant_residual(s, W, k, PE, el.TT, nb, nu0, el.p_off, P)
        if k % sub == 0:
            out_u[k // sub, :] = scr.u
        _matvec_t(Phi_u, s, a)
        _matvec_t(Gn1_u, nu0, corr)
        for r in range(ns):
            a[r] += corr[r]
        _road_step(k, h, W, Wd, GT_u, a)
        if nh > 0:
            for r in range(ns):
                a[r] += gh_u[r]
        th_a = _clip(theta + h * rate0, lo, hi)
        for c in range(n_road):
            ev[c] = W[k + 1, c]
        rate1, sat1 = _residual(d, a, th_a, law, nu1, scr, False)
        if npe > 0:
            code1, stop1 = plant_residual(a, W, k + 1, PE, el.TT, nb, nu1, el.p_off, P)
        if code0 == code1 and not (stop0 or stop1):
            for c in range(na):
                dnu[c] = nu1[c] - nu0[c]
            _matvec_t(Gn2_u, dnu, corr)
            for r in range(ns):
                s[r] = a[r] + corr[r]
            theta = _clip(theta + 0.5 * h * (rate0 + rate1), lo, hi)
        else:
            # an element switches over the step, or a stop is engaged (its force is an
            # explicit residual): redo the step from s in sub-steps
            _road_coeffs(k, h, W, Wd, scr.C)
            for r in range(ns):
                s_keep[r] = s[r]
            n_el, n_sw = counters[1], counters[2]
            sat_el = _element_step(s, theta, t, h, law, el, scr, th, counters)
            if el.miss[0] != 0:  # a sub-step needs a pattern not formed: stop before the step
                for r in range(ns):
                    s[r] = s_keep[r]
                counters[1], counters[2] = n_el, n_sw
                break
            sat1 = sat_el or sat1
            theta = th[0]
        if sat0 or sat1:
            counters[0] += 1
        k += 1
        if k % sub == 0:
            out[k // sub, :] = s
            out_th[k // sub] = theta
            if abs(theta - th_ref) > law.relin_tol * th_ref:
                break
    th[0] = theta
    if k == k_final:  # the command at the final state
        for c in range(n_road):
            ev[c] = W[k, c]
        _residual(0.0, s, theta, law, nu0, scr, True)
        out_u[k // sub, :] = scr.u
    return k


@njit(cache=True, nogil=True)
def _element_step(
    s: np.ndarray, theta: float, t: float, h: float, law: Law, el: Elements, scr: Scratch,
    th: np.ndarray, counters: np.ndarray,
) -> bool:  # fmt: skip
    """A step of :func:`run_force_loop` over which a plant element switches or a stop is
    engaged, as ``el.n1`` sub-steps (level 1), each split into ``el.n2`` (level 2) where an
    element switches over it; every sub-step with the matrices of its own flight pattern
    (road polynomial ``scr.C`` of the step). ``s`` is advanced in place and theta_hat
    written to ``th[0]``; returns whether the valve saturated. Returns at once, with ``s``
    part-advanced, when a sub-step needs a flight pattern not formed (``el.miss`` set): the
    caller restores the step's start and stops."""
    ns = s.shape[0]
    n1, n2 = el.n1, el.n2
    C, D, wab, a = scr.C, scr.D, scr.wab, scr.a
    damp = law.prm[P_DAMP]
    sat = False
    counters[1] += 1
    h1, dr1 = h / n1, 1.0 / n1
    for j in range(n1):
        r0 = j * dr1
        _road_sub(C, r0, dr1, D, wab)
        t1 = t + j * h1
        d = disturbance_mean_scalar(t1, t1 + h1, damp)
        P = flight_mask(s, wab, 0, el.PE, el.nb)
        th_new, c0, c1, sat1 = _etd2(s, theta, h1, d, 1, P, law, el, scr)
        if el.miss[0] != 0:
            return False
        if c0 == c1:
            for r in range(ns):
                s[r] = a[r]
            theta = th_new
            sat = sat or sat1
            continue
        counters[2] += 1
        h2, dr2 = h1 / n2, dr1 / n2
        for i in range(n2):
            _road_sub(C, r0 + i * dr2, dr2, D, wab)
            t2 = t1 + i * h2
            d = disturbance_mean_scalar(t2, t2 + h2, damp)
            P = flight_mask(s, wab, 0, el.PE, el.nb)
            theta, c0, c1, sat2 = _etd2(s, theta, h2, d, 2, P, law, el, scr)
            if el.miss[0] != 0:
                return False
            for r in range(ns):
                s[r] = a[r]
            sat = sat or sat2
    th[0] = theta
    return sat


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def output_products(
    S: np.ndarray, n_read: int, W: np.ndarray, LA: np.ndarray, BwA: np.ndarray, H: np.ndarray,
    out_xdot: np.ndarray, out_fa: np.ndarray,
) -> None:  # fmt: skip
    """Per output row k: the state derivative ``out_xdot[k] = [q_dot; LA S[k, :n_read] +
    BwA W[k]]`` (``LA``, ``BwA``: the acceleration rows of the plant on ``[x; f]`` where the
    forces are states (force loops), on ``x`` alone for the passive car; the upper half
    copies the velocities) and the virtual force ``out_fa[k] = H x_k`` (``H`` may have zero
    rows).

    Row-wise dot products with reassociation allowed (these are outputs, not state: summing
    in another order changes them by rounding only) so they vectorise; a plain loop instead
    of BLAS because these products are small and strided, where a threaded BLAS spends more
    time waking threads than computing.
    """
    n = S.shape[0]
    na = LA.shape[0]
    m = W.shape[1]
    nh, nx = H.shape
    for k in range(n):
        for j in range(na):
            out_xdot[k, j] = S[k, na + j]
            acc = 0.0
            for c in range(n_read):
                acc += LA[j, c] * S[k, c]
            for c in range(m):
                acc += BwA[j, c] * W[k, c]
            out_xdot[k, na + j] = acc
        for i in range(nh):
            acc = 0.0
            for c in range(nx):
                acc += H[i, c] * S[k, c]
            out_fa[k, i] = acc


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def output_products_applied(
    X: np.ndarray, F: np.ndarray, W: np.ndarray, LA: np.ndarray, LB: np.ndarray,
    BwA: np.ndarray, out_xdot: np.ndarray,
) -> None:  # fmt: skip
    """As :func:`output_products` where the applied force ``F`` (N, m) is not a state
    (ideal actuation): ``out_xdot[k] = [q_dot; LA x_k + LB F_k + BwA W[k]]``."""
    n = X.shape[0]
    na, nx = LA.shape
    nf = LB.shape[1]
    m = W.shape[1]
    for k in range(n):
        for j in range(na):
            out_xdot[k, j] = X[k, na + j]
            acc = 0.0
            for c in range(nx):
                acc += LA[j, c] * X[k, c]
            for c in range(nf):
                acc += LB[j, c] * F[k, c]
            for c in range(m):
                acc += BwA[j, c] * W[k, c]
            out_xdot[k, na + j] = acc


def no_law() -> Law:
    """The :class:`Law` of a loop without hydraulics (a linear law, a passive car with
    plant elements): no channels, theta_hat fixed at 1."""
    prm = np.zeros(N_PRM)
    prm[[P_TH_REF, P_TH_MIN, P_TH_MAX]] = 1.0
    z = np.zeros((0, 0))
    return Law(0, 0, z, z, 0, prm, 0, 0, math.inf)


def no_elements(ns: int, m: int) -> Elements:
    """The :class:`Elements` of a plant without elements (``ns`` states, ``m`` corners)."""
    z = np.zeros((3, 1, 0, ns))
    return Elements(np.zeros((0, N_E)), np.zeros((0, 1)), 0, 0, np.zeros((3, 1, ns, ns)),
                    np.zeros((3, 1, m, 4, ns)), z, z, z, 1, 1, np.ones((3, 1), np.int64),
                    np.zeros(1, np.int64))  # fmt: skip


def renamed(func: Callable[..., object], name: str) -> Callable[..., object]:
    """A copy of the Python function ``func`` called ``name``, to compile a second variant of
    it (serial and threaded, say): numba's cache files a function under its qualified name
    and line, not its compile flags, so two variants of one function share one cache entry
    and the second process to load it gets whichever was written last (the threaded vector
    env ran its cars one after the other, measured, until they were told apart)."""
    fn = cast("types.FunctionType", func)
    out = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    out.__qualname__ = name
    out.__doc__ = fn.__doc__
    out.__module__ = fn.__module__
    out.__annotations__ = dict(fn.__annotations__)
    return out


def entry_point(kernel: Callable[..., object], args: tuple) -> Callable[..., object]:
    """The compiled entry of ``kernel`` for the types of ``args``, to call many times with
    arguments of exactly those types: it skips numba's type dispatch, which for records
    (namedtuples of arrays) costs about 5 us a call, a third of an environment step.
    The caller owns the promise: every later call passes the same records and arrays of
    the same dtype, dimensions and C layout (the entry does not check them)."""
    from numba import typeof

    sig = tuple(typeof(x) for x in args)
    kernel.compile(sig)  # type: ignore[attr-defined]  # compiles, or loads numba's cache
    return kernel.overloads[sig].entry_point  # type: ignore[attr-defined]


def warm_up() -> float:
    """Compile (or load from numba's cache) every kernel once; returns the seconds it took."""
    import time

    t0 = time.perf_counter()
    ns, m = 3, 1
    W = np.zeros((3, m))
    GnT = np.zeros((m, ns))
    step = Step(1e-3, np.eye(ns), np.zeros((m, 4, ns)), GnT, GnT, np.zeros((0, ns)))
    road = Road(W, W)
    out = np.zeros((3, ns))
    run_lti(np.zeros(ns), 2, 1, step, road, out)
    prm = np.zeros(N_PRM)
    prm[[P_THETA1, P_A_D, P_KV_D, P_PS_D, P_A_P, P_KV_P, P_PS_P, P_TH_REF]] = 1.0
    prm[P_XV_MAX] = math.inf
    prm[P_TH_MIN], prm[P_TH_MAX] = 0.5, 2.0
    law = Law(m, ns, np.zeros((ns, 3 * m)), np.zeros((0, 3 * m)), 0, prm, ns - m, ns, 1e-2)
    outs = Outputs(1, out, np.zeros(3), np.zeros((3, m)), np.zeros(3, dtype=np.int64))
    run_force_loop(np.zeros(ns), np.ones(1), 0, 2, 2, 0.0, step, road, law,
                   no_elements(ns, m), outs, np.zeros(0))  # fmt: skip
    D = np.zeros(m * 2)
    one = np.zeros(1, dtype=np.int64)  # one sensor, one preview signal
    smp = Sampling(1, 0, False, np.zeros((ns, 1)), np.zeros((m, 1)), np.zeros((m, 1)),
                   np.zeros((0, 1)), np.zeros(1), np.zeros(1), np.zeros((3, 1)),
                   np.zeros((3, 1)), one, one)  # fmt: skip
    ss = SampledState(D, np.array([0, 0, -1, 0], dtype=np.int64), np.zeros(m), np.zeros(m),
                      np.zeros(2), np.zeros(m), np.zeros(2 * m), np.zeros((3, m)),
                      np.zeros((3, 0)))  # fmt: skip
    drive_sampled_gain(smp, ss, np.zeros(ns), np.ones(1), 2, step, road, no_law(),
                       no_elements(ns, m), outs)  # fmt: skip
    x = np.zeros((2, 2))
    output_products(x, 2, x, np.zeros((1, 2)), np.zeros((1, 2)), x, x, x)
    output_products_applied(x, x, x, np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), x)
    return time.perf_counter() - t0
