"""``simulate``: config + controller + road -> SimResult."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ridelab.config import Config
from ridelab.controllers import Controller
from ridelab.errors import SimulationError
from ridelab.roads import Road, make_road
from ridelab.simulation import _kernel as K
from ridelab.simulation._engine import (
    DIVERGENCE_FACTOR,
    Raw,
    compile_seconds,
    divergence_message,
    run_fast,
    run_scipy,
    sampled_law_of,
)
from ridelab.simulation._linear import valve_law_cancels
from ridelab.simulation._result import SimResult
from ridelab.simulation._setup import setup_loop
from ridelab.simulation._stability import Stability, loop_stability, most_responsible
from ridelab.vehicles import Vehicle

__all__ = ["METHODS", "simulate"]

METHODS = ("fast", "scipy")


def _stability_facts(start: Stability, raw: Raw, car, hyd, ctrl) -> dict[str, Any]:
    """``stable`` (None: not assessed) and the linearised loop at the start and, for an
    adaptive force loop, at the final estimate."""
    final = start
    if start.assessed and raw.theta_hat is not None and raw.theta_hat[-1] != start.theta_hat:
        final = loop_stability(car, hyd, ctrl, float(raw.theta_hat[-1]))
    stable = None if not start.assessed else bool(start.stable and final.stable)
    return {"stable": stable, "stability": {"start": start.as_dict(), "final": final.as_dict()}}


def _check_positive(name: str, value: float, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SimulationError(f"{name} must be a number ({unit}), got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise SimulationError(f"{name} must be a finite number > 0 {unit}, got {value!r}")
    return v


INEXACT_VALVE_SUBSTEPS = 10
"""Default steps per output interval of the fast engine where the valve law does not cancel
(:func:`~ridelab.simulation._linear.valve_law_cancels` is False): the load dependence of the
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


def _grid(
    t_end: float, output_dt: float, dt: float | None, default_sub: int = 1
) -> tuple[int, int, float]:
    """(number of output points, steps per output interval, step length)."""
    n = t_end / output_dt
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
    config: Config | str | Path = "sun2013",
    controller: str | Controller = "passive",
    road: str | Road = "bump",
    *,
    t_end: float = 5.0,
    output_dt: float = 1e-3,
    dt: float | None = None,
    method: str = "fast",
    plant: Config | Mapping[str, Any] | None = None,
    design: Any = None,
    road_options: Mapping[str, Any] | None = None,
    x0: np.ndarray | None = None,
    f0: np.ndarray | None = None,
    use_cache: bool = True,
    rtol: float = 1e-9,
    seed: int | None = None,
    allow_unstable: bool = False,
) -> SimResult:
    """Simulate one car with one controller on one road.

    Parameters
    ----------
    config
        The design model (a :class:`Config`, preset name or TOML path): what the controller
        is designed for and believes about the car.
    controller
        A registered name (``"passive"``, ``"ideal"``, ``"arc"``, ``"lqr"``, ...; see
        :func:`ridelab.controllers.available_controllers`), a plugin ``"module:factory"``, or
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
        ``output_dt``, or ``output_dt / 10`` where the controller's valve model does not match
        the plant's (other A, kv or Ps; spool lag; a travel limit), because the valve
        nonlinearity is then integrated explicitly (see ``INEXACT_VALVE_SUBSTEPS``).
    method
        ``"fast"`` (compiled exponential integrator) or ``"scipy"`` (LSODA reference).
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
        Relative tolerance of the scipy path.
    seed
        Seed of a sampled law's random streams (its ``reset(rng)`` and the sensor noise); the
        same seed gives the same run on both paths.
    allow_unstable
        Run a closed loop whose linearisation is unstable on this plant (otherwise refused
        with a :class:`SimulationError` naming the mode and the parameter most responsible);
        the result then says ``metrics["sim"]["stable"] = False``.

    Returns
    -------
    SimResult

    Examples
    --------
    >>> res = simulate("sun2013", "passive", "bump", t_end=2.0)
    >>> round(res.metrics["peak"]["z"], 4) > 0
    True
    """
    parts = setup_loop(config, controller, plant=plant, design=design, use_cache=use_cache)
    design_cfg, plant_cfg = parts.design_config, parts.plant_config
    car, ctrl, hyd = parts.vehicle, parts.controller, parts.hydraulics
    if method not in METHODS:
        raise SimulationError(f"unknown method {method!r}; known methods: {', '.join(METHODS)}")
    t_end = _check_positive("t_end", t_end, "s")
    output_dt = _check_positive("output_dt", output_dt, "s")
    if dt is not None:
        dt = _check_positive("dt", dt, "s")
    exact = valve_law_cancels(hyd, ctrl)
    sampled = sampled_law_of(ctrl)
    if sampled is not None:
        h_s = _event_grid(output_dt, [sampled.period, sampled.delay], dt)
        if not exact:
            h_s = h_s / math.ceil(h_s / (output_dt / INEXACT_VALVE_SUBSTEPS) * (1 - 1e-12))
        n_out, sub, h = _grid(t_end, output_dt, h_s)
    else:
        n_out, sub, h = _grid(t_end, output_dt, dt, 1 if exact else INEXACT_VALVE_SUBSTEPS)
    if isinstance(road, str):
        road_obj = make_road(road, car, t_end=t_end, dt=h, **dict(road_options or {}))
    else:
        road_obj = road
    if road_obj.n_wheels != car.n_corners:
        raise SimulationError(f"the road has {road_obj.n_wheels} wheels, the car {car.n_corners}")
    x0 = np.zeros(car.n_states) if x0 is None else np.asarray(x0, dtype=float)
    f0 = np.zeros(car.n_corners) if f0 is None else np.asarray(f0, dtype=float)
    if x0.shape != (car.n_states,) or f0.shape != (car.n_corners,):
        raise SimulationError(
            f"x0 must have shape ({car.n_states},) and f0 ({car.n_corners},), "
            f"got {x0.shape} and {f0.shape}"
        )
    start = loop_stability(car, hyd, ctrl)
    if start.stable is False and not allow_unstable:
        blame = most_responsible(design_cfg, plant_cfg, ctrl)
        raise SimulationError(
            f"the {ctrl.name} closed loop is unstable on this plant: {start.describe()}"
            + (f"; most responsible: {blame}" if blame else "")
            + "; pass allow_unstable=True (--allow-unstable) to run it anyway, flagged"
        )
    if method == "fast":
        compile_seconds()  # compile / load the kernels outside the timed run
    wall0 = time.perf_counter()
    if method == "fast":
        raw = run_fast(car, hyd, ctrl, road_obj, n_out=n_out, sub=sub, h=h, x0=x0, f0=f0, seed=seed)
    else:
        t_out = np.linspace(0.0, t_end, n_out)
        raw = run_scipy(car, hyd, ctrl, road_obj, t_out=t_out, x0=x0, f0=f0, rtol=rtol, seed=seed)
    wall = time.perf_counter() - wall0
    facts = {
        "method": method,
        "dt": h if method == "fast" else output_dt,
        "output_dt": output_dt,
        "wall_s": wall,
        "road": road_obj.describe(),
        "design_config": design_cfg.name,
        "seed": seed,
        **_stability_facts(start, raw, car, hyd, ctrl),
    }
    result = assemble(raw, car, hyd, plant_cfg, ctrl, road_obj, facts)
    if not np.all(np.isfinite(result.x)):
        raise SimulationError(
            f"the {ctrl.name} run diverged (non-finite state); the closed loop is unstable "
            "for this plant"
        )
    if hyd is not None:
        peak = float(np.max(np.abs(result.f)))
        if peak > DIVERGENCE_FACTOR * hyd.params.Ps * hyd.params.A:
            raise SimulationError(divergence_message(ctrl, car, hyd, peak))
    return result


def assemble(
    raw: Raw,
    car: Vehicle,
    actuator,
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
    valve = ctrl.actuation == "valve"
    if valve:
        f, th = raw.f, raw.theta_hat
        u = raw.xv if raw.xv is not None else raw.u  # with spool lag the opening is the state
    else:
        th = np.zeros(N)
        u = np.zeros((N, m))
        f = raw.F if raw.F is not None else np.zeros((N, m))
    rows = slice(n_dof, n_x)
    H_static = None
    if raw.Fa is None:  # the paper's Fa = H x, computed with the state
        H_static = ctrl.force_loop().H if hasattr(ctrl, "force_loop") else None
    H = np.ascontiguousarray(H_static if H_static is not None else np.zeros((0, n_x)))
    fa = np.zeros((N, m))
    x_dot = np.empty((N, n_x))
    Wc = np.ascontiguousarray(w)
    if ctrl.actuation == "force":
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
            H, x_dot, fa,
        )  # fmt: skip
    if raw.Fa is not None and ctrl.actuation != "none":
        fa = raw.Fa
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
    from ridelab.controllers import controller_kind

    kind = controller_kind(ctrl)
    law = ctrl.force_loop().virtual if kind == "force_loop" else ctrl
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
