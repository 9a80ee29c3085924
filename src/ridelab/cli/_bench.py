"""``ridelab bench``: a controller's scorecard on a bench suite, and ``--compare``, the
leaderboard of several scorecards of one suite."""

from __future__ import annotations

import argparse
import time

from ridelab.cli._options import Subcommands, _claim_out, _out_dir
from ridelab.cli._studies import _progress_bar

__all__ = ["add_bench"]


def _cmd_bench(args: argparse.Namespace) -> int:
    from ridelab.errors import BenchError

    t0 = time.perf_counter()
    if args.compare:
        if args.controllers:
            raise BenchError("--compare merges scorecards: give no controllers with it")
        from ridelab.reporting.scorecard import write_leaderboard

        with _claim_out(args.out):
            board = write_leaderboard(args.compare, args.out)
        s = board.data["suite"]
        print(f"leaderboard of {len(args.compare)} scorecards, suite {s['name']} v{s['version']} "
              f"({s['hash']}):")  # fmt: skip
        for c in board.controllers:
            print(f"  {c['rank']:>2}. {c['name']:<16} index {_index(c)}  ({c['from']})")
        print(f"wrote {args.out}/leaderboard.md (and .json, .html)")
        return 0

    from ridelab.benchmark import load_suite
    from ridelab.reporting.scorecard import bench

    suite = load_suite(args.suite)  # a bad suite fails before anything is written
    with _claim_out(args.out), _progress_bar(f"bench {suite.name}") as callback:
        card = bench(
            args.controllers or None, suite, out=args.out, keep_runs=args.keep_runs,
            workers=args.workers, scheduler=args.scheduler, address=args.address,
            resume=args.resume, progress=lambda done, total: callback(done, total),
            use_cache=not args.no_cache,
        )  # fmt: skip
    print(f"suite {suite.name} v{suite.version} ({suite.hash}), "
          f"{len(card.table)} runs in {time.perf_counter() - t0:.1f} s:")  # fmt: skip
    for c in card.controllers:
        print(f"  {c['headline']}")
    print(f"scorecard: {args.out}/scorecard.md (and .json, .html)")
    return 0


def _index(c: dict) -> str:
    v = c.get("index")
    return "n/a" if v is None else f"{v:+.3f}"


def add_bench(sub: Subcommands) -> None:
    """The ``bench`` subcommand and its options."""
    p = sub.add_parser(
        "bench",
        help="score controllers against ARC and the references on a bench suite",
        description="Run the controllers and the suite's references (passive, ARC, "
        "arc-robust, skyhook, LQG, hinf-of for the standard suite) on every car, road and "
        "tolerance draw of a bench suite, and write the scorecard: scorecard.json, "
        "scorecard.md and a self-contained scorecard.html. Invalid, refused and failed runs "
        "count as losses. With --compare, merge scorecards of one suite into a leaderboard.",
    )
    p.add_argument(
        "controllers", nargs="*", metavar="CONTROLLER",
        help="a registered name, a plugin or module:factory (none: the references alone)",
    )  # fmt: skip
    p.add_argument(
        "--suite", default="standard", metavar="NAME|FILE",
        help="standard (default), quick, a shipped version such as standard-v1, or a suite "
        "TOML file",
    )  # fmt: skip
    p.add_argument("--out", metavar="DIR", required=True, type=_out_dir, help="output folder")
    p.add_argument(
        "--keep-runs", action="store_true",
        help="also write every run's timeseries.csv and metrics.json under DIR/runs/ "
        "(about 0.3 MB per simulated second of a run: 2.7 GB for the standard suite)",
    )  # fmt: skip
    p.add_argument(
        "--compare", nargs="+", metavar="SCORECARD.json",
        help="merge these scorecards (of one suite version and hash) into a leaderboard",
    )  # fmt: skip
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: cores)")
    p.add_argument(
        "--scheduler",
        choices=("embedded", "dask"),
        default="embedded",
        help="where the runs go: local worker processes (embedded) or a Dask cluster",
    )
    p.add_argument("--address", metavar="tcp://HOST:PORT", help="a running Dask scheduler")
    p.add_argument("--resume", action="store_true", help="continue the bench in DIR")
    p.add_argument("--no-cache", action="store_true", help="solve designs afresh")
    p.set_defaults(func=_cmd_bench)
