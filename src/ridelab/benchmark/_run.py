"""Running a suite: the suite as studies, run by the study flow, one table of every run.

Each car of the suite becomes one study per speed its scenarios are driven at (the speed a
plant-only ``vehicle.V``: every controller keeps the design of its car's nominal speed), each
scenario and seed a labelled road (``iso-C-20#2``), plus one tolerance study per car with
``tolerance = true`` (``[random]`` draws of the plant parameters, all plant-only, on the
tolerance scenario's first seed). The studies run through :func:`ridelab.studies.sweep`
on one shared backend (embedded or Dask), each into its own resumable store under
``OUT/studies/``; a refused or failed run is a row like any other, never dropped.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ridelab.benchmark._entrants import Entrant, describe_sensing
from ridelab.benchmark._suite import CarSpec, Suite
from ridelab.config import config_to_dict
from ridelab.errors import BenchError, RidelabError

__all__ = ["BenchStudy", "BenchTable", "plan", "replay", "replay_runs", "run_path", "run_suite"]


@dataclass(frozen=True)
class BenchStudy:
    """One study of a bench: the car, the part (``scenarios`` or ``tolerance``), the study."""

    car: str
    part: str
    study: Any  # ridelab.studies.Study


@dataclass
class BenchTable:
    """Every run of a bench (a pandas DataFrame with ``car``, ``part``, ``scenario`` and
    ``road_seed`` columns added to a study's), what each controller reads on each car, and
    the cars each controller could be made for (with why not, for the others)."""

    frame: Any
    sensing: dict[str, dict[str, dict[str, Any]]]
    not_made: dict[str, dict[str, str]]
    factories: dict[str, Any]


def road_label(scenario: str, seed: int | None) -> str:
    """The study road label of a scenario's run with ``seed``."""
    return scenario if seed is None else f"{scenario}#{seed}"


def _speed_tag(speed: float) -> str:
    return f"v{speed:g}".replace(".", "p")


def plan(suite: Suite, made: dict[str, list[str]], extra: tuple[str, ...]) -> list[BenchStudy]:
    """The studies of ``suite`` for the controllers ``made[car]`` can run on each car.

    ``extra`` are the names of the controllers that come as factories (the studies accept
    them besides the registered names)."""
    from ridelab.studies import load_study

    out = []
    for car in suite.cars:
        names = made[car.label]
        if not names:
            continue
        base = _base(suite, car, names)
        groups: dict[float, list[str]] = {}
        for label in car.scenarios:
            s = suite.scenario(label)
            speed = s.speed if s.speed is not None else float(car.config.vehicle.V)
            groups.setdefault(speed, []).append(label)
        for speed, labels in groups.items():
            roads = {}
            for label in labels:
                s = suite.scenario(label)
                for seed in s.seeds:
                    opts = dict(s.options) | ({} if seed is None else {"seed": seed})
                    roads[road_label(label, seed)] = {"name": s.road, **opts}
            doc = {
                **base,
                "name": f"{suite.name}-{car.label}-{_speed_tag(speed)}",
                "roads": roads,
                "grid": {"vehicle.V": [speed]},
                "plant_only": ["vehicle.V"],
            }
            out.append(BenchStudy(car.label, "scenarios", _load(load_study, doc, extra)))
        if car.tolerance and suite.tolerance is not None:
            tol = suite.tolerance
            s = suite.scenario(tol.scenario)
            speed = s.speed if s.speed is not None else float(car.config.vehicle.V)
            opts = dict(s.options) | ({} if s.seeds[0] is None else {"seed": s.seeds[0]})
            dists = tol.distributions(car.config)
            doc = {
                **base,
                "name": f"{suite.name}-{car.label}-tolerance",
                "roads": {road_label(tol.scenario, s.seeds[0]): {"name": s.road, **opts}},
                "grid": {"vehicle.V": [speed]},
                "random": {"n": tol.n, **dists},
                "plant_only": ["vehicle.V", *dists],
            }
            out.append(BenchStudy(car.label, "tolerance", _load(load_study, doc, extra)))
    return out


def _base(suite: Suite, car: CarSpec, names: list[str]) -> dict[str, Any]:
    return {
        "description": f"bench suite {suite.name} v{suite.version} ({suite.hash}), car {car.label}",
        "config": config_to_dict(car.config),
        "controllers": names,
        "t_end": suite.t_end,
        "output_dt": suite.output_dt,
        "seed": suite.seed,
    }


def _load(load_study: Callable[..., Any], doc: dict[str, Any], extra: tuple[str, ...]) -> Any:
    from ridelab.errors import StudyError

    try:
        return load_study(doc, extra_controllers=extra)
    except StudyError as exc:
        raise BenchError(f"study {doc['name']!r} of the suite: {exc}") from None


def made_for(
    suite: Suite, entries: list[Entrant], use_cache: bool = True
) -> tuple[dict[str, list[str]], dict[str, dict[str, dict[str, Any]]], dict[str, dict[str, str]]]:
    """Make every controller once per car in this process: which cars each is made for
    (a controller that cannot be made for a car, or has another number of corners, is not
    benched there), what it reads there, and warm design caches the workers then load.

    A reference that cannot be made for a car of its own suite is a bug of the suite (a
    BenchError); a user's controller simply is not made for that car (the scorecard says so).
    """
    from ridelab.controllers import make_controller

    made: dict[str, list[str]] = {c.label: [] for c in suite.cars}
    sensing: dict[str, dict[str, dict[str, Any]]] = {e.name: {} for e in entries}
    not_made: dict[str, dict[str, str]] = {e.name: {} for e in entries}
    for car in suite.cars:
        for e in entries:
            try:
                if e.factory is None:
                    ctrl = make_controller(e.name, car.config, use_cache=use_cache)
                else:
                    ctrl = e.factory(car.config)
                if ctrl.n_corners != car.n_corners:
                    raise BenchError(
                        f"it has {ctrl.n_corners} actuators, the {car.config.vehicle.model} car "
                        f"{car.n_corners}"
                    )
                sensing[e.name][car.label] = describe_sensing(ctrl, car.config)
            except RidelabError as exc:
                if e.reference:
                    raise BenchError(
                        f"reference {e.name!r} cannot be made for car {car.label!r}: {exc}"
                    ) from None
                not_made[e.name][car.label] = " ".join(str(exc).split())
                continue
            made[car.label].append(e.name)
    return made, sensing, not_made


def run_suite(
    suite: Suite,
    entries: list[Entrant],
    *,
    out: Path | None = None,
    workers: int | None = None,
    scheduler: str = "embedded",
    address: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    use_cache: bool = True,
) -> tuple[BenchTable, list[BenchStudy]]:
    """Run every study of ``suite`` for ``entries``; the table of every run."""
    import pandas as pd

    from ridelab.studies import sweep
    from ridelab.studies._backends import check_scheduler, make_backend, warm_kernels_in_background

    try:
        check_scheduler(scheduler, workers, address)
    except RidelabError as exc:
        raise BenchError(str(exc)) from None
    # on a fresh install the kernels compile in a child process while the controllers are
    # made (make_backend waits for it: the workers then load them instead of compiling)
    warm_kernels_in_background()
    made, sensing, not_made = made_for(suite, entries, use_cache)
    factories = {e.name: e.factory for e in entries if e.factory is not None}
    studies = plan(suite, made, tuple(factories))
    total = sum(b.study.n_runs for b in studies)
    offset = [0]

    def tick(done: int, _total: int) -> None:
        if progress is not None:
            progress(offset[0] + done, total)

    frames = []
    backend = make_backend(scheduler, workers, address)
    try:
        for b in studies:
            mine = {k: v for k, v in factories.items() if k in b.study.controllers}
            where = out / "studies" / b.study.name if out is not None else None
            df = sweep(
                b.study,
                out=where,
                resume=resume,
                progress=tick,
                factories=mine,
                backend=backend,
                use_cache=use_cache,
            )
            offset[0] += b.study.n_runs
            labels = df["road"].astype(str)
            head = pd.DataFrame(
                {
                    "car": b.car,
                    "part": b.part,
                    "scenario": labels.str.split("#").str[0],
                    "road_seed": pd.to_numeric(labels.str.split("#").str[1], errors="coerce"),
                },
                index=df.index,
            )
            frames.append(pd.concat([head, df], axis=1))
    finally:
        backend.close()
    frame = pd.concat(frames, ignore_index=True, sort=False) if frames else pd.DataFrame()
    return BenchTable(frame, sensing, not_made, factories), studies


def bench_identity(suite: Suite, entries: list[Entrant]) -> dict[str, Any]:
    """What a bench folder holds: the suite (name, version, hash) and the controllers, so
    that ``resume`` refuses a folder of another bench."""
    return {
        "suite": suite.name,
        "version": suite.version,
        "hash": suite.hash,
        "controllers": [[e.name, e.source] for e in entries],
    }


def check_folder(out: Path, identity: dict[str, Any], resume: bool) -> None:
    """Refuse to mix benches in one folder: a folder holding another bench's runs is
    refused, and one holding this bench's runs needs ``resume``."""
    marker = out / "bench.json"
    if not marker.exists():
        if resume and (out / "studies").exists():
            raise BenchError(f"{out} holds study results but no bench.json: not a bench folder")
        return
    try:
        held = json.loads(marker.read_text())
    except (OSError, ValueError) as exc:
        raise BenchError(f"cannot read {marker}: {exc}") from None
    if held != identity:
        raise BenchError(
            f"{out} holds the runs of another bench (suite {held.get('suite')!r} "
            f"{held.get('hash')}, controllers {[c[0] for c in held.get('controllers', [])]}); "
            "use another --out"
        )
    if not resume:
        raise BenchError(
            f"{out} holds this bench's runs already: continue with --resume or use another --out"
        )


def run_path(car: str, part: str, road: str, sample: int, controller: str) -> tuple[str, ...]:
    """Where ``--keep-runs`` writes a run, relative to ``OUT/runs``: ``car/scenario[#seed]/
    controller`` for a scenario run, ``car/tolerance/draw-NNN/controller`` for a draw.

    Examples
    --------
    >>> run_path("real", "scenarios", "iso-C-20#2", 0, "arc")
    ('real', 'iso-C-20#2', 'arc')
    >>> run_path("real", "tolerance", "iso-C-20#1", 7, "arc")
    ('real', 'tolerance', 'draw-007', 'arc')
    """
    if part == "tolerance":
        return (car, "tolerance", f"draw-{sample:03d}", controller)
    return (car, road, controller)


def replay(
    studies: list[BenchStudy], factories: dict[str, Any], *, use_cache: bool = True
) -> list[tuple[Any, tuple[Any, ...], Any, dict[str, Any]]]:
    """What it takes to run every run of the bench again, study by study: ``(study, runs,
    designs, factories)``, for :func:`replay_runs` (the same inputs as the studies' workers,
    so the results are the scorecard's runs).

    Examples
    --------
    >>> from ridelab.benchmark import run_bench
    >>> tiny = {"suite": "tiny", "version": 1, "t_end": 1.0,
    ...          "references": ["passive", "arc"],
    ...          "cars": {"q": {"config": "sun2013-quarter"}},
    ...          "scenarios": {"bump": {"road": "bump", "options": {"start": 0.2}}}}
    >>> card = run_bench(None, tiny, workers=1)
    >>> tasks = replay(*card.studies)
    >>> [(b.car, b.part, len(runs)) for b, runs, _, _ in tasks]
    [('q', 'scenarios', 2)]
    >>> [where for where, _ in replay_runs(*tasks[0])]
    [('q', 'bump', 'passive'), ('q', 'bump', 'arc')]
    """
    from ridelab.studies._execute import prepare_designs
    from ridelab.studies._expand import expand

    out = []
    for b in studies:
        runs = tuple(expand(b.study))
        mine = {k: v for k, v in factories.items() if k in b.study.controllers}
        designs = prepare_designs(b.study, runs, use_cache=use_cache, factories=mine)
        out.append((b, runs, designs, mine))
    return out


def replay_runs(bench_study: BenchStudy, runs: Any, designs: Any, factories: dict[str, Any]) -> Any:
    """Run ``runs`` of one bench study again: yields ``(run_path(...), SimResult or the
    RidelabError that refused it)``. Run it where the bench's runs ran (a study worker) for
    the same numbers bit for bit.

    Examples
    --------
    >>> from ridelab.benchmark import run_bench
    >>> tiny = {"suite": "tiny", "version": 1, "t_end": 1.0, "references": ["passive"],
    ...         "baseline": "passive", "cars": {"q": {"config": "sun2013-quarter"}},
    ...         "scenarios": {"bump": {"road": "bump", "options": {"start": 0.2}}}}
    >>> card = run_bench(None, tiny, workers=1)
    >>> ((where, res),) = replay_runs(*replay(*card.studies)[0])
    >>> where, res.metrics["sim"]["verdict"]
    (('q', 'bump', 'passive'), 'valid')
    """
    from ridelab.studies._worker import simulate_run

    cache: dict = {}
    for run in runs:
        where = run_path(bench_study.car, bench_study.part, run.road, run.sample, run.controller)
        try:
            res = simulate_run(bench_study.study, run, designs, cache=cache, factories=factories)
        except RidelabError as exc:
            yield where, exc
            continue
        yield where, res
