"""Benchmark: generate and sample 100 s of four-wheel road at 1 kHz (target <= 20 ms).

Run from the repository root::

    python benchmarks/bench_roads.py            # 25 repeats per case
    python benchmarks/bench_roads.py --repeats 50

Each case builds the road for the paper's full car (V = 20 m/s) with ``t_end = 100 s``,
``dt = 1 ms`` and samples ``displacement`` on the 100 001-point grid (4 wheels), i.e. what
``simulate`` does before integrating (the ``band-limited`` road builds its own grid, 1.1 ms
at 20 m/s for ISO 8608's band, whatever ``dt``). Printed: the median and minimum wall time over the
repeats, the target beside it, and the ratio to a reference measured in the same run
(drawing the 4 x 100 001 standard normals a naive per-wheel generator would need), so that
numbers from different machines can be compared. The first call of each kind (numba
loading its cached kernel, scipy imports) is excluded as warm-up.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ridelab.config import load_config
from ridelab.reporting import write_road
from ridelab.roads import METHODS, BumpRoad, FileRoad, RandomRoad
from ridelab.vehicles import build_vehicle

TARGET_MS = 20.0
T_END, DT = 100.0, 1e-3


def timed(fn: Callable[[], object], repeats: int) -> list[float]:
    fn()  # warm-up
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=25)
    args = parser.parse_args()

    car = build_vehicle(load_config("sun2013"))
    t = np.arange(round(T_END / DT) + 1) * DT
    rng = np.random.default_rng(0)
    ref = statistics.median(timed(lambda: rng.standard_normal((4, t.size)), args.repeats))

    cases: dict[str, Callable[[], object]] = {}
    for method in METHODS:
        for coherence in ("independent", "isotropic"):
            cases[f"random {method:<14} {coherence:<11}"] = lambda m=method, c=coherence: (
                RandomRoad(car, t_end=T_END, dt=DT, method=m, coherence=c, seed=1).displacement(t)
            )
    cases["bump (closed form)".ljust(40)] = lambda: BumpRoad(car).displacement(t)
    tmp = Path(tempfile.mkdtemp())
    write_road(RandomRoad(car, t_end=T_END, dt=DT, seed=1), tmp, t_end=T_END, dt=DT)
    cases["file (time-based road.csv, 100k rows)".ljust(40)] = lambda: FileRoad(
        car, tmp / "road.csv", t_end=T_END, dt=DT
    ).displacement(t)

    print(f"100 s of 4-wheel road at 1 kHz, median of {args.repeats} (reference: "
          f"4 x {t.size} normals = {ref:.2f} ms)")  # fmt: skip
    print(f"{'case':<40} {'median':>9} {'min':>9} {'target':>8} {'x ref':>7}")
    for name, fn in cases.items():
        times = timed(fn, args.repeats)
        med = statistics.median(times)
        verdict = "ok" if med <= TARGET_MS else "SLOW"
        if name.startswith(("file", "bump")):
            verdict = "(no target)"  # the target is for generated roads
        print(
            f"{name:<40} {med:7.2f}ms {min(times):7.2f}ms {TARGET_MS:6.0f}ms "
            f"{med / ref:7.1f} {verdict}"
        )


if __name__ == "__main__":
    main()
