"""Benchmark of the simulation engine (issue 5 targets), with the references measured in the
same run on the same machine.

Run from the repository root::

    python benchmarks/bench_simulation.py            # full set (about a minute)
    python benchmarks/bench_simulation.py --quick    # fewer repeats

Reports medians after warm-up:
- a 5 s ARC bump run (full car, 1 kHz output) against the scipy reference path (LSODA,
  rtol 1e-8, the same model) and the largest deviation between them (fraction of each
  column's peak); targets: <= 10 ms, >= 200x faster, deviation <= 1e-6;
- a 10 s random-road ARC run; target <= 20 ms;
- batch throughput of 10 s random-road ARC runs on all cores (loky worker processes with
  the studies' worker environment, chunks of 50 runs; each run generates its own seeded
  road and returns its metrics or, in the "simulation only" line, just one number);
  target >= 200 runs/s on 2 cores;
- the arithmetic floor: flops per step x steps at the peak rate of one core.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import ridelab
from ridelab.controllers import make_controller
from ridelab.simulation import CSV_COLUMNS


def _median_time(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _worst(a, b) -> float:
    out = 0.0
    for name in CSV_COLUMNS:
        peak = np.max(np.abs(b.columns[name]))
        if peak > 0:
            out = max(out, float(np.max(np.abs(a.columns[name] - b.columns[name])) / peak))
    return out


_WORKER: dict = {}


def _random_run(seed: int, with_metrics: bool):
    """One 10 s ARC run on the paper's random road with its own seed."""
    if not _WORKER:  # per process: the config, car and controller (design from the cache)
        cfg = ridelab.load_config("sun2013")
        _WORKER.update(cfg=cfg, car=ridelab.build_vehicle(cfg), arc=make_controller("arc", cfg))
    w = _WORKER
    road = ridelab.make_road("random", w["car"], t_end=10.0, dt=1e-3, seed=seed)
    res = ridelab.simulate(w["cfg"], w["arc"], road, t_end=10.0)
    return res.metrics if with_metrics else float(res.x[-1, 0])


def _chunk(seeds, with_metrics: bool) -> list:
    return [_random_run(s, with_metrics) for s in seeds]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    reps = 10 if args.quick else 50
    cfg = ridelab.load_config("sun2013")
    ridelab.build_vehicle(cfg)
    arc = make_controller("arc", cfg)  # design solved or loaded once, outside the timing
    compile_s = ridelab.simulate(cfg, arc, "bump", t_end=0.01).info["compile_s"]

    fast_bump = _median_time(lambda: ridelab.simulate(cfg, arc, "bump", t_end=5.0), reps)
    scipy_bump = _median_time(
        lambda: ridelab.simulate(cfg, arc, "bump", t_end=5.0, method="scipy", rtol=1e-8),
        2 if args.quick else 5,
    )
    dev = _worst(
        ridelab.simulate(cfg, arc, "bump", t_end=5.0),
        ridelab.simulate(cfg, arc, "bump", t_end=5.0, method="scipy", rtol=1e-8),
    )
    dev_tight = _worst(
        ridelab.simulate(cfg, arc, "bump", t_end=5.0),
        ridelab.simulate(cfg, arc, "bump", t_end=5.0, method="scipy", rtol=1e-11),
    )

    fast_random = _median_time(lambda: _random_run(1, False), reps)

    from joblib.externals.loky import get_reusable_executor

    from ridelab.studies._backends import WORKER_ENV  # one BLAS thread, glibc keeps memory

    workers = os.cpu_count() or 1
    n_batch = 200 if args.quick else 1000
    rates = {}
    pool = get_reusable_executor(max_workers=workers, env=WORKER_ENV)
    list(pool.map(_chunk, [range(k, k + 2) for k in range(0, 2 * workers, 2)], [False] * workers))
    for with_metrics in (False, True):
        runs = []
        for _ in range(3):
            t0 = time.perf_counter()
            chunks = [range(k, min(k + 50, n_batch)) for k in range(0, n_batch, 50)]
            list(pool.map(_chunk, chunks, [with_metrics] * len(chunks)))
            runs.append(n_batch / (time.perf_counter() - t0))
        rates[with_metrics] = statistics.median(runs)
    single = 1.0 / fast_random

    # arithmetic floor: multiply-adds per step of the ARC kernel (ns = 18 states, m = 4):
    # e^{hL} s (ns^2), road term (4 m ns), two residuals (2 nxf 3m), two phi products (2 ns m)
    ns, m, nxf = 18, 4, 18
    fma = ns * ns + 4 * m * ns + 2 * nxf * 3 * m + 2 * ns * m
    peak_fma_per_s = 2.6e9 * 16  # 2.6 GHz, two AVX-512 FMA ports x 8 doubles
    floor_bump = fma * 5000 / peak_fma_per_s

    print(f"numba first-call compile / cache load: {compile_s:.2f} s (not in the timings)")
    print(f"{'measurement':48s} {'median':>12s} {'target':>14s}")
    print(f"{'5 s ARC bump, fast engine':48s} {fast_bump * 1e3:10.2f} ms {'<= 10 ms':>14s}")
    print(f"{'5 s ARC bump, scipy LSODA rtol 1e-8':48s} {scipy_bump * 1e3:10.1f} ms")
    print(f"{'  speed-up':48s} {scipy_bump / fast_bump:11.0f}x {'>= 200x':>14s}")
    print(f"{'  max deviation vs LSODA 1e-8 (of peak)':48s} {dev:12.2e} {'<= 1e-6':>14s}")
    print(f"{'  max deviation vs LSODA 1e-11 (of peak)':48s} {dev_tight:12.2e}")
    row = "10 s random-road ARC run (incl. road)"
    print(f"{row:48s} {fast_random * 1e3:10.2f} ms {'<= 20 ms':>14s}")
    label = f"batch, 10 s random-road ARC, {workers} processes"
    print(f"{label + ', simulation only':48s} {rates[False]:8.0f} runs/s {'>= 200 runs/s':>14s}")
    print(f"{'  the same with metrics.json of every run':48s} {rates[True]:8.0f} runs/s")
    print(f"{'  single run in this process (incl. road)':48s} {single:8.0f} runs/s")
    print(f"{'arithmetic floor of the 5 s bump kernel':48s} {floor_bump * 1e3:10.3f} ms "
          f"({fma} FMA/step at {peak_fma_per_s / 1e9:.0f} GFMA/s)")  # fmt: skip


if __name__ == "__main__":
    main()
