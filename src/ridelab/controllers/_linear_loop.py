"""The linear closed loop of a controller on a plant: ``s' = L s + Bw w + Bh hv + Bn nu``.

The car, the actuator and the controller's law, written as one linear system on ``s = [x; f;
xc; l; x_v]`` (car; hydraulic forces; a linear law's state; sampled sensors' lag states;
spool), linear except for the actuator residual ``nu`` (valve square-root law, saturation,
theta_hat drift, disturbance, plant elements), with the output maps of the applied force,
the virtual force and the sampled sensors. It is a property of the controller on a plant,
so it lives in the controllers' room: ``arc-robust`` certifies its loop with its eigenvalues
here, and the engine (:mod:`ridelab.simulation._linear`) adds to it only what its compiled
kernels need (their parameter vector, the discretisation).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ridelab.actuators import ElectroHydraulic
from ridelab.controllers._base import Controller, SampledCapable
from ridelab.controllers._capability import (
    CommandLaw,
    ForceLoopLaw,
    Law,
    LinearLaw,
    SampledLaw,
    fast_refusal,
    law_of,
)
from ridelab.controllers._laws import LawMatrices
from ridelab.errors import InvariantError, SimulationError
from ridelab.sensors import SensorSet, sensor_set
from ridelab.vehicles import Vehicle, plant_elements

__all__ = [
    "LinearLoop",
    "LoopScalars",
    "force_loops",
    "linear_loop",
    "linear_loops",
    "valve_law_cancels",
]


@dataclass(frozen=True)
class LoopScalars:
    """The scalar parameters of a force loop on its plant (the loop's estimate is
    :attr:`LinearLoop.theta_ref`).

    Attributes
    ----------
    theta1 : the plant's theta1 (N/m^5).
    A_d, kv_d, Ps_d : the design valve the law inverts: area (m^2), flow gain, supply (Pa).
    xv_max : the plant's spool travel limit (m), inf for none.
    A_p, kv_p, Ps_p : the plant's valve.
    rho : linearised valve gain ratio ``c_p c_d`` (no spool lag) or ``c_p`` (spool lag).
    c_d : linearised command gain ``1 / (A_d kv_d sqrt(Ps_d))``.
    spool_tau : spool lag (s), 0 for none.
    d_amp : disturbance amplitude (N/s).
    adaptation_gain : r of ``theta_hat' = Proj(r tau)`` (0 if not adaptive).
    theta_min, theta_max : the projection's bounds on theta_hat (N/m^5).
    robust_gain : c of ``eta_s = -c e1`` (0 if not robust).
    matched : whether the law's valve inversion is exact on the plant
        (:func:`valve_law_cancels`).
    """

    theta1: float
    A_d: float
    kv_d: float
    Ps_d: float
    xv_max: float
    A_p: float
    kv_p: float
    Ps_p: float
    rho: float
    c_d: float
    spool_tau: float
    d_amp: float
    adaptation_gain: float
    theta_min: float
    theta_max: float
    robust_gain: float
    matched: bool


@dataclass(frozen=True, eq=False)
class LinearLoop:
    """Linear closed loop on ``s = [x; f; xc; l; x_v]``: a controller's law closed with the
    plant's car and actuator, linear except for the actuator residual ``nu``.

    Blocks: car state x (2n), hydraulic forces f (m, force loops only), the state xc of a
    continuous linear law (its own, or a force loop's virtual one), sensor lag states l (a
    sampled law's lagged sensors), spool positions x_v (spool lag only). The inputs are the
    road ``w`` (m) and, for sampled laws, the held input ``hv`` (their force, or the held
    virtual force of a force loop).

    Attributes
    ----------
    L : (ns, ns) closed-loop matrix at ``theta_ref``.
    Bw : (ns, m) road input matrix.
    Bn : (ns, na) residual input matrix (na = 0 without hydraulics).
    Bh : (ns, n_h) held-input matrix (n_h = 0 without a sampled law).
    n_x, n_f, n_c, n_l, n_v : block sizes.
    theta_ref : the estimate at which a force loop is linearised (N/m^5; 0 for other kinds).
    scalars : the force loop's scalar parameters (:class:`LoopScalars`), or None.
    law : the force loop's law matrices on ``[x; f; xc]`` (None without hydraulics).
    F : (Fs, Fw, Fh) the force applied to the car ``F = Fs s + Fw w + Fh hv`` (N).
    Fa : (As, Aw, Ah) the virtual force a force loop tracks, or the law's own force.
    Y : (Ys, Yw, Yh) a sampled law's sensors before noise and bias (lagged ones read l).
    closes : the typed law the loop closes (:func:`~ridelab.controllers.law_of`).
    n_p : number of plant-element residual channels (2m with tyre contact or stops, else
        0): the last ``n_p`` columns of ``Bn``, fed ``[p_t; p_s]``
        (:class:`ridelab.vehicles.PlantElements`).
    Fq, Yq : how the applied force and a sampled law's sensors depend on those residual
        forces (m x n_p, p x n_p; None without elements).
    """

    L: np.ndarray
    Bw: np.ndarray
    Bn: np.ndarray
    n_x: int
    n_f: int
    n_v: int
    theta_ref: float
    n_c: int = 0
    n_l: int = 0
    Bh: np.ndarray | None = None
    law: LawMatrices | None = None
    F: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    Fa: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    Y: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    closes: Law | None = None
    n_p: int = 0
    Fq: np.ndarray | None = None
    Yq: np.ndarray | None = None
    scalars: LoopScalars | None = None

    @property
    def n_states(self) -> int:
        return self.n_x + self.n_f + self.n_c + self.n_l + self.n_v

    @property
    def n_read(self) -> int:
        """Rows ``[x; f; xc]`` that the force-loop law reads."""
        return self.n_x + self.n_f + self.n_c

    @property
    def v_off(self) -> int:
        return self.n_x + self.n_f + self.n_c + self.n_l

    @property
    def n_h(self) -> int:
        return 0 if self.Bh is None else self.Bh.shape[1]


def valve_law_cancels(actuator: ElectroHydraulic | None, controller: Controller) -> bool:
    """Whether the controller's inversion of the valve law (eq. 12) is exact on the plant:
    the same valve (A, kv, Ps) in design and plant, no spool lag, no travel limit. Then the
    delivered flow equals the command at every load (unsaturated) and the fast engine's
    residual is only the theta_hat drift and d; otherwise the load dependence of the square
    roots is in the residual too."""
    law = law_of(controller)
    if not isinstance(law, ForceLoopLaw) or actuator is None:
        return True
    design = law.loop.actuator
    pd_, pp = design.params, actuator.params
    # to 1e-12: kv = mu / alpha of a plant built with theta1_overrides differs from the
    # design's by one rounding for some theta1, which is the same valve
    same = all(
        math.isclose(d, p, rel_tol=1e-12)
        for d, p in ((pd_.A, pp.A), (design.kv, actuator.kv), (pd_.Ps, pp.Ps))
    )
    return same and pp.spool_tau == 0.0 and actuator.xv_limit == math.inf


def _lag_layout(
    ctrl: SampledCapable, sensors: SensorSet
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(std, bias, tau, lagged indices) of a sampled law's sensor model."""
    std, bias, tau = ctrl.noise.resolve(sensors.names)
    return std, bias, tau, np.nonzero(tau > 0)[0]


def _solve_algebraic(D: np.ndarray, DF: np.ndarray, name: str) -> np.ndarray:
    """``(I - D DF)^-1``: the loop through sensors that read the applied force."""
    M = np.eye(D.shape[0]) - D @ DF
    if np.linalg.cond(M) > 1e12:
        raise SimulationError(
            f"controller {name!r}: the loop through its force-dependent sensors "
            "(accelerations, f*) is singular (I - D DF is not invertible)"
        )
    return np.linalg.inv(M)


def linear_loop(
    plant: Vehicle, actuator: ElectroHydraulic | None, controller: Controller, theta_ref: float
) -> LinearLoop:
    """Assemble the linear closed loop of ``controller`` on the plant (``plant``, ``actuator``),
    a force loop linearised at the estimate ``theta_ref`` (N/m^5; ignored by other kinds).

    With plant elements (unilateral tyres, stops), their residual forces are appended to the
    residual channels (``n_p`` columns of ``Bn``, see :func:`_with_elements`); the linear
    part is the model in contact and off the stops.
    """
    return linear_loops(plant, actuator, controller, (theta_ref,))[0]


def linear_loops(
    plant: Vehicle,
    actuator: ElectroHydraulic | None,
    controller: Controller,
    theta_refs: Sequence[float],
) -> list[LinearLoop]:
    """:func:`linear_loop` at each estimate of ``theta_refs``, equal to it to the bit; a
    force loop is built once but for the rows the estimate enters (:func:`force_loops`),
    any other law once (the estimate does not enter it)."""
    offer = law_of(controller)
    elements = plant_elements(plant).active
    if not isinstance(offer, ForceLoopLaw):  # one loop whatever the estimate
        loop = _linear_loop(plant, actuator, offer)
        return [_with_elements(plant, loop) if elements else loop] * len(theta_refs)
    if actuator is None:
        raise InvariantError("actuator is not None")
    loops = force_loops(plant, actuator, offer, theta_refs)
    return [_with_elements(plant, loop) for loop in loops] if elements else loops


def _with_elements(plant: Vehicle, loop: LinearLoop) -> LinearLoop:
    """``loop`` with the residual columns of the plant elements ``p = [p_t; p_s]``: they act
    on the car through ``Bq``, and on whatever reads the accelerometers through ``Dq``
    (a linear law's output and state, a sampled law's lagged sensors and read-out)."""
    pe = plant_elements(plant)
    n_x, m = plant.n_states, plant.n_corners
    n_p = 2 * m
    ns = loop.n_states
    Bq = np.zeros((ns, n_p))
    Bq[:n_x] = pe.Bq
    Fq = np.zeros((m, n_p))
    Yq = None
    offer = loop.closes
    if offer is None:
        raise InvariantError("_linear_loop sets closes")
    sampled = offer.virtual if isinstance(offer, ForceLoopLaw) else offer
    if isinstance(offer, LinearLaw):
        law = offer.law
        sens = law.sensor_set(plant)
        if offer.applies_force and sens.uses_residual:
            if sens.uses_force:
                Ku_q = _solve_algebraic(law.D, sens.DF, law.name) @ law.D @ sens.Dq
            else:
                Ku_q = law.D @ sens.Dq
            Bq[:n_x] += plant.Bp @ Ku_q
            if loop.n_c:
                Bq[n_x:] = law.B @ (sens.Dq + sens.DF @ Ku_q)
            Fq = Ku_q
    elif isinstance(sampled, SampledLaw):
        sens = sensor_set(plant, sampled.law.sensors)
        _, _, tau, lagged = _lag_layout(sampled.law, sens)
        l_off = loop.n_read if isinstance(offer, ForceLoopLaw) else n_x
        for r, j in enumerate(lagged):
            Bq[l_off + r] = sens.Dq[j] / tau[j]
        Yq = sens.Dq.copy()
        Yq[lagged] = 0.0
    elif isinstance(sampled, LinearLaw) and sampled.law.sensor_set(plant).uses_residual:
        raise SimulationError(
            f"controller {offer.controller.name!r}: the fast engine cannot yet run a force "
            "loop whose linear virtual law reads accelerometers on a plant with tyre "
            "contact or stops (its tracking law would need their forces' rates); "
            "use method='scipy'"
        )
    return dataclasses.replace(loop, Bn=np.hstack([loop.Bn, Bq]), n_p=n_p, Fq=Fq, Yq=Yq)


def _linear_loop(plant: Vehicle, actuator: ElectroHydraulic | None, offer: Law) -> LinearLoop:
    """The closed loop on the linear model (see :func:`linear_loop`) of a law the estimate
    does not enter (a force loop's: :func:`force_loops`).

    Matches on the typed law the controller offers (:func:`~ridelab.controllers.law_of`):
    a linear law is closed with the car exactly; a sampled law contributes a held input.
    """
    n_x, m = plant.n_states, plant.n_corners
    Ap, Bp, Bw = plant.Ap, plant.Bp, plant.Bw
    if isinstance(offer, ForceLoopLaw):
        raise InvariantError("a force loop is built by force_loops")
    if isinstance(offer, LinearLaw):
        law = offer.law
        sens = law.sensor_set(plant)
        k = law.n_states
        if sens.uses_force and offer.applies_force:
            Minv = _solve_algebraic(law.D, sens.DF, law.name)
            Ku_x, Ku_c, Ku_w = (Minv @ law.D @ sens.Cx, Minv @ law.C, Minv @ law.D @ sens.Dw)
        else:
            Ku_x, Ku_c, Ku_w = law.D @ sens.Cx, law.C, law.D @ sens.Dw
        if not offer.applies_force:
            L, Bw_s = Ap.copy(), Bw.copy()
            Fs, Fw = np.zeros((m, n_x)), np.zeros((m, m))
        else:
            ns = n_x + k
            L = np.zeros((ns, ns))
            L[:n_x, :n_x] = Ap + Bp @ Ku_x
            Bw_s = np.zeros((ns, m))
            Bw_s[:n_x] = Bw + Bp @ Ku_w if sens.uses_road else Bw
            Fs, Fw = np.hstack([Ku_x, Ku_c]), Ku_w
            if k:
                # y = Cx x + DF F + Dw w with F = Fs s + Fw w
                Ys = np.hstack([sens.Cx, np.zeros((sens.size, k))]) + sens.DF @ Fs
                Yw = sens.Dw + sens.DF @ Fw
                L[:n_x, n_x:] = Bp @ Ku_c
                L[n_x:, :] = law.B @ Ys
                L[n_x:, n_x:] += law.A
                Bw_s[n_x:] = law.B @ Yw
        empty = np.zeros((m, 0))
        F = (Fs, Fw, empty)
        return LinearLoop(L, Bw_s, np.zeros((L.shape[0], 0)), n_x, 0, 0, 0.0, n_c=k,
                          F=F, Fa=F, closes=offer)  # fmt: skip
    if isinstance(offer, SampledLaw):
        sampled = offer.law
        sens = sensor_set(plant, sampled.sensors)
        _, _, tau, lagged = _lag_layout(sampled, sens)
        n_l = len(lagged)
        ns = n_x + n_l
        L = np.zeros((ns, ns))
        L[:n_x, :n_x] = Ap
        Bw_s = np.zeros((ns, m))
        Bw_s[:n_x] = Bw
        Bh = np.zeros((ns, m))
        Bh[:n_x] = Bp
        # lag states: tau l' = y - l with y = Cx x + DF hv + Dw w (hv is the applied force)
        for r, j in enumerate(lagged):
            L[n_x + r, :n_x] = sens.Cx[j] / tau[j]
            L[n_x + r, n_x + r] = -1.0 / tau[j]
            Bw_s[n_x + r] = sens.Dw[j] / tau[j]
            Bh[n_x + r] = sens.DF[j] / tau[j]
        Ys, Yw, Yh = _sampled_readout(sens, lagged, n_x, ns, sens.DF)
        F = (np.zeros((m, ns)), np.zeros((m, m)), np.eye(m))
        return LinearLoop(L, Bw_s, np.zeros((ns, 0)), n_x, 0, 0, 0.0, n_l=n_l, Bh=Bh,
                          F=F, Fa=F, Y=(Ys, Yw, Yh), closes=offer)  # fmt: skip
    if not isinstance(offer, CommandLaw):
        raise InvariantError("a Law is one of four types")
    raise SimulationError(fast_refusal(offer.controller) or "no fast capability")


def _sampled_readout(
    sens: SensorSet, lagged: np.ndarray, l_off: int, ns: int, DFh: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ys, Yw, Yh): what a sampled law reads before noise: the lag state where lagged,
    else the signal itself (``DFh`` maps the held input to the applied-force channel)."""
    p = sens.size
    Ys = np.zeros((p, ns))
    Ys[:, : sens.Cx.shape[1]] = sens.Cx
    Yw = sens.Dw.copy()
    Yh = DFh.copy()
    for r, j in enumerate(lagged):
        Ys[j] = 0.0
        Ys[j, l_off + r] = 1.0
        Yw[j] = 0.0
        Yh[j] = 0.0
    return Ys, Yw, Yh


def force_loops(
    plant: Vehicle, actuator: ElectroHydraulic, offer: ForceLoopLaw, theta_refs: Sequence[float]
) -> list[LinearLoop]:
    """The force loop of ``offer`` linearised at each estimate of ``theta_refs`` (N/m^5).

    It adds the hydraulics, the virtual law's state and the valve law linearised at zero
    load pressure: command ``u = c_d eta`` with ``c_d = 1 / (A_d kv_d sqrt(Ps_d))`` (design
    actuator) and flow ``eta = c_p u`` with ``c_p = A_p kv_p sqrt(Ps_p)`` (plant actuator).
    Where design and plant actuator agree and the valve is unsaturated, the true flow
    equals the command and the residual is exactly the theta_hat-drift term plus d.

    The estimate enters only through the valve law's gain ``K_ref = K0 + K1 / theta_ref``:
    the flow rows of ``L`` (the spool rows with a lag) and those rows of ``Bw`` and ``Bh``.
    Everything else is built once and shared by the loops; each loop's ``L``, ``Bw`` and
    ``Bh`` are its own, formed by the same operations as for one estimate alone, so each
    loop equals the one built at its estimate to the bit (a margin search asks for three
    estimates at every plant point)."""
    n_x, m = plant.n_states, plant.n_corners
    Ap, Bp, Bw = plant.Ap, plant.Bp, plant.Bw
    loop, virtual = offer.loop, offer.virtual
    sens = sensor_set(plant, virtual.law.sensors)
    law = loop.law_matrices(sens)
    n_c = virtual.law.n_states if isinstance(virtual, LinearLaw) else 0
    lagged = np.zeros(0, dtype=int)
    tau = np.zeros(0)
    if isinstance(virtual, SampledLaw):
        _, _, tau, lagged = _lag_layout(virtual.law, sens)
    n_l = len(lagged)
    pd_, pp = loop.actuator.params, actuator.params
    c_d = 1.0 / (pd_.A * loop.actuator.kv * math.sqrt(pd_.Ps))
    c_p = pp.A * actuator.kv * math.sqrt(pp.Ps)
    theta1 = pp.alpha
    lag = pp.spool_tau > 0.0
    n_v = m if lag else 0
    n_read = n_x + m + n_c
    ns = n_read + n_l + n_v
    K_e = None  # (K0e, K1e): the valve law's gain on the road and held inputs, if any
    if law.n_e:
        if law.K0e is None or law.K1e is None:
            raise InvariantError("set wherever n_e > 0")
        K_e = (law.K0e, law.K1e)
    L = np.zeros((ns, ns))
    L[:n_x, :n_x] = Ap
    L[:n_x, n_x : n_x + m] = Bp
    f_rows = slice(n_x, n_x + m)
    L[f_rows, :n_x] = -theta1 * pp.A**2 * plant.C2dot
    L[f_rows, f_rows] = -theta1 * pp.Ctp * np.eye(m)
    Bw_s = np.zeros((ns, m))
    Bw_s[:n_x] = Bw
    n_h = law.n_held
    Bh = np.zeros((ns, n_h)) if n_h else None
    v_rows = slice(n_read + n_l, ns)
    if lag:
        L[f_rows, v_rows] = theta1 * c_p * np.eye(m)
        L[v_rows, v_rows] = -np.eye(m) / pp.spool_tau
        rho = c_p
    else:
        rho = c_p * c_d
    Fs = np.zeros((m, ns))
    Fs[:, n_x : n_x + m] = np.eye(m)
    F = (Fs, np.zeros((m, m)), np.zeros((m, n_h)))
    Y = None
    if isinstance(virtual, LinearLaw):
        v = virtual.law
        ys = np.zeros((sens.size, ns))
        ys[:, :n_x] = sens.Cx
        ys[:, n_x : n_x + m] = sens.DF
        L[n_x + m : n_read, :] = v.B @ ys
        L[n_x + m : n_read, n_x + m : n_read] += v.A
        Bw_s[n_x + m : n_read] = v.B @ sens.Dw
        As = v.D @ ys
        As[:, n_x + m : n_read] += v.C
        Fa = (As, v.D @ sens.Dw, np.zeros((m, 0)))
    else:
        l_off = n_read
        for r, j in enumerate(lagged):
            L[l_off + r, :n_x] = sens.Cx[j] / tau[j]
            L[l_off + r, n_x : n_x + m] += sens.DF[j] / tau[j]
            L[l_off + r, l_off + r] = -1.0 / tau[j]
            Bw_s[l_off + r] = sens.Dw[j] / tau[j]
        Ys, Yw, Yh = _sampled_readout(sens, lagged, l_off, ns, np.zeros((sens.size, m)))
        Ys[:, n_x : n_x + m] = np.where(np.isin(np.arange(sens.size), lagged)[:, None], 0.0,
                                        sens.DF)  # fmt: skip
        Y = (Ys, Yw, Yh)
        Fa = (np.zeros((m, ns)), np.zeros((m, m)), np.eye(m))
    Bn = np.zeros((ns, m + n_v))
    Bn[n_x : n_x + m, :m] = np.eye(m)
    if n_v:
        Bn[n_read + n_l :, m:] = np.eye(n_v)
    scalars = LoopScalars(
        theta1=theta1, A_d=pd_.A, kv_d=loop.actuator.kv, Ps_d=pd_.Ps, xv_max=actuator.xv_limit,
        A_p=pp.A, kv_p=actuator.kv, Ps_p=pp.Ps, rho=rho, c_d=c_d, spool_tau=pp.spool_tau,
        d_amp=pp.d_amp, adaptation_gain=loop.adaptation_gain, theta_min=loop.gains.theta_min,
        theta_max=loop.gains.theta_max, robust_gain=loop.robust_gain,
        matched=valve_law_cancels(actuator, loop),
    )  # fmt: skip
    loops = []
    for theta_ref in theta_refs:
        # the rows the estimate enters, on copies of what is shared (rows apart from every
        # row written above but the flow rows' own, which these add to as before)
        K_ref = law.K0 + law.K1 / theta_ref  # eta_ref = K_ref [x; f; xc] + K_ref_e e
        K_ref_e = np.zeros((m, 0)) if K_e is None else K_e[0] + K_e[1] / theta_ref
        Ke_w = K_ref_e[:, : law.n_road]
        Ke_h = K_ref_e[:, law.n_road :]
        L_t, Bw_t = L.copy(), Bw_s.copy()
        Bh_t = None if Bh is None else Bh.copy()
        if lag:
            L_t[v_rows, :n_read] = c_d * K_ref / pp.spool_tau
            if law.n_road:
                Bw_t[v_rows] = c_d * Ke_w / pp.spool_tau
            if Bh_t is not None:
                Bh_t[v_rows] = c_d * Ke_h / pp.spool_tau
        else:
            L_t[f_rows, :n_read] += theta1 * rho * K_ref
            if law.n_road:
                Bw_t[f_rows] += theta1 * rho * Ke_w
            if Bh_t is not None:
                Bh_t[f_rows] = theta1 * rho * Ke_h
        loops.append(LinearLoop(L_t, Bw_t, Bn, n_x, m, n_v, float(theta_ref), n_c=n_c,
                                n_l=n_l, Bh=Bh_t, law=law, F=F, Fa=Fa, Y=Y, closes=offer,
                                scalars=scalars))  # fmt: skip
    return loops
