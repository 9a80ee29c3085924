"""The two integration paths: the compiled exponential integrator ("fast") and the scipy
LSODA reference ("scipy"). Both return raw state histories on the output grid; turning them
into a :class:`SimResult` is shared (:func:`assemble`), so the paths differ only in how they
integrate."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from ridelab.actuators import ElectroHydraulic, disturbance
from ridelab.controllers import (
    Controller,
    ForceLoopCapable,
    LawMatrices,
    LinearController,
    LinearLawCapable,
    SampledCapable,
    controller_kind,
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
from ridelab.errors import ControllerError, InvariantError, RoadError, SimulationError
from ridelab.roads import Road
from ridelab.sensors import SensorSet, sensor_set
from ridelab.simulation import _kernel as K
from ridelab.simulation._linear import ClosedLoop, Discrete, closed_loop, discretise
from ridelab.vehicles import Vehicle, plant_elements

__all__ = ["Raw", "run_fast", "run_scipy", "stability_limit"]

DIVERGENCE_FACTOR = 100.0
"""A run whose actuator force exceeds this many times the cylinder's limit Ps A has diverged:
the model (paper eq. 1) bounds nothing once the valve saturates, so an unstable closed loop
grows without limit instead of stopping at a physical pressure."""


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


SCIPY_EVALUATIONS_PER_S = 20_000
"""Right-hand-side evaluations per simulated second (at least 100 000) after which the scipy
path gives up: a 5 s bump run needs 3 000-16 000 at rtol 1e-10; an unstable or chattering
loop needs millions."""


SCIPY_EVALUATIONS_PER_RESTART = 100
"""Evaluations added to the scipy path's budget per restart (LSODA restarts cost ~40)."""


class _Budget(Exception):
    """Raised inside the scipy right-hand side when its evaluation budget is used up."""


ELEMENT_SUBSTEPS = 10
"""Sub-steps into which the fast engine splits a step on which a plant element (a flying
wheel, an engaged stop) is active: its force is an explicit residual there, resolved to
1e-5 of the peak at a tenth of the default step."""

SWITCH_SUBSTEPS = 16
"""Finer sub-steps into which such a sub-step is split where an element switches over it
(lift-off, landing, a stop's contact): the kink then costs ``1 / 16^2`` of its error."""

RELIN_TOL = 1e-2
"""Relative drift of theta_hat from the linearisation point after which the fast engine
re-forms its matrices. The drift term is integrated explicitly (ETD2); at 1 % its stiffness
is ~1 % of the force loop's, far inside the explicit limit at the default step."""

_COMPILE_S: list[float] = []  # first-call compile/load time of the kernels, measured once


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
    Fa: np.ndarray | None = None  # (N, m) virtual force (N), None: the paper's H x
    xc: np.ndarray | None = None  # (N, k) continuous state of a linear law (own or virtual)
    held_state: np.ndarray | None = None  # (N, k) a sampled law's state, held per sample


def compile_seconds() -> float:
    """Seconds the first compile (or numba cache load) of the kernels took in this process."""
    if not _COMPILE_S:
        _COMPILE_S.append(K.warm_up())
    return _COMPILE_S[0]


_LIMIT_CACHE: dict[bytes, float] = {}


def _loop_limit(L: np.ndarray) -> float:
    key = L.tobytes()
    if key not in _LIMIT_CACHE:
        if len(_LIMIT_CACHE) >= 64:
            _LIMIT_CACHE.pop(next(iter(_LIMIT_CACHE)))
        _LIMIT_CACHE[key] = 2.0 / float(np.max(np.abs(np.linalg.eigvals(L))))
    return _LIMIT_CACHE[key]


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
    if controller_kind(controller) != "force_loop":
        return np.inf
    loop = cast(ForceLoopCapable, controller).force_loop()
    return _loop_limit(closed_loop(plant, actuator, controller, loop.gains.theta0).L)


def _road_nodes(road: Road, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    W = np.ascontiguousarray(road.displacement(t), dtype=float)
    v = road.velocity(t)
    Wd = np.zeros((0, W.shape[1])) if v is None else np.ascontiguousarray(v, dtype=float)
    return W, Wd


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


def sampled_law_of(controller: Controller) -> SampledCapable | None:
    """The sampled law of a controller (itself, or a force loop's virtual law), or None."""
    kind = controller_kind(controller)
    if kind == "sampled":
        return cast(SampledCapable, controller)
    if kind == "force_loop":
        v = cast(ForceLoopCapable, controller).force_loop().virtual
        if controller_kind(v) == "sampled":
            return cast(SampledCapable, v)
    return None


def _rngs(seed: int | None) -> tuple[np.random.Generator, np.random.Generator]:
    """(controller stream, sensor-noise stream) of a run, both from ``seed``."""
    children = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(children[0]), np.random.default_rng(children[1])


class _PyStep:
    """Adapts ``step(t, y, state) -> (u, state)`` to the in-place form of the driver; the
    first ``record.size`` entries of the state (its ``state_names``) are copied to
    ``record`` for the output."""

    def __init__(self, ctrl: SampledCapable, state: np.ndarray, record: np.ndarray) -> None:
        self.ctrl, self.state, self.record = ctrl, state, record

    def __call__(self, t: float, y: np.ndarray, _st: np.ndarray, u: np.ndarray) -> None:
        new_u, self.state = user_step(self.ctrl, t, y.copy(), self.state, u.shape)
        if self.record.size:
            self.record[:] = user_record(self.ctrl, t, self.state, self.record.size)
        u[:] = new_u


def user_step(
    law: SampledCapable, t: float, y: np.ndarray, state: Any, shape: tuple[int, ...]
) -> tuple[np.ndarray, Any]:
    """``law.step(t, y, state)`` through the user-code boundary: any failure, or a result
    that is not ``(finite real force of shape, state)``, is one ControllerError."""
    name = getattr(law, "name", type(law).__name__)
    call = f"step(t={t:.6g} s, y, state)"
    if is_builtin(law):
        out = law.step(t, y, state)
    else:
        out = call_user(name, call, law.step, t, y, state)
    u, new_state = user_pair(name, call, out)
    return user_force(name, call, u, shape), new_state


def user_record(law: SampledCapable, t: float, state: Any, n: int) -> np.ndarray:
    """The first ``n`` entries of a sampled law's state (its ``state_names`` columns)."""
    name = getattr(law, "name", type(law).__name__)
    arr = real_array(state)
    flat = arr.reshape(-1) if arr is not None else np.zeros(0)
    if flat.size < n:
        raise ControllerError(
            f"controller {name!r}: step(t={t:.6g} s, y, state) returned a state that is not "
            f"an array of at least {n} real numbers (its state_names need them), got "
            f"{type(state).__name__}"
        )
    return flat[:n]


def _state_array(law: SampledCapable, state: Any) -> np.ndarray:
    """A compiled law's initial state from ``reset``: a real float vector."""
    arr = real_array(state)
    if arr is None:
        raise ControllerError(
            f"controller {law.name!r}: reset(rng) returned {type(state).__name__} "
            f"{short_repr(state)}; a compiled law's state must be an array of real numbers"
        )
    return arr.reshape(-1)


def _check_compiled_step(law: SampledCapable, fn: Any, state: np.ndarray, p: int, m: int) -> None:
    """Compile and call ``compiled_step`` once, on copies, with the driver's argument types
    (float, y (p,), state, u (m,)), so a function that is not numba-compiled or has another
    signature is one ControllerError here, not a numba TypingError from inside the driver."""
    sig = "compiled_step(t: float, y: float64[:], state: float64[:], u: float64[:]) -> None"
    if not hasattr(fn, "py_func") or not callable(getattr(fn, "compile", None)):
        raise ControllerError(
            f"controller {law.name!r}: compiled_step must be a numba @njit function with "
            f"the signature {sig}, got {type(fn).__name__} {getattr(fn, '__name__', '')!r}"
        )
    try:
        fn(0.0, np.zeros(p), state.copy(), np.zeros(m))
    except Exception as exc:
        first = " ".join(str(exc).split())[:200]
        raise ControllerError(
            f"controller {law.name!r}: compiled_step does not run as {sig}: "
            f"{type(exc).__name__}: {first}"
        ) from exc


def user_reset(law: SampledCapable, rng: np.random.Generator) -> Any:
    """``law.reset(rng)`` through the user-code boundary."""
    if is_builtin(law):
        return law.reset(rng)
    return call_user(getattr(law, "name", type(law).__name__), "reset(rng)", law.reset, rng)


def sample_noise(
    law: SampledCapable, sensors: SensorSet, n_samples: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(std, bias, standard-normal draws (n_samples, p)) of a sampled law's sensors."""
    std, bias, _ = law.noise.resolve(sensors.names)
    draws = (
        rng.standard_normal((n_samples, sensors.size))
        if np.any(std > 0)
        else np.zeros((n_samples, sensors.size))
    )
    return std, bias, draws


def run_fast(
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
) -> Raw:
    """Integrate with the compiled exponential integrator: ``n_out - 1`` output intervals of
    ``sub`` steps of length ``h`` (s). Raises :class:`SimulationError` if ``h`` exceeds
    :func:`stability_limit`, or if the controller offers nothing the engine can run as
    defined (:func:`ridelab.controllers.fast_refusal`)."""
    why = fast_refusal(controller)
    if why is not None:
        raise SimulationError(why)
    compile_s = compile_seconds()
    n_steps = (n_out - 1) * sub
    t_nodes = np.arange(n_steps + 1) * h
    W, Wd = _road_nodes(road, t_nodes)
    t_out = t_nodes[::sub]
    valve = controller_kind(controller) == "force_loop"
    theta = float(cast(ForceLoopCapable, controller).force_loop().gains.theta0) if valve else 0.0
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
    law = sampled_law_of(controller)
    if law is not None and loop.n_l:
        # lagged sensors start settled on their initial signal
        if loop.Y is None:
            raise InvariantError("loop.Y is not None")
        sens = sensor_set(plant, law.sensors)
        F0 = f0 if valve else np.zeros(plant.n_corners)
        y0 = sens.measure(x0, F0, W[0], pe.residual(x0, W[0]) if loop.n_p else None)
        _, _, tau = law.noise.resolve(sens.names)
        s0[loop.n_read : loop.n_read + loop.n_l] = y0[tau > 0]
    out = np.empty((n_out, loop.n_states))
    facts: dict[str, Any] = {"compile_s": compile_s}
    if law is not None:
        return _run_sampled(plant, controller, law, loop, disc, s0, theta, W, Wd, t_out,
                            n_steps, sub, h, seed, facts, actuator)  # fmt: skip
    if not valve:
        Wo = W[::sub]
        if loop.n_p:
            counters = np.zeros(3, dtype=np.int64)
            prm = np.zeros(K.N_PRM)
            prm[[K.P_TH_REF, K.P_TH_MIN, K.P_TH_MAX]] = 1.0
            out[0] = s0
            e = np.zeros((0, 0))
            K.run_force_loop(
                s0.copy(), np.ones(1), 0, n_steps, sub, 0.0, h, disc.PhiT, disc.GT, disc.Gn1T,
                disc.Gn2T, W, Wd, 0, 0, e, prm, np.inf, out, np.empty(n_out),
                np.zeros((n_out, 0)), counters, loop.n_x, loop.n_x, e, 0, disc.GhT,
                np.zeros(0), n_steps, *_element_args(plant, loop, h),
            )  # fmt: skip
            facts["n_element_steps"] = int(counters[1])
            facts["n_switch_steps"] = int(counters[2])
        else:
            K.run_lti(s0, n_steps, sub, h, disc.PhiT, disc.GT, W, Wd, out)
        F = _apply_maps(loop.F, out, Wo, None)
        if loop.n_p and loop.Fq is not None and np.any(loop.Fq):
            F = F + element_forces(plant, out[:, : loop.n_x], Wo) @ loop.Fq.T
        xc = out[:, loop.n_x : loop.n_x + loop.n_c]
        return Raw(t_out, out, out[:, : loop.n_x], None, None, None, None, n_steps, 0, facts,
                   Wo, F=F, Fa=F, xc=xc)  # fmt: skip
    out_th = np.empty(n_out)
    out_u = np.empty((n_out, loop.n_f))
    out[0], out_th[0] = s0, theta
    s, th = s0.copy(), np.array([theta])
    counters = np.zeros(3, dtype=np.int64)
    k, n_relin = 0, 0
    while True:
        law_m = loop.law
        if law_m is None or loop.prm is None:
            raise InvariantError("a force loop's ClosedLoop has both")
        KT, KET = _law_arrays(law_m)
        k = K.run_force_loop(
            s, th, k, n_steps, sub, 0.0, h, disc.PhiT, disc.GT, disc.Gn1T, disc.Gn2T, W, Wd,
            loop.n_f, loop.n_read, KT, loop.prm, RELIN_TOL, out, out_th, out_u,
            counters, loop.n_x, loop.v_off, KET, law_m.n_road, disc.GhT, np.zeros(0), n_steps,
            *_element_args(plant, loop, h),
        )  # fmt: skip
        if k >= n_steps:
            break
        # theta_hat drifted: re-form L about the new estimate and go on from step k
        loop = closed_loop(plant, actuator, controller, float(th[0]))
        disc = discretise(loop, h)
        n_relin += 1
    nx, m = loop.n_x, loop.n_f
    xv = out[:, loop.v_off :] if loop.n_v else None
    facts["n_relinearised"] = n_relin
    if loop.n_p:
        facts["n_element_steps"] = int(counters[1])
        facts["n_switch_steps"] = int(counters[2])
    Wo = W[::sub]
    static_h = cast(ForceLoopCapable, controller).force_loop().H is not None
    Fa = None if static_h else _apply_maps(loop.Fa, out, Wo, None)
    return Raw(
        t_out, out, out[:, :nx], out[:, nx : nx + m], xv, out_th, out_u, n_steps,
        int(counters[0]), facts, Wo, F=out[:, nx : nx + m], Fa=Fa,
        xc=out[:, nx + m : loop.n_read],
    )  # fmt: skip


def _element_args(plant: Vehicle, loop: ClosedLoop, h: float) -> K.ElementArgs:
    """The trailing arguments of ``run_force_loop`` for the plant's elements: their table,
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

    args: K.ElementArgs = (
        np.ascontiguousarray(pe.table), np.ascontiguousarray(plant.T), plant.n_body,
        loop.Bn.shape[1] - loop.n_p, stack("PhiT"), stack("GT"), stack("Gn1T"), stack("Gn2T"),
        stack("GhT"), ELEMENT_SUBSTEPS, SWITCH_SUBSTEPS,
    )  # fmt: skip
    if len(_ELEMENT_ARGS) >= 8:
        _ELEMENT_ARGS.pop(next(iter(_ELEMENT_ARGS)))
    _ELEMENT_ARGS[key] = args
    return args


_ELEMENT_ARGS: dict[bytes, K.ElementArgs] = {}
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


def _law_arrays(law: LawMatrices | None) -> tuple[np.ndarray, np.ndarray]:
    """``KT = [K0; K1; E1]^T`` and ``KET`` (the exogenous inputs' rows) as the kernel reads."""
    if law is None:
        raise InvariantError("a force loop's ClosedLoop carries its law")
    KT = np.ascontiguousarray(np.vstack([law.K0, law.K1, law.E1]).T)
    m3 = KT.shape[1]
    if law.n_e:
        if law.K0e is None or law.K1e is None or law.E1e is None:
            raise InvariantError(
                "law.K0e is not None and law.K1e is not None and law.E1e is not None"
            )
        KET = np.ascontiguousarray(np.vstack([law.K0e, law.K1e, law.E1e]).T)
    else:
        KET = np.zeros((0, m3))
    return KT, KET


def _event_steps(what: str, value: float, h: float) -> int:
    n = value / h
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise SimulationError(
            f"the {what} ({value:g} s) must be a whole number of steps of {h:g} s"
        )
    return round(n)


def _run_sampled(
    plant: Vehicle,
    controller: Controller,
    law: SampledCapable,
    loop: ClosedLoop,
    disc: Discrete,
    s0: np.ndarray,
    theta: float,
    W: np.ndarray,
    Wd: np.ndarray,
    t_out: np.ndarray,
    n_steps: int,
    sub: int,
    h: float,
    seed: int | None,
    facts: dict[str, Any],
    actuator: ElectroHydraulic | None,
) -> Raw:
    """A sampled law (alone, or as the virtual force of a force loop) on the fast engine."""
    valve = loop.kind == "force_loop"
    sens = sensor_set(plant, law.sensors)
    sps = _event_steps("sample period", law.period, h)
    d_steps = _event_steps("computation delay", law.delay, h)
    n_samples = n_steps // sps + 1
    ctrl_rng, noise_rng = _rngs(seed)
    std, bias, noise = sample_noise(law, sens, n_samples, noise_rng)
    state0 = user_reset(law, ctrl_rng)
    compiled = type(law).compiled_step
    n_rec = len(law.state_names)
    step_fn: Callable[..., None]
    if compiled is not None:
        st = _state_array(law, state0)
        _check_compiled_step(law, compiled, st, sens.size, plant.n_corners)
        step_fn, driver = compiled, K.drive_sampled
    else:
        st = np.zeros(n_rec)
        step_fn, driver = _PyStep(law, state0, st), K.drive_sampled_py
    if n_rec > st.size:
        raise SimulationError(
            f"{law.name} declares {n_rec} state_names but its state has {st.size} entries"
        )
    m = plant.n_corners
    n_out = len(t_out)
    out = np.empty((n_out, loop.n_states))
    out[0] = s0
    out_h = np.zeros((n_out, m))
    out_st = np.zeros((n_out, st.size))
    out_th = np.full(n_out, theta)
    out_u = np.zeros((n_out, m))
    s, th = s0.copy(), np.array([theta])
    hv, pending = np.zeros(m), np.zeros(m)
    y, ucmd = np.zeros(sens.size), np.zeros(m)
    ist = np.array([0, 0, -1, 0], dtype=np.int64)
    counters = np.zeros(3, dtype=np.int64)
    if loop.Y is None:
        raise InvariantError("a sampled law's ClosedLoop carries its sensor read-out")
    Ys, Yw, Yh = loop.Y
    YsT, YwT, YhT = (np.ascontiguousarray(M.T) for M in (Ys, Yw, Yh))
    uses_fl = valve or loop.n_p > 0  # plant elements need run_force_loop's residual
    YqT = (
        np.ascontiguousarray(loop.Yq.T)
        if loop.Yq is not None and np.any(loop.Yq)
        else np.zeros((0, sens.size))
    )
    n_relin = 0
    m3 = 3 * m
    while True:
        if valve:
            if loop.law is None or loop.prm is None:
                raise InvariantError("loop.law is not None and loop.prm is not None")
            KT, KET = _law_arrays(loop.law)
            n_road = loop.law.n_road
            prm = loop.prm
        elif loop.n_p:  # no hydraulics: run_force_loop with m = 0 for the elements
            KT, KET, n_road, prm = np.zeros((0, 0)), np.zeros((0, 0)), 0, np.zeros(K.N_PRM)
            prm[[K.P_TH_REF, K.P_TH_MIN, K.P_TH_MAX]] = 1.0
            th[0] = 1.0
        else:
            KT, KET, n_road, prm = np.zeros((0, m3)), np.zeros((0, m3)), 0, np.zeros(K.N_PRM)
        k = driver(
            step_fn, st, ist, s, th, n_steps, sub, sps, d_steps, 0.0, h, disc.PhiT, disc.GT,
            disc.GhT, disc.Gn1T, disc.Gn2T, W, Wd, YsT, YwT, YhT, bias, std, noise, hv,
            pending, y, ucmd, out, out_h, out_st, uses_fl, m if valve else 0,
            loop.n_read if valve else 0, KT, prm, RELIN_TOL, out_th,
            out_u if valve else np.zeros((n_out, 0)), counters, loop.n_x, loop.v_off, KET,
            n_road, *_element_args(plant, loop, h), YqT, np.zeros(2 * m),
        )  # fmt: skip
        if k < 0:
            raise ControllerError(
                f"controller {law.name!r}: compiled_step(t={(-k - 1) * h:.6g} s, y, state, u) "
                f"wrote non-finite forces {short_repr(ucmd)}; the force must be finite (N)"
            )
        if k >= n_steps:
            break
        loop = closed_loop(plant, actuator, controller, float(th[0]))
        disc = discretise(loop, h)
        n_relin += 1
    facts.update(n_samples=int(ist[3]), compiled_step=compiled is not None)
    if loop.n_p:
        facts["n_element_steps"] = int(counters[1])
        facts["n_switch_steps"] = int(counters[2])
    Wo = W[::sub]
    nx = loop.n_x
    if valve:
        facts["n_relinearised"] = n_relin
        xv = out[:, loop.v_off :] if loop.n_v else None
        f = out[:, nx : nx + m]
        return Raw(t_out, out, out[:, :nx], f, xv, out_th, out_u, n_steps, int(counters[0]),
                   facts, Wo, F=f, Fa=out_h.copy(), held_state=out_st[:, :n_rec])  # fmt: skip
    return Raw(t_out, out, out[:, :nx], None, None, None, None, n_steps, 0, facts, Wo,
               F=out_h.copy(), Fa=out_h.copy(), held_state=out_st[:, :n_rec])  # fmt: skip


ScipyLaw = Callable[
    [float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None],
    tuple[np.ndarray, np.ndarray, np.ndarray],
]
"""``law(t, x, f, cs, w, hv, p) -> (command, cs_dot, Fa)`` (see :func:`_scipy_law`); ``p``
the plant elements' residual forces (None without elements), which accelerometers feel."""


def _scipy_law(controller: Controller, plant: Vehicle) -> ScipyLaw:
    """The readable numpy law the scipy path integrates: a function
    ``law(t, x, f, cs, w, hv, p) -> (command (m,), cs_dot, Fa (m,))`` where ``command`` is
    the force applied (ideal actuation) or the valve opening (force loops), ``cs`` the
    continuous controller state, ``hv`` the held output of a sampled law and ``p`` the plant
    elements' forces its accelerometers feel (None without elements)."""
    kind = controller_kind(controller)
    m = plant.n_corners
    if kind == "sampled":

        def sampled(
            t: float,
            x: np.ndarray,
            f: np.ndarray,
            cs: np.ndarray,
            w: np.ndarray,
            hv: np.ndarray,
            p: np.ndarray | None,
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return hv, cs[:0], hv

        return sampled
    if kind == "force_loop" and fast_refusal(controller) is None:
        fl = cast(ForceLoopCapable, controller).force_loop()
        vkind = controller_kind(fl.virtual)
        if fl.H is not None:
            pass  # the paper's law: command() below, as it always was
        elif vkind == "linear":
            sens = sensor_set(plant, cast(LinearController, fl.virtual).sensors)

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
        else:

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
    if kind == "linear" and fast_refusal(controller) is None:
        lin = cast(LinearLawCapable, controller).linear_law()
        sens = lin.sensor_set(plant)
        algebraic = sens.uses_force and controller.actuation == "force"

        def linear(
            t: float,
            x: np.ndarray,
            f: np.ndarray,
            cs: np.ndarray,
            w: np.ndarray,
            hv: np.ndarray,
            p: np.ndarray | None,
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            if controller.actuation == "none":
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
        return cmd, cs_dot, controller.virtual_force(x) if controller.actuation == "valve" else cmd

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


def _solve_segment(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    ta: float,
    tb: float,
    y: np.ndarray,
    t_eval: np.ndarray,
    rtol: float,
    atol: np.ndarray,
    diverged: Callable[[float, np.ndarray], float],
    switching: Callable[[float, np.ndarray], np.ndarray] | None,
) -> Any:
    """LSODA over ``[ta, tb]``; with plant elements (``switching`` the functions whose zeros
    are their switches), stopped at every switch and restarted there, so that no step
    straddles a kink of the tyre or stop forces. Returns a solve_ivp-like result over all of
    ``t_eval`` (``status`` 1 only for the divergence event)."""
    from types import SimpleNamespace

    from scipy.integrate import solve_ivp

    if switching is None:
        return solve_ivp(
            rhs, (ta, tb), y, method="LSODA", t_eval=t_eval, rtol=rtol, atol=atol, events=diverged
        )
    memo: dict[str, Any] = {"key": None, "g": None}

    def g_all(t: float, y_: np.ndarray) -> np.ndarray:
        key = (t, y_.tobytes())
        if memo["key"] != key:
            memo["key"], memo["g"] = key, switching(t, y_)
        return cast(np.ndarray, memo["g"])

    n_g = len(switching(ta, y))
    Y = np.empty((len(y), len(t_eval)))
    t_cur, y_cur, nfev = ta, y, 0
    masked: dict[int, float] = {}
    while True:

        def make(
            j: int, start: float, after: dict[int, float]
        ) -> Callable[[float, np.ndarray], float]:
            def event(t: float, y_: np.ndarray) -> float:
                if j in after and t <= start:
                    return after[j]  # the switch just located: its sign after the kink
                return float(g_all(t, y_)[j])

            event.terminal = True  # type: ignore[attr-defined]  # the flag solve_ivp reads
            return event

        todo = np.nonzero(t_eval >= t_cur)[0]
        sol = solve_ivp(
            rhs, (t_cur, tb), y_cur, method="LSODA", t_eval=t_eval[todo], rtol=rtol, atol=atol,
            events=[diverged, *(make(j, t_cur, masked) for j in range(n_g))],
        )  # fmt: skip
        nfev += sol.nfev
        got = np.asarray(sol.y, dtype=float).reshape(len(y), -1)
        Y[:, todo[: got.shape[1]]] = got
        if sol.status != 1 or len(sol.t_events[0]):
            sol.t, sol.y, sol.nfev = t_eval, Y, nfev
            return sol
        t_cur = min(float(te[0]) for te in sol.t_events[1:] if len(te))
        j_hit = [
            j for j in range(n_g) if len(sol.t_events[1 + j]) and sol.t_events[1 + j][0] == t_cur
        ]
        y_cur = sol.y_events[1 + j_hit[0]][0]
        if t_cur >= tb:
            break
        # the sign of each switching function just before and after the kink, from short
        # Euler probes: every function that changes sign here (several may at once, e.g. a
        # stop's penetration and its clamp) starts the next segment on its new side
        delta = 1e-9 * max(1.0, abs(t_cur))
        slope = rhs(t_cur, y_cur)
        g_before = np.sign(switching(t_cur - delta, y_cur - delta * slope))
        g_after = np.sign(switching(t_cur + delta, y_cur + delta * slope))
        masked = {
            j: float(g_after[j] or 1.0)
            for j in range(n_g)
            if j in j_hit or g_after[j] != g_before[j]
        }
    sol_end = SimpleNamespace(t=t_eval, y=Y, status=0, success=True, nfev=nfev, message="")
    Y[:, t_eval >= t_cur] = y_cur[:, None]
    return sol_end


def run_scipy(
    plant: Vehicle,
    actuator: ElectroHydraulic | None,
    controller: Controller,
    road: Road,
    *,
    t_out: np.ndarray,
    x0: np.ndarray,
    f0: np.ndarray,
    rtol: float = 1e-9,
    seed: int | None = None,
) -> Raw:
    """Reference path: ``scipy.integrate.solve_ivp`` (LSODA) on the readable numpy model.

    The right-hand side uses the controllers' and actuator's numpy methods (not the compiled
    kernels or the closed-loop matrices), so agreement with the fast path checks both the
    integrator and the compiled laws. Integration restarts at every road breakpoint,
    disturbance switch and, for sampled laws, every sample and actuation instant, so that no
    step straddles a kink. A controller whose class overrides the law its fast capability
    compiles runs its own ``command`` here (the fast path refuses it).
    """
    n_x, m = plant.n_states, plant.n_corners
    valve = controller.actuation == "valve"
    if valve:
        if actuator is None:
            raise InvariantError("setup_loop gives a valve controller the plant's hydraulics")
    # read only where `valve`
    hyd = cast(ElectroHydraulic, actuator)
    lag = valve and hyd.params.spool_tau > 0.0
    n_f = m if valve else 0
    n_v = m if lag else 0
    law = _scipy_law(controller, plant)
    sampled = sampled_law_of(controller)
    if controller_kind(controller) == "sampled" and fast_refusal(controller) is None:
        sampled = cast(SampledCapable, controller)
    c0 = np.zeros(0) if controller_kind(controller) == "sampled" else controller.init_state()
    # a sampled law's sensors, lag and noise
    sens: SensorSet | None
    if sampled is not None:
        sens = sensor_set(plant, sampled.sensors)
        std, bias, tau = sampled.noise.resolve(sens.names)
        lagged = np.nonzero(tau > 0)[0]
    else:
        sens, lagged = None, np.zeros(0, dtype=int)
    n_l = len(lagged)
    Ap, Bp, Bw, C2dot = plant.Ap, plant.Bp, plant.Bw, plant.C2dot
    pe = plant_elements(plant)
    nl = pe.active
    d_amp = hyd.params.d_amp if valve else 0.0
    counts = {"saturated": 0, "evaluations": 0}
    budget = max(100_000, int(SCIPY_EVALUATIONS_PER_S * float(t_out[-1])))
    held = {"hv": np.zeros(m)}
    o_l = n_x + n_f + n_v  # lag states, then the controller's continuous state
    o_c = o_l + n_l

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        counts["evaluations"] += 1
        if counts["evaluations"] > budget:
            raise _Budget
        x = y[:n_x]
        f = y[n_x : n_x + n_f] if valve else np.zeros(m)
        cs = y[o_c:]
        w = road(t)
        p = pe.residual(x, w) if nl else None
        cmd, cs_dot, _ = law(t, x, f, cs, w, held["hv"], p)
        force = f if valve else cmd
        x_dot = Ap @ x + Bp @ force + Bw @ w
        if p is not None:
            x_dot = x_dot + pe.Bq @ p
        parts = [x_dot]
        if valve:
            d = disturbance(t, d_amp)
            if lag:
                xv = y[n_x + n_f : n_x + n_f + n_v]
                xv_dot = (cmd - xv) / hyd.params.spool_tau
                opening = xv
            else:
                xv_dot = np.zeros(0)
                opening = cmd
            if np.any(hyd.flow(opening, f)[1]):
                counts["saturated"] += 1
            parts += [hyd.force_rate(f, opening, C2dot @ x, d), xv_dot]
        if n_l:
            if sens is None:
                raise InvariantError("lagged sensors are a sampled law's")
            y_true = sens.measure(x, force, w, p)
            parts.append((y_true[lagged] - y[o_l:o_c]) / tau[lagged])
        parts.append(cs_dot)
        return np.concatenate(parts)

    f_bound = DIVERGENCE_FACTOR * hyd.params.Ps * hyd.params.A if valve else np.inf

    def diverged(t: float, y: np.ndarray) -> float:
        """Zero when a force leaves the divergence bound: stops LSODA before it grinds."""
        return f_bound - np.max(np.abs(y[n_x : n_x + n_f])) if valve else 1.0

    diverged.terminal = True  # type: ignore[attr-defined]  # the flag solve_ivp reads

    y0 = np.concatenate([x0, f0[:n_f], np.zeros(n_v), np.zeros(n_l), c0])
    if n_l:
        if sens is None:
            raise InvariantError("sens is not None")
        F0 = f0 if valve else np.zeros(m)
        w0 = road(0.0)
        y0[o_l:o_c] = sens.measure(x0, F0, w0, pe.residual(x0, w0) if nl else None)[lagged]
    scale = np.concatenate(
        [
            np.full(plant.n_dof, 1e-2),
            np.full(plant.n_dof, 1e-1),
            np.full(n_f, 1e2),
            np.full(n_v, 1e-5),
            np.full(n_l, 1e-2),
            np.abs(c0) + 1.0,
        ]
    )
    t_end = float(t_out[-1])
    cuts = {0.0, t_end, *(b for b in road.breakpoints if 0.0 < b < t_end)}
    if valve and d_amp > 0:
        cuts |= {k + 0.5 for k in range(int(t_end + 1)) if k + 0.5 < t_end}
    samples: dict[float, int] = {}
    applies: set[float] = set()
    if sampled is not None:
        if sens is None:
            raise InvariantError("sens is not None")
        T, delay = sampled.period, sampled.delay
        n_samp = int(np.floor(t_end / T * (1 + 1e-12))) + 1
        ctrl_rng, noise_rng = _rngs(seed)
        std, bias, noise = sample_noise(sampled, sens, n_samp, noise_rng)
        c_state = user_reset(sampled, ctrl_rng)
        for n in range(n_samp):
            tn = round(n * T, 12)
            if tn < t_end:
                samples[tn] = n
                if delay > 0 and tn + delay < t_end:
                    applies.add(round(tn + delay, 12))
        cuts |= set(samples) | applies
    edges = sorted(cuts)
    # every restart costs LSODA a fresh start-up (~40 evaluations on this model): a road
    # with a kink at every grid node needs that much more than a smooth one
    budget += SCIPY_EVALUATIONS_PER_RESTART * (len(edges) - 1)
    ys = np.empty((len(t_out), len(y0)))
    hv_out = np.zeros((len(t_out), m))
    n_rec = len(sampled.state_names) if sampled is not None else 0
    st_out = np.zeros((len(t_out), n_rec))
    y, n_fev = y0, 0
    pending = None
    for ta, tb in itertools.pairwise(edges):
        if round(ta, 12) in applies and pending is not None:
            held["hv"], pending = pending, None
        if sampled is not None and round(ta, 12) in samples:
            if sens is None:
                raise InvariantError("sens is not None")
            n = samples[round(ta, 12)]
            x = y[:n_x]
            F = y[n_x : n_x + m] if valve else held["hv"]
            w_a = road(ta)
            meas = sens.measure(x, F, w_a, pe.residual(x, w_a) if nl else None)
            if n_l:
                meas[lagged] = y[o_l:o_c]
            meas = meas + bias + std * noise[n]
            u_new, c_state = user_step(sampled, ta, meas, c_state, (m,))
            if sampled.delay > 0:
                pending = u_new
            else:
                held["hv"] = u_new
        sel = (t_out >= ta) & ((t_out < tb) | (tb == t_end))
        t_eval = np.unique(np.concatenate([t_out[sel], [tb]]))
        try:
            sol = _solve_segment(
                rhs, ta, tb, y, t_eval, rtol, rtol * scale, diverged,
                (lambda t, y_: pe.switching(y_[:n_x], road(t))) if nl else None,
            )  # fmt: skip
        except _Budget:
            raise SimulationError(
                f"the scipy reference gave up at t = {ta:g}..{tb:g} s after {budget} "
                f"right-hand-side evaluations over {len(edges) - 1} integration segments: "
                f"{counts['saturated']} evaluations saw a saturated valve; the loop chatters "
                "or is too stiff for LSODA here (method='fast' integrates it exactly)"
            ) from None
        if sol.status == 1:  # the divergence event fired
            peak = float(np.max(np.abs(sol.y_events[0][-1][n_x : n_x + n_f])))
            raise SimulationError(divergence_message(controller, plant, hyd, peak))
        if not sol.success:
            raise SimulationError(f"scipy reference failed on [{ta}, {tb}] s: {sol.message}")
        ys[sel] = sol.y.T[np.searchsorted(t_eval, t_out[sel])]
        hv_out[sel] = held["hv"]
        if n_rec:
            st_out[sel] = user_record(cast(SampledCapable, sampled), ta, c_state, n_rec)
        y, n_fev = sol.y[:, -1], n_fev + sol.nfev
    # what the law applied at the output instants, from the readable law itself
    x_o = ys[:, :n_x]
    f_o = ys[:, n_x : n_x + n_f] if valve else np.zeros((len(t_out), m))
    w_o = road.displacement(t_out)
    cmds, Fas = [], []
    for j in range(len(t_out)):
        p_j = pe.residual(x_o[j], w_o[j]) if nl else None
        cmd, _, fa = law(t_out[j], x_o[j], f_o[j], ys[j, o_c:], w_o[j], hv_out[j], p_j)
        cmds.append(cmd)
        Fas.append(fa)
    cmd_o, Fa_o = np.array(cmds).reshape(-1, m), np.array(Fas).reshape(-1, m)
    if valve:
        F_o = f_o
    elif controller.actuation == "none":
        F_o = np.zeros((len(t_out), m))
    else:
        F_o = cmd_o
    th = controller.theta_hat(ys[:, o_c:]) if valve else None
    states = np.ascontiguousarray(ys[:, :o_l])
    extra = {"rtol": rtol, "n_fev": n_fev}
    if sampled is not None:
        extra["n_samples"] = len(samples)
    static_h = (
        valve
        and fast_refusal(controller) is None
        and cast(ForceLoopCapable, controller).force_loop().H is not None
    )
    kind = controller_kind(controller)
    xc = None
    if fast_refusal(controller) is None and kind in ("linear", "force_loop"):
        xc = ys[:, o_c + 1 :] if kind == "force_loop" else ys[:, o_c:]
    return Raw(
        t_out,
        states,
        ys[:, :n_x],
        f_o if valve else None,
        ys[:, n_x + n_f : n_x + n_f + n_v] if lag else None,
        th,
        cmd_o if valve else None,
        n_fev,
        counts["saturated"],
        extra,
        w_o,
        F=F_o,
        Fa=None if static_h or (valve and kind == "continuous") else Fa_o,
        xc=xc,
        held_state=st_out if sampled is not None else None,
    )


class UserRoad(Road):
    """A user's :class:`Road` behind the user-code boundary: ``displacement`` and
    ``velocity`` are called through :func:`~ridelab.controllers._user.call_user` and their
    results checked (finite real arrays of shape ``(len(t), n_wheels)``), so a road that
    raises or returns NaN, complex numbers or the wrong shape is one RoadError naming it,
    not a traceback from numpy or numba, nor a run called unstable."""

    def __init__(self, road: Road) -> None:
        super().__init__(road.n_wheels)
        self.inner = road
        self.name = getattr(road, "name", "road")
        self.label = self.name if self.name != Road.name else type(road).__name__
        """How the messages name the road: its ``name``, or its class if it kept the default."""

    def _checked(self, what: str, t: np.ndarray, value: Any) -> np.ndarray:
        shape = (len(t), self.n_wheels)
        arr = real_array(value)
        if arr is None or arr.shape != shape or not np.all(np.isfinite(arr)):
            got = "None" if value is None else short_repr(value)
            if arr is not None and arr.shape != shape:
                got = f"an array of shape {arr.shape}"
            elif arr is not None:
                got = f"non-finite values {got}"
            unit = "m/s" if what == "velocity" else "m"
            raise RoadError(
                f"road {self.label!r}: {what}(t) returned {got}; it must be a finite real "
                f"array of shape (len(t), n_wheels) = {shape} ({unit})"
            )
        return arr

    def displacement(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = call_user(self.label, "displacement(t)", self.inner.displacement, t, kind="road",
                        error=RoadError)  # fmt: skip
        return self._checked("displacement", t, out)

    def velocity(self, t: np.ndarray) -> np.ndarray | None:
        t = np.asarray(t, dtype=float)
        out = call_user(self.label, "velocity(t)", self.inner.velocity, t, kind="road",
                        error=RoadError)  # fmt: skip
        return None if out is None else self._checked("velocity", t, out)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        try:
            return tuple(float(b) for b in self.inner.breakpoints)
        except Exception as exc:
            raise RoadError(
                f"road {self.label!r}: breakpoints must be a sequence of times (s): {exc}"
            ) from exc

    def describe(self) -> dict:
        out = call_user(self.label, "describe()", self.inner.describe, kind="road", error=RoadError)
        return dict(out) if isinstance(out, dict) else {"name": self.name}

    def __getattr__(self, name: str) -> Any:  # profiles, V ... of the user's road
        if name in ("inner", "label"):  # not yet set (copy, pickle): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)
