"""Benchmark of what a user waits for beyond the compiled kernels (issue 27).

Run from the repository root::

    python benchmarks/bench_scale.py              # all parts, 1000-run study
    python benchmarks/bench_scale.py --quick      # 200-run study, fewer repeats
    python benchmarks/bench_scale.py --part simulate   # one part: simulate | study | batch |
                                                       # reproduce
    python benchmarks/bench_scale.py --part simulate --worker-env   # as a study's worker runs

A run's fresh arrays (its states and outputs, megabytes for a 10 s run) are faulted in by
the operating system page by page in a default process, where glibc returns freed memory
at once; the study workers keep it (``studies._backends.WORKER_ENV``), and
``--worker-env`` times the parts in a child with their environment, which shows what of
the "rest" is those page faults.

Four parts, each printing its ratio, the numbers the ratio rests on, and the issue's target:

``simulate``
    One ``simulate`` call (no metrics: they are computed when first read) against the time
    spent inside its compiled kernel (``run_lti``, ``run_force_loop``, ``drive_sampled``),
    measured in the same calls by wrapping the kernels: overhead = (call − kernel) / kernel.
    For ``ideal``, a dynamic ``LinearController`` (``hinf-of``), ``lqg`` and ARC, on the
    5 s bump and a 10 s random road, called on a config and on a prepared loop
    (:func:`ridelab.prepare`). Target: overhead <= 25 %. Also the ``rest``: what is left
    beyond the kernel, the output products (the accelerations and forces every result
    holds at every output row) and the road (synthesis and node values), the target
    proposed for the linear laws, whose output products alone cost a large part of the
    kernel (the per-row fit below measures how large).
    Then the same costs per output row, fitted over run lengths of 1 to 20 s
    (``fixed + per_row * N``): the overhead's slope against the kernel's, and the part of
    it that the output products and the road alone take.
``study``
    The Monte Carlo of ``examples/theta_monte_carlo.toml`` restricted to ARC (N runs of 10 s,
    each a different car and road), run by :func:`ridelab.studies.sweep` embedded on every
    core, after a warm-up study (workers started, kernels loaded), and on a local Dask
    cluster that each sweep starts (its fixed cost, measured alone alongside and
    subtracted: the cluster's start, its workers' imports and kernel loads, its close;
    ``--no-dask`` skips it). The wall time is set against two references measured in a
    child process with the workers' environment (one BLAS thread, glibc's heap kept:
    ``studies._backends.WORKER_ENV``), on the same study's first 60 runs: the kernel
    alone (issue 27's reference, N x kernel / cores; target <= 1.3) and a whole run as a
    worker does it (the simulation *and its metrics*, the study's output: N x run /
    cores), which shows what the scheduling itself adds; the whole run is also split into
    its car's loop (``prepare``), the simulation beyond the kernel and the metrics.
``batch``
    :func:`ridelab.simulate_batch` against ``simulate`` one run at a time, in this process:
    N runs of 10 s ARC on the study's cars and roads (every run its own car), batched on
    one thread and on every core, against the loop of ``simulate`` calls timed in the same
    run, and against the kernel alone (N x kernel / cores, the issue's reference). The
    batched runs are checked equal to the ones alone, bit for bit.
``reproduce``
    ``ridelab reproduce`` in a fresh process, warm (designs cached, numba cache on disk),
    against ``--workers 1`` (one process) timed in turn. Target: <= 8 s warm. The cold
    figure (designs not cached, numba cache empty) needs a fresh install and is left to
    ``--cold``, which clears this tree's numba cache and uses an empty design cache (it
    then takes minutes, and recompiles for the next run); it also prints cold / (warm +
    the kernels' compile alone), the compile timed in a fresh process on an empty cache:
    a cold start's floor (numba compiles on one core), which on the 2-core machine is
    more than the issue's 25 s by itself.

The machine is shared and noisy: every figure is a median over repeats, and each ratio's
reference is measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "examples" / "theta_monte_carlo.toml"
KERNELS = ("run_lti", "run_force_loop", "drive_sampled", "drive_sampled_py")
SIMULATE_TARGET = 0.25
STUDY_TARGET = 1.3
REPRODUCE_WARM_TARGET_S = 8.0
REPRODUCE_COLD_TARGET_S = 25.0


class Clock:
    """Wraps functions (looked up as ``module.<name>`` at call time) so that the seconds
    spent inside them accumulate in :attr:`seconds`; :meth:`restore` unwraps them."""

    def __init__(self, targets: tuple[tuple[object, str], ...]) -> None:
        self.seconds = 0.0
        self._orig = [
            (mod, name, getattr(mod, name)) for mod, name in targets if hasattr(mod, name)
        ]
        for mod, name, fn in self._orig:
            setattr(mod, name, self._timed(fn))

    def _timed(self, fn):  # type: ignore[no-untyped-def]
        def timed(*args, **kwargs):  # type: ignore[no-untyped-def]
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - t0

        return timed

    def restore(self) -> None:
        for mod, name, fn in self._orig:
            setattr(mod, name, fn)


def timed_call(fn, clock: Clock, outputs: Clock) -> tuple[float, float, float]:  # type: ignore[no-untyped-def]
    """One call of ``fn``: (its seconds, those inside the kernels, those in the output
    products and the road)."""
    clock.seconds = outputs.seconds = 0.0
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0, clock.seconds, outputs.seconds


def kernel_clock() -> Clock:
    """The engine's compiled integration kernels."""
    import ridelab.simulation._kernel as K

    return Clock(tuple((K, n) for n in KERNELS))


def output_clock() -> Clock:
    """What every result must hold besides the integration: the output products (the
    accelerations and forces at every output row) and the road (its synthesis, and its
    values at the integration nodes)."""
    import ridelab.simulation._api as api
    import ridelab.simulation._engine as engine
    import ridelab.simulation._kernel as K

    return Clock(((K, "output_products"), (K, "output_products_applied"), (api, "make_road"),
                  (engine, "_road_nodes")))  # fmt: skip


def part_simulate(repeats: int) -> None:
    import ridelab
    from ridelab.controllers import make_controller

    print("simulate: overhead beyond the kernel, (call - kernel) / kernel, target <= 25 %;")
    print("and beyond the kernel, the output products and the road ('rest', proposed target)")
    print(f"{'controller':<10} {'road':<7} {'called on':<9} {'call ms':>8} {'kernel ms':>10} "
          f"{'out+road':>9} {'overhead':>9} {'rest':>6}")  # fmt: skip
    cfg = ridelab.load_config("sun2013")
    clock, outputs = kernel_clock(), output_clock()
    worst = worst_rest = 0.0
    try:
        for name in ("ideal", "hinf-of", "lqg", "arc"):
            ctrl = make_controller(name, cfg)
            loop = ridelab.prepare(cfg, ctrl)
            for road, t_end in (("bump", 5.0), ("random", 10.0)):
                calls = {
                    "config": lambda c=ctrl, r=road, T=t_end: ridelab.simulate(cfg, c, r, t_end=T),
                    "prepared": lambda p=loop, r=road, T=t_end: ridelab.simulate(
                        p, road=r, t_end=T
                    ),
                }
                # a few calls first (a new law's first calls are slower: the allocator
                # and BLAS settle), then the two kinds of call in turn, so that neither
                # is timed in a machine state of its own
                for fn in calls.values():
                    for _ in range(3):
                        fn()
                times = {label: ([], [], []) for label in calls}
                for _ in range(repeats):
                    for label, fn in calls.items():
                        for acc, v in zip(times[label], timed_call(fn, clock, outputs),
                                          strict=True):  # fmt: skip
                            acc.append(v)
                for label, (total, kernel, required) in times.items():
                    a, k = statistics.median(total), statistics.median(kernel)
                    o = statistics.median(required)
                    ratio, rest = (a - k) / k, (a - k - o) / k
                    worst, worst_rest = max(worst, ratio), max(worst_rest, rest)
                    print(f"{name:<10} {road:<7} {label:<9} {a * 1e3:8.2f} {k * 1e3:10.2f} "
                          f"{o * 1e3:9.2f} {ratio:9.0%} {rest:6.0%}")  # fmt: skip
    finally:
        clock.restore()
        outputs.restore()
    print(f"worst overhead {worst:.0%} (issue 27's target {SIMULATE_TARGET:.0%}); worst rest "
          f"{worst_rest:.0%} (proposed target {SIMULATE_TARGET:.0%})\n")  # fmt: skip


ROW_LENGTHS_S = (1.0, 2.5, 5.0, 10.0, 20.0)
"""Run lengths (s) the per-row costs are fitted over (1 kHz output rows)."""


def part_rows(repeats: int) -> None:
    """The simulate part's costs per output row: on a prepared loop, the call, the kernel
    and the output products with the road, timed at each of :data:`ROW_LENGTHS_S` and
    fitted as ``fixed + per_row * N`` (least squares). The slope is what a long run costs
    per row whatever its length, which the overhead ratio of one length mixes with the
    fixed cost: where the required outputs alone cost a sizeable part of the kernel per
    row, no per-call trimming brings the ratio under that part."""
    import numpy as np

    import ridelab
    from ridelab.controllers import make_controller

    print("simulate per output row (prepared loop; fit over "
          f"{', '.join(f'{t:g}' for t in ROW_LENGTHS_S)} s): kernel, and beyond it all / the "
          "output products and road / the rest")  # fmt: skip
    print(f"{'controller':<10} {'road':<7} {'kernel ns':>9} {'beyond ns':>9} {'out+road':>8} "
          f"{'rest ns':>7} {'beyond/kernel':>13} {'out+road/kernel':>15} "
          f"{'fixed us':>8}")  # fmt: skip
    cfg = ridelab.load_config("sun2013")
    clock, outputs = kernel_clock(), output_clock()
    try:
        for name in ("ideal", "hinf-of", "lqg", "arc"):
            loop = ridelab.prepare(cfg, make_controller(name, cfg))
            for road in ("bump", "random"):
                opts = {"start": 0.2} if road == "bump" else None  # the bump inside 1 s
                rows, call, kern, req = [], [], [], []
                for t_end in ROW_LENGTHS_S:
                    run = partial(ridelab.simulate, loop, road=road, t_end=t_end,
                                  road_options=opts)  # fmt: skip
                    run()
                    a, k, o = zip(*(timed_call(run, clock, outputs) for _ in range(repeats)),
                                  strict=True)  # fmt: skip
                    rows.append(round(t_end * 1e3) + 1)
                    call.append(statistics.median(a))
                    kern.append(statistics.median(k))
                    req.append(statistics.median(o))
                n = np.array(rows, dtype=float)
                k_row = np.polyfit(n, kern, 1)[0]
                beyond_row, fixed = np.polyfit(n, np.array(call) - np.array(kern), 1)
                o_row = np.polyfit(n, req, 1)[0]
                print(f"{name:<10} {road:<7} {k_row * 1e9:9.0f} {beyond_row * 1e9:9.0f} "
                      f"{o_row * 1e9:8.0f} {(beyond_row - o_row) * 1e9:7.0f} "
                      f"{beyond_row / k_row:13.0%} {o_row / k_row:15.0%} "
                      f"{fixed * 1e6:8.0f}")  # fmt: skip
    finally:
        clock.restore()
        outputs.restore()
    print()


def _study(n: int):  # type: ignore[no-untyped-def]
    from ridelab.studies import load_study

    return load_study(STUDY, overrides={"controllers": ["arc"], "random.n": n})


def _per_run(n_probe: int) -> dict[str, float]:
    """Median seconds per run, over the study's first ``n_probe`` runs, of a whole run as a
    worker does it in a chunk (simulate and metrics, flattened to a row; the controllers
    made once for the chunk) and of its parts: ``kernel`` (the compiled integration),
    ``loop`` (``prepare``: the run's car, its closed loop and stability check), ``metrics``
    (``run_metrics``) and ``simulate`` (the call, the kernel included)."""
    import ridelab.metrics as metrics_module
    import ridelab.simulation as simulation_module
    from ridelab.studies._execute import prepare_designs
    from ridelab.studies._expand import expand
    from ridelab.studies._worker import _one

    study = _study(n_probe)
    runs = expand(study)
    designs = prepare_designs(study, runs)
    cache: dict = {}  # a chunk's: the controllers and design models, made once
    _one(study, runs[0], designs, cache, {})  # warm-up
    clocks = {
        "kernel": kernel_clock(),
        "loop": Clock(((simulation_module, "prepare"),)),
        "metrics": Clock(((metrics_module, "run_metrics"),)),
        "simulate": Clock(((simulation_module, "simulate"),)),
    }
    times: dict[str, list[float]] = {k: [] for k in ("whole", *clocks)}
    try:
        for run in runs[1:]:
            for c in clocks.values():
                c.seconds = 0.0
            t0 = time.perf_counter()
            _one(study, run, designs, cache, {})
            times["whole"].append(time.perf_counter() - t0)
            for k, c in clocks.items():
                times[k].append(c.seconds)
    finally:
        for c in clocks.values():
            c.restore()
    return {k: statistics.median(v) for k, v in times.items()}


def _in_worker_env(argv: list[str], *, capture: bool = False) -> subprocess.CompletedProcess:
    """This script run with ``argv`` in a child process with the study workers' environment
    (``studies._backends.WORKER_ENV``: one BLAS thread, glibc's heap kept)."""
    from ridelab.studies._backends import WORKER_ENV

    return subprocess.run([sys.executable, __file__, *argv], env={**os.environ, **WORKER_ENV},
                          check=True, capture_output=capture, text=True)  # fmt: skip


def _per_run_as_a_worker(n_probe: int) -> dict[str, float]:
    """:func:`_per_run` in a child with the workers' environment (:func:`_in_worker_env`),
    so that the reference is the run as a worker does it: in this process a run's matrix
    products wake idle BLAS threads and its fresh arrays fault their pages in, which no
    worker pays."""
    done = _in_worker_env(["--probe", str(n_probe)], capture=True)
    per: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return per


def part_study(n: int, repeats: int, with_dask: bool = True) -> None:
    from joblib.externals.loky import cpu_count

    from ridelab.studies import sweep

    cores = max(1, cpu_count())
    print(f"study: {n} runs of 10 s ARC (theta_monte_carlo, every run its own car and road), "
          f"{cores} workers")  # fmt: skip
    sweep(_study(8), workers=cores)  # warm-up: workers, kernels, design cache
    walls = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            df = sweep(_study(n), out=Path(tmp) / "out", workers=cores)
            walls.append(time.perf_counter() - t0)
        if not (df["status"] == "ok").all():
            raise SystemExit("a run of the benchmark study did not finish ok")
    wall = statistics.median(walls)
    dask = _dask_walls(n, cores, repeats) if with_dask else None
    per = _per_run_as_a_worker(60)
    kernel, whole = per["kernel"], per["whole"]
    ideal_kernel = n * kernel / cores
    ideal_whole = n * whole / cores
    print(f"embedded wall (median of {repeats})  {wall:7.2f} s")
    print(f"kernel per run (a worker's env)   {kernel * 1e3:7.2f} ms")
    print(f"whole run per run (a worker's env){whole * 1e3:7.2f} ms   (simulate, metrics, row)")
    print(f"  its parts (ms): the car's loop {per['loop'] * 1e3:.2f}, simulate beyond the "
          f"kernel {(per['simulate'] - kernel) * 1e3:.2f}, metrics {per['metrics'] * 1e3:.2f}; "
          f"whole / kernel {whole / kernel:.2f}")  # fmt: skip
    print(f"wall / (N x kernel / cores)       {wall / ideal_kernel:7.2f}    "
          f"(issue 27's target <= {STUDY_TARGET})")  # fmt: skip
    print(f"wall / (N x whole run / cores)    {wall / ideal_whole:7.2f}    "
          "(what scheduling, storage and the table add)")  # fmt: skip
    if dask is not None:
        d_wall, d_start = dask
        print(f"dask wall (median of {repeats})      {d_wall:7.2f} s, of which a cluster's "
              f"start-up (its workers' imports and kernels) and close {d_start:.2f} s")  # fmt: skip
        net = d_wall - d_start
        print(f"(dask - start-up) / (N x kernel / cores)     {net / ideal_kernel:5.2f}"
              "  (issue 27's target <= 1.5)")  # fmt: skip
        print(f"(dask - start-up) / (N x whole run / cores)  {net / ideal_whole:5.2f}")
    print()


def _dask_walls(n: int, cores: int, repeats: int) -> tuple[float, float] | None:
    """Median wall of the study on a local Dask cluster (each sweep starts and closes one),
    and the median of its fixed cost measured alongside: a cluster started, its workers'
    imports and kernel loads, and its close."""
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        print("dask: not installed (the [distributed] extra); skipped")
        return None
    from ridelab.simulation import load_kernels
    from ridelab.studies import sweep
    from ridelab.studies._backends import DaskBackend

    walls, starts = [], []
    for _ in range(repeats):
        # the fixed cost: a cluster started, each worker with ridelab imported and the
        # kernels loaded from numba's cache (what its first task would pay), and closed
        t0 = time.perf_counter()
        backend = DaskBackend(cores, None)
        backend.client.run(load_kernels)
        backend.close()
        starts.append(time.perf_counter() - t0)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            sweep(_study(n), out=Path(tmp) / "out", workers=cores, scheduler="dask")
            walls.append(time.perf_counter() - t0)
    return statistics.median(walls), statistics.median(starts)


def part_batch(n: int, repeats: int) -> None:
    import numpy as np

    import ridelab
    from ridelab.simulation._batch import cores
    from ridelab.studies._execute import prepare_designs
    from ridelab.studies._expand import expand, run_inputs
    from ridelab.studies._worker import loop_of

    study = _study(n)
    runs = expand(study)
    designs = prepare_designs(study, runs)
    cache: dict = {}
    loops = [loop_of(study, r, designs, cache) for r in runs]
    inputs = [run_inputs(study, r) for r in runs]
    roads = [i.road.name for i in inputs]
    options = [i.road_options for i in inputs]
    kw = {"t_end": study.t_end, "output_dt": study.output_dt}
    n_cores = cores()

    def alone() -> list:
        return [ridelab.simulate(lp, road=r, road_options=o, **kw)
                for lp, r, o in zip(loops, roads, options, strict=True)]  # fmt: skip

    def batch(threads: int) -> list:
        return ridelab.simulate_batch(loops, roads, road_options=options, threads=threads, **kw)

    batch(n_cores)  # warm-up: the batch kernels loaded
    clock = kernel_clock()
    t_alone, t_one, t_all, kernel = [], [], [], []
    try:
        for _ in range(repeats):
            clock.seconds = 0.0
            t0 = time.perf_counter()
            ref = alone()
            t_alone.append(time.perf_counter() - t0)
            kernel.append(clock.seconds)
            for threads, times in ((1, t_one), (n_cores, t_all)):
                t0 = time.perf_counter()
                got = batch(threads)
                times.append(time.perf_counter() - t0)
                if not all(np.array_equal(a.x, b.x) and np.array_equal(a.f, b.f)
                           for a, b in zip(ref, got, strict=True)):  # fmt: skip
                    raise SystemExit("a batched run differs from the run alone")
    finally:
        clock.restore()
    a, one, every = (statistics.median(t) for t in (t_alone, t_one, t_all))
    ideal = statistics.median(kernel) / n_cores
    print(f"batch: {n} runs of 10 s ARC (every run its own car and road), {n_cores} cores, "
          f"medians of {repeats}")  # fmt: skip
    print(f"simulate one at a time       {a:7.2f} s   ({a / n * 1e3:.2f} ms a run)")
    print(f"simulate_batch, 1 thread     {one:7.2f} s   ratio to one at a time {one / a:5.2f}")
    print(f"simulate_batch, {n_cores} threads    {every:7.2f} s   ratio to one at a time "
          f"{every / a:5.2f}")  # fmt: skip
    print(f"kernel alone / cores         {ideal:7.2f} s   batch on every core / that "
          f"{every / ideal:5.2f}   (issue 27's reference; the rest is each run's plan, "
          "road and output products)")  # fmt: skip
    print()


def _compile_alone(cache: Path) -> float:
    """Seconds a fresh process takes to compile the one-run kernels into an empty numba
    cache ``cache`` (the part of a cold start no other work can shorten: numba compiles on
    one core)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    code = ("import time; t = time.perf_counter(); "
            "from ridelab.simulation._kernel import warm_up; warm_up(); "
            "print(time.perf_counter() - t)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                         capture_output=True, text=True)  # fmt: skip
    return float(out.stdout.strip().splitlines()[-1])


def part_reproduce(repeats: int, cold: bool, with_bench: bool = True) -> None:
    """``ridelab reproduce`` whole and with ``--no-bench`` (the paper's experiments and the
    report alone; the standard bench has a budget of its own), each in a fresh process;
    warm, also ``--workers 1`` (everything in one process, in order), timed in turn with
    the default so that their ratio is of one machine state; cold, then warm on the caches
    it filled, and the kernels' compile alone."""
    for extra in ([], ["--no-bench"]) if with_bench else (["--no-bench"],):
        what = " ".join(["reproduce", *extra])
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(os.environ)
            if cold:  # an empty design cache, kept for the warm run after it
                env["RIDELAB_CACHE_DIR"] = str(Path(tmp) / "cache")
                for p in (ROOT / "src").rglob("*.nb[ic]"):
                    p.unlink()
            cmd = [sys.executable, "-m", "ridelab.cli", "reproduce", "--out",
                   str(Path(tmp) / "o"), *extra]  # fmt: skip
            variants = {"": cmd} if cold else {"": cmd, " --workers 1": [*cmd, "--workers", "1"]}
            times: dict[str, list[float]] = {k: [] for k in variants}
            for i in range(1 if cold else repeats + 1):
                for key, argv in variants.items():
                    t0 = time.perf_counter()
                    subprocess.run(argv, env=env, check=True, capture_output=True)
                    if cold or i > 0:  # the first warm run fills the caches
                        times[key].append(time.perf_counter() - t0)
            med = statistics.median(times[""])
            if cold:
                print(f"{what} cold (numba cache cleared, empty design cache): {med:.1f} s "
                      f"(the issue's target <= {REPRODUCE_COLD_TARGET_S:g} s)")  # fmt: skip
                t0 = time.perf_counter()
                subprocess.run(cmd, env=env, check=True, capture_output=True)
                warm = time.perf_counter() - t0  # on the caches the cold run filled
                compile_s = _compile_alone(Path(tmp) / "numba")
                print(f"{what}: warm {warm:.1f} s + the one-run kernels' compile alone "
                      f"{compile_s:.1f} s; cold / (warm + compile) "
                      f"{med / (warm + compile_s):.2f} (1 would be every design solve and "
                      "the batch kernels' compile hidden behind that compile)")  # fmt: skip
                continue
            print(f"{what} warm: {med:.1f} s, median of {len(times[''])} (target <= "
                  f"{REPRODUCE_WARM_TARGET_S:g} s)")  # fmt: skip
            one = statistics.median(times[" --workers 1"])
            ratios = [a / b for a, b in zip(times[""], times[" --workers 1"], strict=True)]
            print(f"{what} --workers 1 warm: {one:.1f} s; default / one process "
                  f"{statistics.median(ratios):.2f} (median of paired ratios)")  # fmt: skip
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200-run study, fewer repeats")
    ap.add_argument("--part", choices=("simulate", "study", "batch", "reproduce"),
                    action="append")  # fmt: skip
    ap.add_argument("--cold", action="store_true", help="reproduce cold (clears numba cache)")
    ap.add_argument("--no-dask", action="store_true", help="skip the study on a Dask cluster")
    ap.add_argument(
        "--no-full-reproduce",
        action="store_true",
        help="time reproduce --no-bench only (the whole command takes minutes)",
    )
    ap.add_argument(
        "--worker-env",
        action="store_true",
        help="run the parts in a child with the study workers' environment (one BLAS "
        "thread, glibc's heap kept: no page faults for a run's fresh arrays)",
    )
    ap.add_argument("--probe", type=int, help=argparse.SUPPRESS)  # _per_run_as_a_worker's child
    args = ap.parse_args()
    if args.worker_env:
        from ridelab.studies._backends import WORKER_ENV

        print(f"(in a child with {' '.join(f'{k}={v}' for k, v in WORKER_ENV.items())})")
        _in_worker_env([a for a in sys.argv[1:] if a != "--worker-env"])
        return
    if args.probe:
        print(json.dumps(_per_run(args.probe)))
        return
    parts = args.part or ["simulate", "study", "batch", "reproduce"]
    if "simulate" in parts:
        part_simulate(15 if args.quick else 40)
        part_rows(7 if args.quick else 15)
    if "study" in parts:
        part_study(200 if args.quick else 1000, 1 if args.quick else 3, not args.no_dask)
    if "batch" in parts:
        part_batch(64 if args.quick else 200, 3 if args.quick else 5)
    if "reproduce" in parts:
        part_reproduce(1 if args.quick else 3, args.cold, not args.no_full_reproduce)


if __name__ == "__main__":
    main()
