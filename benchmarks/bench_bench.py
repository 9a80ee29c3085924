"""Benchmark of ``ridelab bench``: the quick and the standard suite for one controller plus
the references, against the same runs swept as plain studies (the reference, measured in
the same process and session).

Run from the repository root::

    python benchmarks/bench_bench.py            # quick x3, standard x2
    python benchmarks/bench_bench.py --quick    # quick x3 only

Each timing is end to end and after warm-up (a first quick bench starts the worker
processes, compiles or loads the numba cache and fills the design cache): the suite's
studies, the scoring, and the scorecard's files (JSON, Markdown, HTML and three figures).
The reference runs exactly the bench's studies with ``ridelab.studies.sweep`` into a
folder, so ``bench / reference`` is what the bench adds (the controllers made once per car,
the scoring, the figures). Targets (issue 23, on the 2-core machine): quick <= 20 s,
standard <= 180 s. Reported: medians, the spread, runs/s and the ratio.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import ridelab
from ridelab.benchmark import load_suite
from ridelab.benchmark._entrants import entrants
from ridelab.benchmark._run import made_for, plan
from ridelab.studies import sweep
from ridelab.studies._backends import make_backend

CONTROLLER = "lqr"
TARGETS = {"quick": 20.0, "standard": 180.0}


def _bench(suite: str) -> tuple[float, int]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        card = ridelab.bench(CONTROLLER, suite, out=Path(tmp) / "out")
        return time.perf_counter() - t0, len(card.table)


def _reference(suite: str) -> float:
    s = load_suite(suite)
    entries = entrants(CONTROLLER, s)
    made, _, _ = made_for(s, entries)
    studies = plan(s, made, ())
    with tempfile.TemporaryDirectory() as tmp:
        backend = make_backend("embedded", None, None)
        t0 = time.perf_counter()
        for b in studies:
            sweep(b.study, out=Path(tmp) / b.study.name, backend=backend)
        return time.perf_counter() - t0


def _line(label: str, times: list[float], n: int, target: str = "") -> None:
    med = statistics.median(times)
    spread = f"[{min(times):.1f} .. {max(times):.1f}]" if len(times) > 1 else ""
    print(f"{label:<34} {med:7.1f} s {spread:<14} {n / med:7.1f} runs/s   {target}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the quick suite only")
    args = ap.parse_args()
    _bench("quick")  # warm-up: workers, numba cache, designs
    suites = {"quick": 3} if args.quick else {"quick": 3, "standard": 2}
    for suite, repeats in suites.items():
        times, refs, n = [], [], 0
        for _ in range(repeats):
            t, n = _bench(suite)
            times.append(t)
            refs.append(_reference(suite))
        _line(f"bench {CONTROLLER} --suite {suite}", times, n, f"target <= {TARGETS[suite]:g} s")
        _line("  reference: its studies swept", refs, n)
        ratio = statistics.median(times) / statistics.median(refs)
        print(f"  bench / reference (median):        {ratio:.2f}")


if __name__ == "__main__":
    main()
