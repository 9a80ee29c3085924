"""The fast engine's dispatch: :func:`fast_plan` prepares the closed loop, its step and
the road once (a :class:`~ridelab.simulation._raw.FastStart` in a :class:`FastPlan`) and
:func:`run_plan` hands it to the runner of the typed law the controller offers
(``controllers.law_of``), never its class.

The rooms of the two integration paths, each with one job:

- ``_engine`` (here): the fast path's dispatch, and the kernels' compile time.
- ``_fast_linear``, ``_fast_force_loop``, ``_fast_sampled``: the fast runners of a
  continuous law without hydraulics, of a force loop tracking a continuous law, and of a
  sampled law (alone or as a force loop's virtual law).
- ``_batch``, ``_kernel_batch``: many fast runs of one loop structure integrated by one
  compiled call per thread (``simulate_batch``), each by the runner it would take alone.
- ``_scipy_reference``: the scipy LSODA path on the readable numpy model: ``run_scipy``,
  the driver that wires ``_scipy_rhs`` (the readable law of each capability kind and the
  state derivative), ``_scipy_events`` (where the integration restarts: kinks, samples,
  plant-element switches) and ``_scipy_sampler`` (a sampled law measured, stepped and held
  at its instants).
- ``_raw``: what the fast runners are given (``FastStart``) and what every runner returns
  (``Raw``: state histories, which ``simulation._api.assemble`` turns into a SimResult).
- ``_sampled_law``: a sampled law as both paths call it (the user-code boundary, seeded
  streams, sensor noise); ``_plant_elements``: tyres and stops on the fast engine;
  ``_bounds``: the largest fast step and the divergence bound; ``_user_road``: a user's
  road behind the user-code boundary; ``_kernel``: the compiled kernels; ``_warm``: their
  first compilation in a background process while a command does other work.

The names imported ``as`` themselves are re-exported from their homes, where
``simulation._api``, ``simulation._check``, ``envs``, ``analysis`` and the tests import
them from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridelab.actuators import ElectroHydraulic
from ridelab.controllers import (
    Controller,
    ForceLoopLaw,
    SampledCapable,
    SampledLaw,
    fast_refusal,
    law_of,
)
from ridelab.errors import InvariantError, SimulationError
from ridelab.roads import Road
from ridelab.sensors import sensor_set
from ridelab.simulation import _kernel as K
from ridelab.simulation._bounds import DIVERGENCE_FACTOR as DIVERGENCE_FACTOR
from ridelab.simulation._bounds import _loop_limit
from ridelab.simulation._bounds import divergence_message as divergence_message
from ridelab.simulation._bounds import stability_limit as stability_limit
from ridelab.simulation._fast_force_loop import RELIN_TOL as RELIN_TOL
from ridelab.simulation._fast_force_loop import fast_force_loop
from ridelab.simulation._fast_force_loop import law_record as law_record
from ridelab.simulation._fast_linear import fast_linear
from ridelab.simulation._fast_sampled import fast_sampled
from ridelab.simulation._linear import ClosedLoop, closed_loop, discretise
from ridelab.simulation._plant_elements import ELEMENT_SUBSTEPS as ELEMENT_SUBSTEPS
from ridelab.simulation._plant_elements import SWITCH_SUBSTEPS as SWITCH_SUBSTEPS
from ridelab.simulation._plant_elements import element_forces as element_forces
from ridelab.simulation._plant_elements import flight_loop as flight_loop
from ridelab.simulation._raw import FastStart
from ridelab.simulation._raw import Raw as Raw
from ridelab.simulation._sampled_law import sampled_law_of as sampled_law_of
from ridelab.simulation._sampled_law import user_reset as user_reset
from ridelab.simulation._sampled_law import user_step as user_step
from ridelab.simulation._scipy_reference import SCIPY_EVALUATIONS_PER_S as SCIPY_EVALUATIONS_PER_S
from ridelab.simulation._scipy_reference import run_scipy as run_scipy
from ridelab.simulation._user_road import UserRoad as UserRoad
from ridelab.simulation._warm import wait_for_kernels
from ridelab.vehicles import Vehicle, plant_elements

__all__ = [
    "FastPlan", "Raw", "fast_plan", "load_kernels", "run_plan", "run_scipy", "stability_limit",
]  # fmt: skip

_COMPILE_S: list[float] = []  # first-call compile/load time of the kernels, measured once


def load_kernels() -> float:
    """Load the one-run kernels from numba's cache now (on a fresh install: wait for their
    background compilation, or compile them) rather than in the first run; the seconds
    that first load took in this process (measured once: later calls return it). Call it
    before forking workers, so that each inherits them loaded.

    Examples
    --------
    >>> load_kernels() >= 0.0
    True
    """
    if not _COMPILE_S:  # a background compilation (simulation._warm) first, if one runs
        waited = wait_for_kernels()
        _COMPILE_S.append(waited + K.warm_up())
    return _COMPILE_S[0]


def _road_nodes(road: Road, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    W = np.ascontiguousarray(road.displacement(t), dtype=float)
    v = road.velocity(t)
    Wd = np.zeros((0, W.shape[1])) if v is None else np.ascontiguousarray(v, dtype=float)
    return W, Wd


def fast_plan(
    plant: Vehicle,
    actuator: ElectroHydraulic | None,
    controller: Controller,
    road: Road,
    *,
    n_out: int,
    sub: int,
    h: float,
    x0: np.ndarray,
    f0: np.ndarray,
    seed: int | None = None,
    loop: ClosedLoop | None = None,
) -> FastPlan:
    """A run for the compiled exponential integrator, prepared (a :class:`FastPlan`):
    ``n_out - 1`` output intervals of ``sub`` steps of length ``h`` (s), from the closed
    ``loop`` at the law's linearisation point (a prepared loop's; built here when None),
    its discretisation and the road at the step nodes. Raises :class:`SimulationError` if
    ``h`` exceeds :func:`stability_limit`, or if the controller offers nothing the engine
    can run as defined (:func:`ridelab.controllers.fast_refusal`). :func:`run_plan`
    integrates it alone; :func:`ridelab.simulate_batch` with others."""
    why = fast_refusal(controller)
    if why is not None:
        raise SimulationError(why)
    compile_s = load_kernels()
    n_steps = (n_out - 1) * sub
    t_nodes = np.arange(n_steps + 1) * h
    W, Wd = _road_nodes(road, t_nodes)
    t_out = t_nodes[::sub]
    offer = law_of(controller)
    valve = isinstance(offer, ForceLoopLaw)
    theta = float(offer.loop.gains.theta0) if isinstance(offer, ForceLoopLaw) else 0.0
    if loop is None:
        loop = closed_loop(plant, actuator, controller, theta)
    if valve and h > (limit := _loop_limit(loop.L)):
        raise SimulationError(
            f"integration step {h:g} s is too large for this closed loop: the fast engine "
            f"needs dt <= {limit:.3g} s (2 / fastest closed-loop rate); pass a smaller dt "
            "or output_dt"
        )
    disc = discretise(loop, h)
    s0 = np.concatenate([x0, f0 if loop.n_f else [], np.zeros(loop.n_c + loop.n_l + loop.n_v)])
    pe = plant_elements(plant)
    sampled = offer.virtual if isinstance(offer, ForceLoopLaw) else offer
    law = sampled.law if isinstance(sampled, SampledLaw) else None
    if law is not None and loop.n_l:
        # lagged sensors start settled on their initial signal
        if loop.Y is None:
            raise InvariantError("loop.Y is not None")
        sens = sensor_set(plant, law.sensors)
        F0 = f0 if valve else np.zeros(plant.n_corners)
        y0 = sens.measure(x0, F0, W[0], pe.residual(x0, W[0]) if loop.n_p else None)
        _, _, tau = law.noise.resolve(sens.names)
        s0[loop.n_read : loop.n_read + loop.n_l] = y0[tau > 0]
    start = FastStart(
        plant=plant, actuator=actuator, controller=controller, loop=loop, disc=disc, s0=s0,
        theta=theta, W=W, Wd=Wd, t_out=t_out, n_steps=n_steps, sub=sub, h=h, seed=seed,
        facts={"compile_s": compile_s}, road=road,
    )  # fmt: skip
    return FastPlan(start, law, valve)


@dataclass(frozen=True, eq=False)
class FastPlan:
    """A fast run ready to integrate: its :class:`FastStart`, the sampled law it drives
    (None: a continuous law) and whether it is a force loop (``valve``). Which runner it
    takes: :func:`run_plan`; a batch groups plans by :attr:`kind`."""

    start: FastStart
    law: SampledCapable | None
    valve: bool

    @property
    def kind(self) -> str:
        """``"sampled"``, ``"force-loop"`` or ``"linear"``: the runner of this plan."""
        if self.law is not None:
            return "sampled"
        return "force-loop" if self.valve else "linear"


def run_plan(plan: FastPlan) -> Raw:
    """Integrate ``plan`` by the runner of its kind, alone."""
    if plan.law is not None:
        return fast_sampled(plan.start, plan.law)
    if not plan.valve:
        return fast_linear(plan.start)
    return fast_force_loop(plan.start)
