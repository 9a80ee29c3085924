"""Compiled stepping of N cars through the engine's own force-loop kernel
(``simulation._kernel.run_force_loop``): the batched core of ``envs._engine_batch``.

One call advances every active car one control period in parallel (numba ``prange``): the
action is clipped and scaled, ``run_force_loop`` takes the delay's steps under the previous
command and the rest under the new one (with the car's plant elements, their flight
patterns' matrices stacked per car), then :func:`finish_car` scores the period, observes
and sets the flags. A car the kernel cannot finish alone -- its theta_hat drifted past the
re-linearisation tolerance (its loop must be re-formed in scipy), or a wheel left the road
in a flight pattern not formed yet -- is left where it stopped (``stop``, ``stage``);
``envs._engine_batch`` forms what it needs and takes it on from there with the same
:func:`advance_car` and :func:`finish_car`, so either way a car's period is the same
arithmetic.

The records are module-level namedtuples (numba types them field by field and its cache
finds them by name); a leading axis is the car.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, prange

from ridelab.envs import _kernel as EK
from ridelab.simulation._kernel import (
    Elements,
    Law,
    Outputs,
    Road,
    Step,
    plant_residual,
    run_force_loop,
)
from ridelab.simulation._kernel import renamed as _renamed

__all__ = [
    "EngCars", "EngCtl", "EngLaw", "EngMats", "advance_car", "apply_action", "finish_car",
    "observe_car", "step_engine_car", "step_engine_cars",
]  # fmt: skip

EngCars = namedtuple(
    "EngCars",
    [
        "S", "TH", "K", "W", "Wd", "hv", "hv_old", "prev", "rate", "Z", "terms", "aw2_sum",
        "samples", "noise", "obs", "out", "out_th", "out_u", "counters", "stop", "stage",
    ],
)  # fmt: skip
EngCars.__doc__ = """The cars' episode state: the loop states ``S``, theta_hat ``TH`` (n, 1), the
physics step reached ``K``; the road ``W`` at the nodes and its slopes ``Wd`` (zero rows:
linear between nodes); the command held now ``hv``, the one before ``hv_old`` (acting during
the delay), that one scaled ``prev``, the period's squared action change ``rate``; the Wk
filter ``Z``; the period's reward ``terms``; the episode's ``aw2_sum`` and ``samples``; the
measurement ``noise`` of the period's end; ``obs`` (float32); per car the period's outputs
``out`` (n_sub + 1 rows of the state), ``out_th``, ``out_u``, ``counters``; and where the
kernel left a car it could not finish, ``stop`` (the step, -1: finished) and ``stage``
(0: in the delay, 1: after it)."""

EngMats = namedtuple(
    "EngMats",
    ["h", "PhiT", "GT", "Gn1T", "Gn2T", "GhT", "KT", "KET", "prm", "YsT", "YwT", "YhT", "YqT",
     "f_max", "PE", "n_pe", "TT", "PhiA", "GA", "Gn1A", "Gn2A", "GhA", "have", "miss", "acc_q"],
)  # fmt: skip
EngMats.__doc__ = """Each car's loop: its :class:`~ridelab.simulation._kernel.Step` matrices at
the integration step ``h``, its force law's ``KT``, ``KET``, ``prm``
(:class:`~ridelab.simulation._kernel.Law`), its sensors' read-out maps (transposed; ``YqT``
of the plant elements' forces), ``f_max`` the force beyond which it has diverged (N; inf
with ideal actuators); its plant elements as :class:`~ridelab.simulation._kernel.Elements`
reads them: the table ``PE`` (its first ``n_pe`` rows: 0 on a linear car), the deflection
map ``TT``, the flight patterns' matrices ``PhiA`` ... ``GhA`` with the flags ``have`` of
those formed and ``miss`` (set by the kernel to 1 + the pattern it stopped for); and
``acc_q``, the CG acceleration's row on the elements' forces."""

EngLaw = namedtuple(
    "EngLaw", ["m", "n_read", "n_road", "f_off", "v_off", "relin_tol", "nb", "p_off", "n1", "n2"]
)
EngLaw.__doc__ = """The fields of :class:`~ridelab.simulation._kernel.Law` and
:class:`~ridelab.simulation._kernel.Elements` the cars share."""

EngCtl = namedtuple(
    "EngCtl",
    ["n_sub", "n_steps", "d_steps", "q", "limit", "weights", "stop_on_travel", "preview",
     "inv_scale", "valve"],
)  # fmt: skip
EngCtl.__doc__ = """The control period (``n_sub`` physics steps of ``n_steps``, the command
applied ``d_steps`` late, scaled by ``limit`` N), each physics step integrated as ``q``
steps (``mats.h`` each; the road ``W`` at their nodes), the reward's ``weights``,
``stop_on_travel``, the road ``preview`` steps, ``inv_scale`` (float32; empty: raw
observations), ``valve``: the forces are hydraulic states (else the held command is the
force)."""


@njit(cache=True, nogil=True)
def _elements(c: int, mats: EngMats, law: EngLaw) -> Elements:
    """Car ``c``'s :class:`~ridelab.simulation._kernel.Elements`, views of the stacked ones."""
    npe = mats.n_pe[c]
    return Elements(mats.PE[c, :npe], mats.TT[c], law.nb, law.p_off, mats.PhiA[c], mats.GA[c],
                    mats.Gn1A[c], mats.Gn2A[c], mats.GhA[c], law.n1, law.n2, mats.have[c],
                    mats.miss[c])  # fmt: skip


@njit(cache=True, nogil=True)
def observe_car(c: int, cars: EngCars, mats: EngMats, law: EngLaw, ctl: EngCtl) -> None:
    """Car ``c``'s observation at its step ``K[c]``: the sensors (the plant elements' forces
    included, which accelerometers feel), its noise, the road preview; float32, scaled."""
    s, hv, k = cars.S[c], cars.hv[c], cars.K[c]
    q = ctl.q
    W = cars.W[c]
    YsT, YwT, YhT, YqT = mats.YsT[c], mats.YwT[c], mats.YhT[c], mats.YqT[c]
    p = YsT.shape[1]
    m = W.shape[1]
    obs = cars.obs[c]
    n_nodes = W.shape[0]
    extra = np.zeros(p)
    npe = mats.n_pe[c]
    if npe > 0:  # what the sensors read of the elements' forces (their whole correction)
        pq = np.zeros(2 * npe)
        plant_residual(s, W, k * q, mats.PE[c, :npe], mats.TT[c], law.nb, pq, 0, 0)
        for j in range(2 * npe):
            for i in range(p):
                extra[i] += YqT[j, i] * pq[j]
    for i in range(p):
        y = 0.0
        for r in range(YsT.shape[0]):
            sr = s[r]
            if sr != 0.0:
                y += YsT[r, i] * sr
        for r in range(m):
            y += YwT[r, i] * W[k * q, r]
        for r in range(m):
            y += YhT[r, i] * hv[r]
        y += extra[i]
        y += cars.noise[c, i]
        obs[i] = np.float32(y)
    j = p
    for r in range(m):  # corner by corner, as ridelab.sensors.RoadPreview orders them
        for d in ctl.preview:
            obs[j] = np.float32(W[min((k + d) * q, n_nodes - 1), r])
            j += 1
    if ctl.inv_scale.shape[0] > 0:
        for i in range(obs.shape[0]):
            obs[i] = obs[i] * ctl.inv_scale[i]


@njit(cache=True, nogil=True)
def _forces(c: int, cars: EngCars, law: EngLaw, ctl: EngCtl) -> np.ndarray:
    """The actuator forces at the period's samples (n_sub + 1, m): the hydraulic states of
    ``out[c]``, or the commands held (the previous one over the delay; at the episode's
    end the last step's, as ``simulate``'s last output row)."""
    n_sub, d = ctl.n_sub, ctl.d_steps
    m = cars.hv.shape[1]
    out = cars.out[c]
    F = np.empty((n_sub + 1, m))
    for r in range(n_sub + 1):
        for i in range(m):
            if ctl.valve:
                F[r, i] = out[r, law.f_off + i]
            elif r < d or (r == n_sub and d >= n_sub):
                F[r, i] = cars.hv_old[c, i]
            else:
                F[r, i] = cars.hv[c, i]
    return F


@njit(cache=True, nogil=True)
def finish_car(
    c: int, cars: EngCars, mats: EngMats, law: EngLaw, rows: EK.TermRows, ctl: EngCtl,
    res: EK.Outcome,
) -> None:  # fmt: skip
    """Car ``c`` after its period's physics steps (in ``out[c]``): the reward terms (the
    plant elements' forces on the body added to the CG acceleration at each sample), the
    episode's account, the step reached, the observation, the reward and the flags, into
    ``res``."""
    n_sub = ctl.n_sub
    k0 = cars.K[c]
    final = k0 + n_sub >= ctl.n_steps
    n_rows = n_sub + (1 if final else 0)
    out = cars.out[c]
    m = cars.hv.shape[1]
    q = ctl.q
    W = cars.W[c, k0 * q : (k0 + n_sub) * q + 1 : q]  # at the physics samples
    F = _forces(c, cars, law, ctl)
    terms = cars.terms[c]
    for j in range(terms.shape[0]):
        terms[j] = 0.0
    terms[EK.T_FINITE] = 1.0
    Z = cars.Z[c]
    acc_row, T, tyre, W0 = rows.acc_row[c], rows.T[c], rows.tyre[c], rows.W0[c]
    inv_W0, inv_y, uni = 1.0 / W0, 1.0 / rows.y_max[c], rows.unilateral[c] != 0.0
    npe = mats.n_pe[c]
    PE, acc_q = mats.PE[c, :npe], mats.acc_q[c]
    pq = np.zeros(2 * npe)
    for r in range(n_rows):  # the rows taken out of the records once (EK.sample_terms)
        a_el = 0.0
        if npe > 0:  # the stops' forces on the body (the elements' whole correction)
            plant_residual(out[r], W, r, PE, mats.TT[c], law.nb, pq, 0, 0)
            for j in range(2 * npe):
                a_el += acc_q[j] * pq[j]
        EK.sample_terms(out[r], F[r], W[r], acc_row, T, tyre, W0, inv_W0, inv_y, uni, rows.sos, Z,
                  terms, a_el)  # fmt: skip
    for j in (EK.T_AW2, EK.T_TRAVEL2, EK.T_TYRE2, EK.T_POWER):
        terms[j] /= n_rows
    for r in range(out.shape[1]):
        if not np.isfinite(out[n_rows - 1, r]):
            terms[EK.T_FINITE] = 0.0
    cars.aw2_sum[c] += terms[EK.T_AW2] * n_rows
    cars.samples[c] += n_rows
    cars.K[c] = k0 + n_sub
    observe_car(c, cars, mats, law, ctl)
    terms[EK.T_RATE] = cars.rate[c]
    res.rewards[c] = EK.reward(terms, ctl.weights)
    s = cars.S[c]
    finite = terms[EK.T_FINITE] > 0.5
    for r in range(s.shape[0]):
        if not np.isfinite(s[r]):
            finite = False
    over = ctl.stop_on_travel and terms[EK.T_TRAVEL_MAX] > 1.0
    diverged = False
    if ctl.valve:  # a force beyond DIVERGENCE_FACTOR Ps A: the loop has run away
        for i in range(m):
            if abs(s[law.f_off + i]) > mats.f_max[c]:
                diverged = True
    term = (not finite) or over or diverged
    res.terminated[c] = term
    res.truncated[c] = (not term) and cars.K[c] >= ctl.n_steps


@njit(cache=True, nogil=True)
def apply_action(c: int, cars: EngCars, ctl: EngCtl, action: np.ndarray) -> None:
    """Car ``c``'s new command: the action clipped to [-1, 1] times the limit; the previous
    one kept for the delay; the squared change of the scaled action, averaged over the
    corners."""
    m = cars.hv.shape[1]
    rate = 0.0
    for i in range(m):
        a = min(max(action[i], -1.0), 1.0)
        cars.hv_old[c, i] = cars.hv[c, i]
        cars.prev[c, i] = cars.hv[c, i] / ctl.limit
        cars.hv[c, i] = a * ctl.limit
        rate += (a - cars.prev[c, i]) ** 2
    cars.rate[c] = rate / m


@njit(cache=True, nogil=True)
def advance_car(
    c: int, cars: EngCars, mats: EngMats, law: EngLaw, ctl: EngCtl, k: int, stage: int
) -> int:
    """Car ``c``'s integration steps of the period (``q`` a physics step) from step ``k``
    (of the period's) in ``stage`` (0: the delay, under ``hv_old``; 1: under ``hv``),
    through ``run_force_loop`` with its loop's matrices, recording the state at the physics
    samples. Returns -1 when the period is done, else the step at which the kernel stopped
    (``stage[c]`` tells which): theta_hat drifted, or a flight pattern is missing."""
    q = ctl.q
    n_in = ctl.n_sub * q
    a = cars.K[c] * q  # the period's first node
    t0 = a * mats.h
    step = Step(mats.h, mats.PhiT[c], mats.GT[c], mats.Gn1T[c], mats.Gn2T[c], mats.GhT[c])
    rec = Law(law.m, law.n_read, mats.KT[c], mats.KET[c], law.n_road, mats.prm[c], law.f_off,
              law.v_off, law.relin_tol)  # fmt: skip
    Wd = cars.Wd[c]
    road = Road(cars.W[c, a : a + n_in + 1],
                Wd[a : a + n_in + 1] if Wd.shape[0] > 0 else Wd)  # fmt: skip
    outs = Outputs(q, cars.out[c], cars.out_th[c], cars.out_u[c], cars.counters[c])
    el = _elements(c, mats, law)
    for st in range(stage, 2):
        stop = ctl.d_steps * q if st == 0 else n_in
        held = cars.hv_old[c] if st == 0 else cars.hv[c]
        if k < stop:
            k = run_force_loop(cars.S[c], cars.TH[c], k, stop, n_in, t0, step, road, rec, el,
                               outs, held)  # fmt: skip
            if k < stop:
                cars.stop[c] = k
                cars.stage[c] = st
                return k
    cars.stop[c] = -1
    return -1


def step_engine_cars(
    cars: EngCars, mats: EngMats, law: EngLaw, rows: EK.TermRows, ctl: EngCtl,
    active: np.ndarray, actions: np.ndarray, res: EK.Outcome,
) -> None:  # fmt: skip
    """Every car with ``active[c]``: its new command, its period and :func:`finish_car`, in
    parallel over the cars. A car left unfinished (theta_hat drifted, or a flight pattern
    not formed yet) has ``stop[c] >= 0``; an inactive car gets reward 0 and no flags."""
    n = cars.S.shape[0]
    # arrays taken out of their records before the parallel loop (see envs._kernel.step_cars:
    # written through the record inside it, numba's parfor lowering lost the rewards)
    rewards, terminated, truncated, stops = res.rewards, res.terminated, res.truncated, cars.stop
    for i_car in prange(n):
        c: int = np.int64(i_car)  # type: ignore[assignment]  # an integer to numba (see _kernel)
        if not active[c]:
            rewards[c] = 0.0
            terminated[c] = False
            truncated[c] = False
            stops[c] = -1
            continue
        apply_action(c, cars, ctl, actions[c])
        cars.stage[c] = 0
        out = cars.out[c]
        for r in range(out.shape[1]):
            out[0, r] = cars.S[c, r]
        for j in range(3):
            cars.counters[c, j] = 0
        if advance_car(c, cars, mats, law, ctl, 0, 0) < 0:
            finish_car(c, cars, mats, law, rows, ctl, res)


step_engine_car = njit(cache=True, nogil=True)(_renamed(step_engine_cars, "step_engine_car"))
""":func:`step_engine_cars` without threads (one car: no launch cost)."""
step_engine_cars = njit(cache=True, nogil=True, parallel=True)(step_engine_cars)
