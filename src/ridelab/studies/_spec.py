"""The study description, the first step's product: a plain, validated, immutable
:class:`Study`, its identity (the resolved study and its hash) and its size.

:func:`~ridelab.studies.load_study` (:mod:`ridelab.studies._parse`) builds it from a study
file, whose format is :mod:`ridelab.studies._schema`. The steps after it read it:
:mod:`ridelab.studies._expand` turns it into runs, :mod:`ridelab.studies._runner` runs them.
Its convenience methods (:meth:`Study.runs`, :meth:`Study.inputs` ...) are one call each of
the expansion step, imported when called: the description does not depend on it."""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ridelab.config import Config, config_to_dict
from ridelab.studies._schema import (
    DERIVED_PARAMETERS,
    DISTRIBUTIONS,
    Distribution,
    RoadSpec,
    keep_metric,
)

if TYPE_CHECKING:
    from ridelab.studies._expand import Run, RunInputs

__all__ = [
    "DERIVED_PARAMETERS",
    "DISTRIBUTIONS",
    "Distribution",
    "RoadSpec",
    "Study",
    "dumps_toml",
]


@dataclass(frozen=True, eq=False)
class Study:
    """A validated study: base configuration, what is varied, and how runs are made.

    Build it with :func:`load_study`. It is immutable plain data: the expansion step turns
    it into runs (:meth:`runs`), :attr:`hash` identifies its results (a hash of
    :meth:`to_dict`, the resolved study).

    Attributes
    ----------
    name, description : str
    config : Config
        The base configuration with the study's fixed overrides applied.
    controllers : tuple of str
    roads : tuple of RoadSpec
    grid : tuple of (key, tuple of values)
    random : tuple of (key, Distribution)
    n : int
        Draws per grid point (1 when there is no ``[random]``, which then draws nothing).
    plant_only : tuple of str
    seed : int
    t_end, output_dt : float
        Run length and output grid (s).
    dt : float or None
        Integration step (s); None: ``output_dt``.
    allow_unstable : bool
        Passed to every ``simulate`` call: run closed loops unstable on their plant (an
        invalid result) instead of refusing them.
    metrics : tuple of str
        Patterns of the metric columns kept (``fnmatch``; a group name keeps its members).
    summary_metrics : tuple of str
        Metrics of ``summary.md`` and the plots.

    Examples
    --------
    >>> from ridelab.studies import load_study
    >>> study = load_study({"controllers": ["passive", "arc"],
    ...                     "roads": {"bump": {"name": "bump"},
    ...                               "rough": {"name": "random", "road_class": "C"}},
    ...                     "random": {"n": 3, "vehicle.M": {"uniform": [1100.0, 1300.0]}},
    ...                     "t_end": 1.0, "seed": 7})
    >>> study.n_runs               # 2 controllers x 2 roads x 3 draws
    12
    >>> [r.label for r in study.roads], study.n, study.t_end       # t_end in s
    (['bump', 'rough'], 3, 1.0)
    >>> load_study(study.to_dict()).hash == study.hash     # the resolved study reproduces it
    True
    """

    name: str
    description: str
    config: Config
    controllers: tuple[str, ...]
    roads: tuple[RoadSpec, ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    random: tuple[tuple[str, Distribution], ...]
    n: int
    plant_only: tuple[str, ...]
    seed: int
    t_end: float
    output_dt: float
    dt: float | None
    metrics: tuple[str, ...]
    summary_metrics: tuple[str, ...]
    allow_unstable: bool = False
    source: Path | None = field(default=None, compare=False)

    # -- identity ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The resolved study as plain data: what ``study.toml`` holds.

        The base configuration is written out in full, with the fixed overrides already
        applied, so the resolved study reproduces the results without the original files.
        """
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "controllers": list(self.controllers),
            "t_end": self.t_end,
            "output_dt": self.output_dt,
        }
        if self.dt is not None:
            out["dt"] = self.dt
        out.update(
            allow_unstable=self.allow_unstable,
            seed=self.seed,
            plant_only=list(self.plant_only),
            metrics=list(self.metrics),
            summary_metrics=list(self.summary_metrics),
            config=config_to_dict(self.config),
            roads={r.label: r.to_data() for r in self.roads},
        )
        if self.grid:
            out["grid"] = {k: list(v) for k, v in self.grid}
        if self.random:
            out["random"] = {"n": self.n, **{k: d.to_data() for k, d in self.random}}
        return out

    @cached_property
    def hash(self) -> str:
        """Hash (16 hex digits) of the resolved study: results of two studies are
        interchangeable exactly when their hashes agree."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]

    def to_toml(self) -> str:
        """``study.toml``: the resolved study; :func:`load_study` reads it back to the same
        :attr:`hash`."""
        head = (
            f"# Resolved ridelab study {self.name!r} (hash {self.hash}).\n"
            "# Written by ridelab.studies.sweep; load_study() reads it back unchanged.\n"
        )
        return head + dumps_toml(self.to_dict())

    # -- size ----------------------------------------------------------------------
    @property
    def swept_keys(self) -> tuple[str, ...]:
        """Every swept key in column order: grid keys, then random keys."""
        return tuple(k for k, _ in self.grid) + tuple(k for k, _ in self.random)

    @property
    def n_grid_points(self) -> int:
        return math.prod(len(v) for _, v in self.grid)

    @property
    def n_runs(self) -> int:
        return self.n_grid_points * self.n * len(self.roads) * len(self.controllers)

    def keep_metric(self, name: str) -> bool:
        """Whether the flattened metric ``name`` (e.g. ``rms.z``) is a column of the table."""
        return keep_metric(name, self.metrics)

    # -- conveniences: each one call of the expansion step ---------------------------
    # The flow calls ridelab.studies._expand itself; these are for users and tests. The
    # import is inside them so that the description does not depend on its expansion.
    def runs(self) -> list[Run]:
        """All runs (a list of :class:`Run`, index = run id): ``expand(study)``."""
        from ridelab.studies._expand import expand

        return expand(self)

    def iter_runs(self) -> Iterator[Run]:
        """Runs in run-id order: ``iter_runs(study)``."""
        from ridelab.studies._expand import iter_runs

        return iter_runs(self)

    def draws(self, sample: int) -> tuple[tuple[str, Any], ...]:
        """The random values of sample ``sample``: ``draws(study, sample)``."""
        from ridelab.studies._expand import draws

        return draws(self, sample)

    def inputs(self, run: Run) -> RunInputs:
        """What ``run`` hands the simulation: ``run_inputs(study, run)``."""
        from ridelab.studies._expand import run_inputs

        return run_inputs(self, run)

    def road(self, label: str) -> RoadSpec:
        """The road labelled ``label``: ``road_spec(study, label)``."""
        from ridelab.studies._expand import road_spec

        return road_spec(self, label)


def dumps_toml(doc: Mapping[str, Any]) -> str:
    """TOML text of a study dict (``tomli_w``): nested tables as ``[a.b]`` sections."""
    import tomli_w

    return tomli_w.dumps(doc)
