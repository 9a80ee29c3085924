"""``sweep``: a study end to end, the one place that calls its steps in order.

The flow, in the order :func:`sweep` calls its steps (each a module of its own)::

    load_study       study file -> Study                   ridelab.studies._parse
    expand           Study -> runs                         ridelab.studies._expand
    prepare_designs  runs -> one design per design model   ridelab.studies._execute
    execute          runs -> rows, on a backend            ridelab.studies._execute
                     (a chunk at a time in a worker)       ridelab.studies._worker
    ResultStore      rows -> disk, resumable               ridelab.studies._store
    build_frame      rows -> the result table              ridelab.studies._table

The summary and the plots of the reporting layer read that table
(:func:`ridelab.sweep`). Everything that can refuse the study (the study itself, the
arguments, the output directory, the metric names) is checked before anything is written.
Each finished chunk is stored at once, so a crash or Ctrl-C loses only the chunks in flight,
and ``resume=True`` runs only what is missing; a chunk whose worker died is run again
(:mod:`ridelab.studies._execute`). An error of a whole task (not of a run) stops the study
with a :class:`StudyError`; the chunks stored so far stay, for ``resume``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from contextlib import nullcontext
from pathlib import Path
from typing import Any

from ridelab.errors import StudyError
from ridelab.studies._execute import Sink, _run_chunks, check_metric_names, execute, prepare_designs
from ridelab.studies._execute import _Chunk as _Chunk
from ridelab.studies._expand import expand
from ridelab.studies._outcomes import all_failed
from ridelab.studies._parse import load_study
from ridelab.studies._spec import Study
from ridelab.studies._store import ResultStore
from ridelab.studies._table import build_frame

__all__ = ["all_failed", "sweep"]

# tests/test_studies.py drives the retry loop of execution as _runner._Chunk and _execute.
_execute = _run_chunks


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
    factories: Mapping[str, Callable[[Any], Any]] | None = None,
    backend: Any = None,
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
    factories
        Controllers the caller supplies, by name: ``factory(design_config) -> Controller``
        for each name the study lists that is not a registered controller (load the study
        with ``load_study(..., extra_controllers=names)``). Shipped to the workers with
        cloudpickle; a controller of a factory needs no design from the study.
    backend
        A started backend to run on instead of starting one from ``scheduler``,
        ``workers`` and ``address``; it is left open, so that several studies share one
        pool or cluster (the bench).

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
        result).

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
    from ridelab._files import output_lock
    from ridelab.errors import OutputError
    from ridelab.studies._backends import check_scheduler, make_backend

    check_scheduler(scheduler, workers, address)  # before anything is written
    # The output directory is ours for the whole study: a second sweep (or any other
    # ridelab writer) into it fails at once instead of mixing its results in.
    with output_lock(out) if out is not None else nullcontext():
        runs = expand(study)
        total = len(runs)
        store = ResultStore(out, study) if out is not None else None
        done = store.check(resume=resume) if store is not None else set()
        pending = [r for r in runs if r.run_id not in done]
        factories = dict(factories or {})
        unknown = sorted(set(factories) - set(study.controllers))
        if unknown:
            raise StudyError(
                f"factories name {unknown[0]!r}, which the study does not list; "
                f"its controllers: {', '.join(study.controllers)}"
            )
        designs = prepare_designs(study, pending, use_cache=use_cache, factories=factories)
        check_metric_names(study, runs[0], designs, factories)
        # The scheduler is started (a Dask cluster connected) before the store is: a failed
        # connection leaves no store behind that would refuse the next plain run.
        own_backend = backend is None
        if own_backend:
            backend = make_backend(scheduler, workers, address) if pending else None
        memory: list[dict[str, Any]] = []
        count = [0]

        def tick(n: int) -> None:
            count[0] += n
            if progress is not None:
                progress(count[0], total)

        try:
            if store is not None:
                done = store.open(resume=resume)
                pending = [r for r in runs if r.run_id not in done]
            tick(total - len(pending))
            if pending and backend is not None:
                sink: Sink = store.write if store is not None else memory.extend
                try:
                    execute(
                        study,
                        pending,
                        backend,
                        designs,
                        sink,
                        tick=tick,
                        chunk_size=chunk_size,
                        factories=factories,
                    )
                except OutputError as exc:
                    raise OutputError(
                        f"{exc}; the {count[0]} runs stored so far stay in {str(out)!r}: make "
                        "room, then run the study again with resume (--resume)"
                    ) from None
        finally:
            if backend is not None and own_backend:
                backend.close()

        rows = store.rows() if store is not None else memory
        got = sorted(int(r["run_id"]) for r in rows)
        if got != list(range(total)):  # an invariant of execute, not a user error
            raise RuntimeError(
                f"study results incomplete or duplicated: {len(got)} rows, {total} runs"
            )
        df = build_frame(study, rows)
        if store is not None:
            store.write_tables(df)
        return df
