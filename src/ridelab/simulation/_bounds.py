"""The bounds a run is held to: the largest step the fast engine accepts for a closed loop
(:func:`stability_limit`), and the force past which a run of either path has diverged
(:data:`DIVERGENCE_FACTOR`, :func:`divergence_message`)."""

from __future__ import annotations

import numpy as np

from ridelab.actuators import ElectroHydraulic
from ridelab.controllers import Controller, ForceLoopLaw, law_of
from ridelab.simulation._linear import closed_loop
from ridelab.simulation._stability import Stability, eigen
from ridelab.vehicles import Vehicle

__all__ = [
    "DIVERGENCE_FACTOR",
    "divergence_message",
    "nonfinite_message",
    "stability_limit",
]

DIVERGENCE_FACTOR = 100.0
"""A run whose actuator force exceeds this many times the cylinder's limit Ps A has diverged:
the model (paper eq. 1) bounds nothing once the valve saturates, so an unstable closed loop
grows without limit instead of stopping at a physical pressure."""


def nonfinite_message(controller: Controller, plant: Vehicle, stability: Stability) -> str:
    """Why a run whose state went non-finite stopped, consistent with what the linearised
    loop says (``stability``, the prepared loop's): an unstable linearisation is named as
    the cause; a stable one is not claimed unstable, and the message names what the
    linearisation leaves out instead."""
    head = f"the {controller.name} run diverged (non-finite state)"
    if not stability.assessed:
        return f"{head}; there is no continuous linear loop to assess ({stability.reason})"
    where = f"max Re eig {stability.max_real:+.3g} 1/s"
    if not stability.stable:
        return f"{head}; the closed loop is unstable for this plant ({where})"
    if plant.params.nonlinear:
        left_out = "the plant's elements (tyre lift-off, bump and rebound stops)"
    elif law_of(controller).hydraulic:
        left_out = "the valve's nonlinearity and saturation"
    else:
        left_out = "the controller's own nonlinearity"
    return (
        f"{head} although its loop linearised on this plant is stable ({where}): the "
        f"divergence comes from what the linearisation leaves out, {left_out}"
    )


def divergence_message(
    controller: Controller, plant: Vehicle, actuator: ElectroHydraulic, peak: float
) -> str:
    """Why a run stopped: the force reached, the bound, and the linearised loop's stability."""
    limit = actuator.params.Ps * actuator.params.A
    loop = closed_loop(plant, actuator, controller, float(controller.init_state()[0]))
    growth = float(np.max(np.linalg.eigvals(loop.L).real))
    return (
        f"the {controller.name} run diverged: actuator force reached {peak:.3g} N, more than "
        f"{DIVERGENCE_FACTOR:g} x the cylinder limit Ps A = {limit:.3g} N; the closed loop "
        f"linearised at theta0 has max Re eig {growth:+.3g} 1/s"
        + (" (unstable for this plant)" if growth > 0 else "")
    )


def _loop_limit(L: np.ndarray) -> float:
    """``2 / max |lambda(L)|``, from the eigenvalues the stability check computed."""
    return 2.0 / float(np.max(np.abs(eigen(L)[0])))


def stability_limit(
    plant: Vehicle, actuator: ElectroHydraulic | None, controller: Controller
) -> float:
    """Largest step (s) the fast engine accepts for this closed loop.

    The linear part is integrated exactly, but saturation and the theta_hat drift enter as
    an explicit (ETD2RK) correction whose stiffness can reach that of the whole force loop;
    an explicit second-order stage is stable for h |lambda| < 2. The limit is therefore
    ``2 / max |lambda(L)|``. Without hydraulics (passive, ideal) the step is limited only by
    how finely the output is wanted, so the limit is infinite.

    Parameters
    ----------
    plant
        The simulated vehicle.
    actuator
        The plant's electrohydraulic actuator, or None (ideal force).
    controller
        The controller; only a force loop has a finite limit.

    Examples
    --------
    >>> from ridelab.actuators import build_actuator
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> from ridelab.vehicles import build_vehicle
    >>> cfg = load_config("sun2013")
    >>> car, act = build_vehicle(cfg), build_actuator(cfg)
    >>> round(stability_limit(car, act, make_controller("arc", cfg)), 4)     # s: 1 ms is safe
    0.002
    >>> stability_limit(car, act, make_controller("passive", cfg))
    inf
    """
    offer = law_of(controller)
    if not isinstance(offer, ForceLoopLaw):
        return np.inf
    return _loop_limit(closed_loop(plant, actuator, controller, offer.loop.gains.theta0).L)
