"""Benchmark of the stability margins (issue "robustness as a first-class result").

Run from the repository root::

    python benchmarks/bench_margins.py            # about ten seconds
    python benchmarks/bench_margins.py --quick    # fewer repeats

Reports medians of repeated calls, each building its controller by name (the design from
the process / disk cache, as a user's second call would):

- ``stability_margins`` for 5 parameters (Ps, A, kv, theta1, M) x 2 controllers (arc,
  backstepping) on sun2013, without box or confirmation (target <= 2 s in total);
- the same with the default box (Ps +-20 %, kv +-10 %, A +-5 %, theta1 over its bounds);
- a 31 x 31 stability map (Ps, A) of ARC;
- one ``confirm=True`` call (Ps, A of ARC: 4 bump runs of 3 s), once;
and the cost of one trial (plant rebuilt, loop at 3 estimates, eigenvalues).
"""

from __future__ import annotations

import argparse
import statistics
import time

import ridelab
from ridelab.analysis import stability_map, stability_margins

PARAMS = ["actuator.Ps", "actuator.A", "actuator.kv", "theta1", "vehicle.M"]


def _median(fn, repeats: int) -> float:
    fn()  # warm-up: imports, design cache, memoised vehicles
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    repeats = 3 if args.quick else 11
    cfg = ridelab.load_config("sun2013")
    ridelab.load_or_design(cfg)
    a, c = cfg.actuator, cfg.controller
    box = {
        "actuator.Ps": (0.8, 1.2),
        "actuator.kv": (0.9, 1.1),
        "actuator.A": (0.95, 1.05),
        "theta1": (c.theta_min / a.alpha, c.theta_max / a.alpha),
    }

    def both(**kw):
        return lambda: [stability_margins(cfg, n, PARAMS, **kw) for n in ("arc", "backstepping")]

    t_plain = _median(both(), repeats)
    t_box = _median(both(box=box), repeats)
    grid = [0.5 + i / 30 for i in range(31)]
    t_map = _median(
        lambda: stability_map(
            cfg, "arc", "actuator.Ps", "actuator.A", ratios_x=grid, ratios_y=grid
        ),
        repeats,
    )
    res = stability_margins(cfg, "arc", PARAMS)
    n_eval = res._evaluator.n_eval
    t_arc = _median(lambda: stability_margins(cfg, "arc", PARAMS), repeats)
    t0 = time.perf_counter()
    conf = stability_margins(cfg, "arc", ["actuator.Ps", "actuator.A"], confirm=True)
    t_confirm = time.perf_counter() - t0

    print(f"stability margins on sun2013, medians of {repeats} calls:")
    print(f"  5 params x (arc, backstepping)           {t_plain * 1e3:8.1f} ms  (target <= 2000)")
    print(f"  ... with the default box                 {t_box * 1e3:8.1f} ms")
    print(f"  31 x 31 map (Ps, A), arc                 {t_map * 1e3:8.1f} ms")
    print(f"  arc Ps + A with confirm=True (once)      {t_confirm * 1e3:8.1f} ms")
    per = t_arc / max(n_eval, 1)
    print(
        f"  arc alone {t_arc * 1e3:.1f} ms: {n_eval} points for 5 params, "
        f"{per * 1e6:.0f} us per point (3 estimates)"
    )
    agree = [ch.agrees for p in conf.params for ch in p.confirmations]
    print(f"  confirmations agreeing: {sum(agree)} of {len(agree)}")


if __name__ == "__main__":
    main()
