"""Benchmark of the documentation build (issue 29): the whole site, tutorials and
validation checks included, cold and warm.

Run from the repository root (with the ``[docs]`` extra installed)::

    python benchmarks/bench_docs.py              # one cold build, then one warm build
    python benchmarks/bench_docs.py --repeats 3  # medians of 3 of each

*Cold* is the first build after a fresh install: numba's cache is empty
(``NUMBA_CACHE_DIR`` pointed at a new temporary folder, so every kernel compiles) and so is
the design cache (``RIDELAB_CACHE_DIR``), so the LMIs are solved. *Warm* builds again with
both caches kept. Each build goes to a new output folder, so every tutorial and the
validation tests run each time. The reference is a fixed numpy workload timed in the same
run, so figures from different machines compare as ratios. The target: cold <= 240 s on
the 2-core machine the project is tested on (the site says what this measures).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TARGET_COLD_S = 240.0


def build(out: Path, numba_cache: Path, design_cache: Path) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(numba_cache),
           "RIDELAB_CACHE_DIR": str(design_cache), "MPLBACKEND": "Agg"}  # fmt: skip
    env.pop("RIDELAB_VALIDATION_JSON", None)
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
           str(ROOT / "docs"), str(out)]  # fmt: skip
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"the docs build failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return wall


def reference() -> float:
    rng = np.random.default_rng(0)
    a = rng.standard_normal((400, 400))
    start = time.perf_counter()
    for _ in range(20):
        np.linalg.solve(a, a)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    cold, warm, ref = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            numba_cache, design_cache = Path(tmp, f"numba{i}"), Path(tmp, f"designs{i}")
            ref.append(reference())
            cold.append(build(Path(tmp, f"cold{i}"), numba_cache, design_cache))
            warm.append(build(Path(tmp, f"warm{i}"), numba_cache, design_cache))
            print(f"round {i + 1}: cold {cold[-1]:.1f} s, warm {warm[-1]:.1f} s", flush=True)
    c, w, r = (statistics.median(x) for x in (cold, warm, ref))
    print(
        f"docs build, cold (empty numba and design caches): {c:6.1f} s  "
        f"(target <= {TARGET_COLD_S:.0f} s: {'met' if c <= TARGET_COLD_S else 'NOT met'})"
    )
    print(
        f"docs build, warm (both caches kept):              {w:6.1f} s  (cold / warm {c / w:.2f})"
    )
    print(f"reference (numpy 400x400 solve x 20):              {r:6.3f} s  "
          f"(cold / reference {c / r:.0f})")  # fmt: skip


if __name__ == "__main__":
    main()
