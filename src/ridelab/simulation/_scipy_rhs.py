"""The scipy reference path's right-hand side: the readable numpy law of each capability
kind (:func:`scipy_law`: a sampled law's held output, a force loop tracking a linear or a
sampled virtual law, a linear law, or a bare ``command``), the layout of the state it
integrates (:class:`Layout`) and the state derivative of car, actuator, lagged sensors and
controller (:class:`ScipyRhs`), which counts its evaluations against a budget
(:class:`Tally`, :class:`Budget`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ridelab.actuators import ElectroHydraulic, disturbance
from ridelab.controllers import (
    CommandLaw,
    Controller,
    ForceLoop,
    Law,
    LinearLaw,
    SampledLaw,
    fast_refusal,
)
from ridelab.controllers._user import (
    call_user,
    is_builtin,
    real_array,
    short_repr,
    user_force,
    user_pair,
)
from ridelab.errors import ControllerError
from ridelab.roads import Road
from ridelab.sensors import SensorSet, sensor_set
from ridelab.simulation._scipy_sampler import Sampler
from ridelab.vehicles import PlantElements, Vehicle

__all__ = ["Budget", "Layout", "ScipyLaw", "ScipyRhs", "Tally", "layout", "scipy_law"]


ScipyLaw = Callable[
    [float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None],
    tuple[np.ndarray, np.ndarray, np.ndarray],
]
"""``law(t, x, f, cs, w, hv, p) -> (command, cs_dot, Fa)`` (see :func:`scipy_law`); ``p``
the plant elements' residual forces (None without elements), which accelerometers feel."""


def scipy_law(offer: Law, plant: Vehicle) -> ScipyLaw:
    """The readable numpy law the scipy path integrates for the typed law ``offer``: a
    function ``law(t, x, f, cs, w, hv, p) -> (command (m,), cs_dot, Fa (m,))`` where
    ``command`` is the force applied (ideal actuation) or the valve opening (force loops),
    ``cs`` the continuous controller state, ``hv`` the held output of a sampled law and
    ``p`` the plant elements' forces its accelerometers feel (None without elements).

    A class that overrides the law its capability compiles (``fast_refusal``) runs its own
    ``command()`` here; the paper's ARC tracks its ``Fa = H x`` as any linear virtual law
    (eqs. 8-12 through ``eta_from``)."""
    controller = offer.controller
    m = plant.n_corners
    if isinstance(offer, SampledLaw):
        return _held_law
    if isinstance(offer, CommandLaw) or fast_refusal(controller) is not None:
        return _command_law(controller, offer.hydraulic)
    if isinstance(offer, LinearLaw):
        return _linear_law(offer, offer.law.sensor_set(plant), m)
    virtual = offer.virtual
    if isinstance(virtual, LinearLaw):
        return _tracking_linear_law(offer.loop, sensor_set(plant, virtual.law.sensors))
    return _tracking_sampled_law(offer.loop, m)


def _held_law(
    t: float,
    x: np.ndarray,
    f: np.ndarray,
    cs: np.ndarray,
    w: np.ndarray,
    hv: np.ndarray,
    p: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sampled law between its samples: the held output, applied and tracked."""
    return hv, cs[:0], hv


def _tracking_linear_law(fl: ForceLoop, sens: SensorSet) -> ScipyLaw:
    """A force loop tracking a continuous linear virtual law read through ``sens``; ``cs``
    is ``[theta_hat; the virtual law's state]``."""

    def tracking_linear(
        t: float,
        x: np.ndarray,
        f: np.ndarray,
        cs: np.ndarray,
        w: np.ndarray,
        hv: np.ndarray,
        p: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ys = sens.measure(x, f, w, p)
        Fa, Fa_dot, xc_dot = fl.virtual_rate(x, f, ys, cs[1:])
        th = cs[0]
        eta, e1, phi = fl.eta_from(x, f, th, Fa, Fa_dot)
        u, _ = fl.actuator.valve_command(eta, f)
        return u, np.concatenate([[fl.theta_rate(th, e1, phi)], xc_dot]), Fa

    return tracking_linear


def _tracking_sampled_law(fl: ForceLoop, m: int) -> ScipyLaw:
    """A force loop tracking a sampled virtual law's held output (constant between samples,
    so its rate is zero); ``cs`` is ``[theta_hat]``."""

    def tracking_sampled(
        t: float,
        x: np.ndarray,
        f: np.ndarray,
        cs: np.ndarray,
        w: np.ndarray,
        hv: np.ndarray,
        p: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th = cs[0]
        eta, e1, phi = fl.eta_from(x, f, th, hv, np.zeros(m))
        u, _ = fl.actuator.valve_command(eta, f)
        return u, np.array([fl.theta_rate(th, e1, phi)]), hv

    return tracking_sampled


def _linear_law(offer: LinearLaw, sens: SensorSet, m: int) -> ScipyLaw:
    """A linear law ``u = C xc + D y`` on its sensors ``sens``; where the sensors read the
    force it applies, the algebraic loop through them is solved at every call."""
    lin, acts = offer.law, offer.applies_force
    algebraic = sens.uses_force and acts

    def linear(
        t: float,
        x: np.ndarray,
        f: np.ndarray,
        cs: np.ndarray,
        w: np.ndarray,
        hv: np.ndarray,
        p: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not acts:
            return np.zeros(m), cs[:0], np.zeros(m)
        y_no_force = x @ sens.Cx.T + w @ sens.Dw.T
        if p is not None:
            y_no_force = y_no_force + p @ sens.Dq.T
        if algebraic:  # u = C xc + D (y0 + DF u): solve the loop through the sensors
            M = np.eye(m) - lin.D @ sens.DF
            u = np.linalg.solve(M, lin.output(y_no_force, cs))
        else:
            u = lin.output(y_no_force, cs)
        y = y_no_force + u @ sens.DF.T
        return u, lin.state_rate(y, cs), u

    return linear


def _command_law(controller: Controller, hydraulic: bool) -> ScipyLaw:
    """The controller's own ``command`` (a user's through the user-code boundary, checked
    at every call); a valve law tracks its ``virtual_force``."""

    def continuous(
        t: float,
        x: np.ndarray,
        f: np.ndarray,
        cs: np.ndarray,
        w: np.ndarray,
        hv: np.ndarray,
        p: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cmd, cs_dot = command(t, x, f, cs)
        return cmd, cs_dot, controller.virtual_force(x) if hydraulic else cmd

    name, m = controller.name, controller.n_corners

    def checked(
        t: float, x: np.ndarray, f: np.ndarray, cs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """A user's command() through the user-code boundary, checked at every call."""
        call = f"command(t={t:.6g} s, x, f, state)"
        u, cs_dot = user_pair(name, call, call_user(name, call, controller.command, t, x, f, cs))
        return user_force(name, call, u, (m,)), _state_rate(name, call, cs_dot, cs.shape)

    command = controller.command if is_builtin(controller) else checked

    return continuous


def _state_rate(name: str, call: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A user ``command``'s state derivative: a finite real array of the state's shape."""
    arr = real_array(value)
    if arr is None or arr.shape != shape or not np.all(np.isfinite(arr)):
        raise ControllerError(
            f"controller {name!r}: {call} returned a state derivative {short_repr(value)}; it "
            f"must be a finite real array of the state's shape {shape}"
        )
    return arr


class Layout(NamedTuple):
    """The scipy state ``y = [x; f; x_v; l; cs]``: the car's ``n_x`` states, the ``n_f``
    hydraulic forces (``m`` with a valve, else 0), the ``n_v`` spool positions (``m`` with a
    spool lag), the ``n_l`` lagged sensor states from ``o_l`` and the controller's
    continuous state from ``o_c``."""

    n_x: int
    m: int
    valve: bool
    lag: bool
    n_f: int
    n_v: int
    n_l: int
    o_l: int
    o_c: int


def layout(n_x: int, m: int, valve: bool, lag: bool, n_l: int) -> Layout:
    """The :class:`Layout` of a car with ``n_x`` states and ``m`` corners."""
    n_f = m if valve else 0
    n_v = m if lag else 0
    o_l = n_x + n_f + n_v  # lag states, then the controller's continuous state
    return Layout(n_x, m, valve, lag, n_f, n_v, n_l, o_l, o_l + n_l)


class Budget(Exception):
    """Raised inside the scipy right-hand side when its evaluation budget is used up."""


@dataclass
class Tally:
    """The right-hand side's evaluations (against ``budget``) and how many of them saw a
    saturated valve."""

    budget: int
    evaluations: int = 0
    saturated: int = 0


class ScipyRhs:
    """``rhs(t, y) -> y'``: the car, its actuator (forces, spool lag, disturbance), the
    sampled law's lagged sensors and the controller's continuous state, from the readable
    ``law``; a sampled law's held output is read from ``sampler`` at each call. Raises
    :class:`Budget` past ``tally.budget`` evaluations."""

    def __init__(
        self,
        plant: Vehicle,
        hyd: ElectroHydraulic,
        law: ScipyLaw,
        road: Road,
        pe: PlantElements,
        lay: Layout,
        sampler: Sampler,
        tally: Tally,
    ) -> None:
        self.law, self.road, self.pe, self.lay = law, road, pe, lay
        self.sampler, self.tally, self.hyd = sampler, tally, hyd
        self.Ap, self.Bp, self.Bw, self.C2dot = plant.Ap, plant.Bp, plant.Bw, plant.C2dot
        self.d_amp = hyd.params.d_amp if lay.valve else 0.0  # read only where `valve`

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        tally, lay, pe = self.tally, self.lay, self.pe
        tally.evaluations += 1
        if tally.evaluations > tally.budget:
            raise Budget
        n_x = lay.n_x
        x = y[:n_x]
        f = y[n_x : n_x + lay.n_f] if lay.valve else np.zeros(lay.m)
        cs = y[lay.o_c :]
        w = self.road(t)
        p = pe.residual(x, w) if pe.active else None
        cmd, cs_dot, _ = self.law(t, x, f, cs, w, self.sampler.hv, p)
        force = f if lay.valve else cmd
        x_dot = self.Ap @ x + self.Bp @ force + self.Bw @ w
        if p is not None:
            x_dot = x_dot + pe.Bq @ p
        parts = [x_dot]
        if lay.valve:
            parts += self._actuator_rate(t, y, x, f, cmd)
        if lay.n_l:
            parts.append(self.sampler.lag_rate(x, force, w, p, y[lay.o_l : lay.o_c]))
        parts.append(cs_dot)
        return np.concatenate(parts)

    def _actuator_rate(
        self, t: float, y: np.ndarray, x: np.ndarray, f: np.ndarray, cmd: np.ndarray
    ) -> list[np.ndarray]:
        """``[f', x_v']``: the hydraulic forces driven by the spool opening (the command, or
        the lagged spool) and the disturbance; counts an evaluation with a saturated valve."""
        hyd, lay = self.hyd, self.lay
        d = disturbance(t, self.d_amp)
        if lay.lag:
            o_v = lay.n_x + lay.n_f
            xv = y[o_v : o_v + lay.n_v]
            xv_dot = (cmd - xv) / hyd.params.spool_tau
            opening = xv
        else:
            xv_dot = np.zeros(0)
            opening = cmd
        if np.any(hyd.flow(opening, f)[1]):
            self.tally.saturated += 1
        return [hyd.force_rate(f, opening, self.C2dot @ x, d), xv_dot]
