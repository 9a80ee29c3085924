"""Benchmark of the Gymnasium environments (issue "reinforcement learning"), references
measured in the same run.

Run from the repository root (needs ``pip install ".[rl]"``)::

    python benchmarks/bench_envs.py            # about a minute
    python benchmarks/bench_envs.py --quick

Reports, for the full car at 1 kHz physics and 100 Hz control:
- env-steps/s of the native vector env (N = 256, one compiled threaded call per step)
  against ``gymnasium.make_vec(..., vectorization_mode="sync")`` on the same env
  (targets: >= 30x, and >= 200 000 env-steps/s);
- the median of one ``step()`` of a single env (target <= 30 us).
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import ridelab.envs  # noqa: F401


def _rate(env, n_steps: int, n_envs: int) -> float:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, (n_steps, n_envs, 4)).astype(np.float32)
    env.reset(seed=0)
    env.step(actions[0])  # warm-up (compile, first autoreset bookkeeping)
    t0 = time.perf_counter()
    for k in range(1, n_steps):
        env.step(actions[k])
    return (n_steps - 1) * n_envs / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    n_envs = 256
    steps_native = 300 if args.quick else 1500
    steps_sync = 20 if args.quick else 60
    native = gym.make_vec("ridelab/FullCar-v0", num_envs=n_envs,
                          vectorization_mode="vector_entry_point")  # fmt: skip
    sync = gym.make_vec("ridelab/FullCar-v0", num_envs=n_envs, vectorization_mode="sync")
    rates_native, rates_sync = [], []
    for _ in range(3):  # interleaved rounds: the machine is shared and noisy
        rates_native.append(_rate(native, steps_native, n_envs))
        rates_sync.append(_rate(sync, steps_sync, n_envs))
    rn, rs = statistics.median(rates_native), statistics.median(rates_sync)
    print(f"full car, N = {n_envs}, 1 kHz physics, 100 Hz control (medians of 3 rounds):")
    print(f"  native vector env  {rn:12,.0f} env-steps/s   (>= 200,000)")
    print(f"  sync vector env    {rs:12,.0f} env-steps/s")
    print(f"  ratio              {rn / rs:12.1f} x           (>= 30)")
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
