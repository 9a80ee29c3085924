"""Compiled stepping of N cars under held forces: the batched core of the environments.

Each car is the exact discretisation of the engine's closed loop of a sampled law with
ideal actuators (:func:`ridelab.simulation._linear.closed_loop`): ``s_{k+1} = Phi s_k +
road term + Gh u`` with the road linear (or cubic Hermite) between nodes and the action
``u`` held over the control period. The same arithmetic as the engine's
``run_lti_held``, so a policy in the environment and the same law in ``simulate`` give the
same trajectory. Per physics step the kernel also advances the ISO 2631-1 Wk filter of the
vertical acceleration at the CG (direct form II transposed second-order sections, as
``scipy.signal.sosfilt``) and accumulates the reward terms.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ridelab.simulation._kernel import _matvec_t, _road_step

__all__ = ["N_TERMS", "T_AW2", "T_POWER", "T_TRAVEL2", "T_TRAVEL_MAX", "T_TYRE2", "step_cars"]

# layout of the per-car reward terms accumulated over one control period
T_AW2 = 0  # mean of the squared Wk-weighted CG vertical acceleration ((m/s^2)^2)
T_TRAVEL2 = 1  # mean over steps and corners of (deflection / y_max)^2
T_TYRE2 = 2  # mean over steps and corners of (dynamic tyre load / static load)^2
T_POWER = 3  # mean actuator mechanical power sum_i |F_i s_i'| (W)
T_TRAVEL_MAX = 4  # largest |deflection| / y_max in the period
T_LIFT = 5  # 1 if a wheel's total load went negative in the period
T_FINITE = 6  # 0 if the state stopped being finite
T_RATE = 7  # mean over corners of the squared change of the scaled action
N_TERMS = 8


@njit(cache=True, nogil=True)
def _sos_step(sos: np.ndarray, z: np.ndarray, x: float) -> float:
    """One sample through second-order sections in direct form II transposed (in place)."""
    y = x
    for j in range(sos.shape[0]):
        b0, b1, b2, a1, a2 = sos[j, 0], sos[j, 1], sos[j, 2], sos[j, 4], sos[j, 5]
        out = b0 * y + z[j, 0]
        z[j, 0] = b1 * y - a1 * out + z[j, 1]
        z[j, 1] = b2 * y - a2 * out
        y = out
    return y


@njit(cache=True, nogil=True)
def _sample_terms(
    s: np.ndarray, hv: np.ndarray, w: np.ndarray, acc_row: np.ndarray, T: np.ndarray,
    tyre: np.ndarray, W0: np.ndarray, y_max: float, sos: np.ndarray,
    z: np.ndarray, terms: np.ndarray,
) -> None:  # fmt: skip
    """Reward terms of one physics sample (state ``s``, force ``hv``, road ``w``); ``T``
    maps the coordinates q to the deflections, so ``T q`` and ``T q_dot`` are the travel
    and its rate."""
    n = T.shape[1]
    nx = 2 * n
    m = hv.shape[0]
    nb = n - m  # body coordinates: the wheels' positions follow them in q
    a = 0.0
    for c in range(nx):
        a += acc_row[c] * s[c]
    for i in range(m):
        a += acc_row[nx + i] * hv[i] + acc_row[nx + m + i] * w[i]
    aw = _sos_step(sos, z, a)
    terms[T_AW2] += aw * aw
    tr2 = 0.0
    ty2 = 0.0
    power = 0.0
    for i in range(m):
        d = 0.0
        r = 0.0
        for c in range(n):
            d += T[i, c] * s[c]
            r += T[i, c] * s[n + c]
        ratio = abs(d) / y_max
        tr2 += ratio * ratio
        if ratio > terms[T_TRAVEL_MAX]:
            terms[T_TRAVEL_MAX] = ratio
        dyn = tyre[i] * (w[i] - s[nb + i])  # k_t (road - wheel): load above static
        q = dyn / W0[i]
        ty2 += q * q
        if W0[i] + dyn < 0.0:
            terms[T_LIFT] = 1.0
        power += abs(hv[i] * r)
    terms[T_TRAVEL2] += tr2 / m
    terms[T_TYRE2] += ty2 / m
    terms[T_POWER] += power


@njit(cache=True, nogil=True)
def _road_step_linear(k: int, W: np.ndarray, GT: np.ndarray, s_out: np.ndarray) -> None:
    """The engine's road step for a road without slopes (linear between nodes): the same
    sums without the two cubic terms, which are exact zeros there."""
    m = W.shape[1]
    ns = s_out.shape[0]
    for i in range(m):
        c0 = W[k, i]
        c1 = W[k + 1, i] - c0
        if c0 == 0.0 and c1 == 0.0:
            continue
        for r in range(ns):
            s_out[r] += GT[i, 0, r] * c0 + GT[i, 1, r] * c1


@njit(cache=True, nogil=True)
def _advance_one(
    c: int, S: np.ndarray, Z: np.ndarray, K: np.ndarray, n_sub: int, h: float, W: np.ndarray,
    Wd: np.ndarray, PhiT: np.ndarray, GT: np.ndarray, GhT: np.ndarray, hv: np.ndarray,
    acc_row: np.ndarray, T: np.ndarray, tyre: np.ndarray, W0: np.ndarray,
    y_max: np.ndarray, sos: np.ndarray, terms: np.ndarray, final: bool, nxt: np.ndarray,
    gh: np.ndarray, hv_old: np.ndarray, d_steps: int, gh_old: np.ndarray,
) -> None:  # fmt: skip
    """Car ``c``: ``n_sub`` physics steps from step ``K[c]`` under the held force ``hv[c]``
    (the first ``d_steps`` still under the previous force ``hv_old[c]``: the actuation
    delay); the reward terms of the samples at the start of each step (and of the final
    state if ``final``) are averaged into ``terms[c]``."""
    s = S[c]
    ns = s.shape[0]
    pc = c if PhiT.shape[0] > 1 else 0
    for j in range(terms.shape[1]):
        terms[c, j] = 0.0
    terms[c, T_FINITE] = 1.0
    _matvec_t(GhT[pc], hv[c], gh)
    if d_steps > 0:
        _matvec_t(GhT[pc], hv_old[c], gh_old)
    k0 = K[c]
    n_samples = 0
    for k in range(k0, k0 + n_sub):
        late = k - k0 < d_steps
        force = hv_old[c] if late else hv[c]
        g = gh_old if late else gh
        _sample_terms(s, force, W[c, k], acc_row[pc], T[pc], tyre[pc], W0[pc],
                      y_max[pc], sos, Z[c], terms[c])  # fmt: skip
        n_samples += 1
        _matvec_t(PhiT[pc], s, nxt)
        if Wd.shape[1] == 0:
            _road_step_linear(k, W[c], GT[pc], nxt)
        else:
            _road_step(k, h, W[c], Wd[c], GT[pc], nxt)
        for r in range(ns):
            s[r] = nxt[r] + g[r]
    if final:
        # the force of the last physics step: a delay of a whole period moves the new one to
        # the episode's end, where it never acts (simulate's last output row agrees)
        last = hv_old[c] if d_steps >= n_sub else hv[c]
        _sample_terms(s, last, W[c, k0 + n_sub], acc_row[pc], T[pc], tyre[pc], W0[pc],
                      y_max[pc], sos, Z[c], terms[c])  # fmt: skip
        n_samples += 1
    for j in (T_AW2, T_TRAVEL2, T_TYRE2, T_POWER):
        terms[c, j] /= n_samples
    for r in range(ns):
        if not np.isfinite(s[r]):
            terms[c, T_FINITE] = 0.0
    K[c] = k0 + n_sub


@njit(cache=True, nogil=True)
def _observe_one(
    c: int, S: np.ndarray, K: np.ndarray, W: np.ndarray, hv: np.ndarray, YsT: np.ndarray,
    YwT: np.ndarray, YhT: np.ndarray, preview: np.ndarray, noise: np.ndarray, obs: np.ndarray,
) -> None:  # fmt: skip
    """Sensors of car ``c`` at its current step (the force held so far in ``hv``), plus the
    road ``preview`` steps ahead of each wheel, into ``obs[c]`` (float32)."""
    pc = c if YsT.shape[0] > 1 else 0
    s = S[c]
    k = K[c]
    p = YsT.shape[2]
    m = hv.shape[1]
    for i in range(p):
        v = noise[c, i]
        for r in range(YsT.shape[1]):
            v += YsT[pc, r, i] * s[r]
        for r in range(m):
            v += YwT[pc, r, i] * W[c, k, r] + YhT[pc, r, i] * hv[c, r]
        obs[c, i] = v
    j = p
    n_nodes = W.shape[1]
    for d in preview:
        kk = min(k + d, n_nodes - 1)
        for r in range(m):
            obs[c, j] = W[c, kk, r]
            j += 1


def step_cars(
    S: np.ndarray, Z: np.ndarray, K: np.ndarray, n_sub: int, h: float, W: np.ndarray,
    Wd: np.ndarray, PhiT: np.ndarray, GT: np.ndarray, GhT: np.ndarray, hv: np.ndarray,
    acc_row: np.ndarray, T: np.ndarray, tyre: np.ndarray, W0: np.ndarray,
    y_max: np.ndarray, sos: np.ndarray, terms: np.ndarray, YsT: np.ndarray, YwT: np.ndarray,
    YhT: np.ndarray, preview: np.ndarray, noise: np.ndarray, obs: np.ndarray,
    active: np.ndarray, actions: np.ndarray, limit: float, weights: np.ndarray,
    prev: np.ndarray, rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray,
    aw2_sum: np.ndarray, samples: np.ndarray, n_steps: int, stop_on_travel: bool,
    hv_old: np.ndarray, d_steps: int,
) -> None:  # fmt: skip
    """Advance every car with ``active[c]`` by one control period under its scaled action
    (clipped to [-1, 1], times ``limit`` N; applied ``d_steps`` physics steps late, the
    previous force held until then), observe it, and write its reward (``weights``
    = comfort, travel, tyre, power, rate), termination and truncation; cars run in parallel
    (numba ``prange``). Matrices with a leading axis of 1 are shared by all cars (no domain
    randomisation of the car)."""
    n = S.shape[0]
    ns = S.shape[1]
    m = hv.shape[1]
    for c in prange(n):
        if not active[c]:
            rewards[c] = 0.0
            terminated[c] = False
            truncated[c] = False
            continue
        rate = 0.0
        for i in range(m):
            a = min(max(actions[c, i], -1.0), 1.0)
            hv_old[c, i] = hv[c, i]
            prev[c, i] = hv[c, i] / limit
            hv[c, i] = a * limit
            rate += (a - prev[c, i]) ** 2
        rate /= m
        final = K[c] + n_sub >= n_steps
        nxt = np.empty(ns)
        gh = np.empty(ns)
        gh_old = np.empty(ns)
        _advance_one(c, S, Z, K, n_sub, h, W, Wd, PhiT, GT, GhT, hv, acc_row, T, tyre, W0,
                     y_max, sos, terms, final, nxt, gh, hv_old, d_steps, gh_old)  # fmt: skip
        _observe_one(c, S, K, W, hv, YsT, YwT, YhT, preview, noise, obs)
        t = terms[c]
        n_samp = n_sub + (1 if final else 0)
        aw2_sum[c] += t[T_AW2] * n_samp
        samples[c] += n_samp
        t[T_RATE] = rate
        rewards[c] = -(weights[0] * t[T_AW2] + weights[1] * t[T_TRAVEL2]
                       + weights[2] * t[T_TYRE2] + weights[3] * t[T_POWER] / 1e3
                       + weights[4] * rate)  # fmt: skip
        term = t[T_FINITE] < 0.5 or (stop_on_travel and t[T_TRAVEL_MAX] > 1.0)
        terminated[c] = term
        truncated[c] = (not term) and K[c] >= n_steps


@njit(cache=True, nogil=True)
def observe_cars(
    S: np.ndarray, K: np.ndarray, W: np.ndarray, hv: np.ndarray, YsT: np.ndarray,
    YwT: np.ndarray, YhT: np.ndarray, preview: np.ndarray, noise: np.ndarray, obs: np.ndarray,
    active: np.ndarray,
) -> None:  # fmt: skip
    """Observe the cars with ``active[c]`` (after a reset)."""
    for c in range(S.shape[0]):
        if active[c]:
            _observe_one(c, S, K, W, hv, YsT, YwT, YhT, preview, noise, obs)


step_car = njit(cache=True, nogil=True)(step_cars)
""":func:`step_cars` without threads (the single environment: one car, no launch cost)."""
step_cars = njit(cache=True, nogil=True, parallel=True)(step_cars)
