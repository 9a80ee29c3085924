"""``sweep``: run every run of a study, embedded or on Dask, streaming results to disk.

The parent process validates the study, computes each distinct H-infinity design once,
cuts the pending runs into chunks and keeps a bounded number of chunks in flight. Each
finished chunk is stored at once (:class:`~ridelab.studies._store.ResultStore`), so a crash
or Ctrl-C loses only the chunks in flight, and ``resume=True`` runs only what is missing.

Worker loss: a chunk whose worker process died is run again. With the embedded scheduler
one death fails every chunk in flight, so those chunks are re-run one at a time until the
culprit is known; a chunk that kills its worker alone twice is split into single runs, and a
single run that does is recorded as failed with the reason. Dask attributes losses itself
(it re-runs the task, then reports ``KilledWorker`` for that task only), so a killed chunk
is split at once. Any other error of a whole task (not of a run) stops the study with a
:class:`StudyError`; the chunks stored so far stay, for ``resume``.
"""

from __future__ import annotations

import math
import pickle
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ridelab.errors import DesignError, RidelabError, StudyError
from ridelab.studies._expand import Run
from ridelab.studies._outcomes import UNSTABLE_HINT
from ridelab.studies._parse import load_study
from ridelab.studies._schema import DEFAULT_SUMMARY_METRICS, matches
from ridelab.studies._spec import Study
from ridelab.studies._store import ResultStore
from ridelab.studies._table import build_frame, flatten_metrics
from ridelab.studies._worker import (
    ChunkTask,
    DesignFailure,
    ShippedDesign,
    failed_row,
    simulate_run,
)

__all__ = ["all_failed", "sweep"]

MAX_CHUNK = 100
CHUNKS_PER_WORKER = 16
"""Automatic chunk size: about this many chunks per worker (load balance, streaming
granularity), at most MAX_CHUNK runs each (per-task overhead is ~1 ms, a run ~2-15 ms)."""


@dataclass
class _Chunk:
    runs: tuple[Run, ...]
    attempts: int = 0
    last_error: str = ""


def _needs_design(controller: str) -> bool:
    from ridelab.controllers import needs_design

    return needs_design(controller)


def prepare_designs(
    study: Study, runs: list[Run], *, use_cache: bool = True
) -> dict[tuple, ShippedDesign | DesignFailure]:
    """One H-infinity design per distinct design-relevant override set of ``runs``.

    Computed here, in the parent (~0.3 s each, or a cache hit), and shipped with the chunks,
    so workers never solve LMIs. A design that cannot be made fails only its runs.
    """
    from ridelab.config import apply_overrides
    from ridelab.synthesis import load_or_design

    keys: dict[tuple, None] = {}
    for run in runs:
        if _needs_design(run.controller):
            keys.setdefault(study.inputs(run).design_key, None)
    designs: dict[tuple, ShippedDesign | DesignFailure] = {}
    for key in keys:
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


def _check_metric_names(study: Study, designs: dict) -> None:
    """Refuse ``metrics`` / ``summary_metrics`` names that match no metric, before any run.

    The metric names are those of a short probe run (20 output steps) of the first run; if
    the probe itself fails, the check is skipped and the runs report their own failures.
    """
    if study.metrics == ("*",) and set(study.summary_metrics) <= set(DEFAULT_SUMMARY_METRICS):
        return  # the defaults are contract keys, present in every run's metrics
    run = next(study.iter_runs())
    try:
        res = simulate_run(study, run, designs, t_end=20 * study.output_dt)
        names = list(flatten_metrics(res.metrics))
    except Exception:
        return
    for i, pattern in enumerate(study.metrics):
        if not any(matches(n, pattern) for n in names):
            raise StudyError(
                f"metrics[{i}]: {pattern!r} matches no metric; metrics are {', '.join(names)}"
            )
    kept = [n for n in names if study.keep_metric(n)]
    for i, name in enumerate(study.summary_metrics):
        if name not in kept:
            raise StudyError(
                f"summary_metrics[{i}]: {name!r} is not a kept metric column; kept: "
                f"{', '.join(kept)}"
            )


def _chunk_size(n_pending: int, parallelism: int, chunk_size: int | None) -> int:
    if chunk_size is not None:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise StudyError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
        return chunk_size
    return max(1, min(MAX_CHUNK, math.ceil(n_pending / (CHUNKS_PER_WORKER * parallelism))))


def _execute(
    backend: Any,
    study: Study,
    chunks: list[_Chunk],
    designs: dict,
    sink: Callable[[list[dict[str, Any]]], None],
    tick: Callable[[int], None],
) -> None:
    """Run ``chunks`` on ``backend``; every run ends up in ``sink`` exactly once."""
    queue: deque[_Chunk] = deque(chunks)
    suspects: deque[_Chunk] = deque()  # lost with others in flight: re-run one at a time
    inflight: dict[Any, tuple[_Chunk, bool]] = {}

    def payload(chunk: _Chunk) -> bytes:
        keys = {study.inputs(r).design_key for r in chunk.runs if _needs_design(r.controller)}
        task = ChunkTask(study, chunk.runs, {k: designs[k] for k in keys})
        return pickle.dumps(task, protocol=pickle.HIGHEST_PROTOCOL)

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


def sweep(
    study: Study | str | Path | Mapping[str, Any],
    *,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: str = "embedded",
    address: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    chunk_size: int | None = None,
    use_cache: bool = True,
) -> Any:
    """Run every run of a study and return the tidy result table.

    Parameters
    ----------
    study
        A :class:`Study`, or what :func:`load_study` takes (a TOML path or a mapping).
    out
        Output directory: results stream into it as they finish (``parts/``), and at the end
        it holds ``results.parquet``, ``results.csv``, ``study.toml`` (the resolved study),
        ``summary.md`` and PNG plots are added by :func:`ridelab.sweep` (the reporting layer).
        None: keep everything in memory.
    workers
        Worker processes (embedded, or the ``LocalCluster`` Dask starts); default: the
        usable CPU cores. Ignored with ``address`` (the cluster has its own).
    scheduler
        ``"embedded"`` (local worker processes, no server) or ``"dask"``
        (``dask.distributed``; the ``[distributed]`` extra). Both give identical tables.
    address
        Dask only: scheduler address (``tcp://host:8786``); None starts a ``LocalCluster``.
    resume
        Continue the results in ``out``: runs already stored are skipped. Refused if ``out``
        holds another study's results (the resolved study's hash differs).
    progress
        Called as ``progress(done, total)`` (runs) at the start and after each stored chunk,
        in the calling process. The library itself prints nothing.
    chunk_size
        Runs per task; default about 16 tasks per worker, at most 100 runs each.
    use_cache
        Whether designs may come from the on-disk design cache.

    Returns
    -------
    pandas.DataFrame
        One row per run, sorted by ``run_id``: ``run_id, sample, controller, road``, every
        swept key (``vehicle.M``, ``theta1`` ...), ``seed`` (of a random road, else empty),
        ``status`` (``ok`` / ``refused`` / ``failed``), ``reason`` (why, without per-run
        numbers: ``unstable`` ...; for an ok run its verdict's reason codes), ``error`` (the
        full message of a refused or failed run), then the metrics flattened (``rms.z``,
        ``suspension.peak.1`` ...; SI units as in ``metrics.json``; ``sim.verdict`` is
        ``valid`` / ``caution`` / ``invalid``; ``sim.wall_s`` is left out as it is no
        result). See :mod:`ridelab.studies._outcomes`.

    Raises
    ------
    StudyError
        Invalid study, arguments or output directory. A *run* never raises: one refused or
        failed is a row with ``status = "refused"`` or ``"failed"``.

    Examples
    --------
    >>> df = sweep({"controllers": ["passive"], "road": {"name": "bump", "start": 0.1},
    ...             "grid": {"vehicle.M": [1100.0, 1300.0]}, "t_end": 0.5}, workers=1)
    >>> df[["vehicle.M", "status", "rms.z"]].round(4)       # kg, -, m
       vehicle.M status   rms.z
    0     1100.0     ok  0.0131
    1     1300.0     ok  0.0125
    """
    if not isinstance(study, Study):
        study = load_study(study)
    if resume and out is None:
        raise StudyError("resume needs out, the directory holding the results to continue")
    if progress is not None and not callable(progress):
        raise StudyError(f"progress must be callable as progress(done, total), got {progress!r}")
    from ridelab.studies._backends import check_scheduler

    check_scheduler(scheduler, workers, address)  # before anything is written
    if out is None:
        return _sweep(study, None, workers, scheduler, address, resume, progress, chunk_size,
                      use_cache)  # fmt: skip
    from ridelab._files import output_lock

    # The output directory is ours for the whole study: a second sweep (or any other
    # ridelab writer) into it fails at once instead of mixing its results in.
    with output_lock(out):
        return _sweep(study, out, workers, scheduler, address, resume, progress, chunk_size,
                      use_cache)  # fmt: skip


def _sweep(
    study: Study,
    out: str | Path | None,
    workers: int | None,
    scheduler: str,
    address: str | None,
    resume: bool,
    progress: Callable[[int, int], None] | None,
    chunk_size: int | None,
    use_cache: bool,
) -> Any:
    """:func:`sweep` after its arguments are checked (and ``out`` is locked)."""
    from ridelab.errors import OutputError
    from ridelab.studies._backends import make_backend

    store = ResultStore(out, study) if out is not None else None
    runs = study.runs()
    total = len(runs)
    # Everything that can refuse the study happens before anything is written.
    done_ids = store.check(resume=resume) if store is not None else set()
    designs = prepare_designs(
        study, [r for r in runs if r.run_id not in done_ids], use_cache=use_cache
    )
    _check_metric_names(study, designs)
    pending = [r for r in runs if r.run_id not in done_ids]
    # The scheduler is started (a Dask cluster connected) before the store is: a failed
    # connection leaves no store behind that would refuse the next plain run.
    backend = make_backend(scheduler, workers, address) if pending else None
    try:
        if store is not None:
            done_ids = store.open(resume=resume)
            pending = [r for r in runs if r.run_id not in done_ids]
        memory: list[dict[str, Any]] = []
        count = [total - len(pending)]

        def sink(rows: list[dict[str, Any]]) -> None:
            if store is not None:
                store.write(rows)
            else:
                memory.extend(rows)

        def tick(n: int) -> None:
            count[0] += n
            if progress is not None:
                progress(count[0], total)

        tick(0)
        if pending and backend is not None:
            size = _chunk_size(len(pending), backend.parallelism, chunk_size)
            chunks = [_Chunk(tuple(pending[i : i + size])) for i in range(0, len(pending), size)]
            try:
                _execute(backend, study, chunks, designs, sink, tick)
            except OutputError as exc:
                raise OutputError(
                    f"{exc}; the {count[0]} runs stored so far stay in {str(out)!r}: make room, "
                    "then run the study again with resume (--resume)"
                ) from None
    finally:
        if backend is not None:
            backend.close()

    rows = store.rows() if store is not None else memory
    got = sorted(int(r["run_id"]) for r in rows)
    if got != list(range(total)):  # an invariant of _execute, not a user error
        raise RuntimeError(f"study results incomplete or duplicated: {len(got)} rows, {total} runs")
    df = build_frame(study, rows)
    if store is not None:
        store.write_tables(df)
    return df


def all_failed(df: Any) -> str | None:
    """If no run of a result table gave a result (each refused or failed): a one-line
    account (how many, the most common reason); else None. The CLI exits non-zero on it.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"status": ["refused", "refused", "failed"],
    ...                    "reason": ["unstable", "unstable", "diverged"]})
    >>> print(all_failed(df))  # doctest: +NORMALIZE_WHITESPACE
    every run of the study was refused or failed (3 of 3: 2 refused, 1 failed); most common
    reason (2 runs): unstable; set allow_unstable = true in the study file to run them
    anyway (each then an invalid result, reason unstable)
    """
    if len(df) == 0 or "status" not in df or bool((df["status"] == "ok").any()):
        return None
    n = len(df)
    refused = int((df["status"] == "refused").sum())
    if refused == 0:
        head = f"every run of the study failed ({n} of {n})"
    elif refused == n:
        head = f"every run of the study was refused ({n} of {n})"
    else:
        head = (
            f"every run of the study was refused or failed ({n} of {n}: {refused} refused, "
            f"{n - refused} failed)"
        )
    column = "reason" if "reason" in df else "error" if "error" in df else None
    top = ""
    if column is not None:
        counts = df[column].fillna("unknown").astype(str).value_counts()
        top = f"; most common reason ({int(counts.iloc[0])} runs): {counts.index[0]}"
        if counts.index[0] == "unstable":
            top += f"; {UNSTABLE_HINT}"
    return head + top
