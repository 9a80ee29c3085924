"""The linear(ised) closed loop's analyses: ``ridelab freq`` (frequency responses) and
``ridelab robustness`` (stability margins over plant parameters and boxes)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ridelab.cli._options import (
    Subcommands,
    _add_config_options,
    _claim_out,
    _load,
    _number,
    _out_dir,
)
from ridelab.errors import RidelabError

__all__ = ["add_freq", "add_robustness"]


def _cmd_freq(args: argparse.Namespace) -> int:
    from ridelab.reporting.frequency_plot import write_frequency_report

    config, _ = _load(args)
    with _claim_out(args.out):  # checked and locked before the responses are computed
        written = write_frequency_report(config, args.out, controllers=tuple(args.controllers))
    for path in written:
        print(f"wrote {path}")
    return 0


def _ratio_pair(text: str) -> tuple[float, float]:
    """``LO:HI`` -> (lo, hi), both finite ratios > 0 with lo <= hi."""
    lo_s, sep, hi_s = text.partition(":")
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        lo = hi = float("nan")
    if not sep or not (0.0 < lo <= hi < float("inf")):
        raise argparse.ArgumentTypeError(
            f"expected LO:HI with 0 < LO <= HI (ratios to nominal), got {text!r}"
        )
    return lo, hi


def _ratio_range(text: str) -> tuple[float, float]:
    lo, hi = _ratio_pair(text)
    if not lo < 1.0 < hi:
        raise argparse.ArgumentTypeError(f"expected LO:HI with LO < 1 < HI, got {text!r}")
    return lo, hi


def _box_item(text: str) -> tuple[str, tuple[float, float]]:
    key, sep, rng = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=LO:HI, got {text!r}")
    return key.strip(), _ratio_pair(rng)


def _map_keys(text: str) -> tuple[str, str]:
    keys = [k.strip() for k in text.split(",")]
    if len(keys) != 2 or not all(keys) or keys[0] == keys[1]:
        raise argparse.ArgumentTypeError(f"expected two different keys KEY_X,KEY_Y, got {text!r}")
    return keys[0], keys[1]


def _cmd_robustness(args: argparse.Namespace) -> int:
    config, plant = _load(args)
    box = dict(args.box) if args.box else None
    if len(box or {}) != len(args.box or []):
        raise RidelabError("a key is repeated in --box")
    with _claim_out(args.out):
        return _robustness(args, config, plant, box)


def _robustness(args: argparse.Namespace, config: Any, plant: Any, box: Any) -> int:
    import re

    from ridelab.analysis import stability_margins
    from ridelab.reporting.robustness import write_robustness

    results = [
        stability_margins(
            config,
            name,
            args.params,
            box=box,
            plant=plant,
            ratio_range=args.ratio_range,
            tol=args.tol,
            theta_points=args.theta_points,
            confirm=args.confirm,
            use_cache=not args.no_cache,
            map_params=args.map,
        )
        for name in args.controllers
    ]
    written, used = [], set()
    for res in results:
        folder = re.sub(r"[^A-Za-z0-9_.-]+", "_", res.controller).strip("._") or "controller"
        while folder in used:
            folder += "_"
        used.add(folder)
        written += write_robustness(res, Path(args.out) / folder)
    if args.json:
        print(json.dumps([r.to_dict() for r in results], indent=2))
        return 0
    for res in results:
        print(res.summary())
        print()
    for path in written:
        print(f"wrote {path}")
    return 0


def add_freq(sub: Subcommands) -> None:
    """The ``freq`` subcommand and its options."""
    p = sub.add_parser("freq", help="frequency responses (transmissibility), Bode plot + CSV")
    p.add_argument(
        "--controllers", nargs="+", default=["passive", "ideal", "arc"], metavar="NAME",
        help="controllers to compare (default: passive ideal arc)",
    )  # fmt: skip
    p.add_argument("--out", metavar="DIR", required=True, type=_out_dir, help="output directory")
    _add_config_options(p)
    p.set_defaults(func=_cmd_freq)


def add_robustness(sub: Subcommands) -> None:
    """The ``robustness`` subcommand and its options."""
    p = sub.add_parser(
        "robustness",
        help="stability margins: how far plant parameters may move before the loop is unstable",
        description="Stable interval of each --param (ratio to the nominal plant) of the "
        "linearised closed loop, by bisection; the worst case over a --box; the files of each "
        "controller go to DIR/<controller>/: margins.csv, margins.json, margin_curves.png, "
        "stability_map.png, robustness.md. Keys: vehicle.* and actuator.* (per-corner lists "
        "scale every entry), theta1 (true theta1 at a fixed valve), actuator.kv (mu at fixed "
        "alpha). --plant-set moves the nominal plant: ratios are to its values.",
    )  # fmt: skip
    p.add_argument(
        "--controller", dest="controllers", action="append", required=True, metavar="NAME",
        help="a controller with a continuous linear loop (repeatable)",
    )  # fmt: skip
    p.add_argument(
        "--param", dest="params", action="append", default=[], metavar="KEY",
        help="a plant parameter, e.g. actuator.Ps (repeatable)",
    )  # fmt: skip
    p.add_argument(
        "--range", dest="ratio_range", type=_ratio_range, default=(0.5, 1.5), metavar="LO:HI",
        help="ratios to nominal searched, LO < 1 < HI (default 0.5:1.5)",
    )  # fmt: skip
    p.add_argument(
        "--box", action="append", type=_box_item, default=[], metavar="KEY=LO:HI",
        help="a box dimension for the worst case, e.g. actuator.Ps=0.8:1.2 (repeatable)",
    )  # fmt: skip
    p.add_argument(
        "--map", type=_map_keys, metavar="KEY_X,KEY_Y",
        help="parameters of stability_map.png (default: the first two keys)",
    )  # fmt: skip
    p.add_argument("--tol", type=_number, default=1e-4, help="bisection tolerance (ratio)")
    p.add_argument(
        "--theta-points", type=int, default=3, metavar="N",
        help="estimates over [theta_min, theta_max] an adaptive force loop must be stable at",
    )  # fmt: skip
    p.add_argument(
        "--confirm", action="store_true",
        help="simulate the bump just inside and just outside every boundary found",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--out", metavar="DIR", required=True, type=_out_dir, help="output directory")
    _add_config_options(p, plant=True)
    p.set_defaults(func=_cmd_robustness)
