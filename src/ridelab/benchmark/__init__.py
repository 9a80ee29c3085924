"""The bench: does a controller beat ARC, on a car that could exist, on the roads and with
the tolerances it will meet?

A versioned **suite** (:func:`load_suite`; ``standard`` and ``quick`` ship with ridelab)
names the cars, roads, speeds, seeds, the tolerance box, the sensing and the scoring rules.
:func:`run_bench` turns the suite into studies, runs them through the study flow
(:mod:`ridelab.studies`: every run a row, refused and failed ones included), and scores the
runs into a :class:`Scorecard`; :func:`compare` merges scorecards of one suite into a
leaderboard. ``ridelab.bench`` (the reporting layer) does the same and writes
``scorecard.json``, ``scorecard.md`` and ``scorecard.html``.

The flow, one step after another::

    load_suite     suite file -> Suite
    entrants       the user's controllers + references
    run_suite      Suite -> studies -> one run table
    score          run table -> Scorecard
    compare        scorecards -> leaderboard
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from ridelab.benchmark._compare import compare
from ridelab.benchmark._entrants import PolicyController, policy_controller
from ridelab.benchmark._run import replay, replay_runs, run_path
from ridelab.benchmark._score import CRITERIA, SCHEMA, SCHEMA_VERSION, Scorecard, criteria
from ridelab.benchmark._suite import SUITES, Suite, load_suite, shipped_suites

__all__ = [
    "CRITERIA",
    "SCHEMA",
    "SCHEMA_VERSION",
    "SUITES",
    "PolicyController",
    "Scorecard",
    "Suite",
    "compare",
    "criteria",
    "load_suite",
    "policy_controller",
    "replay",
    "replay_runs",
    "run_bench",
    "run_path",
    "shipped_suites",
    "tolerance_randomize",
]


def tolerance_randomize(
    suite: str | Path | Suite | Any = "standard", car: str | None = None
) -> dict[str, dict[str, list[float]]]:
    """The suite's tolerance box as an environment's ``randomize=``: each parameter's uniform
    distribution around the nominal of ``car`` (the label of a suite car with
    ``tolerance = true``; default the first), so an agent is trained over the plants the
    bench will score it on (``kv`` and ``theta1`` as a study sets them: mu and alpha).

    Raises
    ------
    BenchError
        The suite has no tolerance box, or ``car`` is not one of its cars with one.

    Examples
    --------
    >>> box = tolerance_randomize("standard")
    >>> sorted(box)
    ['actuator.A', 'actuator.Ps', 'kv', 'theta1', 'vehicle.M']
    >>> lo, hi = box["vehicle.M"]["uniform"]; round(hi / lo, 4)       # +-15 % of M
    1.3529
    """
    from ridelab.errors import BenchError

    s = load_suite(suite)
    cars = [c for c in s.cars if c.tolerance]
    if s.tolerance is None or not cars:
        raise BenchError(f"suite {s.name!r} has no tolerance box")
    if car is None:
        chosen = cars[0]
    else:
        match = [c for c in cars if c.label == car]
        if not match:
            raise BenchError(f"car {car!r}: the cars of suite {s.name!r} with a tolerance box "
                             f"are {', '.join(c.label for c in cars)}")  # fmt: skip
        chosen = match[0]
    return s.tolerance.distributions(chosen.config)


def run_bench(
    controllers: Any = None,
    suite: str | Path | Suite | Any = "standard",
    *,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: str = "embedded",
    address: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    use_cache: bool = True,
) -> Scorecard:
    """Bench ``controllers`` beside the suite's references; the scorecard (no files but the
    studies' stores in ``out``; :func:`ridelab.bench` writes the scorecard's files).

    Parameters
    ----------
    controllers
        One controller or a list: a registered name, a plugin, ``"module:factory"``, a
        Controller object, a factory ``factory(config) -> Controller`` (called for each car)
        or a :func:`policy_controller`; or a mapping ``{name: controller}`` to name them.
        None: the references alone.
    suite
        A shipped suite's name, a suite TOML file, a mapping or a :class:`Suite`.
    out
        Folder of the studies' resumable stores (``out/studies/``) and ``bench.json``;
        None: in memory.
    workers, scheduler, address
        Where the runs run (as for :func:`ridelab.studies.sweep`).
    resume
        Continue the bench in ``out``: stored runs are not run again.
    progress
        ``progress(done, total)`` in runs.
    use_cache
        Whether designs may come from the on-disk design cache.

    Examples
    --------
    >>> from ridelab.benchmark import run_bench
    >>> tiny = {"suite": "tiny", "version": 1, "t_end": 1.0, "references": ["passive", "arc"],
    ...         "cars": {"q": {"config": "sun2013-quarter"}},
    ...         "scenarios": {"bump": {"road": "bump", "options": {"start": 0.2}}}}
    >>> card = run_bench(None, tiny, workers=1)
    >>> card.ranking, card.controller("passive")["counts"]["runs"]   # ARC: worse a_w here
    (['passive', 'arc'], 1)
    """
    import json
    from contextlib import nullcontext

    from ridelab._files import atomic_write_text, output_lock, prepare_out_dir
    from ridelab.benchmark._entrants import entrants
    from ridelab.benchmark._run import bench_identity, check_folder, run_suite
    from ridelab.benchmark._score import score

    s = load_suite(suite)
    entries = entrants(controllers, s)
    folder = prepare_out_dir(out) if out is not None else None
    if folder is None and resume:
        from ridelab.errors import BenchError

        raise BenchError("resume needs out, the folder holding the bench to continue")
    with output_lock(folder) if folder is not None else nullcontext():
        if folder is not None:
            identity = bench_identity(s, entries)
            check_folder(folder, identity, resume)
            atomic_write_text(folder / "bench.json", json.dumps(identity, indent=1) + "\n")
        # in a folder, the studies' stores always resume: check_folder has refused a
        # folder holding runs unless resume was asked for
        table, studies = run_suite(
            s,
            entries,
            out=folder,
            workers=workers,
            scheduler=scheduler,
            address=address,
            resume=folder is not None,
            progress=progress,
            use_cache=use_cache,
        )
    card = score(s, entries, table.frame, table.sensing, table.not_made)
    card.studies = (studies, table.factories)
    return card
