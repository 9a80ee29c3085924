"""One run and one road: ``ridelab simulate`` (a controller on a road: the run's line, its
verdict's warnings, its files) and ``ridelab road`` (a road profile and its PSD check)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ridelab.cli._options import (
    Subcommands,
    _add_config_options,
    _add_road_options,
    _claim_out,
    _load,
    _number,
    _out_dir,
    _road,
)

__all__ = ["add_road", "add_simulate"]


def _check_run_size(args: argparse.Namespace, vehicle: Any) -> int:
    """The grid and the memory of the run, before its road is built (a long random road
    alone can fill the memory): the same checks and messages as ``simulate``. Returns the
    number of output rows."""
    from ridelab.simulation._api import _check_positive, _grid, check_run_memory

    t_end = _check_positive("t_end", args.t_end, "s")
    output_dt = _check_positive("output_dt", args.output_dt, "s")
    dt = None if args.dt is None else _check_positive("dt", args.dt, "s")
    n_out, sub, _ = _grid(t_end, output_dt, dt)
    nodes = (n_out - 1) * sub * 2 if args.road in ("random", "file") else 0
    check_run_memory(n_out, sub, vehicle, t_end=t_end, output_dt=output_dt, road_nodes=nodes)
    return n_out


def _cmd_simulate(args: argparse.Namespace) -> int:
    """``ridelab simulate``; ``args.long_run_rows`` and ``args.seconds_per_row`` are the
    thresholds of the long-run line, which ``main`` adds to the parsed options."""
    from ridelab.reporting import write_run
    from ridelab.simulation import simulate
    from ridelab.vehicles import build_vehicle

    config, plant = _load(args)
    with _claim_out(args.out):
        vehicle = build_vehicle(plant)
        n_out = _check_run_size(args, vehicle)
        if n_out >= args.long_run_rows:
            what = " and writing timeseries.csv" if args.out is not None else ""
            print(
                f"ridelab: a long run: {n_out:,} output rows; simulating{what} "
                f"(about {n_out * args.seconds_per_row:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
        road = _road(args, vehicle, args.t_end, args.dt or args.output_dt)
        result = simulate(
            config, args.controller, road, t_end=args.t_end, output_dt=args.output_dt,
            dt=args.dt, method=args.method, plant=plant, use_cache=not args.no_cache,
            seed=args.seed, allow_unstable=args.allow_unstable,
        )  # fmt: skip
        result = result.in_axes(args.axes)
        written = write_run(result, args.out) if args.out is not None else []
    _warn_validity(result.metrics["sim"])
    if args.json:
        print(json.dumps(result.metrics, indent=2))
    else:
        m = result.metrics
        print(
            f"{args.controller} on {road.name}: {m['sim']['n_steps']} steps in "
            f"{m['sim']['wall_s'] * 1e3:.1f} ms ({args.method}); peak heave "
            f"{m['peak']['z'] * 100:.3f} cm, max suspension use {m['suspension']['max_ratio']:.1%}"
        )
        for path in written:
            print(f"wrote {path}")
    return 0


def _warn_validity(sim: dict[str, Any]) -> None:
    """The run's verdict on stderr when it is not ``valid``: one line for the level, then one
    per reason with its figure, threshold and what to change."""
    level = sim.get("verdict", "valid")
    if level == "valid":
        return
    meaning = ("an assumption is strained; the result is still meaningful"
               if level == "caution" else "not a result a car could give")  # fmt: skip
    print(f"ridelab: warning: this run is {level.upper()}: {meaning}", file=sys.stderr)
    for reason in sim.get("reasons", []):
        print(
            f"ridelab: warning:   {reason['level']}: {reason['message']}; {reason['advice']}",
            file=sys.stderr,
        )


def _cmd_road(args: argparse.Namespace) -> int:
    from ridelab.reporting import write_road
    from ridelab.vehicles import build_vehicle

    config, _ = _load(args)
    with _claim_out(args.out):
        road = _road(args, build_vehicle(config), args.t_end, args.output_dt)
        written = write_road(road, args.out, t_end=args.t_end, dt=args.output_dt)
    for path in written:
        print(f"wrote {path}")
    return 0


def add_simulate(sub: Subcommands) -> None:
    """The ``simulate`` subcommand and its options."""
    p = sub.add_parser("simulate", help="simulate one controller on one road")
    p.add_argument(
        "--controller", default="passive", metavar="NAME",
        help="a registered controller (ridelab controllers lists them) or a plugin as "
        "module:factory (default passive)",
    )  # fmt: skip
    _add_road_options(p, "bump")
    p.add_argument("--t-end", type=_number, default=5.0, help="run length (s)")
    p.add_argument("--output-dt", type=_number, default=1e-3, help="output grid (s)")
    p.add_argument("--dt", type=_number, default=None, help="integration step (s)")
    p.add_argument(
        "--method",
        default="fast",
        choices=("fast", "scipy"),
        help="the compiled exponential integrator (fast) or the scipy LSODA reference",
    )
    p.add_argument(
        "--out", metavar="DIR", type=_out_dir,
        help="write timeseries.csv, metrics.json and manifest.json here",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    p.add_argument(
        "--axes", default="ridelab", choices=("ridelab", "iso8855"),
        help="sign convention of pitch and roll in the output (default ridelab: pitch nose "
        "up, roll left side down; iso8855: both reversed, columns named theta_iso8855 ...)",
    )  # fmt: skip
    p.add_argument(
        "--allow-unstable", action="store_true",
        help="run a closed loop that is unstable on this plant (flagged) instead of refusing it",
    )  # fmt: skip
    _add_config_options(p, plant=True)
    p.set_defaults(func=_cmd_simulate)


def add_road(sub: Subcommands) -> None:
    """The ``road`` subcommand and its options."""
    p = sub.add_parser("road", help="generate a road profile: road.csv and a PSD check")
    _add_road_options(p, "random")
    p.add_argument("--t-end", type=_number, default=100.0, help="length (s)")
    p.add_argument("--output-dt", type=_number, default=1e-3, help="sample time (s)")
    p.add_argument("--out", metavar="DIR", required=True, type=_out_dir, help="output directory")
    _add_config_options(p)
    p.set_defaults(func=_cmd_road)
