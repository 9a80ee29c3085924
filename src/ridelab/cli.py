"""The ``ridelab`` command line: the only module that parses arguments, prints, or decides
exit codes. Each subcommand is a thin call into the Python API.

Exit codes: 0 success; 2 bad input or a user-caused failure (one line on stderr, no
traceback), including an output directory that cannot be written (read-only, a full disk,
a name too long, another ridelab writing into it) and a study in which every run failed;
130 interrupted (Ctrl-C), 143 terminated (SIGTERM): one line, the workers stopped, nothing
half-written; 1 an internal error (a bug: the traceback is shown). Warnings are one line
each, ``ridelab: warning: ...``, printed when the command ends (not before an error line).

Every command that writes (``--out DIR``) claims DIR first, before computing anything: the
path is checked and DIR locked, so a second writer into the same DIR fails at once.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ridelab import __version__
from ridelab.errors import RidelabError

__all__ = ["main"]

_ROAD_NAMES = ("bump", "random", "file")

_EXIT_CODES = (
    "exit status: 0 success; 2 bad input, an output that cannot be written, or (sweep) a "
    "study in which every run failed, with one line on stderr; 130 interrupted; 143 "
    "terminated (SIGTERM); 1 an internal error (a bug)"
)


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that it unwinds like Ctrl-C (workers stopped,
    temporary files removed)."""


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2 and a one-line message for every usage error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


# -- shared option groups ---------------------------------------------------------------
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


# -- subcommands ------------------------------------------------------------------------
LONG_RUN_ROWS = 200_000
"""Output rows from which ``simulate`` says on stderr what it is doing before it starts."""

SECONDS_PER_ROW = 25e-6
"""What one output row of a passive run costs, simulated, measured and written to the CSV
(measured: 10^6 rows in 18 s of CPU, 35 s of wall time on a loaded 2-core machine), for
the estimate the long-run line gives."""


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
    from ridelab.reporting import write_run
    from ridelab.simulation import simulate
    from ridelab.vehicles import build_vehicle

    config, plant = _load(args)
    with _claim_out(args.out):
        vehicle = build_vehicle(plant)
        n_out = _check_run_size(args, vehicle)
        if n_out >= LONG_RUN_ROWS:
            what = " and writing timeseries.csv" if args.out is not None else ""
            print(
                f"ridelab: a long run: {n_out:,} output rows; simulating{what} "
                f"(about {n_out * SECONDS_PER_ROW:.0f} s)",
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
    with _claim_out(args.out):  # checked and locked before the runs (about 90; 60 with --quick)
        with _progress_bar("reproduce") as callback:
            rep = reproduce_sun2013(
                config, scenario, progress=callback, use_cache=not args.no_cache
            )
        written = write_reproduction(rep, args.out)
    print(f"wrote {len(written)} files to {args.out} in {time.perf_counter() - t0:.1f} s")
    print(f"report: {args.out}/report.md (and report.html)")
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
    p.add_argument("--method", default="fast", choices=("fast", "scipy"))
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

    p = sub.add_parser("controllers", help="list the controllers usable by name (and plugins)")
    p.add_argument("--json", action="store_true", help="print name -> description as JSON")
    p.set_defaults(func=_cmd_controllers)

    p = sub.add_parser(
        "reproduce", help="run the paper's experiments: Figs. 3-5, Table I, extensions, report"
    )
    p.add_argument(
        "--out", metavar="DIR", default="results", type=_out_dir, help="output folder (results)"
    )
    p.add_argument("--quick", action="store_true", help="a shortened scenario (seconds)")
    _add_config_options(p)
    p.set_defaults(func=_cmd_reproduce)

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
    p.add_argument("--scheduler", choices=("embedded", "dask"), default="embedded")
    p.add_argument("--address", metavar="tcp://HOST:PORT", help="a running Dask scheduler")
    p.add_argument("--resume", action="store_true", help="skip runs already in DIR")
    p.add_argument(
        "--allow-unstable", action="store_true",
        help="run loops unstable on their plant (each an invalid result, reason 'unstable') "
        "instead of refusing them; the study file's allow_unstable = true does the same",
    )  # fmt: skip
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("freq", help="frequency responses (transmissibility), Bode plot + CSV")
    p.add_argument(
        "--controllers", nargs="+", default=["passive", "ideal", "arc"], metavar="NAME",
        help="controllers to compare (default: passive ideal arc)",
    )  # fmt: skip
    p.add_argument("--out", metavar="DIR", required=True, type=_out_dir, help="output directory")
    _add_config_options(p)
    p.set_defaults(func=_cmd_freq)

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

    p = sub.add_parser("road", help="generate a road profile: road.csv and a PSD check")
    _add_road_options(p, "random")
    p.add_argument("--t-end", type=_number, default=100.0, help="length (s)")
    p.add_argument("--output-dt", type=_number, default=1e-3, help="sample time (s)")
    p.add_argument("--out", metavar="DIR", required=True, type=_out_dir, help="output directory")
    _add_config_options(p)
    p.set_defaults(func=_cmd_road)
    return parser


class _Warnings:
    """Collects the warnings of a command, one line each, printed when it ends: after its
    output on success, before the line of an interruption, and not at all before an error
    (whose one line then stands alone; the warning was about input the error refuses)."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def show(
        self,
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: Any = None,
        line: str | None = None,
    ) -> None:
        text = "ridelab: warning: " + " ".join(str(message).split())
        if text not in self.lines:
            self.lines.append(text)

    def flush(self) -> None:
        for text in self.lines:
            print(text, file=sys.stderr)
        self.lines.clear()


def _raise_terminated(signum: int, frame: Any) -> None:
    raise _Terminated()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ridelab`` console script; returns the exit code.

    A :class:`~ridelab.errors.RidelabError` becomes one line on stderr and exit code 2.

    Parameters
    ----------
    argv
        The arguments after the program name; None: ``sys.argv[1:]``.

    Examples
    --------
    >>> main(["controllers"])
    passive       no actuator force (springs and dampers)
    ...
    0
    >>> main(["simulate", "--config", "sun2031"])     # the error line goes to stderr
    2
    """
    import signal
    import threading
    import warnings

    parser = build_parser()
    args = parser.parse_args(argv)
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if in_main else None
    pending = _Warnings()
    try:
        with warnings.catch_warnings():
            warnings.showwarning = pending.show
            code = int(args.func(args))
        pending.flush()
        return code
    except RidelabError as exc:
        print(f"ridelab: error: {' '.join(str(exc).split())}", file=sys.stderr)
        if args.debug or os.environ.get("RIDELAB_DEBUG", "").strip() not in ("", "0"):
            import traceback

            traceback.print_exception(exc, file=sys.stderr)
        return 2
    except _Terminated:
        pending.flush()
        print("ridelab: terminated (SIGTERM); nothing half-written is left", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        pending.flush()
        print("ridelab: interrupted", file=sys.stderr)
        return 130
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
