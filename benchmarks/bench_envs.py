"""Benchmark of the Gymnasium environments (issue "reinforcement learning"), references
measured in the same run.

Run from the repository root (needs ``pip install ".[rl]"``)::

    python benchmarks/bench_envs.py            # about two minutes
    python benchmarks/bench_envs.py --quick

Reports, for the full car at 1 kHz physics and 100 Hz control, N = 256 cars, medians of
interleaved rounds (the machine is shared and noisy):

- the native vector env with ideal actuators against **the arithmetic floor of its step**:
  hand-written batched kernels (below, threaded over the cars as the env's) that do only
  what a step must -- the same exact discretisation ``s <- Phi s + road + held force`` over
  the period's physics steps and the observation (checked to reach the env's states to the
  bit), and that plus the reward's terms at every physics sample, which the reward is
  defined on (checked against the env's info); target: the env within 2x of the latter;
- the native vector env with the paper's ARC force loop on every car against the ideal
  one; target: >= 25 % of its throughput;
- the native vector env against ``gymnasium.make_vec(..., vectorization_mode="sync")``;
- the median of one ``step()`` of a single env (target <= 30 us).
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
from numba import njit, prange

import ridelab.envs  # noqa: F401

N_ENVS = 256


@njit(cache=True, inline="always")
def _held_force(GhT, hv, c, ns):  # pragma: no cover
    gh = np.zeros(ns)
    for i in range(hv.shape[1]):
        for r in range(ns):
            gh[r] += GhT[0, i, r] * hv[c, i]
    return gh


@njit(cache=True, inline="always")
def _state_step(s, W, c, k, PhiT, GT, gh, nxt):  # pragma: no cover
    """One physics step: ``s <- Phi s + road (linear between nodes) + held force``."""
    ns = s.shape[0]
    for r in range(ns):
        acc = 0.0
        for j in range(ns):
            acc += PhiT[0, j, r] * s[j]
        nxt[r] = acc
    for i in range(W.shape[2]):
        c0 = W[c, k, i]
        c1 = W[c, k + 1, i] - c0
        for r in range(ns):
            nxt[r] += GT[0, i, 0, r] * c0 + GT[0, i, 1, r] * c1
    for r in range(ns):
        s[r] = nxt[r] + gh[r]


@njit(cache=True, inline="always")
def _sensors(s, W, c, k, YsT, YwT, YhT, hv, obs):  # pragma: no cover
    for q in range(YsT.shape[2]):
        y = 0.0
        for r in range(s.shape[0]):
            y += YsT[0, r, q] * s[r]
        for i in range(hv.shape[1]):
            y += YwT[0, i, q] * W[c, k, i] + YhT[0, i, q] * hv[c, i]
        obs[c, q] = y


@njit(parallel=True, cache=True)
def floor_step(S, W, K, PhiT, GT, GhT, YsT, YwT, YhT, hv, n_sub, obs):  # pragma: no cover
    """Every car one control period under its held force ``hv``: the linear closed loop's
    exact step (value and slope of the road between nodes, as the env's), then the
    sensors. Nothing else: no reward, filter, noise, flags or bookkeeping."""
    n, ns = S.shape
    for c in prange(n):
        gh = _held_force(GhT, hv, c, ns)
        nxt = np.empty(ns)
        k0 = K[c]
        for k in range(k0, k0 + n_sub):
            _state_step(S[c], W, c, k, PhiT, GT, gh, nxt)
        K[c] = k0 + n_sub
        _sensors(S[c], W, c, K[c], YsT, YwT, YhT, hv, obs)


@njit(parallel=True, cache=True)
def floor_step_scored(S, W, K, PhiT, GT, GhT, YsT, YwT, YhT, hv, n_sub, obs, acc_row, T, tyre,
                      W0, y_max, sos, Z, terms):  # pragma: no cover  # fmt: skip
    """:func:`floor_step` plus what the reward is defined on at every physics sample (the
    Wk-filtered CG acceleration squared, the travel, tyre and power terms, the largest
    travel, a lifted wheel), written out here again from the reward's definition."""
    n, ns = S.shape
    m = hv.shape[1]
    nq = T.shape[2]
    for c in prange(n):
        s = S[c]
        gh = _held_force(GhT, hv, c, ns)
        nxt = np.empty(ns)
        k0 = K[c]
        t = terms[c]
        t[:] = 0.0
        for k in range(k0, k0 + n_sub):
            a = 0.0
            for j in range(2 * nq):
                a += acc_row[0, j] * s[j]
            for i in range(m):
                a += acc_row[0, 2 * nq + i] * hv[c, i] + acc_row[0, 2 * nq + m + i] * W[c, k, i]
            for j in range(sos.shape[0]):  # ISO 2631-1 Wk, direct form II transposed
                out = sos[j, 0] * a + Z[c, j, 0]
                Z[c, j, 0] = sos[j, 1] * a - sos[j, 4] * out + Z[c, j, 1]
                Z[c, j, 1] = sos[j, 2] * a - sos[j, 5] * out
                a = out
            t[0] += a * a
            for i in range(m):
                d = 0.0
                v = 0.0
                for j in range(nq):
                    d += T[0, i, j] * s[j]
                    v += T[0, i, j] * s[nq + j]
                ratio = abs(d) / y_max[0]
                t[1] += ratio * ratio / m
                t[4] = max(t[4], ratio)
                dyn = tyre[0, i] * (W[c, k, i] - s[nq - m + i])
                t[2] += (dyn / W0[0, i]) ** 2 / m
                t[3] += abs(hv[c, i] * v)
                if W0[0, i] + dyn < 0.0:
                    t[5] = 1.0
            _state_step(s, W, c, k, PhiT, GT, gh, nxt)
        K[c] = k0 + n_sub
        _sensors(s, W, c, K[c], YsT, YwT, YhT, hv, obs)


class Floor:
    """The floor kernel on a native vector env's matrices, roads and initial states."""

    def __init__(self, env) -> None:
        b = env.unwrapped._batch
        self.b = b
        M = b.mats
        self.mats = (M["PhiT"], M["GT"], M["GhT"], M["YsT"], M["YwT"], M["YhT"])
        self.S, self.K = b.S.copy(), b.K.copy()
        self.obs = np.zeros((b.n, len(b.base.std)), dtype=np.float64)
        self.limit = b._limit
        self.n_sub = b.spec.n_sub

        R = b._rows
        self.terms_args = (R.acc_row, R.T, R.tyre, R.W0, R.y_max, R.sos, b.Z.copy(),
                           np.zeros((b.n, 8)))  # fmt: skip

    def step(self, actions: np.ndarray, scored: bool = False) -> None:
        hv = np.clip(actions.astype(np.float64), -1.0, 1.0) * self.limit
        if scored:
            floor_step_scored(self.S, self.b.W, self.K, *self.mats, hv, self.n_sub, self.obs,
                              *self.terms_args)  # fmt: skip
        else:
            floor_step(self.S, self.b.W, self.K, *self.mats, hv, self.n_sub, self.obs)


def _actions(n_steps: int, n_envs: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.2, 0.2, (n_steps, n_envs, 4)).astype(np.float32)


def _rate(env, n_steps: int, n_envs: int) -> float:
    actions = _actions(n_steps, n_envs)
    env.reset(seed=0)
    env.step(actions[0])  # warm-up (compile, first autoreset bookkeeping)
    t0 = time.perf_counter()
    for k in range(1, n_steps):
        env.step(actions[k])
    return (n_steps - 1) * n_envs / (time.perf_counter() - t0)


def _floor_rate(env, n_steps: int, n_envs: int, scored: bool = False) -> float:
    actions = _actions(n_steps, n_envs)
    env.reset(seed=0)
    floor = Floor(env)
    floor.step(actions[0], scored)
    t0 = time.perf_counter()
    for k in range(1, n_steps):
        floor.step(actions[k], scored)
    return (n_steps - 1) * n_envs / (time.perf_counter() - t0)


def check_floor(env, n_steps: int = 50) -> float:
    """The floor kernel and the env from the same reset under the same actions: the largest
    difference of their states, relative (they must be the same arithmetic)."""
    actions = _actions(n_steps, env.num_envs, seed=1)
    env.reset(seed=3)
    floor = Floor(env)
    for k in range(n_steps):
        env.step(actions[k])
        floor.step(actions[k])
    S = env.unwrapped._batch.S
    return float(np.max(np.abs(S - floor.S)) / np.max(np.abs(S)))


def check_scored_floor(env) -> float:
    """The scored floor's reward terms of one period against the env's (info), relative."""
    env.reset(seed=3)
    floor = Floor(env)
    a = _actions(1, env.num_envs, seed=2)[0]
    info = env.step(a)[4]
    floor.step(a, scored=True)
    t = floor.terms_args[-1] / env.unwrapped.spec_.n_sub
    mine = np.stack([t[:, 0], t[:, 1], t[:, 2], t[:, 3]])
    env_t = np.stack([info["aw2"], info["travel2"], info["tyre2"], info["power"]])
    # the env averages the period's samples and the final state of an episode's last period;
    # mid-episode both are the n_sub samples at the period's physics steps
    return float(np.max(np.abs(mine - env_t) / np.maximum(np.abs(env_t), 1e-300)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    n = N_ENVS
    steps_native = 300 if args.quick else 1500
    steps_arc = 100 if args.quick else 400
    steps_sync = 20 if args.quick else 60
    rounds = 3 if args.quick else 5
    make = {"num_envs": n, "vectorization_mode": "vector_entry_point", "episode_s": 100.0}
    native = gym.make_vec("ridelab/FullCar-v0", **make)
    arc = gym.make_vec("ridelab/FullCar-v0", actuation="arc", **make)
    sync = gym.make_vec("ridelab/FullCar-v0", num_envs=n, vectorization_mode="sync")
    err = check_floor(native)
    print(f"floor kernel against the env's states after 50 periods: {err:.1e} (relative)")
    err = check_scored_floor(native)
    print(f"scored floor's reward terms against the env's, one period: {err:.1e} (relative)")
    rates: dict[str, list[float]] = {"native": [], "floor": [], "scored": [], "arc": [],
                                     "sync": []}  # fmt: skip
    for _ in range(rounds):  # interleaved rounds: the machine is shared and noisy
        rates["native"].append(_rate(native, steps_native, n))
        rates["floor"].append(_floor_rate(native, steps_native, n))
        rates["scored"].append(_floor_rate(native, steps_native, n, scored=True))
        rates["arc"].append(_rate(arc, steps_arc, n))
        rates["sync"].append(_rate(sync, steps_sync, n))
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"full car, N = {n}, 1 kHz physics, 100 Hz control (medians of {rounds} rounds):")
    print(f"  floor: state, obs   {med['floor']:12,.0f} env-steps/s   floor / native "
          f"{med['floor'] / med['native']:5.2f}")  # fmt: skip
    print(f"  floor: + reward     {med['scored']:12,.0f} env-steps/s   floor / native "
          f"{med['scored'] / med['native']:5.2f}   (<= 2)")  # fmt: skip
    print(f"  native, ideal       {med['native']:12,.0f} env-steps/s")
    print(f"  native, ARC         {med['arc']:12,.0f} env-steps/s   ARC / ideal    "
          f"{med['arc'] / med['native']:5.2f}   (>= 0.25)")  # fmt: skip
    print(f"  Gymnasium sync      {med['sync']:12,.0f} env-steps/s   native / sync "
          f"{med['native'] / med['sync']:6.1f}")  # fmt: skip
    env = gym.make("ridelab/FullCar-v0")
    env.reset(seed=0)
    a = np.zeros(4, dtype=np.float32)
    times = []
    for _ in range(3000):
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        times.append(time.perf_counter() - t0)
        if term or trunc:
            env.reset()
    print(f"single env step() median {statistics.median(times[100:]) * 1e6:.1f} us   (<= 30 us)")
    raw = env.unwrapped
    times = []
    raw.reset(seed=0)
    for _ in range(3000):
        t0 = time.perf_counter()
        _, _, term, trunc, _ = raw.step(a)
        times.append(time.perf_counter() - t0)
        if term or trunc:
            raw.reset()
    print(f"  without gymnasium's wrappers {statistics.median(times[100:]) * 1e6:.1f} us")


if __name__ == "__main__":
    main()
