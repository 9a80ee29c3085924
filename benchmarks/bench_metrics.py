"""Cost of the metrics of one run and of a frequency response.

Run: ``python benchmarks/bench_metrics.py [--t-end 10] [--repeat 30]``

For each controller it times, on one bump run of ``t_end`` s at 1 kHz: the simulation
(``simulate``, fast engine), the contract metrics alone (the reference measured in the same
run), and the full ``run_metrics`` (contract + ISO 2631-1 comfort + road holding + effort),
and reports the medians and the ratios run_metrics / contract and run_metrics / simulate.
Then the 400-point frequency response of each controller against one simulation.
"""

from __future__ import annotations

import argparse
import statistics
import time

import ridelab
from ridelab.analysis import frequency_response
from ridelab.metrics import contract_metrics, run_metrics

CONTROLLERS = ("passive", "ideal", "backstepping", "arc")


def median_seconds(fn, repeat: int) -> float:
    fn()  # warm: caches (filter designs, numba) are not what is measured
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=10.0, help="run length (s)")
    parser.add_argument("--repeat", type=int, default=30, help="timed repetitions")
    args = parser.parse_args()
    print(f"bump run, t_end = {args.t_end:g} s at 1 kHz; medians of {args.repeat}")
    print(f"{'controller':<13}{'simulate':>11}{'contract':>11}{'run_metrics':>13}"
          f"{'/contract':>11}{'/simulate':>11}")  # fmt: skip
    for c in CONTROLLERS:
        res = ridelab.simulate("sun2013", c, "bump", t_end=args.t_end)
        t_sim = median_seconds(
            lambda c=c: ridelab.simulate("sun2013", c, "bump", t_end=args.t_end), args.repeat
        )
        t_con = median_seconds(lambda res=res: contract_metrics(res), args.repeat)
        t_all = median_seconds(lambda res=res: run_metrics(res), args.repeat)
        print(f"{c:<13}{t_sim * 1e3:>9.2f}ms{t_con * 1e3:>9.2f}ms{t_all * 1e3:>11.2f}ms"
              f"{t_all / t_con:>10.2f}x{t_all / t_sim:>10.2f}x")  # fmt: skip
    print("\nfrequency response, 400 points 0.1-50 Hz, all patterns and outputs")
    for c in CONTROLLERS:
        t_fr = median_seconds(
            lambda c=c: frequency_response("sun2013", c), max(3, args.repeat // 5)
        )
        t_sim = median_seconds(
            lambda c=c: ridelab.simulate("sun2013", c, "bump", t_end=args.t_end), 3
        )
        print(f"{c:<13}{t_fr * 1e3:>9.2f}ms  ({t_fr / t_sim:.2f}x one {args.t_end:g} s simulation)")


if __name__ == "__main__":
    main()
