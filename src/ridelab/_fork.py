"""Work shared out over forked processes, for the commands whose parts are independent:
``reproduce``'s experiments (:func:`run_beside`) and its drawings (:func:`run_shared`).

Nothing depends on a child but time. A child that fails, is killed, or cannot hand its
result back has its work done again in this process, so an error (a full disk, a bug, a
refused run) is raised here exactly as it would be serially; a child's files are whole
whichever process wrote them (every writer renames a finished file into place). A child
leaves with ``os._exit``: no ``atexit`` handler or ``finally`` of the parent (a staged
output's clean-up) runs in it. Where there is no ``fork`` (Windows), one core, or one
task, the work is done here in order.

Stdlib only (and ``errors``), so that any layer may use it (the bottom row of
``docs/architecture.md``).
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from ridelab.errors import ConfigError

__all__ = ["checked_processes", "cores", "run_beside", "run_shared", "shares"]

T = TypeVar("T")
U = TypeVar("U")

Task = tuple[float, Callable[[], object]]
"""A task: its estimated cost (any unit, to balance the shares) and what it does."""


def cores() -> int:
    """The cores this process may run on (its CPU affinity where the system says): the
    default ``threads`` of :func:`ridelab.simulate_batch` and the processes that
    ``reproduce`` and its drawings share their work over.

    Examples
    --------
    >>> cores() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on every system
        return max(1, os.cpu_count() or 1)


def checked_processes(value: object, name: str = "processes") -> int | None:
    """``value`` as a count of processes (None: the default, the cores); anything but an
    integer >= 1 or None is a :class:`~ridelab.errors.ConfigError` naming ``name``.

    Examples
    --------
    >>> checked_processes(2), checked_processes(None)
    (2, None)
    >>> checked_processes(0, "workers")
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: workers must be an integer >= 1 or None, got 0
    """
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{name} must be an integer >= 1 or None, got {value!r}")
    return value


def _can_fork() -> bool:
    return hasattr(os, "fork") and sys.platform != "win32"


def shares(tasks: Sequence[Task], n: int) -> list[list[int]]:
    """``tasks``' indices in ``n`` shares of about equal cost (largest first, each to the
    lightest share so far); share 0 is the parent's."""
    out: list[list[int]] = [[] for _ in range(n)]
    load = [0.0] * n
    for i in sorted(range(len(tasks)), key=lambda i: -tasks[i][0]):
        k = load.index(min(load))
        out[k].append(i)
        load[k] += tasks[i][0]
    return [sorted(s) for s in out]


def run_shared(tasks: Sequence[Task], *, processes: int | None = None) -> None:
    """Run every task once (its files written) on up to ``processes`` processes (default:
    the cores), this one included; raises what a task raises when run here.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> run_shared([(1.0, lambda i=i: (out / f"{i}.txt").write_text(str(i))) for i in range(3)])
    >>> sorted(p.read_text() for p in out.iterdir())
    ['0', '1', '2']
    """
    n = min(checked_processes(processes) or cores(), cores(), len(tasks))
    if n <= 1 or not _can_fork():
        for _, task in tasks:
            task()
        return
    parts = shares(tasks, n)
    sys.stdout.flush()
    sys.stderr.flush()
    children: dict[int, list[int]] = {}
    for part in parts[1:]:
        if not part:
            continue
        try:
            pid = os.fork()
        except OSError:  # no child: its share runs here
            parts[0] += part
            continue
        if pid == 0:  # the child: its share, then out without the parent's clean-up
            code = 0
            try:
                for i in part:
                    tasks[i][1]()
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        children[pid] = part
    try:
        for i in parts[0]:
            tasks[i][1]()
    finally:
        failed: list[int] = []
        for pid, part in children.items():
            _, status = os.waitpid(pid, 0)
            if not (os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0):
                failed += part
    for i in sorted(failed):  # run again here: the error, if any, is raised as it is
        tasks[i][1]()


Send = Callable[[Any], None]
"""How a part reports as it goes (a progress label, say): ``send(message)``."""


def run_beside(
    here: Callable[[Send], T],
    there: Callable[[Send], U],
    *,
    on_message: Callable[[Any], None] | None = None,
    processes: int | None = None,
) -> tuple[T, U]:
    """``here(send)`` in this process and, at the same time, ``there(send)`` in a forked
    child; returns both results (``there``'s pickled back). Each part reports through its
    ``send``: every message of either part reaches ``on_message`` in this process, the
    child's whenever this process sends one of its own, and the rest while it waits.

    Where there is no fork or one process (``processes=1``, one core), ``here`` runs, then
    ``there``. Where the child fails, is killed, or its result cannot be pickled,
    ``there`` runs again here after ``here``, so its error is raised here as serially; its
    messages are not delivered twice (the re-run's first messages, those the child had
    sent, are dropped: a part must send the same messages each time it runs). Where
    ``here`` raises, the child is stopped and reaped before the error goes on.

    Examples
    --------
    >>> seen = []
    >>> a, b = run_beside(lambda send: send("a") or 1, lambda send: send("b") or 2,
    ...                   on_message=seen.append)
    >>> a, b, sorted(seen)
    (1, 2, ['a', 'b'])
    """
    deliver = on_message or (lambda _message: None)
    if min(checked_processes(processes) or cores(), cores()) <= 1 or not _can_fork():
        return here(deliver), there(deliver)
    import multiprocessing.connection as mpc

    reader, writer = mpc.Pipe(duplex=False)
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        pid = os.fork()
    except OSError:  # no child: both parts here
        reader.close()
        writer.close()
        return here(deliver), there(deliver)
    if pid == 0:  # the child: its part, its messages and result down the pipe, then out
        code = 1
        try:
            reader.close()
            result = there(lambda message: writer.send(("message", message)))
            writer.send(("result", result))
            code = 0
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    writer.close()
    received = 0  # the child's messages delivered so far
    outcome: list[Any] = []

    def drain(block: bool) -> None:
        nonlocal received
        while not outcome and (block or reader.poll()):
            try:
                kind, value = reader.recv()
            except Exception:  # gone without a result (EOFError), or one that does not
                outcome.append(None)  # unpickle here: its part runs again here
                return
            if kind == "message":
                received += 1
                deliver(value)
            else:
                outcome.append((value,))

    def send_here(message: Any) -> None:
        deliver(message)
        drain(False)

    try:
        mine = here(send_here)
    except BaseException:
        _stop(pid)
        reader.close()
        raise
    try:
        drain(True)
    finally:
        reader.close()
        _, status = os.waitpid(pid, 0)
    if outcome and outcome[0] is not None and os.WIFEXITED(status) and not os.WEXITSTATUS(status):
        return mine, outcome[0][0]
    skip = received

    def resend(message: Any) -> None:  # the re-run: what the child delivered is not resent
        nonlocal skip
        if skip > 0:
            skip -= 1
            return
        deliver(message)

    return mine, there(resend)


def _stop(pid: int) -> None:
    """Stop the child ``pid`` and reap it."""
    try:
        os.kill(pid, signal.SIGTERM)
    except OSError:
        pass
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass
