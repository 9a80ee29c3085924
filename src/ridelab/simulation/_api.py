"""``simulate``: config + controller + road -> SimResult."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ridelab.actuators import ElectroHydraulic
from ridelab.config import Config
from ridelab.controllers import Controller, ForceLoopLaw, law_of
from ridelab.controllers._user import is_builtin
from ridelab.errors import InvariantError, SimulationError
from ridelab.roads import Road, make_road
from ridelab.simulation import _kernel as K
from ridelab.simulation._bounds import nonfinite_message
from ridelab.simulation._engine import (
    DIVERGENCE_FACTOR,
    FastPlan,
    Raw,
    UserRoad,
    divergence_message,
    element_forces,
    fast_plan,
    load_kernels,
    run_plan,
    run_scipy,
    sampled_law_of,
)
from ridelab.simulation._prepared import (
    STIFF_RATE_LIMIT,
    Fast,
    PreparedLoop,
    Scipy,
    Solver,
    check_design_argument,
    check_no_loop_parts,
    check_stiffness,
    loop_for,
    resolve_loop_configs,
    solver_of,
)
from ridelab.simulation._result import SimResult
from ridelab.simulation._stability import most_responsible
from ridelab.vehicles import Vehicle

__all__ = [
    "MAX_OUTPUT_ROWS",
    "MAX_PYTHON_SAMPLES",
    "MAX_RUN_BYTES",
    "MAX_SCIPY_SAMPLES",
    "METHODS",
    "STIFF_RATE_LIMIT",
    "RunPlan",
    "check_run_memory",
    "estimate_run_bytes",
    "finish_run",
    "integrate",
    "plan_run",
    "simulate",
]

METHODS = ("fast", "scipy")


def _stability_facts(prepared: PreparedLoop, raw: Raw) -> dict[str, Any]:
    """``stable`` (None: not assessed) and the linearised loop at the start and, for an
    adaptive force loop, at the final estimate."""
    start = final = prepared.stability
    if start.assessed and raw.theta_hat is not None and raw.theta_hat[-1] != start.theta_hat:
        final = prepared.stability_at(float(raw.theta_hat[-1]))
    stable = None if not start.assessed else bool(start.stable and final.stable)
    return {"stable": stable, "stability": {"start": start.as_dict(), "final": final.as_dict()}}


def _check_positive(name: str, value: Any, unit: str) -> float:
    if isinstance(value, bool | np.bool_):
        raise SimulationError(f"{name} must be a number ({unit}), got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SimulationError(f"{name} must be a number ({unit}), got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise SimulationError(f"{name} must be a finite number > 0 {unit}, got {value!r}")
    return v


MAX_RUN_BYTES = 2 * 1024**3
"""Largest memory (bytes, 2 GiB) a run may need by :func:`estimate_run_bytes` before
``simulate`` refuses it up front (instead of filling the memory and failing with a
MemoryError); the environment variable ``RIDELAB_MAX_RUN_BYTES`` overrides it."""

RUN_COLUMNS_PER_STATE = 8
"""Columns of 8 bytes held per output row and car state: the state histories of the path,
their derivatives, the output columns and the metrics' temporaries (measured: about 120
columns per row for the full car's 14 states)."""


def max_run_bytes() -> int:
    """:data:`MAX_RUN_BYTES`, or ``$RIDELAB_MAX_RUN_BYTES`` if set (an integer)."""
    import os

    env = os.environ.get("RIDELAB_MAX_RUN_BYTES", "").strip()
    if env:
        try:
            return int(float(env))
        except ValueError:
            raise SimulationError(
                f"RIDELAB_MAX_RUN_BYTES must be a number of bytes, got {env!r}"
            ) from None
    return MAX_RUN_BYTES


def estimate_run_bytes(n_out: int, sub: int, car: Vehicle, road_nodes: int = 0) -> int:
    """Memory (bytes) a run of ``n_out`` output rows at ``sub`` steps per row needs: rows x
    (RUN_COLUMNS_PER_STATE x states + 4 x corners) columns x 8 bytes, plus the road the
    engine reads (2 values per wheel and step) and ``road_nodes`` stored road samples."""
    cols = RUN_COLUMNS_PER_STATE * car.n_states + 4 * car.n_corners
    steps = max(n_out - 1, 1) * sub
    return 8 * (n_out * cols + 2 * car.n_corners * steps + road_nodes)


def check_run_memory(
    n_out: int, sub: int, car: Vehicle, *, t_end: float, output_dt: float, road_nodes: int = 0
) -> int:
    """:func:`estimate_run_bytes`, or a SimulationError with the numbers if it exceeds
    :func:`max_run_bytes`."""
    need = estimate_run_bytes(n_out, sub, car, road_nodes)
    limit = max_run_bytes()
    if need > limit:
        gib = 1024**3
        raise SimulationError(
            f"a run of t_end = {t_end:g} s at output_dt = {output_dt:g} s needs about "
            f"{need / gib:.3g} GiB of memory ({n_out} output rows"
            + (f", {(n_out - 1) * sub} steps" if sub > 1 else "")
            + (f", {road_nodes} road samples" if road_nodes else "")
            + f"), more than the limit of {limit / gib:.3g} GiB (RIDELAB_MAX_RUN_BYTES); "
            "use a shorter t_end or a larger output_dt"
        )
    return need


def _solver(method: Any, dt: Any, rtol: Any) -> Solver:
    """The solver of ``method`` (a name or a solver object) with ``dt`` / ``rtol``, each
    option checked; an option given both on a solver object and as an argument is refused."""
    if isinstance(method, Fast | Scipy):
        if dt is not None or rtol is not None:
            given = ", ".join(n for n, v in (("dt", dt), ("rtol", rtol)) if v is not None)
            raise SimulationError(
                f"method is a {type(method).__name__} solver: give {given} as its option "
                f"({type(method).__name__}(...)), not as an argument of simulate"
            )
        dt = method.dt if isinstance(method, Fast) else None
        rtol = method.rtol if isinstance(method, Scipy) else None
    solver = solver_of(method, None, 1e-9)
    if dt is not None:
        dt = _check_positive("dt", dt, "s")
    rtol = _check_positive("rtol", 1e-9 if rtol is None else rtol, "(-)")
    return Fast(dt) if isinstance(solver, Fast) else Scipy(rtol)


def _check_run_arguments(road: Any, road_options: Any, seed: Any) -> None:
    """Refuse a road, road options or seed of the wrong kind with one line each (no
    AttributeError from deep inside)."""
    from ridelab.roads import ROADS

    if not isinstance(road, str | Road):
        raise SimulationError(
            f"road must be a road name ({', '.join(sorted(ROADS))}) or a ridelab.roads.Road, "
            f"got {type(road).__name__} {road!r}"
        )
    if road_options is not None:
        if not isinstance(road_options, Mapping):
            raise SimulationError(
                f"road_options must be a mapping of option -> value, got {road_options!r}"
            )
        if not isinstance(road, str):
            raise SimulationError(
                "road_options apply to a road given by name; this road is already built "
                f"({type(road).__name__})"
            )
    if seed is not None and (
        isinstance(seed, bool | np.bool_) or not isinstance(seed, int | np.integer) or seed < 0
    ):
        raise SimulationError(f"seed must be None or a non-negative integer, got {seed!r}")


def _initial(name: str, value: Any, shape: tuple[int]) -> np.ndarray:
    if value is None:
        return np.zeros(shape)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SimulationError(f"{name} must be an array of numbers, got {value!r}") from None
    if arr.shape == shape and not np.all(np.isfinite(arr)):
        raise SimulationError(f"{name} must be finite")
    return arr


INEXACT_VALVE_SUBSTEPS = 10
"""Default steps per output interval of the fast engine where the valve law does not cancel
(the valve model does not match the plant's): the load dependence of the
valve's square roots is then integrated explicitly, with an error second order in the step
(measured on a plant with Ps 20 % below the design's: 1.5e-3 of peak at 1 ms, 1.3e-5 at
0.1 ms)."""


def _event_grid(output_dt: float, events: list[float], dt: float | None) -> float:
    """The step length for a sampled law: the largest step (at most ``dt`` or
    ``output_dt``) that divides the output interval, the sample period and the delay."""
    from fractions import Fraction

    vals = [Fraction(v).limit_denominator(10**9) for v in (output_dt, *events) if v > 0]
    g = vals[0]
    for v in vals[1:]:
        g = Fraction(math.gcd(g.numerator * v.denominator, v.numerator * g.denominator),
                     g.denominator * v.denominator)  # fmt: skip
    for v, raw in zip(vals, (output_dt, *[e for e in events if e > 0]), strict=True):
        if abs(float(v) - raw) > 1e-12 * raw:
            raise SimulationError(
                f"the sample period and delay must be commensurate with output_dt: {raw!r} s "
                "is not a ratio of whole numbers"
            )
    h_max = output_dt if dt is None else dt
    g_f = float(g)
    h = g_f / math.ceil(g_f / h_max * (1 - 1e-12))
    if h < 1e-7:
        raise SimulationError(
            f"output_dt ({output_dt} s), the sample period and the delay ({events}) share no "
            f"step >= 1e-7 s; choose commensurate values"
        )
    return h


MAX_OUTPUT_ROWS = 1e10
"""Output rows (t_end / output_dt) beyond which a grid is refused before anything else is
computed (the memory limit, :data:`MAX_RUN_BYTES`, refuses far fewer; this one keeps the
arithmetic of the grid itself finite)."""

MAX_PYTHON_SAMPLES = 2_000_000
"""Samples (calls of a Python ``step``) one fast run may make: at the 10-20 us a call costs,
about half a minute. A faster or longer law sets ``compiled_step`` (numba), which has no
such limit, or runs shorter."""

MAX_SCIPY_SAMPLES = 200_000
"""Samples of a sampled law on the scipy reference path, which restarts LSODA at each (a
restart costs about 40 evaluations): beyond it the reference would run for many minutes."""


def _check_samples(law: Any, t_end: float, solver: Solver) -> None:
    """Refuse a sampled law whose number of samples the chosen path cannot honour in
    reasonable time (a rate of 1e7 Hz on a Python step), saying what to do instead."""
    n = t_end * float(law.rate)
    python = type(law).compiled_step is None
    if isinstance(solver, Scipy) and n > MAX_SCIPY_SAMPLES:
        limit, why = MAX_SCIPY_SAMPLES, "the scipy reference restarts at each sample"
    elif isinstance(solver, Fast) and python and n > MAX_PYTHON_SAMPLES:
        limit, why = MAX_PYTHON_SAMPLES, "each is a call of its Python step"
    else:
        return
    raise SimulationError(
        f"{law.name} samples at {law.rate:g} Hz: {n:.3g} samples in {t_end:g} s, more than "
        f"the {limit:,} this path allows ({why}); lower the rate, shorten t_end"
        + (
            ", or set compiled_step (numba) to run it in the compiled loop"
            if isinstance(solver, Fast)
            else ", or use method='fast'"
        )
    )


def _grid(
    t_end: float, output_dt: float, dt: float | None, default_sub: int = 1
) -> tuple[int, int, float]:
    """(number of output points, steps per output interval, step length)."""
    n = t_end / output_dt
    if not math.isfinite(n) or n > MAX_OUTPUT_ROWS:
        raise SimulationError(
            f"t_end / output_dt = {t_end:g} s / {output_dt:g} s gives {n:.3g} output rows, "
            f"more than any run can hold ({MAX_OUTPUT_ROWS:.0e}); use a shorter t_end or a "
            "larger output_dt"
        )
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise SimulationError(
            f"t_end ({t_end} s) must be a whole number of output intervals "
            f"(output_dt = {output_dt} s)"
        )
    if dt is None:
        return round(n) + 1, default_sub, output_dt / default_sub
    sub = output_dt / dt
    if abs(sub - round(sub)) > 1e-9 * max(1.0, sub) or round(sub) < 1:
        raise SimulationError(f"output_dt ({output_dt} s) must be a whole multiple of dt ({dt} s)")
    return round(n) + 1, round(sub), output_dt / round(sub)


def simulate(
    config: Config | str | Path | PreparedLoop = "sun2013",
    controller: str | Controller | None = None,
    road: str | Road = "bump",
    *,
    t_end: float = 5.0,
    output_dt: float = 1e-3,
    dt: float | None = None,
    method: str | Solver = "fast",
    plant: Config | Mapping[str, Any] | None = None,
    design: Any = None,
    road_options: Mapping[str, Any] | None = None,
    x0: np.ndarray | None = None,
    f0: np.ndarray | None = None,
    use_cache: bool = True,
    rtol: float | None = None,
    seed: int | None = None,
    allow_unstable: bool = False,
) -> SimResult:
    """Simulate one car with one controller on one road.

    Parameters
    ----------
    config
        The design model (a :class:`Config`, preset name or TOML path): what the controller
        is designed for and believes about the car; or a
        :class:`~ridelab.simulation.PreparedLoop` (:func:`ridelab.prepare`), which already
        holds the controller, the plant and the design (pass none of them with it).
    controller
        Default ``"passive"``. A registered name (``"passive"``, ``"ideal"``, ``"arc"``,
        ``"lqr"``, ...; see :func:`ridelab.controllers.available_controllers`), a plugin
        ``"module:factory"``, or
        a :class:`Controller`: a :class:`LinearController`, a :class:`SampledController`, a
        :class:`ForceLoop` tracking either, or any object with ``command`` (scipy only).
    road
        A road name (``"bump"``, ``"random"``, ...) built with ``road_options``, or a
        :class:`Road` built for the plant's vehicle.
    t_end
        Length of the run (s); a whole number of ``output_dt``.
    output_dt
        Output grid spacing (s); the result holds ``t = 0, output_dt, ..., t_end``.
    dt
        Integration step (s) of the fast engine, dividing ``output_dt``; default
        ``output_dt``, or ``output_dt / 10`` where the controller's valve model does not
        match the plant's (other A, kv or Ps; spool lag; a travel limit), because the valve
        nonlinearity is then integrated explicitly. With tyre contact or stops, the steps on
        which one is active are split further (into 10), so a wheel's lift-off or a stop's
        contact is resolved within the step.
    method
        ``"fast"`` (compiled exponential integrator) or ``"scipy"`` (LSODA reference), or a
        solver object with its options: :class:`~ridelab.simulation.Fast` (``dt``) or
        :class:`~ridelab.simulation.Scipy` (``rtol``).
    plant
        The simulated car if it differs from the design model: a :class:`Config`, or a
        mapping of dotted overrides applied to ``config`` (e.g. ``{"vehicle.M": 1300}``).
    design
        An H-infinity design to use instead of computing / loading one.
    x0, f0
        Initial car state (2n,) and actuator forces (m,) (N); zeros by default.
    use_cache
        Whether a needed design may come from the on-disk design cache.
    rtol
        Relative tolerance of the scipy path (default 1e-9).
    seed
        Seed of a sampled law's random streams (its ``reset(rng)`` and the sensor noise); the
        same seed gives the same run on both paths.
    allow_unstable
        Run a closed loop whose linearisation is unstable on this plant (otherwise refused
        with a :class:`SimulationError` naming the mode and the parameter most responsible);
        the result then says ``metrics["sim"]["stable"] = False``.
    road_options
        Keywords of a named road (``{"start": 0.5}`` for the bump, in s;
        ``{"road_class": "D", "seed": 3}`` for the random road); see :func:`ridelab.make_road`
        and the road reference of the documentation. The car drives at its configuration's
        speed ``vehicle.V`` (m/s): set it in ``config`` (``overrides={"vehicle.V": 25.0}``,
        ``--set vehicle.V=25`` on the command line); ``{"speed_profile": [[0, 10], [5,
        30]]}`` (s, m/s) drives any named road at a speed varying piecewise linearly.

    Returns
    -------
    SimResult

    Examples
    --------
    The paper's bump (met by the front wheels at 0.2 s), passive and with ARC:

    >>> passive = simulate("sun2013", "passive", "bump", t_end=1.0, road_options={"start": 0.2})
    >>> res = simulate("sun2013", "arc", "bump", t_end=1.0, road_options={"start": 0.2})
    >>> res.t.shape, res.x.shape, res.f.shape        # 1 ms output grid, 14 states, 4 forces
    ((1001,), (1001, 14), (1001, 4))
    >>> round(passive.metrics["peak"]["z"], 4), round(res.metrics["peak"]["z"], 4)   # m
    (0.0221, 0.0154)
    >>> res.metrics["sim"]["valid"], res.info["method"]
    (True, 'fast')
    """
    plan = plan_run(
        config, controller, road, t_end=t_end, output_dt=output_dt, dt=dt, method=method,
        plant=plant, design=design, road_options=road_options, x0=x0, f0=f0,
        use_cache=use_cache, rtol=rtol, seed=seed, allow_unstable=allow_unstable,
    )  # fmt: skip
    wall0 = time.perf_counter()
    raw = integrate(plan)
    return finish_run(plan, raw, time.perf_counter() - wall0)


@dataclass(frozen=True, eq=False)
class RunPlan:
    """One run of :func:`simulate`, every argument checked and everything but the
    integration made: the prepared loop and its parts, the solver, the road, the grid
    (``n_out`` rows, ``sub`` steps of ``h`` s each), the initial state and the seed.
    :func:`integrate` runs it alone; :func:`ridelab.simulate_batch` many at once."""

    prepared: PreparedLoop
    solver: Solver
    road: Road
    n_out: int
    sub: int
    h: float
    t_end: float
    output_dt: float
    x0: np.ndarray
    f0: np.ndarray
    seed: int | None

    def fast_plan(self) -> FastPlan:
        """This run's :class:`~ridelab.simulation._engine.FastPlan` (the fast path only)."""
        parts = self.prepared.setup
        return fast_plan(parts.vehicle, parts.hydraulics, parts.controller, self.road,
                         n_out=self.n_out, sub=self.sub, h=self.h, x0=self.x0, f0=self.f0,
                         seed=self.seed, loop=self.prepared.closed)  # fmt: skip


def plan_run(
    config: Config | str | Path | PreparedLoop = "sun2013",
    controller: str | Controller | None = None,
    road: str | Road = "bump",
    *,
    t_end: float = 5.0,
    output_dt: float = 1e-3,
    dt: float | None = None,
    method: str | Solver = "fast",
    plant: Config | Mapping[str, Any] | None = None,
    design: Any = None,
    road_options: Mapping[str, Any] | None = None,
    x0: np.ndarray | None = None,
    f0: np.ndarray | None = None,
    use_cache: bool = True,
    rtol: float | None = None,
    seed: int | None = None,
    allow_unstable: bool = False,
) -> RunPlan:
    """:func:`simulate`'s checks and preparation, up to the integration; raises what
    :func:`simulate` raises before it integrates."""
    # Every argument is checked before anything is designed or allocated.
    solver = _solver(method, dt, rtol)
    prepared = config if isinstance(config, PreparedLoop) else None
    if prepared is not None:
        check_no_loop_parts(prepared, controller=controller, plant=plant, design=design)
        _check_run_arguments(road, road_options, seed)
    else:
        design_cfg, plant_cfg = resolve_loop_configs(config, plant)
        _check_run_arguments(road, road_options, seed)
        check_design_argument(design)
        check_stiffness(design_cfg, plant_cfg)
    dt = solver.dt if isinstance(solver, Fast) else None
    t_end = _check_positive("t_end", t_end, "s")
    output_dt = _check_positive("output_dt", output_dt, "s")
    _grid(t_end, output_dt, dt)  # the output grid, before a design is solved
    if prepared is None:
        named = "passive" if controller is None else controller
        prepared = loop_for(design_cfg, plant_cfg, named, design=design, use_cache=use_cache)
    parts = prepared.setup
    design_cfg, plant_cfg = parts.design_config, parts.plant_config
    car, ctrl = parts.vehicle, parts.controller
    exact = prepared.valve_exact
    sampled = sampled_law_of(ctrl)
    if sampled is not None:
        _check_samples(sampled, t_end, solver)
        h_s = _event_grid(output_dt, [sampled.period, sampled.delay], dt)
        if not exact:
            h_s = h_s / math.ceil(h_s / (output_dt / INEXACT_VALVE_SUBSTEPS) * (1 - 1e-12))
        n_out, sub, h = _grid(t_end, output_dt, h_s)
    else:
        n_out, sub, h = _grid(t_end, output_dt, dt, 1 if exact else INEXACT_VALVE_SUBSTEPS)
    stored = getattr(road, "profiles", None)
    if isinstance(road, str):
        sampled_road = road in ("random", "file")
        nodes = (n_out - 1) * (2 if car.n_corners == 4 else 1) if sampled_road else 0
    else:
        nodes = int(stored.size) if isinstance(stored, np.ndarray) else 0
    check_run_memory(n_out, sub, car, t_end=t_end, output_dt=output_dt, road_nodes=nodes)
    if isinstance(road, str):
        # on the output grid, not the integration step: the road is the scenario's, so a
        # seed gives the same road whatever step a controller needs (a spool lag's 0.1 ms)
        road_obj = make_road(road, car, t_end=t_end, dt=output_dt, **dict(road_options or {}))
    else:  # a user's road goes behind the user-code boundary; ridelab's are called as is
        road_obj = road if is_builtin(road) else UserRoad(road)
    if road_obj.n_wheels != car.n_corners:
        raise SimulationError(f"the road has {road_obj.n_wheels} wheels, the car {car.n_corners}")
    x0 = _initial("x0", x0, (car.n_states,))
    f0 = _initial("f0", f0, (car.n_corners,))
    if x0.shape != (car.n_states,) or f0.shape != (car.n_corners,):
        raise SimulationError(
            f"x0 must have shape ({car.n_states},) and f0 ({car.n_corners},), "
            f"got {x0.shape} and {f0.shape}"
        )
    start = prepared.stability
    if start.stable is False and not allow_unstable:
        blame = most_responsible(design_cfg, plant_cfg, ctrl)
        raise SimulationError(
            f"the {ctrl.name} closed loop is unstable on this plant: {start.describe()}"
            + (f"; most responsible: {blame}" if blame else "")
            + "; pass allow_unstable=True (--allow-unstable) to run it anyway, flagged"
        )
    if isinstance(solver, Fast):
        if prepared.fast_refusal is not None:
            raise SimulationError(prepared.fast_refusal)
        load_kernels()  # compile / load the kernels outside the timed run
    return RunPlan(prepared, solver, road_obj, n_out, sub, h, t_end, output_dt, x0, f0, seed)


def integrate(plan: RunPlan) -> Raw:
    """Integrate ``plan`` alone, on its solver's path."""
    parts = plan.prepared.setup
    car, ctrl, hyd = parts.vehicle, parts.controller, parts.hydraulics
    if isinstance(plan.solver, Fast):
        return run_plan(plan.fast_plan())
    t_out = np.linspace(0.0, plan.t_end, plan.n_out)
    return run_scipy(car, hyd, ctrl, plan.road, t_out=t_out, x0=plan.x0, f0=plan.f0,
                     rtol=plan.solver.rtol, seed=plan.seed)  # fmt: skip


def finish_run(
    plan: RunPlan, raw: Raw, wall: float, facts: Mapping[str, Any] | None = None
) -> SimResult:
    """The :class:`SimResult` of ``plan`` integrated into ``raw`` in ``wall`` seconds, with
    ``facts`` added to its info; raises :class:`SimulationError` if the run went
    non-finite or past the divergence bound."""
    prepared, solver, road_obj = plan.prepared, plan.solver, plan.road
    parts = prepared.setup
    design_cfg, plant_cfg = parts.design_config, parts.plant_config
    car, ctrl, hyd = parts.vehicle, parts.controller, parts.hydraulics
    fast = isinstance(solver, Fast)
    facts = {
        "method": solver.name,
        "dt": plan.h if fast else plan.output_dt,
        "output_dt": plan.output_dt,
        "wall_s": wall,
        "road": road_obj.describe(),
        "design_config": design_cfg.name,
        "seed": plan.seed,
        **({"design": parts.design_facts} if parts.design_facts is not None else {}),
        **_stability_facts(prepared, raw),
        **(facts or {}),
    }
    result = assemble(raw, car, hyd, plant_cfg, ctrl, road_obj, facts)
    if not np.all(np.isfinite(result.x)):
        raise SimulationError(nonfinite_message(ctrl, car, prepared.stability))
    if hyd is not None:
        peak = float(np.max(np.abs(result.f)))
        if peak > DIVERGENCE_FACTOR * hyd.params.Ps * hyd.params.A:
            raise SimulationError(divergence_message(ctrl, car, hyd, peak))
    return result


def assemble(
    raw: Raw,
    car: Vehicle,
    actuator: ElectroHydraulic | None,
    plant_cfg: Config,
    ctrl: Controller,
    road: Road,
    facts: dict | None = None,
) -> SimResult:
    """Turn raw state histories into the contract columns (shared by both paths); ``facts``
    (method, steps, wall time ...) go into ``SimResult.info``.

    Forces come from what the path applied (``raw.F``), and the accelerations follow from
    them: ``q'' = [Ap Bp] [x; F] + Bw w`` (rows of the plant), for every controller."""
    t, x = raw.t, raw.x
    w = raw.road if raw.road is not None else road.displacement(t)
    m = car.n_corners
    n_dof, n_x = car.n_dof, car.n_states
    N = len(t)
    offer = law_of(ctrl)
    valve = offer.hydraulic
    if valve:
        f, th = raw.f, raw.theta_hat
        u = raw.xv if raw.xv is not None else raw.u  # with spool lag the opening is the state
        if f is None or th is None or u is None:
            raise InvariantError("both paths record them")
    else:
        th = np.zeros(N)
        u = np.zeros((N, m))
        f = raw.F if raw.F is not None else np.zeros((N, m))
    rows = slice(n_dof, n_x)
    # a virtual force of the car state alone (the paper's Fa = H x) is computed with x_dot
    H = raw.Fa_state if raw.Fa is None and raw.Fa_state is not None else np.zeros((0, n_x))
    # the virtual force: the path's own where it applies one, else H x (zeros without H)
    own_fa = raw.Fa is not None and offer.applies_force
    fa = raw.Fa if raw.Fa is not None and own_fa else np.zeros((N, m))
    x_dot = np.empty((N, n_x))
    Wc = np.ascontiguousarray(w)
    if offer.applies_force and not valve:  # the applied force is not a state
        K.output_products_applied(
            raw.S, np.ascontiguousarray(f), Wc, np.ascontiguousarray(car.Ap[rows]),
            np.ascontiguousarray(car.Bp[rows]), np.ascontiguousarray(car.Bw[rows]), x_dot,
        )  # fmt: skip
    else:
        # force loops: [x; f] are the first columns of the state; passive: x alone
        n_read = n_x + m if valve else n_x
        LA = np.hstack([car.Ap[rows], car.Bp[rows]])[:, :n_read]
        K.output_products(
            raw.S, n_read, Wc, np.ascontiguousarray(LA), np.ascontiguousarray(car.Bw[rows]),
            H, x_dot, np.empty((N, 0)) if own_fa else fa,  # H has no rows where fa is own
        )  # fmt: skip
    if car.params.nonlinear:  # the tyre's lift-off and the stops accelerate the car too
        element_forces(car, x, Wc, x_dot)
    extra = _extra_columns(raw, ctrl)
    info = {
        "n_steps": raw.n_steps,
        "n_saturated": raw.n_saturated,
        "flow_saturated": raw.n_saturated > 0,
        "controller": ctrl.describe(),
        **raw.extra,
        **(facts or {}),
    }
    return SimResult(
        t=t,
        x=x,
        x_dot=x_dot,
        road=w,
        f=f,
        fa=fa,
        u=u,
        theta_hat=th,
        vehicle=car,
        config=plant_cfg,
        controller=ctrl.name,
        info=info,
        extra=extra,
    )


def _extra_columns(raw: Raw, ctrl: Controller) -> dict[str, np.ndarray]:
    """The output columns a controller declared, from the path's own state histories."""
    offer = law_of(ctrl)
    law = offer.virtual.controller if isinstance(offer, ForceLoopLaw) else ctrl
    out: dict[str, np.ndarray] = {}
    rows = getattr(law, "extra_outputs", None)
    if rows and raw.xc is not None and raw.xc.shape[1]:
        for name, row in rows.items():
            out[name] = raw.xc @ row
    names = getattr(law, "state_names", ())
    if names and raw.held_state is not None:
        for i, name in enumerate(names):
            out[name] = raw.held_state[:, i].copy()
    return out
