"""Ride comfort of one run per ISO 2631-1: weighted vertical acceleration at seat points,
weighted pitch and roll acceleration, VDV, and the comfort-reaction label.

Seat points are given in body axes with the origin at the centre of gravity, ``x`` forward
and ``y`` to the **left** (ISO 8855), in metres. The vertical displacement of the body at
``(x, y)`` is ``z + x θ − y φ`` (small angles): this is the convention of the vehicle's
corner-geometry matrix ``L``, whose row for corner i is ``[1, x_i, −y_i]`` (front-left
``[1, a, −c]``: ``x = a``, ``y = +c``). :func:`corner_positions` reads the corners back
from ``L``, so a seat "above a corner" reproduces that corner's row of ``L`` exactly.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ridelab.metrics._iso2631 import (
    SEAT_ROTATION_FACTORS,
    comfort_reaction,
    vibration_summaries,
    weight,
    weighting_error_db,
    weighting_valid_to_hz,
)

__all__ = [
    "comfort_metrics",
    "corner_positions",
    "default_seats",
    "point_acceleration",
    "point_rows",
    "sample_rate",
]

_ROTATIONS = {"theta": "pitch", "phi": "roll"}


def corner_positions(vehicle: Any) -> np.ndarray:
    """``(x, y)`` of each corner (m), shape ``(m, 2)``, read from ``vehicle.L``.

    ``x = L[:, 1]`` (forward of the CG) and ``y = −L[:, 2]`` (left positive); half and
    quarter cars have ``y = 0`` (and the quarter car ``x = 0``).

    Parameters
    ----------
    vehicle
        A :class:`~ridelab.vehicles.Vehicle` (its corner matrix ``L``, m).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> corner_positions(build_vehicle(load_config("sun2013"))).tolist()   # FL FR RL RR
    [[1.2, 0.7], [1.2, -0.8], [-1.4, 0.7], [-1.4, -0.8]]
    """
    L = np.asarray(vehicle.L, dtype=float)
    xy = np.zeros((L.shape[0], 2))
    if L.shape[1] > 1:
        xy[:, 0] = L[:, 1]
    if L.shape[1] > 2:
        xy[:, 1] = -L[:, 2]
    return xy


def default_seats(vehicle: Any) -> dict[str, tuple[float, float]]:
    """The default evaluation points: ``"cg"`` and one above each corner (names as
    ``vehicle.corner_names``), ``{name: (x, y)}`` in m.

    Parameters
    ----------
    vehicle
        A :class:`~ridelab.vehicles.Vehicle`.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> default_seats(build_vehicle(load_config("sun2013-quarter")))
    {'cg': (0.0, 0.0), 'C': (0.0, 0.0)}
    """
    seats = {"cg": (0.0, 0.0)}
    for name, (x, y) in zip(vehicle.corner_names, corner_positions(vehicle), strict=True):
        seats[name] = (float(x), float(y))
    return seats


def point_rows(vehicle: Any, points: Mapping[str, tuple[float, float]]) -> np.ndarray:
    """Rows ``[1, x, −y][:n_body]`` mapping body coordinates to the vertical motion of each
    point (shape ``(len(points), n_body)``); see the module docstring for the signs."""
    nb = vehicle.n_body
    rows = np.array([[1.0, float(x), -float(y)] for x, y in points.values()]).reshape(-1, 3)
    return rows[:, :nb]


def point_acceleration(
    result: Any, points: Mapping[str, tuple[float, float]] | None = None
) -> np.ndarray:
    """Vertical body acceleration at seat points (m/s²), shape ``(N, n_points)``:
    ``z̈ + x θ̈ − y φ̈`` for each ``(x, y)`` of ``points`` (default :func:`default_seats`).

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult` (duck-typed).
    points
        ``{name: (x, y)}`` (m, x forward, y left of the CG); default
        :func:`default_seats`.

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0,
    ...                        road_options={"start": 0.2})
    >>> point_acceleration(res).shape                            # cg + 4 corners
    (1001, 5)
    >>> a = point_acceleration(res, {"cg": (0.0, 0.0)})[:, 0]    # m/s²
    >>> bool(np.allclose(a, res.columns["z_acc"]))
    True
    """
    car = result.vehicle
    points = default_seats(car) if points is None else points
    return np.asarray(result.body_acc) @ point_rows(car, points).T


def sample_rate(t: np.ndarray) -> float:
    """Sample rate (Hz) of a uniform time grid ``t`` (s); raises if it is not uniform."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        from ridelab.errors import RidelabError

        raise RidelabError("comfort metrics need at least two samples")
    dt = np.diff(t)
    step = float(t[-1] - t[0]) / (t.size - 1)
    if not np.allclose(dt, step, rtol=1e-6, atol=1e-12 * max(1.0, abs(float(t[-1])))):
        from ridelab.errors import RidelabError

        raise RidelabError("ISO 2631-1 weighting needs a uniform time grid")
    return 1.0 / step


def _check_seats(points: Mapping[str, tuple[float, float]]) -> None:
    from ridelab.errors import RidelabError

    if not points:
        raise RidelabError("seats must name at least one point {name: (x, y)} in m")
    for name, xy in points.items():
        try:
            x, y = (float(v) for v in xy)
        except (TypeError, ValueError):
            raise RidelabError(
                f"seat {name!r} must be (x, y) in m (x forward, y left of the CG), got {xy!r}"
            ) from None
        if not (np.isfinite(x) and np.isfinite(y)):
            raise RidelabError(f"seat {name!r} position must be finite, got ({x}, {y}) m")


def comfort_metrics(
    result: Any, seats: Mapping[str, tuple[float, float]] | None = None
) -> dict[str, Any]:
    """ISO 2631-1 comfort of one run (the ``"comfort"`` key of ``metrics.json``).

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult` (duck-typed: ``t``, ``body_acc``,
        ``vehicle``).
    seats
        ``{name: (x, y)}`` evaluation points (m, x forward, y left of the CG); default
        :func:`default_seats` (the CG and above each corner).

    Returns
    -------
    dict
        ``seats``: per point ``x``, ``y`` and the
        :func:`~ridelab.metrics.vibration_summary` of its Wk-weighted vertical acceleration
        (m/s², VDV m/s^1.75) plus ``reaction``;
        ``rotation``: the same for We-weighted ``pitch``/``roll`` acceleration (rad/s²) where
        the model has them; ``a_v``: point vibration total value at the CG combining
        vertical and rotational axes with :data:`SEAT_ROTATION_FACTORS` (m/s²) and its
        ``reaction``; ``fs`` (Hz), the realised filters' largest error up to 80 Hz
        (``filter_error_db``: ``{"Wk": dB, "We": dB}``) and the frequency up to which they
        stay within ±1 dB (``filter_valid_to_hz``; 80 Hz at fs >= 500 Hz).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0,
    ...                        road_options={"start": 0.2})
    >>> c = comfort_metrics(res)
    >>> c["standard"], c["fs"], list(c["seats"])
    ('ISO 2631-1:1997', 1000.0, ['cg', 'FL', 'FR', 'RL', 'RR'])
    >>> round(c["a_v"], 2), c["a_v_reaction"]           # m/s²
    (0.46, 'a little uncomfortable')
    """
    car = result.vehicle
    seats = default_seats(car) if seats is None else dict(seats)
    _check_seats(seats)
    fs = sample_rate(result.t)
    body_acc = np.asarray(result.body_acc)
    # One filter call for all seats, one for the rotations (the costly part: ~1 ms / 10 s).
    # The CG is appended as a last column: a_v needs it whatever the seats are.
    # Signals are rows (n, N): filtering and reducing along the contiguous axis is fastest.
    rows = np.vstack([point_rows(car, seats), point_rows(car, {"cg": (0.0, 0.0)})])
    acc = rows @ body_acc.T
    weighted = weight(acc, fs, "Wk", axis=-1)
    summaries = vibration_summaries(weighted, fs)  # the seats', then the CG's
    out_seats: dict[str, Any] = {}
    for summary, (name, (x, y)) in zip(summaries, seats.items(), strict=False):
        out_seats[name] = {
            "x": float(x),
            "y": float(y),
            **summary,
            "reaction": comfort_reaction(summary["a_w"]),
        }
    rot_idx = [(k, _ROTATIONS[lab]) for k, lab in enumerate(car.body_labels) if lab in _ROTATIONS]
    rotation: dict[str, Any] = {}
    if rot_idx:
        rot_w = weight(body_acc[:, [k for k, _ in rot_idx]].T, fs, "We", axis=-1)
        for (_, name), summary in zip(rot_idx, vibration_summaries(rot_w, fs), strict=True):
            rotation[name] = summary
    # Point vibration total value at the CG (ISO 2631-1 eq. 9 with the seat-surface factors).
    cg_vertical = summaries[-1]["a_w"]
    a_v = cg_vertical**2 + sum(
        (SEAT_ROTATION_FACTORS[name] * r["a_w"]) ** 2 for name, r in rotation.items()
    )
    a_v = float(np.sqrt(a_v))
    return {
        "standard": "ISO 2631-1:1997",
        "fs": fs,
        "seats": out_seats,
        "rotation": rotation,
        "a_v": a_v,
        "a_v_reaction": comfort_reaction(a_v),
        "filter_error_db": {
            "Wk": weighting_error_db("Wk", fs),
            "We": weighting_error_db("We", fs),
        },
        "filter_valid_to_hz": {
            "Wk": weighting_valid_to_hz("Wk", fs),
            "We": weighting_valid_to_hz("We", fs),
        },
    }
