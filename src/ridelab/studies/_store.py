"""The resumable result store of a study: results stream to disk as chunks finish.

Layout of the output directory::

    store.json          the store's manifest: study hash, number of runs, format version
    study.toml          the resolved study (written before the first run)
    parts/*.jsonl       one file per finished chunk: one JSON object (table row) per line
    results.parquet     the final table (written when every run is done)
    results.csv
    summary.md, *.png

Each part is written to a temporary file, flushed to disk (fsync) and renamed into place, so
a part is either absent or complete: a crash or Ctrl-C loses at most the chunks in flight.
Floats go through JSON as ``repr`` (exact round trip; NaN and infinities as JSON's
extensions), so a resumed study gives the same table bit for bit as an uninterrupted one.
"""

from __future__ import annotations

import json
import os
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ridelab import __version__
from ridelab._files import (
    atomic_write,
    atomic_write_json,
    atomic_write_many,
    atomic_write_text,
    prepare_out_dir,
)
from ridelab.errors import StudyError
from ridelab.studies._spec import Study

__all__ = ["ResultStore"]

FORMAT = 2
"""Version of the store layout; a store of another version is refused. 2: rows carry a
``status`` of ``ok`` / ``refused`` / ``failed`` and a ``reason`` (1 had ``ok`` / ``failed``
only, so its rows cannot be mixed with new ones)."""


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


class ResultStore:
    """Results of one study in one directory; see the module docstring.

    Parameters
    ----------
    out
        Output directory (created if missing).
    study
        The study whose results are stored; its :attr:`~Study.hash` keys the store.
    """

    MANIFEST = "store.json"
    PARTS = "parts"

    def __init__(self, out: str | Path, study: Study) -> None:
        self.dir = Path(out)
        self.study = study
        self.parts = self.dir / self.PARTS

    def check(self, *, resume: bool) -> set[int]:
        """The run ids already done here (none if there is no store yet); writes nothing.

        Raises
        ------
        StudyError
            The directory holds another study's results (always refused), or this study's
            results without ``resume``.
        """
        manifest = self.dir / self.MANIFEST
        if self.dir.is_dir() and manifest.exists():
            try:
                info = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise StudyError(f"{manifest} is not a readable study store: {exc}") from None
            if info.get("format") != FORMAT:
                raise StudyError(
                    f"{self.dir} holds a study store of format {info.get('format')!r}; this "
                    f"ridelab writes format {FORMAT}. Use another output directory"
                )
            if info.get("study_hash") != self.study.hash:
                raise StudyError(
                    f"{self.dir} holds results of another study ({info.get('name')!r}, hash "
                    f"{info.get('study_hash')}); this study ({self.study.name!r}) has hash "
                    f"{self.study.hash}. Resume only the same resolved study (its study.toml), "
                    "or choose another output directory"
                )
            done = {row["run_id"] for row in self.rows()}
            if not resume:
                raise StudyError(
                    f"{self.dir} already holds results of this study ({len(done)} of "
                    f"{self.study.n_runs} runs done); resume to finish it, or choose another "
                    "output directory"
                )
            return done
        return set()

    def open(self, *, resume: bool) -> set[int]:
        """Start a new store or reopen one (as :meth:`check`); returns the run ids done."""
        done = self.check(resume=resume)
        prepare_out_dir(self.dir)
        self.parts.mkdir(exist_ok=True)
        self._clean_temporaries()
        manifest = self.dir / self.MANIFEST
        if manifest.exists():
            return done
        atomic_write_text(self.dir / "study.toml", self.study.to_toml())
        atomic_write_json(
            manifest,
            {
                "format": FORMAT,
                "name": self.study.name,
                "study_hash": self.study.hash,
                "n_runs": self.study.n_runs,
                "ridelab_version": __version__,
            },
        )
        _fsync_dir(self.dir)
        return set()

    def _clean_temporaries(self) -> None:
        # Left by a crash in the middle of atomic_write: never part of the results.
        if self.parts.is_dir():
            for tmp in self.parts.glob(".*.tmp"):
                tmp.unlink(missing_ok=True)

    def write(self, rows: Sequence[Mapping[str, Any]]) -> Path:
        """Store the rows of one finished chunk durably (one new part file)."""
        first = min(int(r["run_id"]) for r in rows)
        path = self.parts / f"part-{first:09d}-{uuid.uuid4().hex[:8]}.jsonl"
        text = "".join(json.dumps(r, allow_nan=True, separators=(",", ":")) + "\n" for r in rows)

        def write(tmp: Path) -> None:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())

        atomic_write(path, write)
        _fsync_dir(self.parts)
        return path

    def rows(self) -> list[dict[str, Any]]:
        """Every stored row, each run once (the first stored wins should a run have been
        stored twice)."""
        seen: dict[int, dict[str, Any]] = {}
        if not self.parts.is_dir():
            return []
        for part in sorted(self.parts.glob("part-*.jsonl")):
            for lineno, line in enumerate(part.read_text(encoding="utf-8").splitlines(), 1):
                try:
                    row = json.loads(line)
                except ValueError:
                    raise StudyError(
                        f"{part}:{lineno} is not a valid result row; the store is damaged "
                        "(delete that part file to rerun its runs with resume)"
                    ) from None
                seen.setdefault(int(row["run_id"]), row)
        return list(seen.values())

    def write_tables(self, df: Any) -> list[Path]:
        """``results.parquet`` and ``results.csv`` of the final table, together: both are
        written to temporary files first and renamed only when both are complete, so a full
        disk leaves neither (and the parts stay, for resume)."""
        return atomic_write_many(
            self.dir,
            [
                ("results.parquet", lambda p: df.to_parquet(p, index=False)),
                ("results.csv", lambda p: df.to_csv(p, index=False)),
            ],
            writer="ridelab sweep",
            config_hash=self.study.hash,
            manifest=False,  # store.json is this directory's manifest
        )
