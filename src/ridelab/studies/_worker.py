"""What runs in a worker process: one chunk of runs in, one table row per run out.

This module is the unit both schedulers ship (by import path), so embedded and Dask
execution run the same code on the same inputs and give the same numbers. It never raises
for a run: a run ridelab declines or that fails becomes a row with ``status = "refused"`` or
``"failed"``, its ``reason`` and its message (the rows are :mod:`ridelab.studies._table`'s).
"""

from __future__ import annotations

import pickle
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ridelab.studies._expand import Run, run_inputs
from ridelab.studies._spec import Study
from ridelab.studies._table import error_row, flatten_metrics, result_row

__all__ = [
    "BATCH_RUNS",
    "ChunkTask",
    "ControllerFactory",
    "DesignFailure",
    "ShippedDesign",
    "loop_of",
    "pack",
    "run_chunk",
    "run_packed",
    "simulate_run",
]


@dataclass(frozen=True)
class ShippedDesign:
    """The part of a :class:`ridelab.synthesis.Design` a controller needs: ``H`` (m, 2n) and
    ``P`` (2n, 2n), plus the design's ``key``. Small, so it travels with every chunk."""

    key: str
    H: np.ndarray
    P: np.ndarray


@dataclass(frozen=True)
class DesignFailure:
    """The design of these runs could not be made (infeasible, uncertified ...): why."""

    message: str


ControllerFactory = Callable[[Any], Any]
"""A caller-supplied controller: ``factory(design_config) -> Controller``, called in the
worker with the run's design model (a :class:`ridelab.config.Config`). It must be picklable
by cloudpickle (a module-level function or class, a lambda, a closure)."""


@dataclass(frozen=True)
class ChunkTask:
    """One unit of work: runs of one study and the designs they use (keyed by
    :attr:`RunInputs.design_key`), plus the factories of caller-supplied controllers, and
    the ``threads`` its runs may be integrated on (more than 1: the chunk's runs go through
    :func:`ridelab.simulate_batch` on that many threads, :data:`BATCH_RUNS` at a time)."""

    study: Study
    runs: tuple[Run, ...]
    designs: dict[tuple[tuple[str, Any], ...], ShippedDesign | DesignFailure]
    factories: Mapping[str, ControllerFactory] = field(default_factory=dict)
    threads: int = 1


BATCH_RUNS = 32
"""Runs of a chunk integrated together when the chunk has threads to spare: their results
are held at once until their rows are made (a 10 s run at 1 ms holds about 3 MB)."""


def simulate_run(
    study: Study,
    run: Run,
    designs: dict,
    *,
    cache: dict | None = None,
    t_end: float | None = None,
    factories: Mapping[str, ControllerFactory] | None = None,
) -> Any:
    """Simulate one run (a :class:`ridelab.simulation.SimResult`); raises on failure.

    ``cache`` (a dict kept across the runs of a chunk) holds design models and controllers,
    which only depend on the design-model overrides, and the prepared loops
    (:func:`ridelab.prepare`) of each controller on each plant, shared by the runs that
    differ only in their road. A controller named in ``factories`` is made by its factory
    from the design model; any other by ``make_controller``.
    """
    from ridelab.simulation import simulate

    cache = {} if cache is None else cache
    inputs = run_inputs(study, run)
    return simulate(
        loop_of(study, run, designs, cache, factories),
        road=inputs.road.name,
        t_end=study.t_end if t_end is None else t_end,
        output_dt=study.output_dt,
        dt=study.dt,
        road_options=inputs.road_options,
        allow_unstable=study.allow_unstable,
    )


def loop_of(
    study: Study,
    run: Run,
    designs: dict,
    cache: dict,
    factories: Mapping[str, ControllerFactory] | None = None,
) -> Any:
    """The prepared loop (:func:`ridelab.prepare`) of ``run``: its controller (made once per
    design-model override set, kept in ``cache``) on its plant; raises on failure."""
    from ridelab.config import apply_overrides
    from ridelab.controllers import make_controller, needs_design
    from ridelab.errors import DesignError
    from ridelab.simulation import prepare

    inputs = run_inputs(study, run)
    dkey = tuple(sorted(inputs.design_overrides.items()))
    if ("cfg", dkey) not in cache:
        cache[("cfg", dkey)] = apply_overrides(study.config, inputs.design_overrides)
    design_cfg = cache[("cfg", dkey)]
    ckey = ("ctrl", run.controller, dkey)
    if ckey not in cache and factories and run.controller in factories:
        cache[ckey] = factories[run.controller](design_cfg)
    if ckey not in cache:
        design = None
        if needs_design(run.controller):
            design = designs[inputs.design_key]
            if isinstance(design, DesignFailure):
                raise DesignError(design.message)
        cache[ckey] = make_controller(run.controller, design_cfg, design=design)
    lkey = ("loop", ckey, repr(sorted(inputs.plant_overrides.items())))
    if lkey not in cache:
        cache[lkey] = prepare(design_cfg, cache[ckey], plant=inputs.plant_overrides or None)
    return cache[lkey]


def _one(
    study: Study, run: Run, designs: dict, cache: dict, factories: Mapping[str, Any]
) -> dict[str, Any]:
    try:
        result = simulate_run(study, run, designs, cache=cache, factories=factories)
    except Exception as exc:  # every failure of a run is data, never the end of the study
        return error_row(study, run, exc)
    return _row(study, run, result)


def _row(study: Study, run: Run, result: Any) -> dict[str, Any]:
    """The row of ``run`` from its result or its error."""
    if isinstance(result, Exception):
        return error_row(study, run, result)
    try:
        metrics = result.metrics
        flat = flatten_metrics(metrics)
    except Exception as exc:  # every failure of a run is data, never the end of the study
        return error_row(study, run, exc)
    return result_row(study, run, flat, metrics.get("sim", {}))


def _batched(task: ChunkTask, runs: Sequence[Run], cache: dict) -> list[dict[str, Any]]:
    """Rows of ``runs`` integrated together (:func:`ridelab.simulate_batch`), each equal to
    the row of the run alone (a row holds no wall time)."""
    from ridelab.simulation import simulate_batch

    study = task.study
    results: list[Any] = [None] * len(runs)
    todo = []
    for i, run in enumerate(runs):
        try:
            todo.append((i, loop_of(study, run, task.designs, cache, task.factories)))
        except Exception as exc:
            results[i] = exc
    if todo:
        inputs = [run_inputs(study, runs[i]) for i, _ in todo]
        try:
            done = simulate_batch(
                [lp for _, lp in todo], [r.road.name for r in inputs],
                road_options=[r.road_options for r in inputs], t_end=study.t_end,
                output_dt=study.output_dt, dt=study.dt, allow_unstable=study.allow_unstable,
                threads=task.threads, errors="return",
            )  # fmt: skip
        except Exception:  # the batch itself failed: each run alone says why
            done = [_alone(study, runs[i], task, cache) for i, _ in todo]
        for (i, _), res in zip(todo, done, strict=True):
            results[i] = res
    return [_row(study, run, res) for run, res in zip(runs, results, strict=True)]


def _alone(study: Study, run: Run, task: ChunkTask, cache: dict) -> Any:
    try:
        return simulate_run(study, run, task.designs, cache=cache, factories=task.factories)
    except Exception as exc:  # a run's failure is its row
        return exc


def run_chunk(task: ChunkTask) -> list[dict[str, Any]]:
    """Rows of every run of ``task``, in the task's order: one run at a time, or, when the
    task has threads to spare, :data:`BATCH_RUNS` at a time through
    :func:`ridelab.simulate_batch` (the same rows)."""
    cache: dict = {}
    if task.threads > 1:
        rows: list[dict[str, Any]] = []
        for i in range(0, len(task.runs), BATCH_RUNS):
            rows.extend(_batched(task, task.runs[i : i + BATCH_RUNS], cache))
        return rows
    return [_one(task.study, run, task.designs, cache, task.factories) for run in task.runs]


def run_packed(payload: bytes) -> list[dict[str, Any]]:
    """:func:`run_chunk` on a pickled :class:`ChunkTask`.

    Both schedulers ship this bytes payload rather than the objects, so that neither
    inspects or rebuilds the study on the way (Dask traverses dataclass arguments). A task
    with controller factories is pickled by cloudpickle (:func:`pack`), which plain
    ``pickle.loads`` reads back.
    """
    return run_chunk(pickle.loads(payload))


def pack(task: ChunkTask) -> bytes:
    """The payload of ``task`` for :func:`run_packed`: plain pickle, or cloudpickle when the
    task carries controller factories (which may be lambdas or classes of ``__main__``)."""
    if task.factories:
        import cloudpickle

        return bytes(cloudpickle.dumps(task, protocol=pickle.HIGHEST_PROTOCOL))
    return pickle.dumps(task, protocol=pickle.HIGHEST_PROTOCOL)
