"""Work shared out over forked processes (``ridelab._fork``). ``run_shared``: every task
runs once, a child's failure is run again in the parent (so its error is raised there, as
run serially), and no child is left behind."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ridelab._fork import cores, run_beside, run_shared, shares

needs_two = pytest.mark.skipif(
    cores() < 2 or not hasattr(os, "fork"), reason="needs fork and two cores"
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


# run_beside: one part here, the other in a forked child, results and messages back


def _pid_and(value: object, send) -> tuple[int, object]:  # type: ignore[no-untyped-def]
    send(("pid", os.getpid()))
    return os.getpid(), value


@needs_two
def test_run_beside_returns_both_results_the_other_from_a_child():
    seen: list[object] = []
    before = set(_children())
    here, there = run_beside(lambda send: _pid_and("a", send), lambda send: _pid_and("b", send),
                             on_message=seen.append)  # fmt: skip
    assert here == (os.getpid(), "a")
    assert there[1] == "b" and there[0] != os.getpid()  # computed in another process
    assert sorted(seen, key=str) == sorted([("pid", here[0]), ("pid", there[0])], key=str)
    assert set(_children()) <= before  # the child reaped


@needs_two
def test_run_beside_relays_the_childs_messages_while_this_part_runs():
    import time

    seen: list[object] = []

    def here(send) -> bool:  # type: ignore[no-untyped-def]
        deadline = time.monotonic() + 10.0
        n = 0
        while "from the child" not in seen and time.monotonic() < deadline:
            send(n)  # each message of this part also delivers the child's so far
            n += 1
            time.sleep(0.01)
        return "from the child" in seen  # seen while this part ran, not when waited for

    def there(send) -> str:  # type: ignore[no-untyped-def]
        send("from the child")
        time.sleep(0.5)  # still running when this process has seen its message
        return "done"

    seen_while_running, result = run_beside(here, there, on_message=seen.append)
    assert result == "done"
    assert seen_while_running
    assert seen.count("from the child") == 1


@needs_two
def test_a_failed_child_is_run_again_here_its_messages_delivered_once():
    parent = os.getpid()
    seen: list[object] = []

    def there(send) -> int:  # type: ignore[no-untyped-def]
        send("one")
        send("two")
        if os.getpid() != parent:
            raise RuntimeError("fails in the child")
        send("three")
        return os.getpid()

    before = set(_children())
    here, again = run_beside(lambda send: send("here") or 1, there, on_message=seen.append)
    assert (here, again) == (1, parent)  # the second try ran in this process
    assert sorted(seen) == sorted(["here", "one", "two", "three"])  # each exactly once
    assert set(_children()) <= before


@needs_two
def test_a_childs_result_that_cannot_be_pickled_is_computed_here():
    parent = os.getpid()
    _, fn = run_beside(lambda send: None, lambda send: lambda: os.getpid())
    assert fn() == parent


@needs_two
def test_a_child_that_dies_is_run_again_here():
    parent = os.getpid()

    def there(send) -> int:  # type: ignore[no-untyped-def]
        if os.getpid() != parent:
            os._exit(3)  # killed, no result, no error message
        return 7

    assert run_beside(lambda send: 0, there) == (0, 7)


@needs_two
def test_an_error_of_the_other_part_everywhere_is_raised_here():
    def broken(send) -> None:  # type: ignore[no-untyped-def]
        raise OSError(28, "No space left on device")

    ran: list[int] = []
    with pytest.raises(OSError, match="No space left"):
        run_beside(lambda send: ran.append(1), broken)
    assert ran == [1]  # this process's part ran first, as it would serially


@needs_two
def test_an_error_here_stops_and_reaps_the_child(tmp_path):
    import time

    def there(send) -> None:  # type: ignore[no-untyped-def]
        time.sleep(60)
        (tmp_path / "finished").write_text("the child was not stopped")

    def here(send) -> None:  # type: ignore[no-untyped-def]
        raise ValueError("bad input")

    before = set(_children())
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="bad input"):
        run_beside(here, there)
    assert time.monotonic() - t0 < 30.0  # not waited for
    assert set(_children()) <= before
    assert not (tmp_path / "finished").exists()


def test_run_beside_in_one_process_runs_here_then_there():
    order: list[str] = []
    out = run_beside(lambda send: send("here") or os.getpid(),
                     lambda send: send("there") or os.getpid(),
                     on_message=order.append, processes=1)  # fmt: skip
    assert out == (os.getpid(), os.getpid())
    assert order == ["here", "there"]
