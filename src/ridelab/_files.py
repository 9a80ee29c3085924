"""Atomic file output: a file is either absent or complete, never half-written."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = [
    "atomic_write",
    "atomic_write_json",
    "atomic_write_stream",
    "atomic_write_text",
    "file_mode",
    "prepare_out_dir",
    "read_toml",
]


def read_toml(path: str | Path, what: str, error: type[Exception]) -> dict[str, Any]:
    """Parse a TOML file; an unreadable or invalid one raises ``error`` with a one-line
    message naming ``what`` it was meant to be (e.g. "configuration file")."""
    import tomllib

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {str(path)!r} is not valid TOML: {exc}") from None


def prepare_out_dir(out: str | Path) -> Path:
    """Create the output directory (and parents); a clear error if it is a file."""
    from ridelab.errors import RidelabError

    path = Path(out)
    if path.exists() and not path.is_dir():
        raise RidelabError(f"output path {str(path)!r} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RidelabError(
            f"cannot create output directory {str(path)!r}: {exc.strerror}"
        ) from None
    return path


def file_mode() -> int:
    """Permissions a newly created file would get under the process umask (``mkstemp``
    creates 0600 files, which a shared output or cache folder should not end up with)."""
    mask = os.umask(0o022)  # the umask can only be read by setting it: set it straight back
    os.umask(mask)
    return 0o666 & ~mask


def _commit(tmp: Path, path: Path) -> None:
    os.chmod(tmp, file_mode())
    os.replace(tmp, path)


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it into place.

    The rename is atomic on POSIX, so readers see the old file or the complete new one; on
    any error the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        _commit(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path


def atomic_write_stream(path: str | Path, write: Callable[[IO[bytes]], object]) -> Path:
    """Like :func:`atomic_write` with ``write(handle)`` on an open binary file, fsynced
    before the rename (for caches that must survive a crash)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    tmp_path = Path(tmp)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        _commit(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def atomic_write_json(path: str | Path, data: Any) -> Path:
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=True) + "\n")
