"""The ``ridelab`` argument parser: the program's options and the subcommands of each
family, in the order ``ridelab --help`` lists them."""

from __future__ import annotations

import argparse

from ridelab import __version__
from ridelab.cli._analysis import add_freq, add_robustness
from ridelab.cli._bench import add_bench
from ridelab.cli._design import add_controllers, add_design
from ridelab.cli._options import _Parser
from ridelab.cli._run import add_road, add_simulate
from ridelab.cli._studies import add_reproduce, add_sweep

__all__ = ["build_parser"]

_EXIT_CODES = (
    "exit status: 0 success; 2 bad input, an output that cannot be written, or (sweep) a "
    "study in which every run failed, with one line on stderr; 130 interrupted; 143 "
    "terminated (SIGTERM); 1 an internal error (a bug)"
)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="ridelab",
        description="Model, design and evaluate active vehicle suspensions "
        "(Sun, Gao & Yao 2013: full car, electrohydraulic actuators, H-infinity + ARC).",
        epilog=_EXIT_CODES,
    )
    parser.add_argument("--version", action="version", version=f"ridelab {__version__}")
    parser.add_argument(
        "--debug", action="store_true",
        help="after an error's one line, show its traceback and the exception that caused "
        "it (a plugin's own error, say); also RIDELAB_DEBUG=1",
    )  # fmt: skip
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    add_simulate(sub)
    add_controllers(sub)
    add_reproduce(sub)
    add_design(sub)
    add_sweep(sub)
    add_bench(sub)
    add_freq(sub)
    add_robustness(sub)
    add_road(sub)
    return parser
