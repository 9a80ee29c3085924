"""Disk cache of designs, keyed by :attr:`Design.key`: ``KEY.npz`` (arrays) + ``KEY.json``.

No pickle: arrays go to ``.npz`` (loaded with ``allow_pickle=False``), everything else to JSON.
Writes are atomic (a temporary file in the same directory, then :func:`os.replace`), the
``.json`` last, so a reader sees either a whole entry or none. An entry that cannot be read,
has the wrong key or format version, or fails the cheap re-checks on load is ignored (the
design is then solved again and the entry overwritten).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import numpy as np

from ridelab._files import atomic_write_stream
from ridelab.synthesis._design import Design
from ridelab.synthesis._request import FORMAT_VERSION

__all__ = ["ENV_VAR", "DesignCache", "default_cache_dir"]

ENV_VAR = "RIDELAB_CACHE_DIR"
"""Environment variable naming the cache directory (overrides the default)."""

_log = logging.getLogger("ridelab.synthesis")


def default_cache_dir() -> Path:
    """``$RIDELAB_CACHE_DIR`` if set, else ``~/.cache/ridelab/designs``."""
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "ridelab" / "designs"


class _Corrupt(Exception):
    """A cache entry that exists but must not be used."""


class DesignCache:
    """A directory of cached designs.

    Parameters
    ----------
    directory : path-like, optional
        Where entries live; default :func:`default_cache_dir`. Created on first write.

    Examples
    --------
    >>> cache = DesignCache("/tmp/ridelab-doc-cache")
    >>> cache.paths("0" * 32)[1].name
    '00000000000000000000000000000000.json'
    """

    def __init__(self, directory: str | os.PathLike[str] | None = None) -> None:
        self._directory = (
            Path(directory).expanduser() if directory is not None else default_cache_dir()
        )

    @property
    def directory(self) -> Path:
        """The cache directory."""
        return self._directory

    def paths(self, key: str) -> tuple[Path, Path]:
        """The ``(npz, json)`` paths of the entry for ``key``."""
        if not key or not all(c in "0123456789abcdef" for c in key):
            raise ValueError(f"a design key is a hex string, got {key!r}")
        return self._directory / f"{key}.npz", self._directory / f"{key}.json"

    def load(self, key: str, Ap: np.ndarray, Bp: np.ndarray) -> Design | None:
        """The cached design for ``key``, or None if absent or unusable.

        The stored certificate is trusted (re-running it would cost more than the 50 ms a
        load may take), but the cheap facts are re-checked against the plant the caller is
        designing for: shapes, finiteness, and that the eigenvalues of ``Ap + Bp H`` give the
        stored largest real part (1e-9 relative), which also ties the entry to this plant.

        Parameters
        ----------
        key : str
        Ap : ndarray (2n x 2n)
            Plant matrix of the request.
        Bp : ndarray (2n x m)
            Actuator input matrix of the request (N).
        """
        npz_path, json_path = self.paths(key)
        if not (npz_path.is_file() and json_path.is_file()):
            return None
        try:
            record = json.loads(json_path.read_text(encoding="utf-8"))
            if record.get("format_version") != FORMAT_VERSION or record.get("key") != key:
                raise _Corrupt("wrong key or format version")
            with np.load(npz_path, allow_pickle=False) as data:
                arrays = {name: np.array(data[name]) for name in ("H", "P", "X")}
            design = Design._from_storage(arrays, record["design"])
            _recheck(design, key, Ap, Bp)
        except Exception as exc:  # any unreadable or inconsistent entry is a cache miss
            _log.info("ignoring cache entry %s: %s: %s", json_path, type(exc).__name__, exc)
            return None
        return design

    def save(self, design: Design) -> None:
        """Write ``design`` atomically (npz first, json last). Raises OSError if it cannot."""
        npz_path, json_path = self.paths(design.key)
        self._directory.mkdir(parents=True, exist_ok=True)
        arrays, meta = design._storage()
        record = {"format_version": FORMAT_VERSION, "key": design.key, "design": meta}
        atomic_write_stream(npz_path, lambda fh: np.savez(fh, **arrays))
        text = json.dumps(record, indent=1, sort_keys=True)
        atomic_write_stream(json_path, lambda fh: fh.write(text.encode("utf-8")))

    def clear(self) -> int:
        """Remove every entry; returns how many files were removed."""
        removed = 0
        if not self._directory.is_dir():
            return 0
        for path in self._directory.iterdir():
            if path.suffix in (".npz", ".json") and path.is_file():
                path.unlink()
                removed += 1
        return removed


def _recheck(design: Design, key: str, Ap: np.ndarray, Bp: np.ndarray) -> None:
    n, m = Bp.shape
    if design.key != key:
        raise _Corrupt("key mismatch")
    if design.H.shape != (m, n) or design.P.shape != (n, n) or design.X.shape != (n, n):
        raise _Corrupt(f"shapes {design.H.shape}, {design.P.shape} do not fit the plant")
    if not all(np.all(np.isfinite(a)) for a in (design.H, design.P, design.X)):
        raise _Corrupt("non-finite arrays")
    max_re = float(np.linalg.eigvals(Ap + Bp @ design.H).real.max())
    if not abs(max_re - design.max_real_eig) <= 1e-9 * max(1.0, abs(design.max_real_eig)):
        raise _Corrupt(f"max Re eig {max_re:.6g} != stored {design.max_real_eig:.6g}")
    if design.certified and not max_re < 0:
        raise _Corrupt("stored as certified but the closed loop is not Hurwitz")
