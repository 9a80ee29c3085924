# This docstring is the road-file reference of the documentation (docs/api/roads.rst renders
# it as it is, after its first line), so it names only public things.
"""Measured (or previously written) road profiles read from CSV.

A profile is the ``file`` road (``ridelab simulate --road file
--road-file PATH``, ``make_road("file", car, path=PATH, ...)``). Two layouts, told apart by
the name of the first column of the header row:

* **distance-based** — first column ``x`` / ``distance`` / ``s`` (m), then one elevation
  column (m) used for both tracks, or two (left, right, in that order). The car drives along
  it at its speed ``vehicle.V``: the front axle is at ``offset`` at ``t = 0``, a rear wheel
  reads its track ``a + b`` metres behind. Half and quarter cars use the left (first)
  elevation column.
* **time-based** — first column ``t`` / ``time`` (s), then one elevation column (m) per
  wheel in the vehicle's corner order (FL FR RL RR; F R; C): wheel delays are already in the
  data, so none is applied. ``road.csv`` as written by ``ridelab road --out DIR`` is of
  this kind.

Units in a header such as ``x [m]`` or ``t (s)`` are ignored; values must be in m and s.
The file must be UTF-8 text (a UTF-8 byte-order mark is accepted); any other encoding, or a
binary file, is refused naming the first offending byte. Lines that are empty or start with
``#`` are skipped. The file is validated (a header, numbers only, finite, strictly
increasing first column, long enough for the run) and then resampled by linear
interpolation onto the road's grid of step ``dt``; it is not low-pass filtered, so waves
shorter than ``2 V dt`` in a finely sampled file alias: use a smaller ``dt`` or filter the
file first.

Physically absurd profiles are run, but warned about (``UserWarning``): an elevation of more
than 10 km (above any road on Earth: wrong units?) or a slope between consecutive samples
steeper than 1, i.e. 45 degrees (for a time-based file, the slope at the car's speed).

A distance-based file with two tracks::

    x [m], left [m], right [m]
    0.0, 0.0, 0.0
    0.5, 0.002, 0.001
    1.0, 0.004, 0.003
"""

from __future__ import annotations

import math
import re
import warnings
from functools import cached_property
from pathlib import Path

import numpy as np

from ridelab._files import read_text
from ridelab.errors import RoadError
from ridelab.roads._random import grid_breakpoints
from ridelab.roads._sampled import SampledRoad, check_grid
from ridelab.vehicles import Vehicle

__all__ = [
    "DISTANCE_COLUMNS",
    "MAX_PLAUSIBLE_ELEVATION",
    "MAX_PLAUSIBLE_SLOPE",
    "TIME_COLUMNS",
    "FileRoad",
    "read_profile_csv",
]

MAX_PLAUSIBLE_ELEVATION = 1e4
"""Largest |elevation| (m) of a road file that is not warned about (10 km)."""

MAX_PLAUSIBLE_SLOPE = 1.0
"""Steepest |slope| (rise over run, -) between two samples of a road file not warned about."""

DISTANCE_COLUMNS = ("x", "distance", "s")
"""Names of the first column of a distance-based file (m), case-insensitive."""
TIME_COLUMNS = ("t", "time")
"""Names of the first column of a time-based file (s), case-insensitive."""


def _bare(name: str) -> str:
    """Header cell without surrounding blanks, case, or a trailing ``[unit]`` / ``(unit)``."""
    return re.sub(r"\s*[\[(].*[\])]\s*$", "", name.strip()).strip().lower()


def _to_float(cell: str) -> float | None:
    try:
        return float(cell)
    except ValueError:
        return None


def read_profile_csv(path: str | Path) -> tuple[str, list[str], np.ndarray, np.ndarray]:
    """Read and validate a road CSV.

    Returns
    -------
    kind
        ``"distance"`` or ``"time"``.
    names
        Header names of the elevation columns.
    axis
        First column (m or s), shape ``(N,)``, strictly increasing.
    values
        Elevations (m), shape ``(n_columns, N)``, all finite.
    """
    path = Path(path)
    text = read_text(path, "road file", RoadError)
    lines = [
        (number, line)
        for number, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise RoadError(f"road file {str(path)!r} is empty")
    header_line, header = lines[0][0], [c.strip() for c in lines[0][1].split(",")]
    first = _bare(header[0])
    if _to_float(header[0]) is not None:
        raise RoadError(
            f"road file {str(path)!r} line {header_line}: the first row must be a header naming "
            "the columns, e.g. 'x,left,right' (m) or 't,road1,road2,road3,road4' (s, m)"
        )
    if first in DISTANCE_COLUMNS:
        kind = "distance"
    elif first in TIME_COLUMNS:
        kind = "time"
    else:
        raise RoadError(
            f"road file {str(path)!r}: the first column must be distance ('x' or 'distance', "
            f"m) or time ('t' or 'time', s), got {header[0]!r}"
        )
    if len(header) < 2:
        raise RoadError(f"road file {str(path)!r} has no elevation column after {header[0]!r}")
    body = lines[1:]
    if len(body) < 2:
        raise RoadError(f"road file {str(path)!r} needs at least 2 data rows, has {len(body)}")
    try:
        data = np.loadtxt([line for _, line in body], delimiter=",", dtype=float, ndmin=2)
        if data.shape[1] != len(header):
            raise ValueError
    except ValueError:
        # loadtxt's message names neither the file nor its line numbers: find the culprit.
        for number, line in body:
            cells = line.split(",")
            if len(cells) != len(header):
                raise RoadError(
                    f"road file {str(path)!r} line {number}: {len(cells)} values, but the header "
                    f"names {len(header)} columns"
                ) from None
            for col, cell in enumerate(cells):
                if _to_float(cell) is None:
                    raise RoadError(
                        f"road file {str(path)!r} line {number}, column {header[col]!r}: "
                        f"{cell.strip()!r} is not a number"
                    ) from None
        raise RoadError(f"road file {str(path)!r} could not be read as numbers") from None
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        row, col = bad[0]
        raise RoadError(
            f"road file {str(path)!r} line {body[row][0]}, column {header[col]!r}: "
            f"value {data[row, col]} is not finite; every value must be a finite number"
        )
    axis = data[:, 0]
    step = np.diff(axis)
    if np.any(step <= 0):
        row = int(np.argmax(step <= 0)) + 1
        what = "distance" if kind == "distance" else "time"
        raise RoadError(
            f"road file {str(path)!r} line {body[row][0]}: {what} must increase strictly, but "
            f"{header[0]} = {axis[row]:g} follows {axis[row - 1]:g} (line {body[row - 1][0]})"
        )
    return kind, header[1:], axis.copy(), np.ascontiguousarray(data[:, 1:].T)


def _warn_if_absurd(path: str, kind: str, axis: np.ndarray, values: np.ndarray, V: float) -> None:
    """Warn about elevations or slopes no road has (see the module docstring)."""
    problems = []
    peak = float(np.max(np.abs(values)))
    if peak > MAX_PLAUSIBLE_ELEVATION:
        problems.append(
            f"elevations up to {peak:.3g} m (more than {MAX_PLAUSIBLE_ELEVATION:g} m: wrong units?)"
        )
    run = np.diff(axis) * (V if kind == "time" else 1.0)
    if values.shape[1] > 1:
        slope = float(np.max(np.abs(np.diff(values, axis=1)) / run))
        if slope > MAX_PLAUSIBLE_SLOPE:
            at = f", at V = {V:g} m/s" if kind == "time" else ""
            problems.append(
                f"slopes up to {slope:.3g} between samples (steeper than "
                f"{MAX_PLAUSIBLE_SLOPE:g}, i.e. 45 degrees{at})"
            )
    if problems:
        warnings.warn(
            f"road file {path!r} is physically implausible: {'; '.join(problems)}",
            UserWarning,
            stacklevel=3,
        )


class FileRoad(SampledRoad):
    """A road profile from a CSV file (its layouts: the road-file reference of the docs).

    Parameters
    ----------
    vehicle
        The car: corner count and tracks, wheelbase delay, speed V (m/s).
    path
        The CSV file.
    t_end
        Run length (s); the file must cover it (including the rear axle's wheelbase behind
        the front, for a distance-based file).
    dt
        Grid step (s) onto which the file is resampled.
    offset
        Distance-based files: position in the file (m, in its ``x`` units) of the front axle at
        ``t = 0``. Default: the first ``x`` plus the wheelbase rounded up to a whole grid
        step, so the rear axle starts on the file's first sample.
    zero_start
        Shift each track (distance-based) or wheel (time-based) so that it reads 0 at the
        front axle's start; off by default: the file's values are used as they are.

    Examples
    --------
    >>> import tempfile, os
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013"))
    >>> f = os.path.join(tempfile.mkdtemp(), "p.csv")
    >>> _ = open(f, "w").write("x,left,right\\n0,0,0\\n100,0.1,0.2\\n")
    >>> FileRoad(car, f, t_end=2.0).displacement(np.array([1.0])).round(4).tolist()
    [[0.0226, 0.0452, 0.02, 0.04]]
    """

    name = "file"

    def __init__(
        self,
        vehicle: Vehicle,
        path: str | Path,
        *,
        t_end: float,
        dt: float = 1e-3,
        offset: float | None = None,
        zero_start: bool = False,
    ) -> None:
        t_end, dt = check_grid(t_end, dt, "file")
        V = float(vehicle.params.V)
        if not (math.isfinite(V) and V > 0):
            raise RoadError(f"file road: vehicle speed V must be > 0 m/s, got {V}")
        kind, names, axis, values = read_profile_csv(path)
        _warn_if_absurd(str(path), kind, axis, values, V)
        self.path, self.kind, self.V = str(path), kind, V
        n_after = math.ceil(t_end / dt - 1e-9) + 2  # nodes at tau >= 0, one step past t_end
        delays = np.asarray(vehicle.corner_delay, dtype=float)
        if kind == "distance":
            if len(names) not in (1, 2):
                raise RoadError(
                    f"road file {self.path!r}: a distance-based file has 1 elevation column "
                    f"(both tracks) or 2 (left, right), got {len(names)}: {', '.join(names)}"
                )
            i0 = math.ceil(float(np.max(delays)) / dt - 1e-9)
            start = axis[0] + V * i0 * dt if offset is None else float(offset)
            if not math.isfinite(start):
                raise RoadError(f"file road: offset must be a finite distance (m), got {offset}")
            first_needed, last_needed = start - V * i0 * dt, start + V * t_end
            if first_needed < axis[0] - 1e-9 * max(1.0, abs(axis[0])):
                raise RoadError(
                    f"road file {self.path!r} starts at x = {axis[0]:g} m, but with offset "
                    f"{start:g} m the rear axle starts at x = {first_needed:g} m; use an "
                    f"offset >= {axis[0] + V * i0 * dt:g} m"
                )
            if last_needed > axis[-1] + 1e-9 * max(1.0, abs(axis[-1])):
                raise RoadError(
                    f"road file {self.path!r} covers x = {axis[0]:g} … {axis[-1]:g} m, but a run "
                    f"of t_end = {t_end:g} s at V = {V:g} m/s from offset {start:g} m (rear axle "
                    f"{V * i0 * dt:g} m behind) needs x up to {last_needed:g} m "
                    f"({last_needed - first_needed:g} m of profile); use a longer file, a "
                    f"shorter t_end or a smaller offset"
                )
            x = start + V * dt * (np.arange(i0 + n_after) - i0)
            rows_used = [0] if vehicle.n_corners < 4 else list(range(len(names)))
            # Past the file's end (at most one step beyond t_end) np.interp holds the last value.
            profiles = np.stack([np.interp(x, axis, values[r]) for r in rows_used])
            if vehicle.n_corners == 4 and len(names) == 2:
                rows = np.asarray(vehicle.corner_track, dtype=np.intp)
            else:
                rows = np.zeros(vehicle.n_corners, dtype=np.intp)
            self.offset: float | None = start
        else:
            if len(names) != vehicle.n_corners:
                raise RoadError(
                    f"road file {self.path!r}: a time-based file needs one elevation column per "
                    f"wheel ({vehicle.n_corners}: {', '.join(vehicle.corner_names)}), got "
                    f"{len(names)}: {', '.join(names)}"
                )
            tol = 1e-9 * max(1.0, t_end)
            if axis[0] > tol or axis[-1] < t_end - tol:
                raise RoadError(
                    f"road file {self.path!r} covers t = {axis[0]:g} … {axis[-1]:g} s, but the run "
                    f"needs 0 … {t_end:g} s; use a longer file or a shorter t_end"
                )
            i0, delays = 0, np.zeros(vehicle.n_corners)
            tau = dt * np.arange(n_after)
            profiles = np.stack([np.interp(tau, axis, v) for v in values])
            rows = np.arange(vehicle.n_corners, dtype=np.intp)
            self.offset = None
        if zero_start:
            profiles -= profiles[:, i0 : i0 + 1]
        self.zero_start = bool(zero_start)
        super().__init__(
            vehicle.n_corners,
            profiles=profiles,
            dt=dt,
            i0=i0,
            rows=rows,
            delays=delays,
            t_end=t_end,
        )

    @cached_property
    def breakpoints(self) -> tuple[float, ...]:
        """Every time a wheel passes a grid node: the resampled profile is piecewise linear,
        so the road's slope jumps there (the scipy reference restarts at each)."""
        return grid_breakpoints(self)

    def describe(self) -> dict:
        return {
            **super().describe(),
            "path": self.path,
            "layout": self.kind,
            "offset": self.offset,
            "V": self.V,
            "zero_start": self.zero_start,
        }
