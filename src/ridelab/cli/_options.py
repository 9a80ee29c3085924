"""What the commands share: the parser class (exit code 2, one line), the option groups
of a configuration and of a road, argument types, the claim on ``--out``, and reading the
configuration and road the options name."""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeAlias

_ROAD_NAMES = ("bump", "random", "file")


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2 and a one-line message for every usage error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


Subcommands: TypeAlias = "argparse._SubParsersAction[_Parser]"
"""What ``build_parser`` hands each family's ``add_*``: the subcommands to add to."""


def _add_config_options(p: argparse.ArgumentParser, *, plant: bool = False) -> None:
    p.add_argument(
        "--config", default="sun2013", metavar="PRESET|FILE",
        help="preset name or TOML file (default: sun2013)",
    )  # fmt: skip
    p.add_argument(
        "--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
        help="override a parameter of plant and design model, e.g. vehicle.M=1100 (repeatable)",
    )  # fmt: skip
    if plant:
        p.add_argument(
            "--plant-set", dest="plant_sets", action="append", default=[], metavar="KEY=VALUE",
            help="override a parameter of the simulated plant only (robustness studies)",
        )  # fmt: skip
    p.add_argument(
        "--force-limit", metavar="N|none",
        help="H-infinity actuator-force constraint (N), 'none' for the paper's unbounded LMIs",
    )  # fmt: skip
    p.add_argument("--no-cache", action="store_true", help="solve the design even if cached")


def _add_road_options(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument("--road", default=default, help=f"{' | '.join(_ROAD_NAMES)} (default {default})")
    p.add_argument("--road-class", metavar="A..H", help="ISO 8608 class of a random road")
    p.add_argument(
        "--road-method", metavar="METHOD",
        help="random-road generator: white-velocity (paper) | filtered (low-cut only) | "
        "harmonic | band-limited (ISO 8608 band, the same road at any step)",
    )  # fmt: skip
    p.add_argument("--road-file", metavar="PATH", help="CSV profile for --road file")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of a random road (and of a sampled controller's noise in simulate)",
    )


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    return v


def _out_dir(text: str) -> str:
    """An ``--out`` value: refused when empty (it would silently write nothing, or into
    the current directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "expected a directory path, got an empty string (use '.' for the current directory)"
        )
    return text


@contextmanager
def _claim_out(out: str | None) -> Iterator[Path | None]:
    """Check and lock the output directory before anything is computed (see
    :func:`ridelab._files.output_lock`); a no-op without ``--out``."""
    if out is None:
        yield None
        return
    from ridelab._files import output_lock

    with output_lock(out) as path:
        yield path


def _overrides(items: Sequence[str]) -> dict[str, Any]:
    from ridelab.config import parse_override

    return dict(parse_override(item) for item in items)


def _load(args: argparse.Namespace) -> tuple[Any, Any]:
    """(design config, plant config) from --config, --set, --force-limit, --plant-set."""
    from ridelab.config import apply_overrides, load_config

    sets = _overrides(args.sets)
    if args.force_limit is not None:
        sets["design.force_limit"] = args.force_limit
    config = load_config(args.config, overrides=sets)
    plant_sets = _overrides(getattr(args, "plant_sets", []))
    plant = apply_overrides(config, plant_sets) if plant_sets else config
    return config, plant


def _road(args: argparse.Namespace, vehicle: Any, t_end: float, dt: float) -> Any:
    from ridelab.roads import road_from_options

    return road_from_options(
        vehicle, road=args.road, t_end=t_end, dt=dt, road_class=args.road_class,
        road_method=args.road_method, seed=args.seed, road_file=args.road_file,
    )  # fmt: skip
