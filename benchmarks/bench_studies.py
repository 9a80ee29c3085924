"""Benchmark of ridelab.studies.sweep: a 1000-run Monte Carlo of 10 s random-road ARC runs.

Run from the repository root::

    python benchmarks/bench_studies.py              # embedded (2 workers) + Dask + 1 worker
    python benchmarks/bench_studies.py --quick      # 200 runs, fewer repeats
    python benchmarks/bench_studies.py --no-dask

The study is ``examples/theta_monte_carlo.toml`` with ``controllers = ["arc"]`` and
``random.n = 1000``: 1000 runs of 10 s (10 001 output points each) with theta1, M and the
road seed drawn per run, i.e. 1000 distinct closed loops (no run reuses another's matrix
exponentials). Each timing is end to end: designs, chunking, the runs, the streamed parts,
``results.parquet`` / ``results.csv`` / ``study.toml`` / ``summary.md``; plots are timed
separately (``plots=False`` in the timed runs, then once with plots). Every timing is
"after warm-up": a small study first starts the worker processes (imports, numba cache) and
the design cache. Reported: median of the repeats, runs/s, and the targets beside them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from ridelab.reporting.study_summary import sweep
from ridelab.studies import load_study

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "examples" / "theta_monte_carlo.toml"
TARGET_S = 10.0  # issue 7: 1000 runs <= 10 s wall on the 2-core machine, embedded


def _study(n: int):
    return load_study(STUDY, overrides={"controllers": ["arc"], "random.n": n})


def _time(study, repeats: int, **kwargs) -> list[float]:
    times = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            df = sweep(study, out=Path(tmp) / "out", plots=False, **kwargs)
            times.append(time.perf_counter() - t0)
            assert (df["status"] == "ok").all(), df.loc[df["status"] != "ok", "error"].head()
    return times


def _line(label: str, times: list[float], n: int, target: str = "") -> None:
    med = statistics.median(times)
    spread = f"[{min(times):.2f} .. {max(times):.2f}]" if len(times) > 1 else ""
    print(f"{label:<42} {med:7.2f} s {spread:<16} {n / med:7.1f} runs/s   {target}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 runs, 1 repeat")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask comparison")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    n = 200 if args.quick else 1000
    repeats = 1 if args.quick else args.repeats
    study = _study(n)
    # The machine may be shared: a busy neighbour halves a 2-core machine. Say so.
    print(f"load average at start: {os.getloadavg()[0]:.2f} (cpus: {os.cpu_count()})")
    print(
        f"study: {STUDY.name}, ARC only, {study.n_runs} runs x {study.t_end:g} s, hash {study.hash}"
    )

    # warm-up: worker processes, numba cache, design cache
    sweep(_study(2 * args.workers), workers=args.workers, plots=False)
    emb = _time(study, repeats, workers=args.workers)
    _line(f"embedded, {args.workers} workers", emb, n, f"target <= {TARGET_S * n / 1000:.1f} s")

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        sweep(study, out=Path(tmp) / "out", workers=args.workers, plots=True)
        with_plots = time.perf_counter() - t0
    print(f"{'embedded, with plots (1 run)':<42} {with_plots:7.2f} s")

    dask_med = None
    if not args.no_dask:
        import dask
        from dask.distributed import Client, LocalCluster

        from ridelab.studies._backends import WORKER_ENV

        env = {**dask.config.get("distributed.nanny.pre-spawn-environ"), **WORKER_ENV}
        with (
            dask.config.set({"distributed.nanny.pre-spawn-environ": env}),
            LocalCluster(
                n_workers=args.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            ) as cluster,
            Client(cluster),
        ):
            sweep(_study(2 * args.workers), scheduler="dask", address=cluster.scheduler_address)
            dsk = _time(study, repeats, scheduler="dask", address=cluster.scheduler_address)
        _line(f"dask LocalCluster, {args.workers} workers", dsk, n, "(cluster start excluded)")
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            sweep(study, out=Path(tmp) / "o", scheduler="dask", workers=args.workers, plots=False)
            own = time.perf_counter() - t0
        print(f"{'dask, cluster started by sweep (1 run)':<42} {own:7.2f} s")
        dask_med = statistics.median(dsk)
        emb_med = statistics.median(emb)
        print(
            f"{'dask overhead vs embedded':<42} {dask_med - emb_med:+7.2f} s "
            f"({100 * (dask_med / emb_med - 1):+.0f} %)"
        )

    n1 = max(100, n // 4)
    single = _study(n1)
    sweep(_study(2), workers=1, plots=False)
    one = _time(single, max(1, repeats - 1), workers=1)
    _line(f"embedded, 1 worker ({n1} runs)", one, n1, "(single process)")
    ratio = (n / statistics.median(emb)) / (n1 / statistics.median(one))
    print(f"{'speed-up, 2 workers vs 1':<42} {ratio:7.2f} x")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
