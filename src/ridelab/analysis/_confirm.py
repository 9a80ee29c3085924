"""Time-domain confirmation of a boundary: the bump run just inside and just outside it by
:func:`ridelab.simulation.simulate` (what agreement means: :class:`~ridelab.analysis.Confirmation`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ridelab.analysis._margin_loop import LoopAtPoint
from ridelab.analysis._margin_records import Confirmation

if TYPE_CHECKING:
    from ridelab.simulation import SimResult

CONFIRM_STEP = 0.02
"""Confirmation runs sit this far (in ratio) inside and outside each boundary."""

CONFIRM_T_END = 3.0
"""Length (s) of the confirmation runs on the bump."""


def _confirm(ev: LoopAtPoint, key: str, side: str, boundary: float) -> Confirmation:
    from ridelab.errors import SimulationError
    from ridelab.simulation import simulate

    toward = 1.0 if boundary < 1.0 else -1.0
    step = min(CONFIRM_STEP, 0.5 * abs(1.0 - boundary))
    inside, outside = boundary + toward * step, boundary - toward * CONFIRM_STEP
    if outside <= 0.0:
        outside = 0.5 * boundary
    notes = []

    def run(ratio: float, allow: bool) -> SimResult:
        return simulate(
            ev.design_cfg, ev.ctrl, "bump", t_end=CONFIRM_T_END,
            plant=ev.plant_config({key: ratio}), allow_unstable=allow,
        )  # fmt: skip

    try:
        res = run(inside, False)
        in_ok, in_stable = True, res.metrics["sim"]["stable"]
    except SimulationError as exc:
        in_ok, in_stable = False, None
        notes.append(f"inside: {exc}")
    try:
        run(outside, False)
        refused = False
    except SimulationError:
        refused = True
    out_stable: bool | None = None
    diverged, limits = False, ()
    try:
        res = run(outside, True)
        sim = res.metrics["sim"]
        out_stable = sim["stable"]
        limits = tuple(k for k, v in sim["limits"].items() if v["exceeded"])
    except SimulationError as exc:
        diverged = True
        notes.append(f"outside: {exc}")
    return Confirmation(side, inside, outside, in_ok, in_stable, refused, out_stable,
                        diverged, limits, "; ".join(notes))  # fmt: skip
