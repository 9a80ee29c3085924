"""The plant elements (unilateral tyres, bump/rebound stops) on the fast engine: the
sub-step counts of a step on which one is active or switches, the discretisation of every
flight pattern (:func:`flight_loop`) handed to ``run_force_loop`` (:func:`_element_args`),
and their residual forces as the kernels evaluate them (:func:`element_forces`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ridelab.errors import InvariantError
from ridelab.simulation import _kernel as K
from ridelab.simulation._linear import ClosedLoop, discretise
from ridelab.vehicles import Vehicle, plant_elements

__all__ = [
    "ELEMENT_SUBSTEPS",
    "SWITCH_SUBSTEPS",
    "element_forces",
    "flight_loop",
    "form_missing_pattern",
]

ELEMENT_SUBSTEPS = 10
"""Sub-steps into which the fast engine splits a step on which a plant element (a flying
wheel, an engaged stop) is active: its force is an explicit residual there, resolved to
1e-5 of the peak at a tenth of the default step."""

SWITCH_SUBSTEPS = 16
"""Finer sub-steps into which such a sub-step is split where an element switches over it
(lift-off, landing, a stop's contact): the kink then costs ``1 / 16^2`` of its error."""


def _element_args(plant: Vehicle, loop: ClosedLoop, h: float, *, lazy: bool = True) -> K.Elements:
    """The kernels' :class:`~ridelab.simulation._kernel.Elements` of the plant: their table,
    the deflection map, the residual offset, and the matrices of the flight patterns
    (:func:`flight_loop`) at the three step levels (``h``; ``h / ELEMENT_SUBSTEPS`` where a
    stop is engaged or an element switches; a further ``/ SWITCH_SUBSTEPS`` over a switch).

    ``lazy``: only pattern 0 (every wheel on the road) is formed here; a run that needs
    another stops before that step and :func:`form_missing_pattern` forms it (each of the
    ``2^m`` patterns costs six matrix exponentials, and most runs meet few of them). Else
    every pattern is formed (a caller that cannot stop and resume). Memoised on the loop's
    matrices: the runs of one loop share the patterns formed so far."""
    if not loop.n_p:
        return K.no_elements(loop.n_states, plant.n_corners)
    pe = plant_elements(plant)
    Bh = loop.Bh if loop.Bh is not None else np.zeros((loop.n_states, 0))
    key = b"".join([np.float64(h).tobytes(), pe.table.tobytes(), loop.L.tobytes(),
                    loop.Bw.tobytes(), loop.Bn.tobytes(), Bh.tobytes(),
                    np.int64(Bh.shape[1]).tobytes()])  # fmt: skip
    args = _ELEMENT_ARGS.get(key)
    if args is None:
        n_pat = 2**plant.n_corners if pe.tyre else 1
        d0 = discretise(loop, h)  # its shapes; pattern 0 is this loop, formed below

        def zeros(a: np.ndarray) -> np.ndarray:
            return np.zeros((3, n_pat, *a.shape))

        args = K.Elements(
            np.ascontiguousarray(pe.table), np.ascontiguousarray(plant.T), plant.n_body,
            loop.Bn.shape[1] - loop.n_p, zeros(d0.PhiT), zeros(d0.GT), zeros(d0.Gn1T),
            zeros(d0.Gn2T), zeros(d0.GhT), ELEMENT_SUBSTEPS, SWITCH_SUBSTEPS,
            np.zeros((3, n_pat), dtype=np.int64), np.zeros(1, dtype=np.int64),
        )  # fmt: skip
        _form(plant, loop, h, args, 0)
        if len(_ELEMENT_ARGS) >= 8:
            _ELEMENT_ARGS.pop(next(iter(_ELEMENT_ARGS)))
        _ELEMENT_ARGS[key] = args
    if not lazy:
        for P in range(args.have.shape[1]):
            if not args.have[0, P]:
                _form(plant, loop, h, args, P)
    # the tables are shared by every run of the loop (threads too: a pattern is formed
    # once, with the same numbers whoever forms it); the flag of a stop is the run's own
    return args._replace(miss=np.zeros(1, dtype=np.int64))


def _form(plant: Vehicle, loop: ClosedLoop, h: float, args: K.Elements, P: int) -> None:
    """Form flight pattern ``P`` of ``args`` at its three levels, in place."""
    steps = (h, h / ELEMENT_SUBSTEPS, h / (ELEMENT_SUBSTEPS * SWITCH_SUBSTEPS))
    fl = flight_loop(plant, loop, P)
    for lv, hl in enumerate(steps):
        d = discretise(fl, hl)
        args.PhiA[lv, P] = d.PhiT
        args.GA[lv, P] = d.GT
        args.Gn1A[lv, P] = d.Gn1T
        args.Gn2A[lv, P] = d.Gn2T
        args.GhA[lv, P] = d.GhT
    args.have[:, P] = 1  # after the matrices: a table never claims a pattern it lacks


def form_missing_pattern(plant: Vehicle, loop: ClosedLoop, h: float, args: K.Elements) -> None:
    """Form the flight pattern a run stopped for (``args.miss``, set by the kernel) and
    clear the flag, so that the run can go on from the step it returned."""
    P = int(args.miss[0]) - 1
    if not 0 <= P < args.have.shape[1]:
        raise InvariantError(f"the kernel stopped for flight pattern {P}, which has none")
    if not args.have[0, P]:  # another run of the loop may have formed it meanwhile
        _form(plant, loop, h, args, P)
    args.miss[0] = 0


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
