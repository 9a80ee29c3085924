"""Drawing shared out over forked processes (``reporting._fork.run_shared``): every task
runs once, a child's failure is run again in the parent (so its error is raised there, as
run serially), and no child is left behind."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ridelab.reporting._fork import _cores, run_shared, shares

needs_two = pytest.mark.skipif(
    _cores() < 2 or not hasattr(os, "fork"), reason="needs fork and two cores"
)


def _children() -> list[int]:
    me = os.getpid()
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat[stat.rindex(")") + 2 :].split()[1]) == me:
                out.append(int(entry.name))
    return out


def test_shares_balance_the_cost_largest_first():
    tasks = [(w, lambda: None) for w in (5.0, 1.0, 1.0, 1.0, 1.0, 1.0, 4.0)]
    parts = shares(tasks, 2)
    assert sorted(i for p in parts for i in p) == list(range(7))  # each task once
    load = [sum(tasks[i][0] for i in p) for p in parts]
    assert load == [7.0, 7.0], parts  # 5 + 1 + 1 against 4 + 1 + 1 + 1
    assert shares(tasks, 1) == [list(range(7))]


def _write_pid(path: Path) -> None:
    path.write_text(str(os.getpid()))


@needs_two
def test_every_task_runs_once_and_some_in_a_child(tmp_path):
    before = set(_children())  # this process's others (a test's workers)
    tasks = [(1.0, lambda i=i: _write_pid(tmp_path / f"{i}.pid")) for i in range(4)]
    run_shared(tasks, processes=2)
    pids = {int((tmp_path / f"{i}.pid").read_text()) for i in range(4)}
    assert os.getpid() in pids and len(pids) == 2
    assert set(_children()) <= before  # every child reaped


@needs_two
def test_a_childs_failure_is_run_again_here(tmp_path):
    parent = os.getpid()

    def only_here(i: int) -> None:
        if os.getpid() != parent:
            raise RuntimeError("fails in a child")
        _write_pid(tmp_path / f"{i}.pid")

    run_shared([(1.0, lambda i=i: only_here(i)) for i in range(4)], processes=2)
    assert {int((tmp_path / f"{i}.pid").read_text()) for i in range(4)} == {parent}


@needs_two
def test_a_task_that_fails_everywhere_raises_its_own_error():
    def broken() -> None:
        raise OSError(28, "No space left on device")

    before = set(_children())
    with pytest.raises(OSError, match="No space left"):
        run_shared([(1.0, lambda: None), (1.0, broken), (1.0, lambda: None)], processes=2)
    assert set(_children()) <= before


def test_one_process_runs_in_order(tmp_path):
    seen: list[int] = []
    run_shared([(w, lambda i=i: seen.append(i)) for i, w in enumerate((1.0, 9.0, 1.0))],
               processes=1)  # fmt: skip
    assert seen == [0, 1, 2]
