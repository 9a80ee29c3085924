"""Benchmark of the plant elements (issue "a car that could exist"): unilateral tyres and
bump/rebound stops against the same run without them.

Run from the repository root::

    python benchmarks/bench_plant_elements.py            # about a minute
    python benchmarks/bench_plant_elements.py --quick    # fewer repeats

A 10 s ARC run on a stationary random road (ISO 8608, harmonic, isotropic left/right
coherence; class C and class D, one seed) of the ``sun2013`` car, fast engine, with
``vehicle.tyre = "unilateral"`` and stops at 60 mm (on) or the paper's linear model (off).
Each pair is timed interleaved (off, on, off, on, ...) on the same road object and the
median of each is reported with their ratio (target <= 2), with the fraction of steps the
engine refined because an element was active. Where the ``sun2013-real`` preset exists, the
same on its car (its own elements, and them switched off).
"""

from __future__ import annotations

import argparse
import statistics
import time

import ridelab
from ridelab.config import PRESETS, load_config

ON = {"vehicle.tyre": "unilateral", "vehicle.bump_stop": 0.06, "vehicle.rebound_stop": 0.06}
OFF = {"vehicle.tyre": "linear", "vehicle.bump_stop": "none", "vehicle.rebound_stop": "none"}


def _pair(preset: str, on: dict, road_class: str, repeats: int) -> tuple[float, float, dict]:
    cfg_on, cfg_off = load_config(preset, on), load_config(preset, OFF)
    road = ridelab.make_road(
        "random", ridelab.build_vehicle(cfg_on), t_end=10.0, dt=1e-3, road_class=road_class,
        method="harmonic", seed=1, coherence="isotropic",
    )  # fmt: skip

    def run(cfg):
        return ridelab.simulate(cfg, "arc", road, t_end=10.0)

    run(cfg_on), run(cfg_off)  # warm-up: compile, designs, discretisations
    t_on, t_off = [], []
    for _ in range(repeats):
        for cfg, acc in ((cfg_off, t_off), (cfg_on, t_on)):
            t0 = time.perf_counter()
            res = run(cfg)
            acc.append(time.perf_counter() - t0)
            if cfg is cfg_on:
                info = res.info
    return statistics.median(t_off), statistics.median(t_on), info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    repeats = 3 if args.quick else 7
    cases = [("sun2013", ON, "C"), ("sun2013", ON, "D")]
    if "sun2013-real" in PRESETS:
        cases += [("sun2013-real", {}, "C"), ("sun2013-real", {}, "D")]
    print(f"{'car':14s} {'road':4s} {'off (s)':>8s} {'on (s)':>8s} {'ratio':>6s} {'refined':>8s}")
    for preset, on, rc in cases:
        off_s, on_s, info = _pair(preset, on, rc, repeats)
        refined = info.get("n_element_steps", 0) / max(info["n_steps"], 1)
        print(f"{preset:14s} {rc:4s} {off_s:8.3f} {on_s:8.3f} {on_s / off_s:6.2f} {refined:8.1%}")


if __name__ == "__main__":
    main()
