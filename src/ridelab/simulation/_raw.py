"""What the integration paths hand on: :class:`FastStart`, the prepared closed loop, grid
and road a fast runner starts from (made once by the dispatch, :func:`~ridelab.simulation.
_engine.fast_plan`), and :class:`Raw`, the state histories every runner returns on the
output grid, which ``simulation._api.assemble`` turns into a :class:`SimResult`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab.actuators import ElectroHydraulic
from ridelab.controllers import Controller
from ridelab.errors import InvariantError
from ridelab.simulation._linear import ClosedLoop, Discrete
from ridelab.vehicles import Vehicle

__all__ = ["FastStart", "Raw", "RunRows"]


@dataclass(frozen=True, eq=False)
class FastStart:
    """What every fast runner starts from: the closed loop at ``theta`` (its linearisation
        point) and its discretisation at the step ``h`` (s), the initial state ``s0`` (ns,), the
        road at every step node (``W`` (n_steps + 1, m) displacements, ``Wd`` their velocities
        or (0, m)), the output times ``t_out`` (N,) every ``sub`` steps, the run's ``seed`` and
        the run facts so far (``facts``: each runner returns a copy with its own added) and the
    ``road`` itself."""

    plant: Vehicle
    actuator: ElectroHydraulic | None
    controller: Controller
    loop: ClosedLoop
    disc: Discrete
    s0: np.ndarray
    theta: float
    W: np.ndarray
    Wd: np.ndarray
    t_out: np.ndarray
    n_steps: int
    sub: int
    h: float
    seed: int | None
    facts: dict[str, Any]
    road: Any = None
    """The run's :class:`~ridelab.roads.Road` (what a road-preview sensor reads ahead)."""


@dataclass(frozen=True, eq=False)
class RunRows:
    """Where a fast run keeps its records: the state ``out`` (N, ns), theta_hat ``out_th``
    (N,) and the valve command ``out_u`` (N, m) every output row; the kernel's ``counters``
    (int64, 3); the state ``s`` (ns,) and theta_hat ``th`` (1,) the kernel advances in place.
    A run alone allocates its own (:meth:`empty`); a batch's runs are rows of its stacks
    (:mod:`ridelab.simulation._batch`)."""

    out: np.ndarray
    out_th: np.ndarray
    out_u: np.ndarray
    counters: np.ndarray
    s: np.ndarray
    th: np.ndarray

    @classmethod
    def empty(cls, n_out: int, ns: int, m: int) -> RunRows:
        """Fresh records of one run: ``n_out`` rows, ``ns`` states, ``m`` commands."""
        return cls(np.empty((n_out, ns)), np.empty(n_out), np.empty((n_out, m)),
                   np.zeros(3, dtype=np.int64), np.empty(ns), np.empty(1))  # fmt: skip


@dataclass(frozen=True, eq=False)
class Raw:
    """State histories on the output grid: ``x`` (N, 2n), ``f`` (N, m) hydraulic forces
    (None without hydraulics), ``xv`` (N, m) spool positions (None without lag),
    ``theta_hat`` (N,) and valve commands ``u`` (N, m) (None without a force loop, or u None
    when the path leaves it to :func:`assemble`), the road at the output times (``road``,
    None when the path did not sample it there), plus run facts (``extra``). ``F`` is the
    force each path actually applied to the car and ``Fa`` the virtual force it tracked (or
    the law's own force), each computed by that path from its own law."""

    t: np.ndarray
    S: np.ndarray  # (N, ns) C-contiguous state [x; f; x_v] the views below are taken from
    x: np.ndarray
    f: np.ndarray | None
    xv: np.ndarray | None
    theta_hat: np.ndarray | None
    u: np.ndarray | None
    n_steps: int
    n_saturated: int
    extra: dict
    road: np.ndarray | None = None
    F: np.ndarray | None = None  # (N, m) force applied to the car (N)
    Fa: np.ndarray | None = None  # (N, m) virtual force (N), None: ``Fa_state`` x
    Fa_state: np.ndarray | None = None  # (m, 2n) a virtual force H x of the car state alone,
    # left to assemble (computed with the outputs: the paper's H x); see state_map
    xc: np.ndarray | None = None  # (N, k) continuous state of a linear law (own or virtual)
    held_state: np.ndarray | None = None  # (N, k) a sampled law's state, held per sample


def state_map(
    maps: tuple[np.ndarray, np.ndarray, np.ndarray] | None, n_x: int
) -> np.ndarray | None:
    """The block ``H`` (m, n_x) of an output map that reads the car state alone
    (``Fa = H x``: no other state, no road, no held input), or None."""
    if maps is None:
        return None
    Ms, Mw, Mh = maps
    if np.any(Ms[:, n_x:]) or np.any(Mw) or np.any(Mh):
        return None
    return np.ascontiguousarray(Ms[:, :n_x])


def _apply_maps(
    maps: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    S: np.ndarray,
    W: np.ndarray,
    held: np.ndarray | None,
) -> np.ndarray:
    """``Ms S + Mw W + Mh held`` row by row (an output map of :class:`ClosedLoop`)."""
    if maps is None:
        raise InvariantError("closed_loop sets F and Fa for every kind")
    Ms, Mw, Mh = maps
    out = S @ Ms.T
    if np.any(Mw):
        out += W @ Mw.T
    if held is not None and Mh.shape[1]:
        out += held @ Mh.T
    return out
