"""Write a road to disk: ``road.csv`` (time-based profile) and ``road_psd.png`` (PSD check).

Both files are written to temporary names in the target folder and moved into place with
``os.replace`` only after everything has been computed and rendered, so an error leaves
neither a half-written file nor a stale pair in which one file is new and the other old
(short of the process dying between the two renames).
"""

from __future__ import annotations

import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from ridelab._files import file_mode
from ridelab.errors import RoadError
from ridelab.roads import Road
from ridelab.roads._sampled import MAX_SAMPLES

__all__ = ["write_road"]

ROAD_CSV = "road.csv"
ROAD_PSD_PNG = "road_psd.png"
_MIN_SAMPLES = 16  # the PSD needs a few segments' worth of samples


def _front_columns(n_wheels: int) -> list[int]:
    """Wheels that see each track first: FL, FR of a full car; F of a half car; C."""
    return [0, 1] if n_wheels == 4 else [0]


def write_road(road: Road, out_dir: str | Path, *, t_end: float, dt: float) -> list[Path]:
    """Write ``road`` sampled on ``t = 0, dt, …, t_end`` to ``out_dir``.

    Files:

    ``road.csv``
        Header ``t,road1,…,roadM`` then one row per sample: time (s) and the elevation under
        each wheel (m) in the vehicle's corner order (FL FR RL RR for a full car), printed
        with 17 significant digits so that reading it back (``FileRoad``, time-based) gives
        the same numbers bit for bit.
    ``road_psd.png``
        Displacement PSD of the front wheel(s) against the ISO 8608 class bands and, for a
        random road, its target line (drawn by ``plot_road_psd`` of the reporting module
        ``road_psd``).

    Parameters
    ----------
    road
        Any road; random and file roads must have been built with a ``t_end`` that covers
        this one.
    out_dir
        Folder; created if missing.
    t_end
        Last time (s), included when it is a whole number of steps ``dt``.
    dt
        Sample step (s).

    Returns
    -------
    list of pathlib.Path
        ``[out_dir/road.csv, out_dir/road_psd.png]``.

    Raises
    ------
    RoadError
        Bad ``t_end`` / ``dt``, a road that does not cover ``t_end``, non-finite values, or
        ``out_dir`` not a folder. Nothing is written then.

    Examples
    --------
    >>> import tempfile
    >>> import ridelab
    >>> car = ridelab.build_vehicle(ridelab.load_config("sun2013"))
    >>> road = ridelab.make_road("random", car, t_end=1.0, seed=1)
    >>> paths = write_road(road, tempfile.mkdtemp(), t_end=1.0, dt=1e-3)
    >>> [p.name for p in paths]
    ['road.csv', 'road_psd.png']
    >>> paths[0].read_text().splitlines()[0]          # then t (s) and one column (m) per wheel
    't,road1,road2,road3,road4'
    """
    t_end, dt = float(t_end), float(dt)
    if not (math.isfinite(t_end) and t_end > 0):
        raise RoadError(f"write_road: t_end must be a finite time > 0 s, got {t_end}")
    if not (math.isfinite(dt) and dt > 0):
        raise RoadError(f"write_road: dt must be a finite step > 0 s, got {dt}")
    count = math.floor(t_end / dt + 1e-9) + 1
    if count < _MIN_SAMPLES:
        raise RoadError(
            f"write_road: t_end / dt = {t_end / dt:g} gives {count} samples; the PSD needs at "
            f"least {_MIN_SAMPLES}: use a longer t_end or a smaller dt"
        )
    if count > MAX_SAMPLES:
        raise RoadError(f"write_road: {count:.3g} samples exceed the limit of {MAX_SAMPLES:.0e}")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise RoadError(f"write_road: {str(out_dir)!r} exists and is not a folder")

    t = np.arange(count) * dt
    w = np.asarray(road.displacement(t), dtype=float)
    if w.shape != (count, road.n_wheels):
        raise RoadError(
            f"road {road.name!r} returned shape {w.shape}, expected {(count, road.n_wheels)}"
        )
    if not np.all(np.isfinite(w)):
        raise RoadError(f"road {road.name!r} gave non-finite elevations; nothing was written")

    buf = io.StringIO()
    header = ",".join(["t", *(f"road{i + 1}" for i in range(road.n_wheels))])
    np.savetxt(buf, np.column_stack([t, w]), fmt="%.17g", delimiter=",", header=header, comments="")
    csv_text = buf.getvalue()

    from ridelab.reporting.road_psd import plot_road_psd

    cols = _front_columns(road.n_wheels)
    names = {4: ("FL", "FR", "RL", "RR"), 2: ("F", "R"), 1: ("C",)}.get(road.n_wheels)
    labels = [names[c] if names else f"road{c + 1}" for c in cols]

    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    targets = [out_dir / ROAD_CSV, out_dir / ROAD_PSD_PNG]
    temps: list[Path] = []
    try:
        fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=".road.csv.", suffix=".tmp")
        temps.append(Path(tmp))
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(csv_text)
        fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=".road_psd.png.", suffix=".tmp")
        os.close(fd)
        temps.append(Path(tmp))
        plot_road_psd(
            t,
            w[:, cols],
            temps[1],
            V=getattr(road, "V", None),
            labels=labels,
            G0=getattr(road, "G0", None),
            title=f"{road.name} road: displacement PSD",
        )
        mode = file_mode()  # mkstemp makes 0600 files; give the usual permissions
        for tmp_path, target in zip(temps, targets, strict=True):
            os.chmod(tmp_path, mode)
            os.replace(tmp_path, target)
    except BaseException:
        for tmp_path in temps:
            tmp_path.unlink(missing_ok=True)
        if created:
            out_dir.rmdir()  # it is empty again: leave no trace of the failed write
        raise
    return targets
