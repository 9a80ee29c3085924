"""Where the runs of a study run: the :class:`Backend` contract and its two schedulers,
embedded (loky processes) and Dask.

Both take pickled :class:`~ridelab.studies._worker.ChunkTask` payloads, run
:func:`~ridelab.studies._worker.run_packed` in a worker process with single-threaded BLAS, and
hand back futures. Execution (:mod:`ridelab.studies._execute`) owns retries, the runner
(:mod:`ridelab.studies._runner`) storage and progress, so the two differ only in where the
processes live.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import os
import uuid
from collections.abc import Sequence
from typing import Any, Protocol

from ridelab.errors import InvariantError, StudyError
from ridelab.studies._worker import run_packed

__all__ = [
    "SCHEDULERS",
    "Backend",
    "DaskBackend",
    "EmbeddedBackend",
    "check_scheduler",
    "make_backend",
    "warm_kernels_in_background",
]

SCHEDULERS = ("embedded", "dask")


class Backend(Protocol):
    """What execution (:func:`ridelab.studies._execute.execute`) asks of a scheduler.

    Attributes
    ----------
    name : the scheduler's name, for messages.
    attributes_losses : whether a task whose worker died is reported alone (Dask), rather
        than with every task then in flight (loky), which execution then re-runs one at a
        time to find the culprit.
    max_attempts : how often execution runs a chunk whose worker died before it splits it.
    parallelism : how many runs can run at once (sizes the chunks).
    max_inflight : how many tasks execution keeps submitted.
    threads_per_task : the threads a task may integrate its runs on
        (:func:`ridelab.simulate_batch`): the cores each worker has to itself, 1 where the
        workers fill every core. Execution reads it with a default of 1.
    """

    name: str
    attributes_losses: bool
    max_attempts: int
    parallelism: int
    max_inflight: int

    def submit(self, payload: bytes) -> Any:
        """Start :func:`~ridelab.studies._worker.run_packed` on ``payload``: a future."""
        ...

    def wait(self, futures: Sequence[Any]) -> list[Any]:
        """Block until at least one of ``futures`` is done; the done ones."""
        ...

    def is_loss(self, exc: BaseException) -> bool:
        """Whether a task's error means its worker died (rather than a bug)."""
        ...

    def abort(self, futures: Sequence[Any]) -> None:
        """Give up ``futures`` (an error or an interrupt stops the study)."""
        ...

    def close(self) -> None:
        """Release the scheduler (the study is done)."""
        ...


WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "MALLOC_MMAP_THRESHOLD_": "268435456",
    "MALLOC_TRIM_THRESHOLD_": "1073741824",
}
"""Environment of the worker processes ridelab starts (embedded, and Dask's LocalCluster).

* One BLAS thread: each worker runs one simulation at a time, and OpenBLAS threads spin
  after each call, competing for the cores (a 10 s run took 2-4x longer with them).
* glibc malloc keeps freed memory: a run allocates tens of MB of short-lived arrays; by
  default each comes from a fresh ``mmap`` and is returned after use, so every run pays the
  page faults again, and in a VM those serialise across processes (measured on the 2-core
  CI machine: two workers each ran at half speed, i.e. no parallel speed-up at all; with
  these settings both run at full speed, and one worker is ~10 % faster too).

Start the workers of your own Dask cluster with the same variables for the same speed; the
results do not depend on them.
"""

IDLE_TIMEOUT_S = 300
"""Embedded workers stay alive this long after a study (s), so the next study in the same
session skips the start-up (imports, numba cache load: ~2 s per worker)."""


PARENT_POLL_S = 0.5
"""How often (s) an embedded worker checks that the process that started it is alive."""


def watch_parent(parent: int) -> None:
    """Worker initializer: exit as soon as the parent process ``parent`` is gone.

    A sweep killed without a chance to clean up (SIGKILL, a crash) would otherwise leave its
    workers idling for IDLE_TIMEOUT_S; a reparented worker (``getppid()`` changes) exits.
    """
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(0)

    threading.Thread(target=watch, name="ridelab-parent-watch", daemon=True).start()


def default_workers() -> int:
    """Usable CPU cores (affinity and cgroup limits respected)."""
    from joblib.externals.loky import cpu_count

    return max(1, cpu_count())


class EmbeddedBackend:
    """Local worker processes (loky's reusable executor): no server, nothing to install.

    ``attributes_losses`` is False: when one worker dies, loky marks every chunk then in
    flight as lost, so the runner must re-run those one at a time to find the culprit.
    """

    name = "embedded"
    attributes_losses = False
    max_attempts = 2

    def __init__(self, workers: int | None) -> None:
        self.workers = default_workers() if workers is None else int(workers)
        self.parallelism = self.workers
        self.max_inflight = 2 * self.workers
        # fewer workers than cores: each task integrates its runs on the cores left over
        self.threads_per_task = max(1, default_workers() // max(1, self.workers))
        self._last = self._executor()

    def _executor(self) -> Any:
        from joblib.externals.loky import get_reusable_executor

        # loky's resource tracker (a process of its own, started with the first executor)
        # warns at its shutdown about the semaphores of workers killed by SIGTERM/Ctrl-C: a
        # second stderr line after ridelab's own one-line message. It inherits this filter.
        quiet = "ignore:resource_tracker:UserWarning"
        current = os.environ.get("PYTHONWARNINGS", "")
        if quiet not in current:
            os.environ["PYTHONWARNINGS"] = f"{current},{quiet}" if current else quiet

        # Same arguments -> the same live executor; a broken one (a worker died) is
        # replaced by a fresh one here.
        self._last = get_reusable_executor(
            max_workers=self.workers,
            timeout=IDLE_TIMEOUT_S,
            env=WORKER_ENV,
            initializer=watch_parent,
            initargs=(os.getpid(),),
        )
        return self._last

    def submit(self, payload: bytes) -> cf.Future:
        return self._executor().submit(run_packed, payload)

    def submit_call(self, fn: Any, payload: bytes) -> cf.Future:
        """Run ``fn(payload)`` (a module-level function) in a worker: the same processes and
        environment as the runs, so that work done there (the bench writing the files of
        its runs) gives the runs' numbers bit for bit (a process with multi-threaded BLAS
        differs in the last digits)."""
        return self._executor().submit(fn, payload)

    def wait(self, futures: Sequence[cf.Future]) -> list[cf.Future]:
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        return list(done)

    @staticmethod
    def is_loss(exc: BaseException) -> bool:
        """Whether a task error means its worker process died (rather than a bug)."""
        from joblib.externals.loky.process_executor import BrokenProcessPool

        return isinstance(exc, BrokenProcessPool | cf.BrokenExecutor)

    def abort(self, futures: Sequence[cf.Future]) -> None:
        for f in futures:
            f.cancel()
        # Running chunks cannot be cancelled; kill the workers so that an interrupted study
        # does not keep the cores busy. The next study starts fresh ones.
        self._last.shutdown(wait=False, kill_workers=True)

    def close(self) -> None:
        """Keep the workers for the next study (they exit after IDLE_TIMEOUT_S)."""

    def describe(self) -> dict[str, Any]:
        return {"scheduler": self.name, "workers": self.workers}


class DaskBackend:
    """``dask.distributed``: a ``LocalCluster`` of worker processes when ``address`` is None,
    else the cluster at ``address`` (``tcp://host:8786``; ridelab must be installed on its
    workers).

    ``attributes_losses`` is True: each worker runs one chunk at a time, and the scheduler
    itself re-runs a task whose worker died (up to ``distributed.scheduler.allowed-failures``
    times) before it reports ``KilledWorker`` for that task alone.
    """

    name = "dask"
    attributes_losses = True
    max_attempts = 1  # the scheduler has already re-run the task allowed-failures times

    def __init__(self, workers: int | None, address: str | None) -> None:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise StudyError(
                "scheduler 'dask' needs dask.distributed: pip install 'ridelab[distributed]'"
            ) from None
        self.cluster = None
        if address is None:
            import dask

            n = default_workers() if workers is None else int(workers)
            # The nanny sets pre-spawn variables before it starts a worker process, which
            # is the only time the malloc settings can take effect.
            spawn_env = {**dask.config.get("distributed.nanny.pre-spawn-environ"), **WORKER_ENV}
            with dask.config.set({"distributed.nanny.pre-spawn-environ": spawn_env}):
                self.cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(address, timeout="30s")
            except (OSError, ValueError, TypeError) as exc:
                raise StudyError(
                    f"cannot connect to the Dask scheduler at {address!r}: {exc}"
                ) from None
        scheduler = self.client.scheduler
        if scheduler is None:
            raise InvariantError("a connected client has its scheduler's rpc")
        self.address = scheduler.address
        self.parallelism = max(1, sum(self.client.nthreads().values()))
        self.max_inflight = 2 * self.parallelism
        self.threads_per_task = 1  # a task is one of a worker's threads already

    def submit(self, payload: bytes) -> Any:
        # pure=False and a unique key: a re-submitted chunk is new work, never a cache hit.
        return self.client.submit(
            run_packed, payload, pure=False, key=f"ridelab-chunk-{uuid.uuid4().hex}"
        )

    def wait(self, futures: Sequence[Any]) -> list[Any]:
        from dask.distributed import wait

        # distributed.wait runs on the *default* client's event loop; in a process with
        # several clients (a test's own, this one) that may not be ours, and waiting on our
        # futures from another loop fails ("bound to a different event loop").
        with self.client.as_current():
            return list(wait(list(futures), return_when="FIRST_COMPLETED").done)

    @staticmethod
    def is_loss(exc: BaseException) -> bool:
        """Whether a task error means its worker died or the task was lost in the cluster."""
        import asyncio

        from distributed import KilledWorker
        from distributed.comm import CommClosedError

        return isinstance(
            exc, KilledWorker | CommClosedError | asyncio.CancelledError | cf.CancelledError
        )

    def abort(self, futures: Sequence[Any]) -> None:
        self.client.cancel(list(futures))

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def describe(self) -> dict[str, Any]:
        return {"scheduler": self.name, "address": self.address, "workers": self.parallelism}


def check_scheduler(scheduler: str, workers: int | None, address: str | None) -> None:
    """Refuse bad ``scheduler`` / ``workers`` / ``address`` arguments (StudyError)."""
    if scheduler not in SCHEDULERS:
        raise StudyError(f"unknown scheduler {scheduler!r}; use one of {', '.join(SCHEDULERS)}")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise StudyError(f"workers must be an integer >= 1, got {workers!r}")
    if scheduler == "embedded" and address is not None:
        raise StudyError("address is for scheduler 'dask'; the embedded scheduler is local")


def warm_kernels_in_background() -> bool:
    """:func:`ridelab.simulation.warm_kernels_in_background`, for the layers above the
    studies (the bench): compile the kernels in a child process while the caller makes its
    controllers; :func:`make_backend` waits for it."""
    from ridelab.simulation import warm_kernels_in_background as warm

    return warm()


def make_backend(
    scheduler: str, workers: int | None, address: str | None
) -> EmbeddedBackend | DaskBackend:
    """The backend for ``sweep(scheduler=..., workers=..., address=...)``.

    A background compilation of the kernels this process started
    (:func:`warm_kernels_in_background`) is waited for first, the metrics' kernels compiled
    here meanwhile: the workers then load them all from numba's cache instead of each
    compiling them again."""
    from ridelab.simulation import compiling_in_background, wait_for_kernels

    check_scheduler(scheduler, workers, address)
    if compiling_in_background():  # this process would wait idle: the metrics' kernels here
        from ridelab.metrics._stats import warm_up

        warm_up()
    wait_for_kernels(batch=True)  # the workers may batch their chunks
    if scheduler == "embedded":
        return EmbeddedBackend(workers)
    return DaskBackend(workers, address)
