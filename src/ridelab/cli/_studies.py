"""The commands of many runs, each with a progress bar: ``ridelab reproduce`` (the paper's
experiments and their report) and ``ridelab sweep`` (a study file)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from ridelab.cli._options import Subcommands, _add_config_options, _claim_out, _load, _out_dir

__all__ = ["add_reproduce", "add_sweep"]


@contextmanager
def _progress_bar(desc: str) -> Iterator[Callable[..., None]]:
    """A tqdm bar on stderr driven by ``callback(done, total, label)``, shown only when
    stderr is a terminal (a log or a pipe gets no bar lines); on an error the bar is
    cleared, so the error is the only line left."""
    from tqdm import tqdm

    bar = tqdm(
        total=0, desc=desc, unit="run", file=sys.stderr, leave=True, dynamic_ncols=True,
        disable=not _is_terminal(sys.stderr),
    )  # fmt: skip

    def callback(done: int, total: int, label: str = "") -> None:
        if bar.disable:
            return
        if bar.total != total:
            bar.total = total
        bar.n = done
        if label:
            bar.set_postfix_str(label, refresh=False)
        bar.refresh()

    try:
        yield callback
    except BaseException:
        bar.leave = False  # close() then clears the line
        bar.close()
        raise
    bar.close()


def _is_terminal(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import time

    from ridelab.experiments import Scenario, reproduce_sun2013
    from ridelab.reporting.sun2013_report import write_reproduction

    t0 = time.perf_counter()
    config, _ = _load(args)
    scenario = (
        Scenario(t_bump=2.0, t_random=2.0, seeds=(1, 2), masses=(1100.0, 1300.0), n_theta=3)
        if args.quick
        else Scenario()
    )
    suite = "quick" if args.quick else "standard"
    with _claim_out(args.out):  # checked and locked before the runs (about 90; 60 with --quick)
        with _progress_bar("reproduce") as callback:
            rep = reproduce_sun2013(
                config, scenario, progress=callback, use_cache=not args.no_cache,
                workers=args.workers,
            )  # fmt: skip
        card = None
        if not args.no_bench:
            from ridelab.benchmark import run_bench

            # the paper's controllers (ARC, a reference, and backstepping) on the bench
            with _progress_bar(f"bench {suite}") as callback:
                card = run_bench(
                    "backstepping", suite, use_cache=not args.no_cache, workers=args.workers,
                    progress=lambda done, total: callback(done, total),
                )  # fmt: skip
        written = write_reproduction(rep, args.out, scorecard=card, workers=args.workers)
    print(f"wrote {len(written)} files to {args.out} in {time.perf_counter() - t0:.1f} s")
    print(f"report: {args.out}/report.md (and report.html)")
    if card is not None:
        print(f"bench: {args.out}/bench/scorecard.md (suite {suite}; and .json, .html)")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import time

    from ridelab.errors import StudyError
    from ridelab.reporting.study_summary import sweep
    from ridelab.studies import load_study
    from ridelab.studies._outcomes import outcome_line
    from ridelab.studies._runner import all_failed

    t0 = time.perf_counter()
    # validated up front: a bad file fails before any run
    overrides = {"allow_unstable": True} if args.allow_unstable else None
    study = load_study(args.study, overrides=overrides)
    with _claim_out(args.out), _progress_bar(f"sweep {study.name}") as callback:
        table = sweep(
            study, out=args.out, workers=args.workers, scheduler=args.scheduler,
            address=args.address, resume=args.resume,
            progress=lambda done, total: callback(done, total),
        )  # fmt: skip
    problem = all_failed(table)
    if problem is not None:
        raise StudyError(f"{problem}; the table is in {args.out}/results.csv")
    print(
        f"{outcome_line(table)} in {time.perf_counter() - t0:.1f} s; "
        f"results in {args.out}/results.parquet, results.csv and summary.md"
    )
    return 0


def add_reproduce(sub: Subcommands) -> None:
    """The ``reproduce`` subcommand and its options."""
    p = sub.add_parser(
        "reproduce", help="run the paper's experiments: Figs. 3-5, Table I, extensions, report"
    )
    p.add_argument(
        "--out", metavar="DIR", default="results", type=_out_dir, help="output folder (results)"
    )
    p.add_argument(
        "--quick", action="store_true",
        help="a shortened scenario (seconds), and the quick bench suite",
    )  # fmt: skip
    p.add_argument(
        "--no-bench", action="store_true",
        help="skip the scorecard of the paper's controllers on the bench suite (bench/)",
    )  # fmt: skip
    p.add_argument(
        "--workers", type=int, default=None,
        help="processes the runs, the drawing and the bench share (default: cores; the "
        "paper's runs use at most 2; 1: all in this process, in order)",
    )  # fmt: skip
    _add_config_options(p)
    p.set_defaults(func=_cmd_reproduce)


def add_sweep(sub: Subcommands) -> None:
    """The ``sweep`` subcommand and its options."""
    p = sub.add_parser(
        "sweep",
        help="run a study: parameter sweep or Monte Carlo (TOML file)",
        description="Run a study. Every run is a row of the table: status 'ok' (with its "
        "verdict: valid, caution or invalid), 'refused' or 'failed', a 'reason' without "
        "per-run numbers and the full message in 'error'; summary.md counts each group's "
        "runs and lists the refused and failed ones by reason. If every run failed, the table "
        "is still written and the exit status is 2. Ctrl-C or SIGTERM stops the workers; what "
        "is stored stays, for --resume.",
    )
    p.add_argument("study", metavar="STUDY.toml", help="the study file (see examples/)")
    p.add_argument("--out", metavar="DIR", required=True, type=_out_dir, help="output directory")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: cores)")
    p.add_argument(
        "--scheduler",
        choices=("embedded", "dask"),
        default="embedded",
        help="where the runs go: local worker processes (embedded) or a Dask cluster",
    )
    p.add_argument("--address", metavar="tcp://HOST:PORT", help="a running Dask scheduler")
    p.add_argument("--resume", action="store_true", help="skip runs already in DIR")
    p.add_argument(
        "--allow-unstable", action="store_true",
        help="run loops unstable on their plant (each an invalid result, reason 'unstable') "
        "instead of refusing them; the study file's allow_unstable = true does the same",
    )  # fmt: skip
    p.set_defaults(func=_cmd_sweep)
