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
design's metadata: gamma, force_limit, the certificate ...). The checksum only detects
accidents: anyone can recompute it. So on load the entry is also re-certified from its
H, P, X and gamma against the plant of the request, and the loaded design carries the
certificate computed then, never the stored one (see :meth:`DesignCache.load`). An entry
that cannot be read, has the wrong key or format version, a wrong or missing checksum, or
fails a re-check is refused with a warning; the design is then solved again and the entry
overwritten.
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
from ridelab.synthesis._certify import HINF_RTOL, Certificate, certify_design
from ridelab.synthesis._design import Design, Solution
from ridelab.synthesis._request import FORMAT_VERSION, DesignRequest
from ridelab.synthesis._scaling import Scaling, make_scaling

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

        The entry's checksum (over its arrays and all its metadata) must match and its
        options must be the request's. Whoever edits an entry can recompute its checksum, so
        nothing the certificate says is taken from the file: the entry is re-certified
        against the plant the caller is designing for, and the loaded design carries the
        certificate computed here (``certify_design`` on the
        stored H, P, X and gamma, as when the design was solved):

        * shapes and finiteness; ``P`` and ``X`` symmetric, ``P`` positive definite,
          ``P X = I``; the stored scaling is the one the request makes;
        * the eigenvalues of ``Ap + Bp H`` (Hurwitz for a certified design; their largest
          real part must also be the stored one, 1e-9 relative, which ties the entry to
          this plant) and ``P`` a Lyapunov matrix of it (``Acl' P + P Acl < 0``, which ties
          ``P``, the matrix the ARC law uses, to ``H``);
        * the closed-loop H-infinity norm, recomputed by the Hamiltonian bisection
          (:func:`~ridelab.synthesis.hinf_norm`): at most gamma (1 + ``HINF_RTOL``), and
          equal to the stored norm (1e-6 relative: a norm edited on its own is refused, not
          silently corrected);
        * every LMI block (the bounded-real LMI (5) at the stored gamma, each (6), each
          force LMI, X > 0) rebuilt at the stored point (X, Y = H X) and negative definite by
          the design-time rule (largest eigenvalue below ``-1e-12 ||block||``): the stored
          gamma is accepted only as a bound this X proves, so a lowered gamma fails (5) even
          where it is still above the norm; and the constraint margins, condition numbers
          and gain norms.

        Only the dense frequency sweep, a cross-check of the Hamiltonian norm, is not run
        again (it costs 10-100 times the norm): its stored peak, a lower bound, must not
        exceed the recomputed norm. The certificate's ``time_s`` stays the design-time one.
        The re-certification costs about 2.5 ms on the quarter car and 5.5 ms on the full
        car (half of it the Hamiltonian norm), a whole load 3.5 and 7 ms (median of 50
        loads on a development machine). A design stored as certified that fails any of
        this, or an entry that fails the structural checks, is refused with a warning (the
        caller then solves the design again and overwrites it); an uncertified entry keeps
        its recomputed failures.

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
            design = _recertified(_from_record(request, arrays, record), key)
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


def _recertified(stored: Design, key: str) -> Design:
    """``stored`` with its certificate recomputed from its solution and its request's plant;
    _Corrupt where the entry does not fit the plant or does not prove what it claims."""
    request, solution = stored.request, stored.solution
    Ap, Bp = request.Ap, request.Bp
    n, m = Bp.shape
    if stored.key != key:
        raise _Corrupt("key mismatch")
    H, P, X = solution.H, solution.P, solution.X
    if H.shape != (m, n) or P.shape != (n, n) or X.shape != (n, n):
        raise _Corrupt(f"shapes {H.shape}, {P.shape} do not fit the plant")
    if not all(np.all(np.isfinite(a)) for a in (H, P, X)):
        raise _Corrupt("non-finite arrays")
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
    scaling = solution.scaling
    expected = make_scaling(request)
    if (
        scaling.name != expected.name
        or len(scaling.state) != n
        or not np.allclose(scaling.state, expected.state, rtol=1e-9, atol=0.0)
        or not math.isclose(scaling.force, expected.force, rel_tol=1e-9)
    ):
        raise _Corrupt("the stored scaling is not the one this request makes")
    for name, value in (("gamma", solution.gamma), ("gamma_min", solution.gamma_min)):
        if not (math.isfinite(value) and value > 0):
            raise _Corrupt(f"{name} {value!r} is not a finite number > 0")
    if not solution.gamma_min <= solution.gamma * (1 + HINF_RTOL):
        raise _Corrupt("gamma_min exceeds gamma")

    cert = certify_design(
        request,
        scaling,
        H=H,
        P=P,
        X=X,
        gamma=solution.gamma,
        status=solution.status,
        sweep_peak=stored.certificate.sweep_peak,
    )
    old = stored.certificate
    if not _close(cert.max_real_eig, old.max_real_eig, 1e-9, floor=1.0):
        raise _Corrupt(f"max Re eig {cert.max_real_eig:.6g} != stored {old.max_real_eig:.6g}")
    if stored.certified and not cert.certified:
        raise _Corrupt(f"stored as certified but the re-check fails: {'; '.join(cert.failures)}")
    if not _close(cert.closed_loop_hinf, old.closed_loop_hinf, 1e-6, floor=0.0):
        raise _Corrupt(
            f"stored closed-loop norm {old.closed_loop_hinf:.6g} != recomputed "
            f"{cert.closed_loop_hinf:.6g}"
        )
    if stored.certified:
        lyap = (Ap + Bp @ H).T @ P + P @ (Ap + Bp @ H)
        if not float(np.linalg.eigvalsh(0.5 * (lyap + lyap.T)).max()) < 0:
            raise _Corrupt("stored as certified but P is not a Lyapunov matrix of Ap + Bp H")
    # time_s stays that of the certification when the design was solved, as solve_time_s does
    kept = old.time_s if isinstance(old.time_s, float) and math.isfinite(old.time_s) else None
    if kept is not None:
        cert = dataclasses.replace(cert, time_s=kept)
    return dataclasses.replace(stored, certificate=cert)


def _close(a: float, b: float, rtol: float, *, floor: float) -> bool:
    """``|a - b| <= rtol max(floor, |a|, |b|)``; equal infinities match, nan matches nothing."""
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= rtol * max(floor, abs(a), abs(b))
