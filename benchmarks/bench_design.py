"""Benchmark of the H-infinity virtual-force design (issue 3) on the full-car default preset.

Run from the repository root::

    python benchmarks/bench_design.py            # 7 repeats after one warm-up
    python benchmarks/bench_design.py --repeats 15

It prints the median wall time of

* ``solve``: building and solving the LMI problem (:func:`ridelab.synthesis._lmi.solve_lmi`),
* ``solve + certify``: :func:`ridelab.synthesis.design_hinf` end to end (request, solve, the
  independent checks),
* ``cached load``: :func:`ridelab.synthesis.load_or_design` from a warm cache in a temporary
  directory (request and key, file reads, the cheap re-checks),
* ``reference``: a fixed numpy workload (LU of a 400 x 400 matrix, 20 times), so timings from
  different machines can be compared as ratios,

with the targets of the issue (solve <= 1 s, cached load <= 50 ms). The first solve of a
process also pays for importing cvxpy (~1 s); the warm-up absorbs it.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable

import numpy as np

from ridelab.config import load_config
from ridelab.synthesis import design_hinf, load_or_design
from ridelab.synthesis._lmi import solve_lmi
from ridelab.synthesis._request import make_request
from ridelab.synthesis._scaling import make_scaling


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up: imports, caches, first-touch
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _reference() -> None:
    rng = np.random.default_rng(0)
    a = rng.standard_normal((400, 400)) + 400 * np.eye(400)
    b = rng.standard_normal(400)
    for _ in range(20):
        np.linalg.solve(a, b)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats (default 7)")
    args = parser.parse_args()

    config = load_config("sun2013")
    request = make_request(config)
    scaling = make_scaling(request)

    with tempfile.TemporaryDirectory(prefix="ridelab-bench-") as cache_dir:
        design = load_or_design(config, cache_dir=cache_dir)  # fills the cache
        rows = [
            ("solve", _median_time(lambda: solve_lmi(request, scaling), args.repeats), 1.0),
            ("solve + certify", _median_time(lambda: design_hinf(config), args.repeats), None),
            (
                "cached load",
                _median_time(lambda: load_or_design(config, cache_dir=cache_dir), args.repeats),
                0.050,
            ),
            ("reference", _median_time(_reference, args.repeats), None),
        ]
        assert load_or_design(config, cache_dir=cache_dir).from_cache

    ref = rows[-1][1]
    print(f"full car (4 x 14 H), default preset, median of {args.repeats} after a warm-up")
    print(
        f"  gamma = {design.gamma:.6g}, closed-loop H-inf = {design.closed_loop_hinf:.6g}, "
        f"|H|max = {design.h_max:.4g}, cond(X) = {design.cond_X:.3g}, "
        f"certified = {design.certified}"
    )
    print(f"  {'step':<18}{'median':>12}{'target':>12}{'ok':>6}{'x reference':>14}")
    for name, t, target in rows:
        target_text = f"{target * 1e3:.0f} ms" if target is not None else "-"
        ok = "-" if target is None else ("yes" if t <= target else "NO")
        print(f"  {name:<18}{t * 1e3:>9.1f} ms{target_text:>12}{ok:>6}{t / ref:>14.2f}")


if __name__ == "__main__":
    main()
