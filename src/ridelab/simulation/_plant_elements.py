"""The plant elements (unilateral tyres, bump/rebound stops) on the fast engine: the
sub-step counts of a step on which one is active or switches, the discretisation of every
flight pattern (:func:`flight_loop`) handed to ``run_force_loop`` (:func:`_element_args`),
and their residual forces as the kernels evaluate them (:func:`element_forces`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ridelab.simulation import _kernel as K
from ridelab.simulation._linear import ClosedLoop, discretise
from ridelab.vehicles import Vehicle, plant_elements

__all__ = ["ELEMENT_SUBSTEPS", "SWITCH_SUBSTEPS", "element_forces", "flight_loop"]

ELEMENT_SUBSTEPS = 10
"""Sub-steps into which the fast engine splits a step on which a plant element (a flying
wheel, an engaged stop) is active: its force is an explicit residual there, resolved to
1e-5 of the peak at a tenth of the default step."""

SWITCH_SUBSTEPS = 16
"""Finer sub-steps into which such a sub-step is split where an element switches over it
(lift-off, landing, a stop's contact): the kink then costs ``1 / 16^2`` of its error."""


def _element_args(plant: Vehicle, loop: ClosedLoop, h: float) -> K.Elements:
    """The kernels' :class:`~ridelab.simulation._kernel.Elements` of the plant: their table,
    the deflection map, the residual offset, and the matrices of every flight pattern
    (:func:`flight_loop`) at the three step levels (``h``; ``h / ELEMENT_SUBSTEPS`` where a
    stop is engaged or an element switches; a further ``/ SWITCH_SUBSTEPS`` over a switch)."""
    if not loop.n_p:
        return K.no_elements(loop.n_states, plant.n_corners)
    pe = plant_elements(plant)
    Bh = loop.Bh if loop.Bh is not None else np.zeros((loop.n_states, 0))
    key = b"".join([np.float64(h).tobytes(), pe.table.tobytes(), loop.L.tobytes(),
                    loop.Bw.tobytes(), loop.Bn.tobytes(), Bh.tobytes(),
                    np.int64(Bh.shape[1]).tobytes()])  # fmt: skip
    hit = _ELEMENT_ARGS.get(key)
    if hit is not None:
        return hit
    m = plant.n_corners
    n_pat = 2**m if pe.tyre else 1
    steps = (h, h / ELEMENT_SUBSTEPS, h / (ELEMENT_SUBSTEPS * SWITCH_SUBSTEPS))
    discs = [[discretise(flight_loop(plant, loop, P), hl) for P in range(n_pat)] for hl in steps]

    def stack(name: str) -> np.ndarray:
        return np.ascontiguousarray(np.array([[getattr(d, name) for d in lv] for lv in discs]))

    args = K.Elements(
        np.ascontiguousarray(pe.table), np.ascontiguousarray(plant.T), plant.n_body,
        loop.Bn.shape[1] - loop.n_p, stack("PhiT"), stack("GT"), stack("Gn1T"), stack("Gn2T"),
        stack("GhT"), ELEMENT_SUBSTEPS, SWITCH_SUBSTEPS,
    )  # fmt: skip
    if len(_ELEMENT_ARGS) >= 8:
        _ELEMENT_ARGS.pop(next(iter(_ELEMENT_ARGS)))
    _ELEMENT_ARGS[key] = args
    return args


_ELEMENT_ARGS: dict[bytes, K.Elements] = {}
"""Memo of :func:`_element_args` on the loop's matrices (a study re-runs one loop often)."""


def flight_loop(plant: Vehicle, loop: ClosedLoop, P: int) -> ClosedLoop:
    """``loop`` with the wheels of flight pattern ``P`` (bit i: wheel i flies) off the road:
    their tyre's ``k_t (y_i - w_i)``, which the tyre correction cancels in flight, moved from
    the residual into the linear part (state and road columns), so that only the constant
    ``-N0_i`` is left in the residual while they fly. ``P = 0`` is ``loop`` itself."""
    if P == 0:
        return loop
    pe = plant_elements(plant)
    L, Bw = loop.L.copy(), loop.Bw.copy()
    p_off = loop.Bn.shape[1] - loop.n_p
    kt = np.asarray(plant.params.k_t, dtype=float)
    for i in range(plant.n_corners):
        if (P >> i) & 1 and pe.tyre:
            b = loop.Bn[:, p_off + i]
            L[:, plant.n_body + i] += kt[i] * b
            Bw[:, i] -= kt[i] * b
    return dataclasses.replace(loop, L=L, Bw=Bw)


def element_forces(
    car: Vehicle, x: np.ndarray, w: np.ndarray, x_dot: np.ndarray | None = None
) -> np.ndarray:
    """The plant elements' residual forces ``[p_t; p_s]`` (N, 2m) at states ``x`` (N, 2n)
    and roads ``w`` (N, m), compiled, row by row, as the fast engine evaluates them (the
    numpy reference :meth:`ridelab.vehicles.PlantElements.residual` is held to it by a
    test); with ``x_dot``, their accelerations are added to its lower half in place."""
    pe = plant_elements(car)
    out = np.empty((x.shape[0], 2 * car.n_corners))
    n = car.n_dof
    BqA = np.ascontiguousarray(pe.Bq[n:]) if x_dot is not None else np.zeros((0, out.shape[1]))
    K.plant_residual_rows(
        np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(w, dtype=float),
        np.ascontiguousarray(pe.table), np.ascontiguousarray(car.T), car.n_body, out, BqA,
        x_dot if x_dot is not None else np.zeros((0, 0)),
    )  # fmt: skip
    return out
