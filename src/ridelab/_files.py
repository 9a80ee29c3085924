"""File input and output that never leaves a half-written or mixed result.

* Reading: :func:`read_text` / :func:`read_toml` decode UTF-8 (a UTF-8 byte-order mark is
  accepted) and refuse anything else with one line naming the file and the problem.
* Writing one file: :func:`atomic_write` and friends write a temporary file beside the target
  and rename it into place, so a file is either absent or complete.
* Writing a set of files: :func:`atomic_write_many` writes every file to a temporary first and
  renames them only when all are written; :func:`staged_output` gives a writer a fresh
  staging directory inside the output directory and moves its files into place only when
  the writer succeeded. Both end with ``manifest.json``, which names every file of the set,
  the writer and the hash of the configuration it came from; files of an earlier set that
  the new one does not contain are removed, so a directory never mixes two results.
* Directories: :func:`output_lock` holds an exclusive lock (``filelock``, on
  ``DIR/.ridelab.lock``) for as long as a command writes into ``DIR``; a second writer fails
  at once with :class:`~ridelab.errors.OutputError` instead of mixing its files in.

Every :class:`OSError` of an output (a read-only directory, a full disk, a name too long) is
raised as :class:`~ridelab.errors.OutputError`, whose message is one line naming the path.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import shutil
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

__all__ = [
    "LOCK_NAME",
    "MANIFEST_NAME",
    "FileKey",
    "Staging",
    "atomic_write",
    "atomic_write_json",
    "atomic_write_many",
    "atomic_write_stream",
    "atomic_write_text",
    "check_out_path",
    "config_hash",
    "decode_text",
    "file_mode",
    "key_names",
    "output_lock",
    "prepare_out_dir",
    "read_text",
    "read_toml",
    "staged_output",
    "write_manifest",
]


@dataclass(frozen=True)
class FileKey:
    """One key of a file format ridelab reads or writes (a study file, a bench suite, a
    scorecard): the one record its parser checks names against and its reference page is
    generated from (``docs/_ext/ridelab_formats.py``), so the two cannot drift.

    ``type`` is the TOML / JSON type as a reader writes it, ``default`` the value taken when
    the key is absent (``"required"`` when it may not be, ``""`` for a key that is always
    written), ``unit`` the SI unit (``"-"`` when dimensionless or not a number)."""

    name: str
    type: str
    default: str
    unit: str
    meaning: str


def key_names(keys: Sequence[FileKey]) -> tuple[str, ...]:
    """The names of ``keys``, in their order: what a parser accepts.

    Examples
    --------
    >>> key_names([FileKey("t_end", "float", "5.0", "s", "length of every run")])
    ('t_end',)
    """
    return tuple(k.name for k in keys)


LOCK_NAME = ".ridelab.lock"
"""The lock file :func:`output_lock` holds inside an output directory (left in place: waiters
must share its inode)."""

MANIFEST_NAME = "manifest.json"
"""The manifest of a set of files written by :func:`atomic_write_many` / :func:`staged_output`."""

MANIFEST_FORMAT = 1

_STAGING_PREFIX = ".ridelab-staging-"


# -- reading -------------------------------------------------------------------------------
_BOMS = (
    (b"\xff\xfe\x00\x00", "UTF-32"),
    (b"\x00\x00\xfe\xff", "UTF-32"),
    (b"\xff\xfe", "UTF-16"),
    (b"\xfe\xff", "UTF-16"),
)


def decode_text(data: bytes, path: str | Path, what: str, error: type[Exception]) -> str:
    """``data`` decoded as UTF-8 (a leading UTF-8 byte-order mark is dropped).

    Anything else raises ``error`` with one line naming ``what`` (e.g. "road file"), the file
    and the problem: a UTF-16/32 byte-order mark, NUL bytes (a binary file), or the first
    byte that is not UTF-8 with its line and column.
    """
    name = repr(str(path))
    for bom, encoding in _BOMS:
        if data.startswith(bom):
            raise error(
                f"{what} {name} is {encoding} text (it starts with a {encoding} byte-order "
                "mark); save it as UTF-8"
            )
    if b"\x00" in data:
        pos = data.index(b"\x00")
        hint = " (it looks like UTF-16 text)" if _looks_utf16(data) else ""
        raise error(
            f"{what} {name} is a binary file, not UTF-8 text: it holds a NUL byte at "
            f"{_where(data, pos)}{hint}; save it as UTF-8 text"
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        byte = data[exc.start]
        raise error(
            f"{what} {name} is not UTF-8 text: byte 0x{byte:02x} at {_where(data, exc.start)} "
            "is not valid UTF-8 (Latin-1 or another legacy encoding?); save it as UTF-8"
        ) from None


def _looks_utf16(data: bytes) -> bool:
    head = data[:200]
    return len(head) >= 4 and (head[1::2].count(0) > 0.4 * len(head[1::2]))


def _where(data: bytes, pos: int) -> str:
    line = data.count(b"\n", 0, pos) + 1
    column = pos - (data.rfind(b"\n", 0, pos) + 1) + 1
    return f"line {line}, column {column}"


MAX_INPUT_BYTES = 256 * 1024**2
"""Largest input file (bytes, 256 MiB) ridelab reads: a config, a study or a road profile.
A road of 10^6 samples is about 30 MB; beyond the limit a file is refused before it is
read, so a wrong path (a disk image, ``/dev/zero``) cannot fill the memory."""


def read_text(path: str | Path, what: str, error: type[Exception]) -> str:
    """The text of a UTF-8 file; an unreadable or undecodable one raises ``error`` with a
    one-line message naming ``what`` it was meant to be and the file.

    Only regular files are read (a device, a pipe or a directory would block or never end),
    and at most :data:`MAX_INPUT_BYTES`: a larger file is refused without reading it all.
    """
    import stat

    path = Path(path)

    def refuse_irregular(mode: int) -> None:
        if not stat.S_ISREG(mode):  # opening a pipe would block, reading a device not end
            kind = "a directory" if stat.S_ISDIR(mode) else "a device or a pipe"
            raise error(f"{what} {str(path)!r} is not a regular file ({kind})")

    try:
        refuse_irregular(os.stat(path).st_mode)
        with open(path, "rb") as fh:
            refuse_irregular(os.fstat(fh.fileno()).st_mode)
            data = fh.read(MAX_INPUT_BYTES + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    if len(data) > MAX_INPUT_BYTES:
        raise error(
            f"{what} {str(path)!r} is larger than {MAX_INPUT_BYTES // 1024**2} MiB, the "
            "largest input ridelab reads (a wrong file?)"
        )
    return decode_text(data, path, what, error)


def read_toml(path: str | Path, what: str, error: type[Exception]) -> dict[str, Any]:
    """Parse a TOML file; an unreadable, non-UTF-8 or invalid one raises ``error`` with a
    one-line message naming ``what`` it was meant to be (e.g. "configuration file")."""
    import tomllib

    text = read_text(path, what, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {str(path)!r} is not valid TOML: {exc}") from None


# -- errors of outputs ---------------------------------------------------------------------
def _output_error(exc: OSError, path: str | Path | None = None, doing: str = "write") -> Exception:
    """The :class:`OutputError` (one line) for an OS error of an output."""
    from ridelab.errors import OutputError

    if isinstance(exc, OutputError):
        return exc
    target = exc.filename if exc.filename is not None else path
    reason = exc.strerror or str(exc) or type(exc).__name__
    if exc.errno == errno.ENAMETOOLONG:
        reason += " (a path component is longer than the file system allows, usually 255 bytes)"
    elif exc.errno == errno.ENOSPC:
        reason += " (the disk is full; nothing of this output was kept)"
    where = f" {str(target)!r}" if target is not None else ""
    return OutputError(f"cannot {doing}{where}: {reason}")


def check_out_path(out: str | os.PathLike[str]) -> Path:
    """The output directory path, refused (OutputError) when it is empty, not a directory,
    or cannot even be looked at (a name too long); nothing is created."""
    from ridelab.errors import OutputError

    if not str(out).strip():
        raise OutputError(
            "the output directory must be a path, got an empty string (use '.' for the "
            "current directory)"
        )
    path = Path(out)
    try:
        exists, is_dir = path.exists(), path.is_dir()
    except OSError as exc:
        raise _output_error(exc, path, "use output directory") from None
    if exists and not is_dir:
        raise OutputError(f"output path {str(path)!r} exists and is not a directory")
    return path


def prepare_out_dir(out: str | os.PathLike[str]) -> Path:
    """Create the output directory (and parents); a one-line OutputError if it is a file,
    empty, or cannot be created."""
    path = check_out_path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _output_error(exc, path, "create output directory") from None
    return path


def file_mode() -> int:
    """Permissions a newly created file would get under the process umask (``mkstemp``
    creates 0600 files, which a shared output or cache folder should not end up with)."""
    mask = os.umask(0o022)  # the umask can only be read by setting it: set it straight back
    os.umask(mask)
    return 0o666 & ~mask


# -- one file ------------------------------------------------------------------------------
def _temp_beside(path: Path) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    return Path(tmp)


def _commit(tmp: Path, path: Path) -> None:
    os.chmod(tmp, file_mode())
    os.replace(tmp, path)


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it into place.

    The rename is atomic on POSIX, so readers see the old file or the complete new one; on
    any error the temporary file is removed and ``path`` is untouched. An OS error (a full
    disk, no permission) is raised as OutputError.
    """
    path = Path(path)
    tmp: Path | None = None
    try:
        tmp = _temp_beside(path)
        write(tmp)
        _commit(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            with suppress(OSError):
                tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise _output_error(exc, path) from None
        raise
    return path


def atomic_write_stream(path: str | Path, write: Callable[[IO[bytes]], object]) -> Path:
    """Like :func:`atomic_write` with ``write(handle)`` on an open binary file, fsynced
    before the rename (for caches that must survive a crash)."""

    def fill(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())

    return atomic_write(path, fill)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) atomically."""
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def atomic_write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON atomically."""
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=True) + "\n")


# -- a set of files ------------------------------------------------------------------------
def config_hash(data: Any) -> str:
    """16 hex digits identifying plain data (a configuration, run facts): the hash
    ``manifest.json`` records for each file."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _manifest_names(out: Path) -> set[str]:
    """The files the manifest in ``out`` names (empty if none or unreadable)."""
    try:
        info = json.loads((out / MANIFEST_NAME).read_text(encoding="utf-8"))
        names = set(info["files"])
    except (OSError, ValueError, KeyError, TypeError):
        return set()
    safe = set()
    for name in names:
        rel = Path(str(name))
        if not rel.is_absolute() and ".." not in rel.parts and rel.parts:
            safe.add(rel.as_posix())
    return safe


def _drop_manifest(out: Path) -> set[str]:
    """Remove ``out``'s manifest (the set is incomplete from now on); the names it held."""
    names = _manifest_names(out)
    with suppress(FileNotFoundError):
        (out / MANIFEST_NAME).unlink()
    return names


def write_manifest(
    out: Path,
    files: Sequence[Path],
    *,
    writer: str,
    config_hash: str,
    previous: set[str] | frozenset[str] = frozenset(),
) -> Path:
    """Write ``out/manifest.json`` naming ``files`` (all under ``out``), each with
    ``config_hash``; files of the ``previous`` set that are not in this one are removed first,
    so the directory holds one result, never parts of two."""
    from ridelab import __version__

    names = [Path(p).relative_to(out).as_posix() for p in files]
    for stale in sorted(set(previous) - set(names) - {MANIFEST_NAME}):
        with suppress(OSError):
            (out / stale).unlink()
    record = {
        "format": MANIFEST_FORMAT,
        "writer": writer,
        "ridelab_version": __version__,
        "config_hash": config_hash,
        "files": {
            name: {"config_hash": config_hash, "bytes": (out / name).stat().st_size}
            for name in names
        },
    }
    return atomic_write_json(out / MANIFEST_NAME, record)


def atomic_write_many(
    out: str | os.PathLike[str],
    items: Sequence[tuple[str, Callable[[Path], object]]],
    *,
    writer: str,
    config_hash: str,
    manifest: bool = True,
) -> list[Path]:
    """Write a set of files into ``out`` together: all appear, or (on any error) none.

    ``items`` are ``(name, write)`` pairs; every ``write(tmp)`` fills a temporary file first,
    and only when all succeeded are they renamed into place and (unless ``manifest`` is
    False: a directory with a manifest of its own) ``manifest.json`` written. On an error
    every temporary (and any file already renamed) is removed. The directory is locked
    (:func:`output_lock`) throughout.
    """
    with output_lock(out) as path:
        temps: list[tuple[Path, Path]] = []
        placed: list[Path] = []
        previous: set[str] = set()
        try:
            for name, write in items:
                target = path / name
                tmp = _temp_beside(target)
                temps.append((tmp, target))
                write(tmp)
            # every file is complete: from here on the old set goes, the new one comes
            if manifest:
                previous = _drop_manifest(path)
            for tmp, target in temps:
                _commit(tmp, target)
                placed.append(target)
        except BaseException as exc:
            for tmp, _ in temps:
                with suppress(OSError):
                    tmp.unlink(missing_ok=True)
            if placed:  # failed while renaming: the set is all or nothing, so none of it
                for _, target in temps:
                    with suppress(OSError):
                        target.unlink(missing_ok=True)
            if isinstance(exc, OSError):
                raise _output_error(exc, path) from None
            raise
        if not manifest:
            return placed
        try:
            write_manifest(path, placed, writer=writer, config_hash=config_hash, previous=previous)
        except OSError as exc:
            raise _output_error(exc, path / MANIFEST_NAME) from None
        return placed


@dataclass
class Staging:
    """A staging directory inside an output directory (see :func:`staged_output`).

    Attributes
    ----------
    out : the output directory.
    dir : the staging directory: write every file here, with the names (and sub-folders)
        it must have in ``out``.
    published : the files moved into ``out``, filled in when the block succeeded.
    """

    out: Path
    dir: Path
    published: list[Path] = field(default_factory=list)

    def final(self, path: str | os.PathLike[str]) -> Path:
        """Where a file written in :attr:`dir` ends up in :attr:`out`."""
        return self.out / Path(path).relative_to(self.dir)


@contextmanager
def staged_output(
    out: str | os.PathLike[str], *, writer: str, config_hash: str
) -> Iterator[Staging]:
    """Lock ``out`` and give the block a fresh staging directory inside it.

    When the block succeeds, every file it wrote is moved into ``out`` and ``manifest.json``
    written (removing files of an earlier set it does not contain); when it fails, the staging
    directory is removed and ``out`` is as it was. OS errors become OutputError.
    """
    with output_lock(out) as path:
        try:
            stage = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=path))
        except OSError as exc:
            raise _output_error(exc, path, "write into output directory") from None
        staging = Staging(path, stage)
        try:
            try:
                yield staging
                files = sorted(p for p in stage.rglob("*") if p.is_file())
                previous = _drop_manifest(path)
                placed: list[Path] = []
                try:
                    for src in files:
                        dst = staging.final(src)
                        dst.parent.mkdir(parents=True, exist_ok=True)
                        os.replace(src, dst)
                        placed.append(dst)
                except BaseException:
                    if placed:  # failed while moving: the set is all or nothing, so none of it
                        for src in files:
                            with suppress(OSError):
                                staging.final(src).unlink(missing_ok=True)
                    raise
                write_manifest(
                    path, placed, writer=writer, config_hash=config_hash, previous=previous
                )
                staging.published = placed
            except OSError as exc:
                raise _output_error(exc) from None
        finally:
            shutil.rmtree(stage, ignore_errors=True)


# -- locking an output directory -----------------------------------------------------------
@dataclass
class _Held:
    lock: Any
    count: int


_HELD: dict[tuple[str, int], _Held] = {}
_HELD_GUARD = threading.Lock()


@contextmanager
def output_lock(out: str | os.PathLike[str]) -> Iterator[Path]:
    """Hold the output directory ``out`` (created if missing) for writing; yields its path.

    The lock is ``DIR/.ridelab.lock`` (a ``filelock`` lock: released by the OS if the
    process dies). A second writer, in this or another process, fails at once with an
    OutputError saying so, before it computes anything; the same thread may nest the lock.
    Any OSError inside the block is raised as OutputError (one line, naming the path). If
    the directory was created here and the block leaves nothing in it, it is removed again.
    """
    from ridelab.errors import OutputError

    path = check_out_path(out)
    try:
        real = os.path.realpath(path)
        missing = [p for p in (path, *path.parents) if not p.exists()]
    except OSError as exc:
        raise _output_error(exc, path, "use output directory") from None
    key = (real, threading.get_ident())
    with _HELD_GUARD:
        held = _HELD.get(key)
        if held is not None:
            held.count += 1
    if held is not None:
        try:
            yield path
        except OSError as exc:
            raise _output_error(exc, path) from None
        finally:
            with _HELD_GUARD:
                held.count -= 1
        return

    import filelock

    prepare_out_dir(path)
    lock = filelock.FileLock(str(path / LOCK_NAME), timeout=0)
    try:
        lock.acquire(timeout=0)
    except filelock.Timeout:
        _remove_if_empty(missing)
        raise OutputError(
            f"output directory {str(path)!r} is being written by another ridelab process; "
            "wait until it has finished, or choose another directory"
        ) from None
    except OSError as exc:
        _remove_if_empty(missing)
        raise _output_error(exc, path, "write into output directory") from None
    with _HELD_GUARD:
        _HELD[key] = _Held(lock, 1)
    try:
        _clean_leftovers(path)
        yield path
    except OSError as exc:
        raise _output_error(exc, path) from None
    finally:
        with _HELD_GUARD:
            del _HELD[key]
        _release(lock, path, missing)


def _release(lock: Any, path: Path, missing: list[Path]) -> None:
    try:
        only_lock = bool(missing) and [p.name for p in path.iterdir()] == [LOCK_NAME]
    except OSError:
        only_lock = False
    if only_lock:  # created here and nothing was written: leave no trace
        with suppress(OSError):
            (path / LOCK_NAME).unlink()
    with suppress(OSError):
        lock.release()
    if only_lock:
        _remove_if_empty(missing)


def _remove_if_empty(created: list[Path]) -> None:
    for p in created:  # deepest first; stops at the first that is not empty
        try:
            p.rmdir()
        except OSError:
            return


_TEMP_NAME = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")
"""The name of a temporary file of :func:`_temp_beside` (``mkstemp``: ``.NAME.XXXXXXXX.tmp``)."""

LEFTOVER_DEPTH = 2
"""Folder levels of an output directory searched for a killed writer's temporary files (the
directory and its sub-folders, where ridelab writes; not a whole tree the user pointed at)."""


def _clean_leftovers(path: Path) -> None:
    """Remove what a killed writer left: staging directories and the hidden temporary files
    of atomic writes (``.NAME.XXXXXXXX.tmp``) in ``path`` and its sub-folders. We hold the
    lock, so no writer is using them."""
    with suppress(OSError):
        for entry in path.glob(_STAGING_PREFIX + "*"):
            if entry.is_dir():
                shutil.rmtree(entry, ignore_errors=True)
    folders = [path]
    for _ in range(LEFTOVER_DEPTH):
        below: list[Path] = []
        for folder in folders:
            try:
                entries = list(os.scandir(folder))
            except OSError:
                continue
            for item in entries:
                with suppress(OSError):
                    if item.is_dir(follow_symlinks=False):
                        below.append(Path(item.path))
                    elif item.is_file(follow_symlinks=False) and _TEMP_NAME.match(item.name):
                        os.unlink(item.path)
        folders = below
