"""Execution, the third step of a study: runs in, one table row per run out, on a backend.

What the parent process does, in the order the runner (:mod:`ridelab.studies._runner`)
calls it: :func:`prepare_designs` solves each distinct H-infinity design once (workers never
solve LMIs), :func:`check_metric_names` refuses metric names a probe run does not have, and
:func:`execute` cuts the runs into chunks, keeps a bounded number of them in flight on a
:class:`~ridelab.studies._backends.Backend` and hands every run's row to a sink exactly once.
What runs in a worker is :mod:`ridelab.studies._worker`.

Worker loss: a chunk whose worker process died is run again. With the embedded scheduler
one death fails every chunk in flight, so those chunks are re-run one at a time until the
culprit is known; a chunk that kills its worker alone twice is split into single runs, and a
single run that does is recorded as failed with the reason. Dask attributes losses itself
(it re-runs the task, then reports ``KilledWorker`` for that task only), so a killed chunk
is split at once. Any other error of a whole task (not of a run) stops the study with a
:class:`StudyError`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ridelab.errors import DesignError, RidelabError, StudyError
from ridelab.studies._expand import Run, run_inputs
from ridelab.studies._schema import DEFAULT_SUMMARY_METRICS, keep_metric, matches
from ridelab.studies._spec import Study
from ridelab.studies._table import failed_row, flatten_metrics
from ridelab.studies._worker import (
    ChunkTask,
    ControllerFactory,
    DesignFailure,
    ShippedDesign,
    pack,
    simulate_run,
)

if TYPE_CHECKING:
    from ridelab.studies._backends import Backend

__all__ = [
    "CHUNKS_PER_WORKER",
    "MAX_CHUNK",
    "Designs",
    "Sink",
    "check_metric_names",
    "execute",
    "prepare_designs",
]

MAX_CHUNK = 100
CHUNKS_PER_WORKER = 16
"""Automatic chunk size: about this many chunks per worker (load balance, streaming
granularity), at most MAX_CHUNK runs each (per-task overhead is ~1 ms, a run ~2-15 ms)."""

Designs = dict[tuple[tuple[str, Any], ...], ShippedDesign | DesignFailure]
"""The designs of a study's runs, keyed by :attr:`RunInputs.design_key`."""

Sink = Callable[[list[dict[str, Any]]], object]
"""Where finished rows go (a chunk's rows at a time): the store, or a list's ``extend``."""


Factories = Mapping[str, ControllerFactory]
"""Caller-supplied controllers by name (:data:`ridelab.studies._worker.ControllerFactory`)."""


def _needs_design(controller: str, factories: Factories) -> bool:
    from ridelab.controllers import needs_design

    # a caller's factory makes its own controller from the design model
    return controller not in factories and needs_design(controller)


def _design_keys(
    study: Study, runs: Sequence[Run], factories: Factories
) -> list[tuple[tuple[str, Any], ...]]:
    """The distinct design keys of the runs whose controller needs a design, in run order."""
    keys = (run_inputs(study, r).design_key for r in runs if _needs_design(r.controller, factories))
    return list(dict.fromkeys(keys))


def prepare_designs(
    study: Study,
    runs: Sequence[Run],
    *,
    use_cache: bool = True,
    factories: Factories | None = None,
) -> Designs:
    """One H-infinity design per distinct design-relevant override set of ``runs``.

    Computed here, in the parent (~0.3 s each, or a cache hit), and shipped with the chunks,
    so workers never solve LMIs. A design that cannot be made fails only its runs. Runs of
    a controller in ``factories`` need none.
    """
    from ridelab.config import apply_overrides
    from ridelab.synthesis import load_or_design

    designs: Designs = {}
    for key in _design_keys(study, runs, factories or {}):
        try:
            design = load_or_design(apply_overrides(study.config, dict(key)), use_cache=use_cache)
            designs[key] = ShippedDesign(
                design.key, np.array(design.H, dtype=float), np.array(design.P, dtype=float)
            )
        except RidelabError as exc:
            # raised again as a DesignError in the run: name another type, not this one twice
            own = isinstance(exc, DesignError)
            designs[key] = DesignFailure(str(exc) if own else f"{type(exc).__name__}: {exc}")
    return designs


def check_metric_names(
    study: Study, run: Run, designs: Designs, factories: Factories | None = None
) -> None:
    """Refuse ``metrics`` / ``summary_metrics`` names that match no metric, before any run.

    The metric names are those of a short probe of ``run`` (20 output steps); if the probe
    itself fails, the check is skipped and the runs report their own failures.
    """
    if study.metrics == ("*",) and set(study.summary_metrics) <= set(DEFAULT_SUMMARY_METRICS):
        return  # the defaults are contract keys, present in every run's metrics
    try:
        res = simulate_run(study, run, designs, t_end=20 * study.output_dt, factories=factories)
        names = list(flatten_metrics(res.metrics))
    except Exception:
        return
    for i, pattern in enumerate(study.metrics):
        if not any(matches(n, pattern) for n in names):
            raise StudyError(
                f"metrics[{i}]: {pattern!r} matches no metric; metrics are {', '.join(names)}"
            )
    kept = [n for n in names if keep_metric(n, study.metrics)]
    for i, name in enumerate(study.summary_metrics):
        if name not in kept:
            raise StudyError(
                f"summary_metrics[{i}]: {name!r} is not a kept metric column; kept: "
                f"{', '.join(kept)}"
            )


def _chunk_size(n_pending: int, parallelism: int, requested: int | None) -> int:
    """Runs per task: ``requested`` (checked), else about :data:`CHUNKS_PER_WORKER` tasks per
    unit of ``parallelism``, at most :data:`MAX_CHUNK` runs each."""
    if requested is not None:
        if isinstance(requested, bool) or not isinstance(requested, int) or requested < 1:
            raise StudyError(f"chunk_size must be an integer >= 1, got {requested!r}")
        return requested
    return max(1, min(MAX_CHUNK, math.ceil(n_pending / (CHUNKS_PER_WORKER * parallelism))))


def execute(
    study: Study,
    runs: Sequence[Run],
    backend: Backend,
    designs: Designs,
    sink: Sink,
    *,
    tick: Callable[[int], None] | None = None,
    chunk_size: int | None = None,
    factories: Factories | None = None,
) -> None:
    """Run ``runs`` of ``study`` on ``backend``: every run's row goes to ``sink`` exactly once.

    Parameters
    ----------
    study, runs
        The study and the runs of it to run.
    backend
        Where they run; not closed here.
    designs
        :func:`prepare_designs` of ``runs``.
    sink
        Called with the rows of each finished chunk (in completion order).
    tick
        Called with the number of runs each time rows went to ``sink``.
    chunk_size
        Runs per chunk (an integer >= 1); default about :data:`CHUNKS_PER_WORKER` chunks per
        unit of the backend's parallelism, at most :data:`MAX_CHUNK` runs each.
    factories
        Caller-supplied controllers by name, shipped with every chunk.
    """
    size = _chunk_size(len(runs), backend.parallelism, chunk_size)
    chunks = [_Chunk(tuple(runs[i : i + size])) for i in range(0, len(runs), size)]
    _run_chunks(backend, study, chunks, designs, sink, tick or (lambda n: None), factories or {})


@dataclass
class _Chunk:
    runs: tuple[Run, ...]
    attempts: int = 0
    last_error: str = ""


def _run_chunks(
    backend: Backend,
    study: Study,
    chunks: list[_Chunk],
    designs: Designs,
    sink: Sink,
    tick: Callable[[int], None],
    factories: Factories | None = None,
) -> None:
    """Run ``chunks`` on ``backend``; every run ends up in ``sink`` exactly once."""
    factories = factories or {}
    queue: deque[_Chunk] = deque(chunks)
    suspects: deque[_Chunk] = deque()  # lost with others in flight: re-run one at a time
    inflight: dict[Any, tuple[_Chunk, bool]] = {}

    threads = int(getattr(backend, "threads_per_task", 1))

    def payload(chunk: _Chunk) -> bytes:
        shipped = {k: designs[k] for k in _design_keys(study, chunk.runs, factories)}
        return pack(ChunkTask(study, chunk.runs, shipped, factories, threads))

    def lost(chunk: _Chunk, exc: BaseException, attributable: bool) -> None:
        chunk.last_error = f"{type(exc).__name__}: {exc}"
        retry = suspects if not backend.attributes_losses else queue
        if not attributable:
            suspects.append(chunk)
            return
        chunk.attempts += 1
        if chunk.attempts < backend.max_attempts:
            retry.appendleft(chunk)
        elif len(chunk.runs) > 1:
            retry.extendleft(_Chunk((r,)) for r in reversed(chunk.runs))
        else:
            (run,) = chunk.runs
            error = (
                f"WorkerLost: the worker process died {chunk.attempts} times while running "
                f"this run alone (last: {chunk.last_error})"
            )
            sink([failed_row(study, run, "failed", "worker_lost", error)])
            tick(1)

    try:
        while queue or suspects or inflight:
            if suspects:
                if not inflight:  # alone, so that a death names its chunk
                    chunk = suspects.popleft()
                    inflight[backend.submit(payload(chunk))] = (chunk, True)
            else:
                while queue and len(inflight) < backend.max_inflight:
                    chunk = queue.popleft()
                    inflight[backend.submit(payload(chunk))] = (chunk, False)
            for fut in backend.wait(list(inflight)):
                chunk, solo = inflight.pop(fut)
                try:
                    rows = fut.result()
                except (KeyboardInterrupt, SystemExit):
                    raise
                except BaseException as exc:
                    if not backend.is_loss(exc):
                        # Not a run failure (those are rows) nor a dead worker: the task
                        # could not run at all (e.g. ridelab missing on a cluster's workers).
                        # Stop; what is stored stays, and resume continues after the fix.
                        raise StudyError(
                            f"a chunk of runs {chunk.runs[0].run_id}..{chunk.runs[-1].run_id} "
                            f"failed outside any run on the {backend.name} scheduler: "
                            f"{type(exc).__name__}: {exc}"
                        ) from exc
                    lost(chunk, exc, attributable=solo or backend.attributes_losses)
                    continue
                sink(rows)
                tick(len(rows))
    except BaseException:
        backend.abort(list(inflight))
        raise
