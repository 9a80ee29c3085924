"""Drawing shared out over forked processes: figures are most of a report's writing time.

:func:`run_shared` runs tasks (each writes its own files) on this process and forked
children, each a share of the estimated cost. Nothing depends on the children but time: a
child that fails, or is killed, has its tasks run again here, so an error (a full disk, a
bug) is raised in this process exactly as it would be run serially, and a task's files are
whole whichever process wrote them (every writer renames a finished file into place). A
child leaves with ``os._exit``: no ``atexit`` handler or ``finally`` of the parent (the
staged output's clean-up) runs in it. Where there is no ``fork`` (Windows), one core, or
one task, the tasks run here in order.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence

__all__ = ["run_shared"]

Task = tuple[float, Callable[[], object]]
"""A task: its estimated cost (any unit, to balance the shares) and what it does."""


def _cores() -> int:
    from ridelab.simulation import cores

    return cores()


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
    n = min(processes or _cores(), _cores(), len(tasks))
    if n <= 1 or not hasattr(os, "fork") or sys.platform == "win32":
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
