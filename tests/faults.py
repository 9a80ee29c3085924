"""Fault injection for the tests of any ridelab interface (CLI, API, the next one).

Each helper makes one thing go wrong the way it does on a real machine:

* :func:`read_only_directory` -- an existing directory nobody may write into (also as root:
  ``chattr +i``, else the file-opening functions are patched);
* :func:`full_disk` -- writes under a directory fail with ``ENOSPC`` once more than N bytes
  were written (Python file objects, ``os.write``, and files renamed into place, which also
  catches C-level writers such as PIL's PNG encoder);
* :func:`name_too_long` -- a path whose last component exceeds the file system's limit
  (``ENAMETOOLONG`` from ``path.exists()`` already);
* :func:`run_and_signal` -- a ``ridelab`` command in a subprocess, signalled (SIGTERM,
  SIGKILL: a killed parent) when a condition holds, with the worker processes it had;
* :func:`hold_output_lock` -- another process writing into a directory;
* :func:`inject_run_faults` -- runs of a study that fail, or whose worker process dies, by
  patching what the schedulers ship to their workers (the package itself has no test hook);
* :func:`one_line_error` / :func:`visible_lines` -- what the user sees on stderr.

Use them as context managers, or through the fixtures at the end of this module
(``from faults import read_only_dir`` in a test module makes the fixture available).
"""

from __future__ import annotations

import builtins
import contextlib
import errno
import functools
import io
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

__all__ = [
    "FullDisk",
    "RunFaults",
    "Signalled",
    "children",
    "full_disk",
    "hold_output_lock",
    "inject_run_faults",
    "name_too_long",
    "one_line_error",
    "pid_alive",
    "read_only_directory",
    "run_and_signal",
    "visible_lines",
    "worker_pids",
]


# -- what the user sees -------------------------------------------------------------------
def visible_lines(text: str) -> list[str]:
    """The non-blank lines a terminal shows for ``text``: a carriage return goes back to
    the start of the line and overwrites it (as a progress bar's redraws do)."""
    lines = []
    for raw in text.split("\n"):
        buf = ""
        for seg in raw.split("\r"):
            buf = seg + buf[len(seg) :]
        if buf.strip():
            lines.append(buf.rstrip())
    return lines


def one_line_error(err: str) -> str:
    """Assert that ``err`` (a command's stderr) is exactly one ``ridelab: error:`` line and
    no traceback, counting raw lines (a pipe or log keeps every redraw); returns it."""
    assert "Traceback" not in err, err
    raw = [line for line in err.replace("\r", "\n").split("\n") if line.strip()]
    assert len(raw) == 1, f"expected one line on stderr, got {len(raw)}: {err!r}"
    assert raw[0].startswith("ridelab: error: "), raw[0]
    return raw[0]


# -- a read-only directory ----------------------------------------------------------------
def _writable(path: Path) -> bool:
    try:
        with tempfile.TemporaryFile(dir=path):
            return True
    except OSError:
        return False


def _under(path: Any, root: Path) -> bool:
    try:
        p = Path(os.fsdecode(path)).absolute()
    except (TypeError, ValueError):
        return False
    return p == root or root in p.parents


@contextlib.contextmanager
def read_only_directory(
    path: Path, monkeypatch: pytest.MonkeyPatch | None = None
) -> Iterator[Path]:
    """Create ``path`` and make it read-only for this process.

    Permissions first (0555); as root, which ignores them, ``chattr +i`` (immutable); where
    that is not allowed either, the file-creating functions (``os.open``, ``open``,
    ``io.open``, ``os.mkdir``) are patched to raise ``EACCES`` under ``path`` (in this
    process only, so pass ``monkeypatch``; a subprocess is then not covered).
    """
    path.mkdir(parents=True, exist_ok=True)
    root = path.absolute()
    os.chmod(path, 0o555)
    immutable = False
    if _writable(path):
        immutable = (
            subprocess.run(["chattr", "+i", str(path)], capture_output=True, check=False).returncode
            == 0
        )
    try:
        if _writable(path):
            if monkeypatch is None:
                pytest.skip("cannot make a read-only directory here (root without chattr)")
            _patch_read_only(monkeypatch, root)
        yield path
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(path)], capture_output=True, check=False)
        os.chmod(path, 0o755)


def _patch_read_only(monkeypatch: pytest.MonkeyPatch, root: Path) -> None:
    def refuse(target: Any) -> None:
        raise PermissionError(errno.EACCES, "Permission denied", os.fsdecode(target))

    real_os_open, real_open, real_mkdir = os.open, builtins.open, os.mkdir

    def os_open(p: Any, flags: int, *args: Any, **kwargs: Any) -> int:
        if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT) and _under(p, root):
            refuse(p)
        return real_os_open(p, flags, *args, **kwargs)

    def py_open(p: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        if isinstance(p, str | bytes | os.PathLike) and set(mode) & set("wax+") and _under(p, root):
            refuse(p)
        return real_open(p, mode, *args, **kwargs)

    def mkdir(p: Any, *args: Any, **kwargs: Any) -> None:
        if _under(p, root):
            refuse(p)
        real_mkdir(p, *args, **kwargs)

    monkeypatch.setattr(os, "open", os_open)
    monkeypatch.setattr(builtins, "open", py_open)
    monkeypatch.setattr(io, "open", py_open)
    monkeypatch.setattr(os, "mkdir", mkdir)


# -- a full disk --------------------------------------------------------------------------
@dataclass
class FullDisk:
    """The state of :func:`full_disk`: ``limit`` bytes may be written under ``root``, then
    every write fails with ENOSPC; ``written`` counts the bytes so far, ``failures`` the
    writes refused."""

    root: Path
    limit: int
    only: str | None = None
    written: int = 0
    failures: int = 0
    counted: dict[str, int] = field(default_factory=dict)

    def take(self, n: int, name: str) -> int:
        """Account ``n`` bytes written to ``name``; how many fit (raises when none do)."""
        if self.only is not None and self.only not in Path(name).name:
            return n  # a file the disk has room for
        room = self.limit - self.written
        if n <= room:
            self.written += n
            self.counted[name] = self.counted.get(name, 0) + n
            return n
        self.failures += 1
        if room > 0:
            self.written += room
            self.counted[name] = self.counted.get(name, 0) + room
            return room
        raise OSError(errno.ENOSPC, "No space left on device", name)


class _CountingFile:
    """A file object whose writes go through a :class:`FullDisk`."""

    def __init__(self, fh: Any, disk: FullDisk, name: str) -> None:
        self._fh, self._disk, self._name = fh, disk, name

    def write(self, data: Any) -> int:
        size = len(data.encode("utf-8")) if isinstance(data, str) else len(memoryview(data))
        fit = self._disk.take(size, self._name)
        if fit < size:  # a partial write, then the error, as a real disk does
            part = data.encode("utf-8")[:fit] if isinstance(data, str) else bytes(data)[:fit]
            if isinstance(data, str):
                self._fh.write(part.decode("utf-8", errors="ignore"))
            else:
                self._fh.write(part)
            raise OSError(errno.ENOSPC, "No space left on device", self._name)
        return self._fh.write(data)

    def writelines(self, lines: Any) -> None:
        for line in lines:
            self.write(line)

    def __enter__(self) -> _CountingFile:
        self._fh.__enter__()
        return self

    def __exit__(self, *exc: Any) -> Any:
        return self._fh.__exit__(*exc)

    def __iter__(self) -> Iterator[Any]:
        return iter(self._fh)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._fh, name)


def _fd_path(fd: int) -> str | None:
    try:
        return os.readlink(f"/proc/self/fd/{fd}")
    except OSError:
        return None


def full_disk(
    monkeypatch: pytest.MonkeyPatch, root: Path, after_bytes: int = 0, only: str | None = None
) -> FullDisk:
    """From now on, writes under ``root`` fail with ENOSPC once ``after_bytes`` bytes were
    written there (the write that crosses the limit is partial, then fails); with ``only``,
    just the files whose name contains it count (the disk fills up at a given file).

    Counted: writes through file objects opened for writing with ``open`` / ``io.open`` /
    ``os.fdopen``, ``os.write``, and, when a file under ``root`` is renamed into place
    (``os.replace`` / ``os.rename``), whatever of its size was not counted yet (C-level
    writers such as PIL's PNG encoder or pyarrow), so atomic writers fail at their commit.
    """
    disk = FullDisk(root.absolute(), int(after_bytes), only)
    real_open, real_fdopen = builtins.open, os.fdopen
    real_write, real_replace, real_rename = os.write, os.replace, os.rename

    def py_open(p: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        fh = real_open(p, mode, *args, **kwargs)
        if isinstance(p, str | bytes | os.PathLike) and set(mode) & set("wax+"):
            if _under(p, disk.root):
                return _CountingFile(fh, disk, os.fsdecode(p))
        return fh

    def fdopen(fd: int, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        fh = real_fdopen(fd, mode, *args, **kwargs)
        name = _fd_path(fd)
        if set(mode) & set("wax+") and name is not None and _under(name, disk.root):
            return _CountingFile(fh, disk, name)
        return fh

    def write(fd: int, data: Any) -> int:
        name = _fd_path(fd)
        if name is not None and _under(name, disk.root):
            fit = disk.take(len(data), name)
            if fit < len(data):
                real_write(fd, bytes(data)[:fit])
                raise OSError(errno.ENOSPC, "No space left on device", name)
        return real_write(fd, data)

    def committed(src: Any) -> None:
        if _under(src, disk.root):
            name = os.fsdecode(src)
            with contextlib.suppress(OSError):
                extra = os.stat(src).st_size - disk.counted.get(name, 0)
                if extra > 0 and disk.take(extra, name) < extra:
                    raise OSError(errno.ENOSPC, "No space left on device", name)

    def replace(src: Any, dst: Any, *args: Any, **kwargs: Any) -> None:
        committed(src)
        real_replace(src, dst, *args, **kwargs)

    def rename(src: Any, dst: Any, *args: Any, **kwargs: Any) -> None:
        committed(src)
        real_rename(src, dst, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", py_open)
    monkeypatch.setattr(io, "open", py_open)
    monkeypatch.setattr(os, "fdopen", fdopen)
    monkeypatch.setattr(os, "write", write)
    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(os, "rename", rename)
    return disk


# -- a name too long ----------------------------------------------------------------------
def name_too_long(base: Path) -> Path:
    """A path under ``base`` whose last component is longer than the file system allows."""
    try:
        limit = os.pathconf(base, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    return base / ("x" * (limit + 45))


# -- other processes ----------------------------------------------------------------------
def _ppid(pid: int) -> int | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat[stat.rindex(")") + 2 :].split()[1])


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def children(pid: int) -> list[int]:
    """The live child processes of ``pid`` (Linux ``/proc``)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and _ppid(int(entry.name)) == pid:
            out.append(int(entry.name))
    return out


def worker_pids(pid: int) -> list[int]:
    """The loky worker processes of the sweep process ``pid``."""
    return [c for c in children(pid) if "LokyProcess" in _cmdline(c)]


def pid_alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (not a zombie)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


@dataclass
class Signalled:
    """What :func:`run_and_signal` saw: the exit code, the output, the workers the process
    had when it was signalled and those of them still alive ``grace`` seconds later."""

    returncode: int | None
    stdout: str
    stderr: str
    workers: list[int]
    survivors: list[int]


def _cli_env(env: dict[str, str] | None) -> dict[str, str]:
    return {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}


def run_and_signal(
    argv: Sequence[str],
    *,
    sig: int = signal.SIGTERM,
    when: Callable[[subprocess.Popen[str]], bool],
    timeout: float = 60.0,
    grace: float = 10.0,
    cwd: str | os.PathLike[str] | None = None,
    env: dict[str, str] | None = None,
) -> Signalled:
    """Run ``ridelab ARGV`` in a subprocess, send it ``sig`` once ``when(proc)`` is true
    (polled every 0.1 s), and report how it ended.

    With SIGKILL (a killed parent) the process cannot clean up: ``survivors`` then says
    whether its workers noticed by themselves. Any worker still alive after ``grace`` s is
    killed here, so a failing test leaves nothing behind.
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "ridelab.cli", *argv],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
        env=_cli_env(env),
    )  # fmt: skip
    deadline = time.monotonic() + timeout
    try:
        while not when(proc):
            if proc.poll() is not None:
                out, err = proc.communicate()
                raise AssertionError(f"ended before the signal (rc {proc.returncode}): {err}")
            if time.monotonic() > deadline:
                raise AssertionError(f"condition not met within {timeout} s")
            time.sleep(0.1)
        workers = worker_pids(proc.pid)
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        end = time.monotonic() + grace
        while any(pid_alive(w) for w in workers) and time.monotonic() < end:
            time.sleep(0.1)
        survivors = [w for w in workers if pid_alive(w)]
        for w in survivors:  # leave no process behind, whatever the test says
            with contextlib.suppress(OSError):
                os.kill(w, signal.SIGKILL)
        # (a surviving worker holds the output pipes open: read them only now)
        out, err = proc.communicate(timeout=30)
        return Signalled(proc.returncode, out, err, workers, survivors)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@contextlib.contextmanager
def hold_output_lock(directory: Path) -> Iterator[subprocess.Popen[str]]:
    """Another process holding ``directory`` for writing (ridelab's output lock) while the
    block runs, as a second ``ridelab reproduce`` would."""
    code = (
        "import sys\n"
        "from ridelab._files import output_lock\n"
        "with output_lock(sys.argv[1]):\n"
        "    print('held', flush=True)\n"
        "    sys.stdin.read()\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(directory)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.strip() == "held", proc.stderr.read() if proc.stderr else line
        yield proc
    finally:
        if proc.stdin is not None:
            proc.stdin.close()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


# -- runs that fail, workers that die -----------------------------------------------------
@dataclass(frozen=True)
class RunFaults:
    """What :func:`inject_run_faults` does to a study's runs, by run id: ``fail`` raise
    inside the run (the worker records them as failed); ``crash_once`` kill their worker
    process (``os._exit``, like a segfault) the first time one starts them, and
    ``marker_dir`` remembers that it did, so the retry succeeds."""

    fail: frozenset[int] = frozenset()
    crash_once: frozenset[int] = frozenset()
    marker_dir: str | None = None

    def strike(self, run_id: int) -> None:
        """Do to run ``run_id`` what the plan says (called in the worker, as the run starts)."""
        if run_id in self.crash_once:
            marker = Path(self.marker_dir or ".") / f"crashed-{run_id}"
            if not marker.exists():
                marker.parent.mkdir(parents=True, exist_ok=True)
                with open(marker, "w") as fh:
                    fh.write(str(os.getpid()))
                    fh.flush()
                    os.fsync(fh.fileno())
                os._exit(70)  # a worker process dying without cleanup
        if run_id in self.fail:
            raise RuntimeError(f"injected failure of run {run_id} (tests/faults.py)")


def run_packed_with_faults(faults: RunFaults, payload: bytes) -> list[dict[str, Any]]:
    """The worker's :func:`ridelab.studies._worker.run_packed`, with ``faults`` striking
    each run as it starts: inside the worker's own per-run error handling, so a failure is
    recorded (or a death seen by the scheduler) exactly as a real one would be. Runs in the
    worker process (pickled by reference: ``tests/`` is on the workers' ``sys.path``).

    The strike is in ``loop_of``, which every run calls first on both of the worker's paths
    (a run alone, ``simulate_run``; a chunk batched, ``simulate_batch``)."""
    from ridelab.studies import _worker

    real = _worker.loop_of

    def loop_of(study: Any, run: Any, *args: Any, **kwargs: Any) -> Any:
        faults.strike(run.run_id)
        return real(study, run, *args, **kwargs)

    _worker.loop_of = loop_of
    try:
        return _worker.run_packed(payload)
    finally:  # a reused worker process runs the next chunk unpatched
        _worker.loop_of = real


def inject_run_faults(
    monkeypatch: pytest.MonkeyPatch,
    *,
    fail: Sequence[int] = (),
    crash_once: Sequence[int] = (),
    marker_dir: str | os.PathLike[str] | None = None,
) -> RunFaults:
    """From now on (in this test), the studies this process sweeps have these runs fail or
    kill their worker (see :class:`RunFaults`), on either scheduler: both backends submit
    ``ridelab.studies._backends.run_packed``, which is replaced here."""
    if crash_once and marker_dir is None:
        raise ValueError("crash_once needs marker_dir (where a crash is remembered)")
    faults = RunFaults(
        frozenset(fail), frozenset(crash_once), None if marker_dir is None else str(marker_dir)
    )
    from ridelab.studies import _backends

    monkeypatch.setattr(_backends, "run_packed", functools.partial(run_packed_with_faults, faults))
    return faults


# -- fixtures -----------------------------------------------------------------------------
@pytest.fixture
def read_only_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """An existing, read-only directory (``tmp_path / "read-only"``)."""
    with read_only_directory(tmp_path / "read-only", monkeypatch) as path:
        yield path


@pytest.fixture
def long_name(tmp_path: Path) -> Path:
    """A path whose name is too long for the file system."""
    return name_too_long(tmp_path)


@pytest.fixture
def disk_full(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Callable[[int], FullDisk]:
    """``disk_full(n)``: writes under ``tmp_path`` fail with ENOSPC after n bytes."""
    return lambda after_bytes=0: full_disk(monkeypatch, tmp_path, after_bytes)
