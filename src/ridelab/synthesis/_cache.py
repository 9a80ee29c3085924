"""Disk cache of designs, keyed by :attr:`Design.key`: ``KEY.npz`` (arrays) + ``KEY.json``.

No pickle: the solution's arrays go to ``.npz`` (loaded with ``allow_pickle=False``), the rest
to JSON: the resolved options the design was asked with, the rest of the
:class:`~ridelab.synthesis._design.Solution` and the whole
:class:`~ridelab.synthesis._certify.Certificate`, each a record of its dataclass's fields (so
a field added to either is stored without a change here, once ``FORMAT_VERSION`` is bumped).
The request's matrices are not stored: the caller has them, and the key hashes them.
Writes are atomic (a temporary file in the same directory, then :func:`os.replace`), the
``.json`` last, so a reader sees either a whole entry or none.

The ``.json`` holds a SHA-256 ``checksum`` over everything the entry holds: every array
(name, dtype, shape and bytes) and the JSON record itself (key, format version and all the
design's metadata: gamma, force_limit, the certificate ...). On load the checksum is
verified and the entry re-certified cheaply against the plant of the request (see
:meth:`DesignCache.load`). An entry that cannot be read, has the wrong key or format
version, a wrong or missing checksum, or fails a re-check is refused with a warning; the
design is then solved again and the entry overwritten.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any, TypeVar

import numpy as np

from ridelab._files import atomic_write_stream
from ridelab.synthesis._certify import Certificate
from ridelab.synthesis._design import Design, Solution
from ridelab.synthesis._request import FORMAT_VERSION, DesignRequest
from ridelab.synthesis._scaling import Scaling

__all__ = ["ENV_VAR", "DesignCache", "default_cache_dir"]

ENV_VAR = "RIDELAB_CACHE_DIR"
"""Environment variable naming the cache directory (overrides the default)."""

_log = logging.getLogger("ridelab.synthesis")


def default_cache_dir() -> Path:
    """``$RIDELAB_CACHE_DIR`` if set, else ``~/.cache/ridelab/designs``.

    Examples
    --------
    >>> import os
    >>> default_cache_dir() == (Path(os.environ[ENV_VAR]).expanduser() if ENV_VAR in os.environ
    ...                         else Path.home() / ".cache" / "ridelab" / "designs")
    True
    """
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "ridelab" / "designs"


class _Corrupt(Exception):
    """A cache entry that exists but must not be used."""


_ARRAY_NAMES = Solution.ARRAYS


def entry_checksum(arrays: Mapping[str, np.ndarray], record: Mapping[str, Any]) -> str:
    """SHA-256 over every array (name, dtype, shape, bytes) and the JSON ``record`` (all but
    its ``checksum``, written canonically): a change of any number of an entry changes it."""
    h = hashlib.sha256(b"ridelab-design-cache-v1")
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    body = {k: v for k, v in record.items() if k != "checksum"}
    h.update(json.dumps(body, sort_keys=True, separators=(",", ":")).encode("utf-8"))
    return h.hexdigest()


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

    def load(self, request: DesignRequest) -> Design | None:
        """The cached design of ``request`` (under its key), or None if absent or unusable.

        The entry's checksum (over its arrays and all its metadata) must match, its options
        must be the request's, and the entry is re-certified cheaply (well under a
        millisecond) against the plant the caller is designing for: shapes and finiteness;
        the eigenvalues of ``Ap + Bp H`` give the stored largest real part (1e-9 relative),
        which ties the entry to this plant; ``P`` and ``X`` are symmetric, ``P`` positive
        definite and ``P X = I``; and for a certified design ``Ap + Bp H`` is Hurwitz, ``P``
        is a Lyapunov matrix of it (``Acl' P + P Acl < 0``, which ties ``P``, the matrix the
        ARC law uses, to ``H``) and the closed-loop norm is at most gamma. The full
        certificate (LMI residuals, Hamiltonian norm) is trusted, as re-running it would
        cost more than a load may take. An entry that exists but fails any of this is
        refused with a warning (the caller then solves the design again and overwrites it).

        Parameters
        ----------
        request : DesignRequest
            What is being designed: its key names the entry, its plant ``Ap``, ``Bp`` and
            options are what the entry must fit, and it is the loaded design's request.
        """
        key = request.key
        npz_path, json_path = self.paths(key)
        if not (npz_path.is_file() or json_path.is_file()):
            return None
        try:
            if not (npz_path.is_file() and json_path.is_file()):
                raise _Corrupt("half of the entry is missing")
            record = json.loads(json_path.read_text(encoding="utf-8"))
            if not isinstance(record, dict):
                raise _Corrupt("the JSON record is not an object")
            if record.get("format_version") != FORMAT_VERSION or record.get("key") != key:
                raise _Corrupt("wrong key or format version")
            with np.load(npz_path, allow_pickle=False) as data:
                if sorted(data.files) != sorted(_ARRAY_NAMES):
                    raise _Corrupt(f"arrays {sorted(data.files)}, expected H, P, X")
                arrays = {name: np.array(data[name]) for name in _ARRAY_NAMES}
            stored = record.get("checksum")
            if stored is None:
                raise _Corrupt("no checksum (written by an older ridelab)")
            if stored != entry_checksum(arrays, record):
                raise _Corrupt("checksum mismatch: the entry was changed after it was written")
            design = _from_record(request, arrays, record)
            _recheck(design, key, request.Ap, request.Bp)
        except Exception as exc:  # any unreadable or inconsistent entry is a cache miss
            _log.info("ignoring cache entry %s: %s: %s", json_path, type(exc).__name__, exc)
            reason = str(exc) if isinstance(exc, _Corrupt) else f"{type(exc).__name__}: {exc}"
            warnings.warn(
                f"design cache entry {json_path} refused ({reason}); solving the design again",
                UserWarning,
                stacklevel=3,
            )
            return None
        return design

    def save(self, design: Design) -> None:
        """Write ``design`` atomically (npz first, json last). Raises OSError if it cannot."""
        npz_path, json_path = self.paths(design.key)
        self._directory.mkdir(parents=True, exist_ok=True)
        arrays = {
            name: np.ascontiguousarray(getattr(design.solution, name), dtype=float)
            for name in _ARRAY_NAMES
        }
        record: dict[str, Any] = {
            "format_version": FORMAT_VERSION,
            "key": design.key,
            "options": _encode(design.options.to_dict()),
            "solution": _fields_record(design.solution, skip=_ARRAY_NAMES),
            "certificate": _fields_record(design.certificate),
        }
        record = json.loads(json.dumps(record))  # as it will read back
        record["checksum"] = entry_checksum(arrays, record)
        atomic_write_stream(
            npz_path, lambda fh: np.savez(fh, H=arrays["H"], P=arrays["P"], X=arrays["X"])
        )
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


# -- records: a dataclass's fields as JSON, and back ------------------------------------------
_T = TypeVar("_T")


def _encode(v: Any) -> Any:
    """JSON-able form: floats JSON cannot hold exactly (inf, nan) as strings, a Scaling as its
    dict, tuples and mappings element by element."""
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)  # 'inf', '-inf', 'nan'
    if isinstance(v, Scaling):
        return v.to_dict()
    if isinstance(v, Mapping):
        return {str(k): _encode(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_encode(x) for x in v]
    return v


def _decode(v: Any) -> Any:
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        return float(v)
    return v


def _fields_record(obj: Any, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    return {
        f.name: _encode(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.name not in skip
    }


def _from_fields(cls: type[_T], record: Mapping[str, Any], **given: Any) -> _T:
    """``cls`` from a record of :func:`_fields_record`, each value decoded by its field's
    declared type (``tuple[...]``, ``Mapping[...]``, ``Scaling``, else a scalar)."""
    if not isinstance(record, Mapping):
        raise _Corrupt(f"the {cls.__name__} record is not an object")
    kwargs = dict(given)
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name in kwargs:
            continue
        if f.name not in record:
            raise _Corrupt(f"the {cls.__name__} record has no {f.name!r}")
        v, kind = record[f.name], str(f.type)
        if kind.startswith("tuple"):
            v = tuple(_decode(x) for x in v)
        elif kind.startswith("Mapping"):
            v = MappingProxyType({str(k): _decode(x) for k, x in v.items()})
        elif kind == "Scaling":
            v = Scaling.from_dict(v)
        else:
            v = _decode(v)
        kwargs[f.name] = v
    return cls(**kwargs)


def _from_record(
    request: DesignRequest, arrays: Mapping[str, np.ndarray], record: Mapping[str, Any]
) -> Design:
    """The design of ``request`` an entry holds; its options must be the request's."""
    if record.get("options") != json.loads(json.dumps(_encode(request.options.to_dict()))):
        raise _Corrupt("the entry's options are not the request's")
    solution = _from_fields(Solution, record["solution"], **arrays)
    certificate = _from_fields(Certificate, record["certificate"])
    return Design(request, solution, certificate, from_cache=True)


def _recheck(design: Design, key: str, Ap: np.ndarray, Bp: np.ndarray) -> None:
    n, m = Bp.shape
    if design.key != key:
        raise _Corrupt("key mismatch")
    if design.H.shape != (m, n) or design.P.shape != (n, n) or design.X.shape != (n, n):
        raise _Corrupt(f"shapes {design.H.shape}, {design.P.shape} do not fit the plant")
    if not all(np.all(np.isfinite(a)) for a in (design.H, design.P, design.X)):
        raise _Corrupt("non-finite arrays")
    A_cl = Ap + Bp @ design.H
    max_re = float(np.linalg.eigvals(A_cl).real.max())
    if not abs(max_re - design.max_real_eig) <= 1e-9 * max(1.0, abs(design.max_real_eig)):
        raise _Corrupt(f"max Re eig {max_re:.6g} != stored {design.max_real_eig:.6g}")
    P, X = design.P, design.X
    for name, S in (("P", P), ("X", X)):
        if np.max(np.abs(S - S.T)) > 1e-9 * np.max(np.abs(S)):
            raise _Corrupt(f"{name} is not symmetric")
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise _Corrupt("P is not positive definite") from None
    eig_x = np.linalg.eigvalsh(X)
    cond_x = float(eig_x.max() / eig_x.min()) if eig_x.min() > 0 else np.inf
    if not np.max(np.abs(P @ X - np.eye(n))) <= 1e-9 * max(1.0, cond_x):
        raise _Corrupt("P is not the inverse of X")
    if not design.certified:
        return
    if not max_re < 0:
        raise _Corrupt("stored as certified but the closed loop is not Hurwitz")
    lyap = A_cl.T @ P + P @ A_cl
    if not float(np.linalg.eigvalsh(0.5 * (lyap + lyap.T)).max()) < 0:
        raise _Corrupt("stored as certified but P is not a Lyapunov matrix of Ap + Bp H")
    if not design.closed_loop_hinf <= design.gamma * (1 + 1e-6):
        raise _Corrupt("stored as certified but its closed-loop norm exceeds gamma")
