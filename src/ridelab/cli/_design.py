"""The controllers and their design: ``ridelab controllers`` (what is usable by name) and
``ridelab design`` (solve or load the H-infinity design and show it)."""

from __future__ import annotations

import argparse
import json
import sys

from ridelab.cli._options import Subcommands, _add_config_options, _load

__all__ = ["add_controllers", "add_design"]


def _cmd_controllers(args: argparse.Namespace) -> int:
    from ridelab.controllers import available_controllers

    known = available_controllers()
    if args.json:
        print(json.dumps(known, indent=2))
        return 0
    width = max(map(len, known))
    for name, description in known.items():
        print(f"{name:<{width}}  {description}")
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from ridelab.synthesis import load_or_design

    config, _ = _load(args)
    kwargs = {}
    if args.disturbance:
        kwargs["disturbance"] = args.disturbance
    design = load_or_design(
        config, use_cache=not args.no_cache, allow_uncertified=args.allow_uncertified, **kwargs
    )
    if not design.certified:
        print("ridelab: warning: this design is NOT certified (see 'failures')", file=sys.stderr)
    if args.json:
        print(json.dumps(design.to_json_dict(), indent=2))
    else:
        print(design.summary())
    return 0


def add_controllers(sub: Subcommands) -> None:
    """The ``controllers`` subcommand and its options."""
    p = sub.add_parser("controllers", help="list the controllers usable by name (and plugins)")
    p.add_argument("--json", action="store_true", help="print name -> description as JSON")
    p.set_defaults(func=_cmd_controllers)


def add_design(sub: Subcommands) -> None:
    """The ``design`` subcommand and its options."""
    p = sub.add_parser("design", help="solve (or load) the H-infinity virtual-force design")
    p.add_argument("--disturbance", choices=("lumped", "road"), help="LMI disturbance input")
    p.add_argument("--json", action="store_true", help="print the design as JSON")
    p.add_argument(
        "--allow-uncertified", action="store_true",
        help="return a design that fails certification (flagged certified: false) instead of "
        "refusing it",
    )  # fmt: skip
    _add_config_options(p)
    p.set_defaults(func=_cmd_design)
