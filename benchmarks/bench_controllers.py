"""Benchmark of the controller contract (issue "bring your own controller"), with each
reference measured in the same run, interleaved, on the same machine.

Run from the repository root::

    python benchmarks/bench_controllers.py            # about half a minute
    python benchmarks/bench_controllers.py --quick    # fewer repeats

Reports medians of 5 s bump runs of the full car (1 kHz output), as ratios to the reference:
- a dynamic LinearController with 8 states against ``ideal`` (target <= 1.5x);
- a numba-compiled SampledController at 1 kHz against ``ideal`` (target <= 2x), and the
  same law as a plain Python step (target <= 150 ms);
- ARC tracking the 8-state linear controller against the paper's ARC (target <= 1.5x);
- ``simulate()`` end to end against its own integration (``info["wall_s"]``) plus the
  output pass, for ``ideal`` by name with a cached design (target: <= 0.3 ms added).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from numba import njit

import ridelab
from ridelab.controllers import ARC, LinearController, SampledController, make_controller
from ridelab.simulation import simulate

SENSORS = ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"]


def _eight_state_law() -> LinearController:
    """A skyhook on a second-order low-pass of each corner velocity: 2 states per corner."""
    wn, zeta = 2 * np.pi * 15.0, 0.7
    a = np.array([[0.0, 1.0], [-(wn**2), -2 * zeta * wn]])
    A = np.kron(np.eye(4), a)
    B = np.kron(np.eye(4), np.array([[0.0], [wn**2]]))
    C = np.kron(np.eye(4), np.array([[-2500.0, 0.0]]))
    return LinearController(A, B, C, np.zeros((4, 4)), SENSORS, name="lowpass-sky")


@njit(cache=True)
def _sky_step(t, y, state, u):
    for i in range(4):
        u[i] = -2500.0 * state[i]
        state[i] += 0.2 * (y[i] - state[i])


class CompiledSky(SampledController):
    compiled_step = _sky_step

    def reset(self, rng):
        return np.zeros(4)


class PythonSky(SampledController):
    def reset(self, rng):
        return np.zeros(4)

    def step(self, t, y, state):
        return -2500.0 * state, state + 0.2 * (y - state)


def _interleaved(fns: dict, repeats: int) -> dict[str, float]:
    """Median wall time of each function, the functions run in turn each round."""
    for fn in fns.values():
        fn()  # warm-up: compile, discretise, cache
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    repeats = 15 if args.quick else 60
    cfg = ridelab.load_config("sun2013")
    design = ridelab.load_or_design(cfg)
    ideal = make_controller("ideal", cfg, design=design)
    arc = make_controller("arc", cfg, design=design)
    lin = _eight_state_law()
    arc_lin = ARC(arc.vehicle, arc.actuator, arc.gains, lin, None)
    comp, py = CompiledSky(1000.0, SENSORS, 4), PythonSky(1000.0, SENSORS, 4)

    def run(ctrl):
        return lambda: simulate(cfg, ctrl, "bump", t_end=5.0)

    t = _interleaved(
        {
            "ideal": run(ideal), "linear8": run(lin), "sampled_numba": run(comp),
            "sampled_python": run(py), "arc": run(arc), "arc_linear8": run(arc_lin),
        },
        repeats,
    )  # fmt: skip
    print(f"5 s bump, full car, medians of {repeats} interleaved runs (ms):")
    for k, v in t.items():
        print(f"  {k:<16} {v * 1e3:8.2f}")
    print("ratios (target):")
    print(f"  linear 8 states / ideal      {t['linear8'] / t['ideal']:5.2f}  (<= 1.5)")
    print(f"  numba sampled 1 kHz / ideal  {t['sampled_numba'] / t['ideal']:5.2f}  (<= 2)")
    print(f"  python sampled 1 kHz         {t['sampled_python'] * 1e3:5.1f} ms  (<= 150 ms)")
    print(f"  ARC[linear 8] / ARC          {t['arc_linear8'] / t['arc']:5.2f}  (<= 1.5)")

    # simulate() by name: what it adds to the engine's own work (integration + output pass)
    def by_name():
        return simulate(cfg, "ideal", "bump", t_end=5.0)

    by_name()
    totals, engine = [], []
    from ridelab.simulation import _api

    assemble = _api.assemble
    spent: list[float] = []

    def timed_assemble(*a, **k):
        t0 = time.perf_counter()
        out = assemble(*a, **k)
        spent.append(time.perf_counter() - t0)
        return out

    _api.assemble = timed_assemble
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = by_name()
            totals.append(time.perf_counter() - t0)
            engine.append(res.info["wall_s"] + spent[-1])
    finally:
        _api.assemble = assemble
    added = statistics.median(np.subtract(totals, engine))
    print(
        f"simulate('ideal') by name: {statistics.median(totals) * 1e3:.2f} ms, of which "
        f"integration + output pass {statistics.median(engine) * 1e3:.2f} ms; added "
        f"{added * 1e3:.2f} ms (<= 0.3 ms)"
    )


if __name__ == "__main__":
    main()
