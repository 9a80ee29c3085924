"""Compiled stepping of N cars under held forces: the batched core of the environments.

Each car is the exact discretisation of the engine's closed loop of a sampled law with
ideal actuators (:func:`ridelab.simulation._linear.closed_loop`), advanced by the engine's
own step (``simulation._kernel._held``, the step of ``run_lti_held``), so a
policy in the environment and the same law in ``simulate`` give the same trajectory. Per
physics step the kernel also advances the ISO 2631-1 Wk filter of the vertical
acceleration at the CG (direct form II transposed second-order sections, as
``scipy.signal.sosfilt``) and accumulates the reward terms; :func:`reward` combines them,
for these cars and for the cars the engine's kernel steps (``envs._engine_batch``) alike.

The arguments are records (module-level namedtuples, each field documented once below);
matrices with a leading axis of 1 are shared by all cars (no domain randomisation of the
car), else indexed by the car.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, prange

from ridelab.simulation._kernel import Road, Step, _held, _matvec_t
from ridelab.simulation._kernel import renamed as _renamed

__all__ = [
    "N_TERMS",
    "T_AW2",
    "T_POWER",
    "T_TRAVEL2",
    "T_TRAVEL_MAX",
    "T_TYRE2",
    "Cars",
    "Control",
    "Outcome",
    "Sensing",
    "TermRows",
    "observe_cars",
    "reward",
    "step_cars",
]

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

TermRows = namedtuple("TermRows", ["acc_row", "T", "tyre", "W0", "y_max", "unilateral", "sos"])
TermRows.__doc__ = """What the reward terms read, per car (leading axis): ``acc_row`` the CG
vertical acceleration's row on ``[s; force; road]``; ``T`` (m x n) the deflection map;
``tyre`` the tyre stiffnesses; ``W0`` the static wheel loads; ``y_max`` the travel limit;
``unilateral`` 1.0 where the tyres cannot pull (their load stops at zero), else 0.0; and,
shared, ``sos`` the Wk filter's second-order sections."""

Cars = namedtuple("Cars", ["S", "Z", "K", "hv", "hv_old", "prev", "terms", "aw2_sum", "samples"])
Cars.__doc__ = """The cars' episode state (leading axis: the car): ``S`` the loop states,
``Z`` the Wk filter's, ``K`` the physics step reached; ``hv`` the force held now, ``hv_old``
the one before (acting during the actuation delay), ``prev`` that one scaled to [-1, 1];
``terms`` (N_TERMS) of the last period; ``aw2_sum`` and ``samples``: the episode's sum of
squared Wk accelerations and its sample count."""

Sensing = namedtuple("Sensing", ["YsT", "YwT", "YhT", "preview", "noise", "obs"])
Sensing.__doc__ = """The observation ``obs`` (float32) = ``Ys s + Yw w + Yh hv + noise`` (maps
transposed, per car), then the road ``preview`` steps ahead of each wheel, corner by corner
(the order of :class:`ridelab.sensors.RoadPreview`)."""

Control = namedtuple(
    "Control", ["n_sub", "n_steps", "d_steps", "limit", "weights", "stop_on_travel"]
)
Control.__doc__ = """The control period: ``n_sub`` physics steps of an episode's ``n_steps``,
the action applied ``d_steps`` late and scaled by ``limit`` (N); the reward ``weights``
(comfort, travel, tyre, power, rate); ``stop_on_travel``: terminate beyond the travel."""

Outcome = namedtuple("Outcome", ["rewards", "terminated", "truncated"])
Outcome.__doc__ = """Per car after a period: its reward, termination and truncation."""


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


@njit(cache=True, nogil=True, inline="always")
def sample_terms(
    s: np.ndarray, hv: np.ndarray, w: np.ndarray, acc_row: np.ndarray, T: np.ndarray,
    tyre: np.ndarray, W0: np.ndarray, inv_W0: np.ndarray, inv_y_max: float, unilateral: bool,
    sos: np.ndarray, z: np.ndarray, terms: np.ndarray, a_extra: float,
) -> None:  # fmt: skip
    """Add the reward terms of one physics sample (state ``s``, force ``hv``, road ``w``) of
    a car to ``terms``: its rows of :class:`TermRows` (``acc_row``, ``T``, ``tyre``, ``W0``,
    ``unilateral``) taken out of the records once per period by the caller (a hot loop that
    slices the records per sample spends more time there than computing), with the
    reciprocals ``inv_W0 = 1 / W0`` and ``inv_y_max`` formed once per period too (a division
    per corner and sample was two thirds of a sample's terms: 210 ns with, 70 ns without;
    the ratios then differ from the divided ones by an ulp); ``z`` is its Wk filter's state,
    ``a_extra`` the CG acceleration the plant elements' forces add (0 on the linear car)."""
    n = T.shape[1]
    nx = 2 * n
    m = hv.shape[0]
    nb = n - m  # body coordinates: the wheels' positions follow them in q
    a = a_extra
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
        ratio = abs(d) * inv_y_max
        tr2 += ratio * ratio
        if ratio > terms[T_TRAVEL_MAX]:
            terms[T_TRAVEL_MAX] = ratio
        dyn = tyre[i] * (w[i] - s[nb + i])  # k_t (road - wheel): load above static
        if W0[i] + dyn < 0.0:
            terms[T_LIFT] = 1.0
            if unilateral:  # a wheel off the road carries no load, however high it flies
                dyn = -W0[i]
        q = dyn * inv_W0[i]
        ty2 += q * q
        power += abs(hv[i] * r)
    terms[T_TRAVEL2] += tr2 / m
    terms[T_TYRE2] += ty2 / m
    terms[T_POWER] += power


@njit(cache=True, nogil=True)
def reward(terms: np.ndarray, weights: np.ndarray) -> float:
    """The reward of a control period from its accumulated ``terms`` and the effective
    ``weights`` (comfort, travel, tyre, power per kW, action rate, a wheel off the road;
    ``envs._make.effective_weights``: the scales and the period's length folded in)."""
    return -(weights[0] * terms[T_AW2] + weights[1] * terms[T_TRAVEL2]
             + weights[2] * terms[T_TYRE2] + weights[3] * terms[T_POWER] / 1e3
             + weights[4] * terms[T_RATE] + weights[5] * terms[T_LIFT])  # fmt: skip


@njit(cache=True, nogil=True)
def _advance_one(
    c: int, cars: Cars, steps: Step, road: Road, rows: TermRows, ctl: Control, final: bool,
    nxt: np.ndarray, gh: np.ndarray, gh_old: np.ndarray,
) -> None:  # fmt: skip
    """Car ``c``: ``ctl.n_sub`` physics steps from step ``K[c]`` under the held force
    ``hv[c]`` (the first ``ctl.d_steps`` still under the previous force ``hv_old[c]``: the
    actuation delay); the reward terms of the samples at the start of each step (and of the
    final state if ``final``) are averaged into ``terms[c]``. ``nxt``, ``gh``, ``gh_old``
    are scratch (ns)."""
    n_sub, d_steps = ctl.n_sub, ctl.d_steps
    hv, hv_old, terms = cars.hv, cars.hv_old, cars.terms
    s = cars.S[c]
    z = cars.Z[c]
    ns = s.shape[0]
    pc = c if steps.PhiT.shape[0] > 1 else 0
    step = Step(steps.h, steps.PhiT[pc], steps.GT[pc], steps.Gn1T[pc], steps.Gn2T[pc],
                steps.GhT[pc])  # fmt: skip
    car_road = Road(road.W[c], road.Wd[c])
    W = road.W[c]
    for j in range(terms.shape[1]):
        terms[c, j] = 0.0
    terms[c, T_FINITE] = 1.0
    _matvec_t(step.GhT, hv[c], gh)
    if d_steps > 0:
        _matvec_t(step.GhT, hv_old[c], gh_old)
    k0 = cars.K[c]
    n_samples = 0
    acc_row, T, tyre, W0 = rows.acc_row[pc], rows.T[pc], rows.tyre[pc], rows.W0[pc]
    inv_W0, inv_y = 1.0 / W0, 1.0 / rows.y_max[pc]
    uni, sos, tc = rows.unilateral[pc] != 0.0, rows.sos, terms[c]
    PhiT, GT, Wd, h = step.PhiT, step.GT, car_road.Wd, step.h
    for k in range(k0, k0 + n_sub):
        late = k - k0 < d_steps
        force = hv_old[c] if late else hv[c]
        g = gh_old if late else gh
        sample_terms(s, force, W[k], acc_row, T, tyre, W0, inv_W0, inv_y, uni, sos, z, tc, 0.0)
        n_samples += 1
        _held(s, k, h, PhiT, GT, W, Wd, g, nxt)
    if final:
        # the force of the last physics step: a delay of a whole period moves the new one to
        # the episode's end, where it never acts (simulate's last output row agrees)
        last = hv_old[c] if d_steps >= n_sub else hv[c]
        sample_terms(s, last, W[k0 + n_sub], acc_row, T, tyre, W0, inv_W0, inv_y, uni, sos, z, tc,
               0.0)  # fmt: skip
        n_samples += 1
    for j in (T_AW2, T_TRAVEL2, T_TYRE2, T_POWER):
        terms[c, j] /= n_samples
    for r in range(ns):
        if not np.isfinite(s[r]):
            terms[c, T_FINITE] = 0.0
    cars.K[c] = k0 + n_sub


@njit(cache=True, nogil=True)
def _observe_one(c: int, cars: Cars, W: np.ndarray, sen: Sensing) -> None:
    """Sensors of car ``c`` at its current step (the force held so far in ``hv``), plus the
    road ``preview`` steps ahead of each wheel, into ``obs[c]`` (float32)."""
    YsT, YwT, YhT, noise, obs = sen.YsT, sen.YwT, sen.YhT, sen.noise, sen.obs
    hv = cars.hv
    pc = c if YsT.shape[0] > 1 else 0
    s = cars.S[c]
    k = cars.K[c]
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
    for r in range(m):  # corner by corner, as ridelab.sensors.RoadPreview orders them
        for d in sen.preview:
            obs[c, j] = W[c, min(k + d, n_nodes - 1), r]
            j += 1


def step_cars(
    cars: Cars, steps: Step, road: Road, rows: TermRows, sen: Sensing, ctl: Control,
    active: np.ndarray, actions: np.ndarray, res: Outcome,
) -> None:  # fmt: skip
    """Advance every car with ``active[c]`` by one control period under its scaled action
    (clipped to [-1, 1], times ``ctl.limit`` N; applied ``ctl.d_steps`` physics steps late,
    the previous force held until then), observe it, and write its reward, termination and
    truncation into ``res``; cars run in parallel (numba ``prange``). ``steps`` holds the
    cars' :class:`~ridelab.simulation._kernel.Step` matrices with a leading car axis."""
    hv, hv_old, prev, K = cars.hv, cars.hv_old, cars.prev, cars.K
    # the outcome's arrays taken out of their record before the parallel loop: written as
    # res.rewards[c] inside it, numba's parfor lowering lost the rewards (all 0, measured)
    rewards, terminated, truncated = res.rewards, res.terminated, res.truncated
    aw2_sum, samples, terms = cars.aw2_sum, cars.samples, cars.terms
    n = cars.S.shape[0]
    ns = cars.S.shape[1]
    m = hv.shape[1]
    limit = ctl.limit
    for i_car in prange(n):
        # an explicit integer: compiled first in a process (no serial step_car typed before
        # it), numba's parfor lowering typed a bare prange index as float64 in the calls below
        c: int = np.int64(i_car)  # type: ignore[assignment]  # an integer to numba, an int to mypy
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
        final = K[c] + ctl.n_sub >= ctl.n_steps
        nxt = np.empty(ns)
        gh = np.empty(ns)
        gh_old = np.empty(ns)
        _advance_one(c, cars, steps, road, rows, ctl, final, nxt, gh, gh_old)
        _observe_one(c, cars, road.W, sen)
        t = terms[c]
        n_samp = ctl.n_sub + (1 if final else 0)
        aw2_sum[c] += t[T_AW2] * n_samp
        samples[c] += n_samp
        t[T_RATE] = rate
        rewards[c] = reward(t, ctl.weights)
        term = t[T_FINITE] < 0.5 or (ctl.stop_on_travel and t[T_TRAVEL_MAX] > 1.0)
        terminated[c] = term
        truncated[c] = (not term) and K[c] >= ctl.n_steps


@njit(cache=True, nogil=True)
def observe_cars(cars: Cars, W: np.ndarray, sen: Sensing, active: np.ndarray) -> None:
    """Observe the cars with ``active[c]`` (after a reset) on their roads ``W``."""
    for c in range(cars.S.shape[0]):
        if active[c]:
            _observe_one(c, cars, W, sen)


step_car = njit(cache=True, nogil=True)(_renamed(step_cars, "step_car"))
""":func:`step_cars` without threads (the single environment: one car, no launch cost)."""
step_cars = njit(cache=True, nogil=True, parallel=True)(step_cars)
