"""Benchmark of ``simulate``'s overhead: what a short run costs beyond its integration.

Issue 30 (one engine, built from objects) asks that ``simulate`` be no slower than before
its restructuring. A 10 ms run (ten output steps) is almost all overhead: argument checks,
configs, controller, closed loop, stability, road, result. This measures it for passive,
LQR and ARC on the full car, called the usual way (``simulate(config, name, ...)``, the
controller built once beforehand so that the design cache is not what is timed) and on a
prepared loop (``simulate(ridelab.prepare(...), ...)``), and, with ``--reference TREE``, the
same calls on another checkout of ridelab (its ``src`` first on ``PYTHONPATH``), measured
in the same run, alternating with this tree's rounds so that the machine's drift falls on
both. Reports medians and the ratio to the reference.

Run from the repository root::

    git worktree add /tmp/ref 18bea6b          # the reference, once
    python benchmarks/bench_overhead.py --reference /tmp/ref
    python benchmarks/bench_overhead.py --quick # this tree alone, fewer repeats
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

CASES = ("passive", "lqr", "arc")


def measure(repeats: int) -> dict[str, float]:
    """Median seconds per call of each case, in this process's ridelab."""
    import ridelab
    from ridelab.controllers import make_controller

    cfg = ridelab.load_config("sun2013")
    out: dict[str, float] = {}
    for name in CASES:
        ctrl = make_controller(name, cfg)
        calls = {f"{name}": lambda c=ctrl: ridelab.simulate(cfg, c, "bump", t_end=0.01)}
        if hasattr(ridelab, "prepare"):
            loop = ridelab.prepare(cfg, ctrl)
            calls[f"{name} prepared"] = lambda p=loop: ridelab.simulate(p, road="bump", t_end=0.01)
        for label, fn in calls.items():
            fn()  # warm-up: kernels, caches
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t0)
            out[label] = statistics.median(times)
    return out


def _in_tree(tree: str, repeats: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": os.path.join(tree, "src")}
    proc = subprocess.run(
        [sys.executable, __file__, "--measure", str(repeats)],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reference", metavar="TREE", help="another ridelab checkout to compare")
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--measure", type=int, metavar="N", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.measure:
        print(json.dumps(measure(args.measure)))
        return
    repeats = 30 if args.quick else 100
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rounds = 1 if args.quick else 6
    mine: dict[str, list[float]] = {}
    ref: dict[str, list[float]] = {}
    trees = [(here, mine), (args.reference, ref)] if args.reference else [(here, mine)]
    for r in range(rounds):
        for tree, into in trees if r % 2 == 0 else trees[::-1]:  # ABBA: drift falls on both
            for k, v in _in_tree(tree, repeats).items():
                into.setdefault(k, []).append(v)
    print(f"simulate overhead: full car, t_end = 10 ms, median of {repeats} calls x {rounds}")
    for k, vs in mine.items():
        t = statistics.median(vs) * 1e3
        line = f"  {k:<18} {t:7.2f} ms"
        base = k.split()[0]
        if base in ref:
            r = statistics.median(ref[base]) * 1e3
            line += f"   reference {r:7.2f} ms   ratio {t / r:5.2f}"
        print(line)


if __name__ == "__main__":
    main()
