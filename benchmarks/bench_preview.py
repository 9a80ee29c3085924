"""Benchmark of the road-preview and MPC baselines (issue 25), with their references.

Targets (issue 25):

- ``lq-preview`` <= 1.5 x ``ideal`` on the fast path: a 5 s run of the paper's bump on
  the full car (``sun2013``), the reference (``ideal``: the H-infinity state feedback with
  an ideal actuator, a continuous static law on the same kernel) timed in the same run,
  rounds alternating so that the machine's drift falls on both. Also timed: the same law
  without preview (``[preview] horizon = 0``: the sampled LQR at the same 200 Hz), so the
  ratio splits into what sampling costs against a continuous law and what the preview
  (41 heights a wheel a sample, a 4 x 178 gain) costs on top;
- ``mpc`` on a 5 s run at 100 Hz <= 1 s on this machine (full car, one OSQP solve per
  sample), on the bump and on a class C road; ``mpc-preview`` alongside.

Every timing is a ``simulate`` call with the controller built once beforehand (its design,
Riccati solutions and QP are not what is timed) and the kernels compiled (the first call
is a warm-up). Prints medians, the ratios and the numbers they rest on.

Run from the repository root::

    python benchmarks/bench_preview.py            # 9 rounds
    python benchmarks/bench_preview.py --quick    # 3 rounds
"""

from __future__ import annotations

import argparse
import statistics
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 rounds instead of 9")
    args = parser.parse_args()
    rounds = 3 if args.quick else 9

    import ridelab
    from ridelab.controllers import make_controller

    cfg = ridelab.load_config("sun2013")
    roads = {"bump": ("bump", {}), "iso-C": ("random", {"road_class": "C", "seed": 1})}
    cases = {
        ("ideal", "bump"): None,
        ("lq-blind", "bump"): None,
        ("lq-preview", "bump"): None,
        ("mpc", "bump"): None,
        ("mpc", "iso-C"): None,
        ("mpc-preview", "bump"): None,
        ("mpc-preview", "iso-C"): None,
    }
    blind = ridelab.config.apply_overrides(cfg, {"preview.horizon": 0.0})
    made = {name: make_controller(name, cfg) for name, _ in cases if name != "lq-blind"}
    made["lq-blind"] = make_controller("lq-preview", blind)
    times: dict[tuple[str, str], list[float]] = {k: [] for k in cases}
    for name, road in cases:  # warm-up: kernels, the OSQP set-up
        r, opts = roads[road]
        ridelab.simulate(cfg, made[name], r, t_end=0.5, road_options=opts)
    for _ in range(rounds):
        for name, road in cases:
            r, opts = roads[road]
            t0 = time.perf_counter()
            ridelab.simulate(cfg, made[name], r, t_end=5.0, road_options=opts)
            times[(name, road)].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"sun2013 full car, 5 s runs, median of {rounds} (s):")
    for (name, road), t in med.items():
        each = ", ".join(f"{v:.4f}" for v in times[(name, road)])
        print(f"  {name:12s} {road:6s} {t:8.4f}   [{each}]")
    ratio = med[("lq-preview", "bump")] / med[("ideal", "bump")]
    verdict = "met" if ratio <= 1.5 else "NOT met"
    print(f"lq-preview / ideal (bump): {ratio:.2f}   target <= 1.5: {verdict}")
    sampling = med[("lq-blind", "bump")] / med[("ideal", "bump")]
    preview = med[("lq-preview", "bump")] / med[("lq-blind", "bump")]
    print(
        f"  of which sampling at 200 Hz (lq-blind / ideal): {sampling:.2f}, the preview "
        f"(lq-preview / lq-blind): {preview:.2f}"
    )
    for road in ("bump", "iso-C"):
        t = med[("mpc", road)]
        verdict = "met" if t <= 1.0 else "NOT met"
        print(f"mpc, 5 s at 100 Hz ({road}): {t:.3f} s   target <= 1 s: {verdict}")


if __name__ == "__main__":
    main()
