"""The experiments of Sun, Gao & Yao (2013), Sec. IV, and the extensions a reader asks for
next. This module only runs simulations and tabulates numbers; figures and the report are
in :mod:`ridelab.reporting`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from ridelab._fork import checked_processes, run_beside
from ridelab.config import Config, apply_overrides, theta1_overrides
from ridelab.controllers import make_controller
from ridelab.errors import RidelabError, SimulationError
from ridelab.metrics import verdict_label, worst_level
from ridelab.metrics._stats import warm_up as warm_up_metrics
from ridelab.roads import make_road
from ridelab.simulation import (
    SimResult,
    compiling_in_background,
    load_kernels,
    simulate,
    warm_kernels_in_background,
)
from ridelab.vehicles import build_vehicle

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "BASELINES",
    "ROBUST_PARAMS",
    "ROBUST_SYSTEMS",
    "SYSTEMS",
    "Reproduction",
    "Scenario",
    "baseline_comparison",
    "make_controllers",
    "reproduce_sun2013",
    "robustness_study",
    "seed_summary",
]

SYSTEMS = ("passive", "backstepping", "arc")
"""The three systems the paper compares (Figs. 3-4, Table I)."""

TABLE_KEYS = ("z", "theta", "phi", "z_acc", "theta_acc", "phi_acc")

BASELINES = (
    "passive", "ideal", "backstepping", "arc", "skyhook", "groundhook", "hybrid", "lqr", "lqg",
    "hinf-of", "lq-preview", "mpc", "mpc-preview",
)  # fmt: skip
"""The controllers of the comparison next to Table I: the paper's and ridelab's baselines."""


@dataclass(frozen=True)
class Scenario:
    """What to run. The defaults are the full reproduction; tests use a shortened one.

    Attributes
    ----------
    t_bump : length of the bump runs (s); the paper's figures show 0-5 s.
    t_random : length of the random-road runs for Table I (s).
    seeds : road seeds; Table I uses the first, the robustness table all of them.
    masses : plant body masses of the Fig. 5 study (kg); the design stays at the config's M.
    theta1 : true theta1 values of the mismatch study (N/m^5); default 9 points spanning
        [theta_min, theta_max] of the config.
    road_method : generator of the random road (the paper's: white-velocity).
    baseline_road_class : ISO 8608 class of the stationary road: Table I over seeds on it and
        the baseline comparison.
    stationary_method : generator of the stationary road (``band-limited``: the ISO line
        inside ISO 8608's band whatever the integration step; ``harmonic`` or ``filtered``
        as options); its left and right tracks have the isotropic-surface coherence.
    real_preset : the preset whose realistically sized actuator is compared with the
        config's (``sun2013-real``); None: no comparison. Made only for a full car.
    real_road_classes : ISO 8608 classes of the stationary roads of that comparison (besides
        the bump), at the first seed.

    Examples
    --------
    >>> short = Scenario(t_bump=0.5, t_random=0.5, seeds=(1,), masses=(250.0,), n_theta=2)
    >>> short.t_bump, short.seeds, short.baseline_road_class       # s, -, ISO 8608 class
    (0.5, (1,), 'C')
    """

    t_bump: float = 5.0
    t_random: float = 10.0
    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    masses: tuple[float, ...] = (1100.0, 1200.0, 1300.0)
    theta1: tuple[float, ...] | None = None
    road_method: str = "white-velocity"
    n_theta: int = 9
    baseline_road_class: str = "C"
    stationary_method: str = "band-limited"
    real_preset: str | None = "sun2013-real"
    real_road_classes: tuple[str, ...] = ("C", "D")


@dataclass
class Reproduction:
    """Everything ``reproduce`` computed: runs by name, tables (pandas), design facts.

    ``stationary`` is Table I's systems on the stationary road (one row per seed and
    system, :func:`baseline_comparison`'s columns); ``real`` the paper's systems with the
    config's actuator and with ``real_config``'s (:func:`actuator_comparison`) and
    ``real_margins`` their force loops' :func:`valve_margins` by config name, or None
    where the reproduction makes no such comparison (``real_skipped`` says why).

    Examples
    --------
    A very short reproduction on the quarter car (the full one takes minutes):

    >>> from ridelab.config import load_config
    >>> rep = reproduce_sun2013(load_config("sun2013-quarter"),
    ...                         Scenario(t_bump=0.5, t_random=0.5, seeds=(1,), masses=(250.0,),
    ...                                  n_theta=2, real_preset=None))
    >>> list(rep.bump), rep.design.certified
    (['passive', 'backstepping', 'arc'], True)
    >>> rep.table1["system"].tolist(), rep.real is None
    (['passive', 'backstepping', 'arc'], True)
    """

    config: Config
    scenario: Scenario
    design: Any
    bump: dict[str, SimResult]
    mass: dict[float, SimResult]
    adaptation: dict[str, SimResult]
    random: dict[str, SimResult]
    table1: Any
    table1_seeds: Any
    mismatch: Any
    comfort: Any = None
    baselines: Any = None
    robustness: Any = None
    stationary: Any = None
    real: Any = None
    real_config: Config | None = None
    real_margins: dict[str, dict[str, Any]] | None = None
    real_skipped: str = ""
    timings: dict[str, float] = field(default_factory=dict)
    n_runs: int = 0


def _improvement(value: float, passive: float) -> float:
    """Per cent reduction relative to passive (positive = better than passive)."""
    return 100.0 * (1.0 - value / passive) if passive else float("nan")


def _pair_verdict(*runs: SimResult) -> dict[str, str]:
    """The worst verdict of a row made of several runs, with all their reasons."""
    sims = [res.metrics["sim"] for res in runs]
    level = worst_level(s["verdict"] for s in sims)
    reasons = [r for s in sims for r in s["reasons"]]
    codes = list(dict.fromkeys(r["code"] for r in reasons))
    return {"verdict": level, "valid": verdict_label(level, reasons), "reasons": ",".join(codes)}


def _table1(runs: dict[str, SimResult]) -> pd.DataFrame:
    import pandas as pd

    rows = []
    passive = runs["passive"].metrics["rms"]
    for name in SYSTEMS:
        rms = runs[name].metrics["rms"]
        row: dict[str, Any] = {"system": name}
        for key in TABLE_KEYS:
            row[f"rms_{key}"] = rms[key]
            if name != "passive":
                row[f"improvement_{key}_pct"] = _improvement(rms[key], passive[key])
        sim = runs[name].metrics["sim"]
        row["verdict"] = sim["verdict"]
        row["valid"] = verdict_label(sim["verdict"], sim["reasons"])
        row["reasons"] = ",".join(r["code"] for r in sim["reasons"])
        row["status"] = "ok"
        rows.append(row)
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class _Runs:
    """What both parts of the reproduction's runs start from (:func:`_paper_runs` here,
    :func:`_table_runs` beside it): made before the fork, so each process has it."""

    config: Config
    scenario: Scenario
    design: Any
    made: Mapping[str, Any]
    ctrl: Mapping[str, Any]
    normalised: Config
    roads: Mapping[int, Any]
    stationary_roads: Mapping[int, Any]
    thetas: tuple[float, ...]
    car: Any
    use_cache: bool

    @property
    def rand_road(self) -> Any:
        """Table I's road (the first seed's), which the baseline comparison shares."""
        return self.roads[self.scenario.seeds[0]]

    @property
    def iso_road(self) -> Any:
        """The first seed's stationary road: the comparison's and the real actuator's."""
        return self.stationary_roads[self.scenario.seeds[0]]


def _reporters(send: Callable[[Any], None]) -> tuple[Callable[[str], None], Callable[[str], None]]:
    """A part's ``stage(label)`` and ``tick(label)``, sent as ``("stage" | "tick", label)``
    to the process that counts them."""

    def stage(label: str) -> None:
        send(("stage", label))

    def tick(label: str) -> None:
        send(("tick", label))

    return stage, tick


def _paper_runs(plan: _Runs, send: Callable[[Any], None]) -> dict[str, Any]:
    """The paper's figures and tables, the robustness study and the real actuator: the
    runs whose histories the report draws (and enough besides to balance the two)."""
    import pandas as pd

    config, scenario, design, made = plan.config, plan.scenario, plan.design, plan.made
    ctrl, normalised, roads = plan.ctrl, plan.normalised, plan.roads
    rand_road, iso_road, thetas, car = plan.rand_road, plan.iso_road, plan.thetas, plan.car
    use_cache = plan.use_cache
    stage_, tick_ = _reporters(send)

    bump = {}
    for name in SYSTEMS:
        stage_(f"bump: {name}")
        bump[name] = simulate(config, ctrl[name], "bump", t_end=scenario.t_bump)
        tick_(f"bump: {name}")
    mass = {}
    for M in scenario.masses:
        stage_(f"mass study: M = {M:g} kg")
        mass[M] = simulate(
            config, ctrl["arc"], "bump", t_end=scenario.t_bump, plant={"vehicle.M": M}
        )
        tick_(f"mass study: M = {M:g} kg")
    stage_("normalised adaptation")
    adaptation = {
        "paper": bump["arc"],
        "normalised": simulate(
            normalised, make_controller("arc", normalised, design=design), "bump",
            t_end=scenario.t_bump,
        ),
    }  # fmt: skip
    tick_("normalised adaptation")
    per_seed = []
    random: dict[str, SimResult] = {}
    for seed, road in roads.items():
        runs = {}
        for name in SYSTEMS:
            stage_(f"random road seed {seed}: {name}")
            runs[name] = simulate(config, ctrl[name], road, t_end=scenario.t_random)
            tick_(f"random road seed {seed}: {name}")
        if not random:
            random = runs
        table = _table1(runs)
        table.insert(0, "seed", seed)
        per_seed.append(table)
    rows = []
    for theta in thetas:
        plant = apply_overrides(config, theta1_overrides(config, theta))
        for name in ("backstepping", "arc"):
            stage_(f"theta1 = {theta:.3g}: {name}")
            try:
                b = simulate(config, ctrl[name], "bump", t_end=scenario.t_bump, plant=plant)
                r = simulate(config, ctrl[name], rand_road, t_end=scenario.t_random, plant=plant)
                rows.append(
                    {
                        "theta1": theta,
                        "system": name,
                        "bump_peak_z": b.metrics["peak"]["z"],
                        "bump_rms_e1": float(np.sqrt(np.mean(b.e1**2))),
                        "random_rms_z_acc": r.metrics["rms"]["z_acc"],
                        "random_rms_e1": float(np.sqrt(np.mean(r.e1**2))),
                        **_pair_verdict(b, r),
                        "status": "ok",
                    }
                )
            except SimulationError as exc:  # e.g. unstable for this mismatch: say so
                rows.append({"theta1": theta, "system": name, "status": f"failed: {exc}"})
            tick_(f"theta1 = {theta:.3g}: {name}")
    stage_("robustness margins")
    robustness = robustness_study(config, design=design, use_cache=use_cache, made=made)
    tick_("robustness margins")
    real_config, real, real_margins = None, None, None
    if _compares_real(config, scenario):
        from ridelab.config import load_config

        real_config = load_config(str(scenario.real_preset))
        roads_real: dict[str, tuple[Any, float]] = {"bump": ("bump", scenario.t_bump)}
        for cls in scenario.real_road_classes:
            road = iso_road if cls == scenario.baseline_road_class else stationary_road(
                car, scenario, scenario.seeds[0], cls)  # fmt: skip
            roads_real[f"ISO 8608 class {cls}"] = (road, scenario.t_random)
        real = actuator_comparison(
            {config.name: config, real_config.name: real_config}, roads_real, tick=tick_,
            stage=stage_, use_cache=use_cache,
        )  # fmt: skip
        stage_("valve margins")
        real_margins = {
            cfg.name: valve_margins(cfg, use_cache=use_cache) for cfg in (config, real_config)
        }
    return {
        "bump": bump, "mass": mass, "adaptation": adaptation, "random": random,
        "table1_seeds": pd.concat(per_seed, ignore_index=True), "mismatch": pd.DataFrame(rows),
        "robustness": robustness, "real_config": real_config, "real": real,
        "real_margins": real_margins,
    }  # fmt: skip


def _table_runs(plan: _Runs, send: Callable[[Any], None]) -> dict[str, Any]:
    """Table I on the stationary road and the baseline comparison: tables only (no
    histories), so they come back from another process small."""
    import pandas as pd

    config, scenario, design, made = plan.config, plan.scenario, plan.design, plan.made
    stationary_roads, rand_road, iso_road = plan.stationary_roads, plan.rand_road, plan.iso_road
    use_cache = plan.use_cache
    stage_, tick_ = _reporters(send)

    per_seed_st = []
    for seed, road in stationary_roads.items():
        table = baseline_comparison(
            config, {f"seed {seed}": road}, t_end=scenario.t_random, design=design,
            controllers=SYSTEMS, tick=tick_, stage=stage_, use_cache=use_cache, made=made,
        )  # fmt: skip
        table.insert(0, "seed", seed)
        per_seed_st.append(table)
    baselines = baseline_comparison(
        config, {"paper random road": rand_road, f"ISO 8608 class "
                 f"{scenario.baseline_road_class} (stationary)": iso_road},
        t_end=scenario.t_random, design=design, tick=tick_, stage=stage_,
        use_cache=use_cache, made=made,
    )  # fmt: skip
    return {"stationary": pd.concat(per_seed_st, ignore_index=True), "baselines": baselines}


def reproduce_sun2013(
    config: Config,
    scenario: Scenario = Scenario(),
    *,
    progress: Callable[[int, int, str], None] | None = None,
    use_cache: bool = True,
    workers: int | None = None,
) -> Reproduction:
    """Run every experiment of the reproduction.

    Parameters
    ----------
    config
        The design model and nominal plant (normally the ``sun2013`` preset).
    scenario
        Lengths, seeds and study grids.
    progress
        Called as ``progress(done, total, label)``: first ``(0, total, "design ...")``
        before anything is computed, then before each step with what it is doing now
        (``done`` unchanged) and after it with ``done`` one higher (the CLI draws a bar).
    use_cache
        Whether the H-infinity design may come from the disk cache.
    workers
        How many processes share the runs (None: the cores, at most 2). With two, Table I
        on the stationary road and the baseline comparison run in a forked child beside
        the rest, their tables and progress sent back; every run is the same wherever it
        runs, so the reproduction is too. 1: everything in this process, in order (what a
        program whose other threads may hold locks should ask for: a fork copies only
        the calling thread).

    Returns
    -------
    Reproduction

    Examples
    --------
    A very short reproduction on the quarter car (the full one takes minutes):

    >>> from ridelab.config import load_config
    >>> rep = reproduce_sun2013(load_config("sun2013-quarter"),
    ...                         Scenario(t_bump=0.5, t_random=0.5, seeds=(1,), masses=(250.0,),
    ...                                  n_theta=2, real_preset=None))
    >>> rep.n_runs, sorted(rep.timings)            # simulations; wall times (s)
    (42, ['design_s', 'runs_s'])
    """
    from ridelab.synthesis import load_or_design

    workers = checked_processes(workers, "workers")
    lo, hi = config.controller.theta_min, config.controller.theta_max
    thetas = scenario.theta1 or tuple(np.linspace(lo, hi, scenario.n_theta))
    total = (
        len(SYSTEMS)  # Fig. 3-4
        + len(scenario.masses)  # Fig. 5
        + 1  # normalised adaptation
        + len(SYSTEMS) * len(scenario.seeds)  # Table I over seeds
        + 2 * len(thetas)  # mismatch study
        + len(SYSTEMS) * len(scenario.seeds)  # Table I over seeds on the stationary road
        + 2 * len(BASELINES)  # baseline comparison on two roads
        + 1  # robustness margins
        + (2 * len(SYSTEMS) * (1 + len(scenario.real_road_classes))  # paper vs real actuator
           if _compares_real(config, scenario) else 0)
    )  # fmt: skip
    done = 0

    def stage(label: str) -> None:
        if progress is not None:
            progress(done, total, label)

    def tick(label: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, label)

    # On a fresh install the kernels compile in a child process while the designs solve.
    warm_kernels_in_background()
    # the first report comes before the first solve (seconds cold), then one per step
    stage("design: H-infinity LMIs")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    design = load_or_design(config, use_cache=use_cache)
    car = build_vehicle(config)
    # every controller made once, before any run (each design solved once, while the
    # kernels compile), and used on every road
    made = make_controllers(
        config, (*SYSTEMS, *BASELINES, *ROBUST_SYSTEMS), design=design, use_cache=use_cache,
        stage=stage,
    )  # fmt: skip
    ctrl = {name: _made_or_make(made, name, config, design, use_cache) for name in SYSTEMS}
    timings["design_s"] = time.perf_counter() - t0
    if compiling_in_background():  # the first run would wait idle: the metrics' kernels now
        warm_up_metrics()
    normalised = apply_overrides(config, {"controller.adaptation": "normalised"})

    roads = {
        seed: make_road(
            "random", car, t_end=scenario.t_random, dt=1e-3, seed=seed,
            method=scenario.road_method,
        )
        for seed in scenario.seeds
    }  # fmt: skip
    stationary_roads = {
        seed: stationary_road(car, scenario, seed, scenario.baseline_road_class)
        for seed in scenario.seeds
    }

    plan = _Runs(
        config=config, scenario=scenario, design=design, made=made, ctrl=ctrl,
        normalised=normalised, roads=roads, stationary_roads=stationary_roads,
        thetas=thetas, car=car, use_cache=use_cache,
    )  # fmt: skip

    def relay(message: tuple[str, str]) -> None:
        (tick if message[0] == "tick" else stage)(message[1])

    t1 = time.perf_counter()
    # the kernels loaded before the fork, so that both processes have them
    load_kernels()
    # the runs the report draws here; the comparison tables beside them in a forked child
    # (each run is the same wherever it runs: seeded roads, one BLAS thread in the command)
    paper, tables = run_beside(partial(_paper_runs, plan), partial(_table_runs, plan),
                               on_message=relay, processes=workers)  # fmt: skip
    timings["runs_s"] = time.perf_counter() - t1
    return Reproduction(
        config=config,
        scenario=scenario,
        design=design,
        bump=paper["bump"],
        mass=paper["mass"],
        adaptation=paper["adaptation"],
        random=paper["random"],
        table1=_table1(paper["random"]),
        table1_seeds=paper["table1_seeds"],
        mismatch=paper["mismatch"],
        baselines=tables["baselines"],
        robustness=paper["robustness"],
        stationary=tables["stationary"],
        real=paper["real"],
        real_config=paper["real_config"],
        real_margins=paper["real_margins"],
        real_skipped=_real_skipped(config, scenario),
        timings=timings,
        n_runs=done,
    )


_VS_PASSIVE = ("rms_z_acc", "a_w_cg", "a_w_pitch", "a_w_roll", "max_tyre_load_rms_ratio")
"""Columns of :func:`baseline_comparison` that also get a ``*_vs_passive_pct``."""


def _comparison_row(res: SimResult) -> dict[str, Any]:
    """The numbers a comparison table reads off one run (SI; NaN where a quantity does not
    apply: rotations of a car without them, the spool ratio without a travel limit)."""
    m = res.metrics
    rot = m["comfort"].get("rotation", {})
    eff = m["effort"]
    xv_max = res.config.actuator.xv_max
    valve_peak = float(np.max(eff["valve_peak"]))
    nan = float("nan")
    return {
        "a_w_cg": m["comfort"]["seats"]["cg"]["a_w"],
        "a_w_pitch": rot["pitch"]["a_w"] if "pitch" in rot else nan,
        "a_w_roll": rot["roll"]["a_w"] if "roll" in rot else nan,
        "max_tyre_load_rms_ratio": m["road_holding"]["max_rms_ratio"],
        **{f"rms_{key}": m["rms"][key] for key in TABLE_KEYS},
        "max_travel_ratio": m["suspension"]["max_ratio"],
        "peak_force": float(np.max(m["actuator"]["peak_force"])),
        "peak_force_ratio": float(np.max(eff["force_peak"])) / res.config.actuator.max_force,
        "peak_valve": valve_peak,
        "peak_valve_ratio": valve_peak / xv_max if xv_max is not None else nan,
        "peak_flow": float(np.max(eff["flow_peak"])),
        "peak_supply_power": eff["supply_power_peak"],
        "peak_pressure_ratio": float(np.max(eff["pressure_ratio_peak"])),
        "rms_e1": float(np.sqrt(np.mean(res.e1**2))),
        # the run's validity verdict, one definition for every table (ridelab.metrics)
        "verdict": m["sim"]["verdict"],
        "valid": verdict_label(m["sim"]["verdict"], m["sim"]["reasons"]),
        "reasons": ",".join(r["code"] for r in m["sim"]["reasons"]),
        "status": "ok",
    }


def stationary_road(car: Any, scenario: Scenario, seed: int, road_class: str) -> Any:
    """The stationary road of the reproduction: ISO 8608 ``road_class`` from the band-limited
    ``scenario.stationary_method`` generator, left and right tracks with the isotropic-surface
    coherence, ``scenario.t_random`` long on the 1 ms grid, for ``car``."""
    return make_road(
        "random", car, t_end=scenario.t_random, dt=1e-3, seed=seed,
        method=scenario.stationary_method, road_class=road_class, coherence="isotropic",
    )  # fmt: skip


def _real_skipped(config: Config, scenario: Scenario) -> str:
    """Why the reproduction does not compare the config's actuator with
    ``scenario.real_preset`` ('' when it does): the preset is a full car, and comparing it
    with itself says nothing."""
    if scenario.real_preset is None:
        return "the scenario names no real_preset"
    if config.vehicle.model != "full":
        model = config.vehicle.model
        return f"`{scenario.real_preset}` is a full car and `{config.name}` a {model} car"
    if config.name == scenario.real_preset:
        return f"the reproduced config is `{config.name}` itself"
    return ""


def _compares_real(config: Config, scenario: Scenario) -> bool:
    return not _real_skipped(config, scenario)


def actuator_comparison(
    configs: dict[str, Config],
    roads: dict[str, tuple[Any, float]],
    *,
    controllers: Sequence[str] = SYSTEMS,
    tick: Callable[[str], None] | None = None,
    stage: Callable[[str], None] | None = None,
    use_cache: bool = True,
) -> pd.DataFrame:
    """The same controllers on the same roads with each config's car and actuator (each
    designed for its own config): :func:`baseline_comparison`'s rows with a ``config``
    column. ``roads`` maps a label to ``(road, t_end)`` (a name or a built road, s);
    ``tick`` and ``stage`` are :func:`baseline_comparison`'s (``stage`` is also called
    before each config's design).

    The peak valve flow, spool opening, supply power and load pressure columns are what
    distinguishes an actuator that could be built from one that could not.
    """
    import pandas as pd

    from ridelab.synthesis import load_or_design

    tables = []
    for label, cfg in configs.items():
        if stage is not None:
            stage(f"design: {label}")
        design = load_or_design(cfg, use_cache=use_cache)
        for road_label, (road, t_end) in roads.items():
            table = baseline_comparison(
                cfg, {road_label: road}, t_end=t_end, design=design, controllers=controllers,
                tick=tick, stage=stage, use_cache=use_cache,
            )  # fmt: skip
            table.insert(0, "config", label)
            tables.append(table)
    return pd.concat(tables, ignore_index=True)


VALVE_PARAMS = ("actuator.Ps", "actuator.A", "actuator.kv")
"""The valve-gain parameters of :func:`valve_margins`."""


def valve_margins(
    config: Config, systems: Sequence[str] = ("backstepping", "arc"), *, use_cache: bool = True
) -> dict[str, Any]:
    """Stability interval (ratios to nominal, searched within [0.5, 1.5]) of each force
    loop of ``systems`` in each of :data:`VALVE_PARAMS`: ``{system: {param: (lower,
    upper)}}``, or ``{system: "failed: ..."}``. Cheap (the linearised loop's eigenvalues)."""
    from ridelab.analysis import stability_margins

    out: dict[str, Any] = {}
    for name in systems:
        try:
            ctrl = make_controller(name, config, use_cache=use_cache)
            m = stability_margins(config, ctrl, VALVE_PARAMS)
        except RidelabError as exc:
            out[name] = f"failed: {exc}"
            continue
        out[name] = {key: (m.param(key).lower, m.param(key).upper) for key in VALVE_PARAMS}
    return out


def make_controllers(
    config: Config,
    names: Sequence[str],
    *,
    design: Any = None,
    use_cache: bool = True,
    stage: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Each controller of ``names`` made once for ``config``: ``{name: Controller}``, or
    ``{name: RidelabError}`` for one that cannot be made (raised again where it is used,
    so that it fails only its own runs). ``stage`` is called with ``"design: NAME"``
    before each (a first design can take seconds).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> made = make_controllers(load_config("sun2013-quarter"), ["passive", "skyhook", "nope"])
    >>> sorted(made), type(made["nope"]).__name__
    (['nope', 'passive', 'skyhook'], 'ConfigError')
    """
    out: dict[str, Any] = {}
    for name in dict.fromkeys(names):
        if stage is not None:
            stage(f"design: {name}")
        try:
            out[name] = make_controller(name, config, design=design, use_cache=use_cache)
        except RidelabError as exc:
            out[name] = exc
    return out


def _made_or_make(
    made: Mapping[str, Any] | None, name: str, config: Config, design: Any, use_cache: bool
) -> Any:
    """The controller ``name`` from ``made`` (raising the error it holds), or made now."""
    if made is None or name not in made:
        return make_controller(name, config, design=design, use_cache=use_cache)
    ctrl = made[name]
    if isinstance(ctrl, RidelabError):
        raise ctrl
    return ctrl


def baseline_comparison(
    config: Config,
    roads: dict[str, Any],
    *,
    t_end: float,
    design: Any = None,
    controllers: Sequence[str] = BASELINES,
    tick: Callable[[str], None] | None = None,
    stage: Callable[[str], None] | None = None,
    use_cache: bool = True,
    made: Mapping[str, Any] | None = None,
) -> pd.DataFrame:
    """Every controller of ``controllers`` on every road: ISO 2631-1 a_w at the CG and in
    pitch and roll, dynamic tyre load, RMS body motion and acceleration, suspension use,
    actuator effort (peak force and its ratio to Ps A, spool opening and its ratio to
    xv_max, valve flow, supply power, load pressure / Ps, RMS force-tracking error), with
    the run's validity ``verdict`` (valid / caution / invalid,
    :func:`ridelab.metrics.run_verdict`), a ``valid`` column that names its reasons with
    their figures (e.g. ``"caution: tyre pulls 2.9 % of the run"``) and ``status`` for runs
    that could not be made.

    Returns a pandas DataFrame, one row per (road, controller), with ``*_vs_passive_pct``
    improvements (positive = better than passive on that road).

    ``roads`` maps a label to a :class:`~ridelab.roads.Road` built for the config's car;
    ``t_end`` is the length of every run (s).

    Parameters
    ----------
    config
        The design model and plant.
    roads
        ``{label: Road}``, each built for the config's car.
    t_end
        Length of every run (s).
    design
        The H-infinity design of the controllers that need one; None: loaded or solved.
    controllers
        Controller names, passive first (the improvements are against it).
    tick
        Called with a label after each run (a progress bar).
    stage
        Called with the same label before each run, design included (what is being done
        now: a controller's first design can take seconds).
    use_cache
        Whether a design may come from the disk cache.
    made
        Controllers already made for ``config`` (:func:`make_controllers`), by name; the
        others are made here.

    Examples
    --------
    >>> import ridelab
    >>> cfg = ridelab.load_config("sun2013")
    >>> bump = ridelab.make_road("bump", ridelab.build_vehicle(cfg), start=0.1)
    >>> df = baseline_comparison(cfg, {"bump": bump}, t_end=0.5,
    ...                          controllers=("passive", "skyhook", "arc"))
    >>> df[["road", "system", "verdict"]].values.tolist()
    [['bump', 'passive', 'valid'], ['bump', 'skyhook', 'valid'], ['bump', 'arc', 'valid']]
    >>> "a_w_cg_vs_passive_pct" in df
    True
    """
    import pandas as pd

    rows = []
    for road_name, road in roads.items():
        passive = None
        for name in controllers:
            row: dict[str, Any] = {"road": road_name, "system": name}
            if stage is not None:
                stage(f"{road_name}: {name}")
            try:
                ctrl = _made_or_make(made, name, config, design, use_cache)
                res = simulate(config, ctrl, road, t_end=t_end)
            except RidelabError as exc:  # a design or run that cannot be made: say so
                row["status"] = f"failed: {exc}"
                rows.append(row)
                if tick is not None:
                    tick(f"{road_name}: {name}")
                continue
            row.update(_comparison_row(res))
            if name == "passive":
                passive = row
            elif passive is not None:
                for key in _VS_PASSIVE:
                    row[f"{key}_vs_passive_pct"] = _improvement(row[key], passive[key])
            rows.append(row)
            if tick is not None:
                tick(f"{road_name}: {name}")
    return pd.DataFrame(rows)


ROBUST_SYSTEMS = ("backstepping", "arc", "arc-robust")
"""The force loops whose stability margins the reproduction reports."""

ROBUST_PARAMS = ("actuator.Ps", "actuator.A", "actuator.kv", "theta1", "vehicle.M")
"""Plant parameters of the margins (ratios to nominal; kv at a fixed theta1)."""

SMALL_RAM = 0.92
"""The ram-area ratio of the failure case: 8 % less area than the force loop believes."""


def robustness_study(
    config: Config,
    *,
    design: Any = None,
    use_cache: bool = True,
    made: Mapping[str, Any] | None = None,
) -> dict:
    """Stability margins of :data:`ROBUST_SYSTEMS` in :data:`ROBUST_PARAMS` (and over the
    default tolerance box), the (Ps, A) stability map of ARC, and the small-ram case run as
    a user would: refused by ``simulate``, then run with ``allow_unstable`` and flagged.

    Returns ``{"margins": {name: StabilityMargins}, "map": StabilityMap, "small_ram":
    {name: {"refused": message or None, "stable", "limits_exceeded", "peak_travel_ratio"}}}``.

    Parameters
    ----------
    config
        The design model and nominal plant.
    design
        The H-infinity design; None: loaded or solved.
    use_cache
        Whether it may come from the disk cache.
    made
        Controllers already made for ``config`` (:func:`make_controllers`), by name.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> study = robustness_study(load_config("sun2013-quarter"))
    >>> list(study["margins"]), study["map"].max_real.shape
    (['backstepping', 'arc', 'arc-robust'], (25, 25))
    >>> small = study["small_ram"]["arc"]          # 8 % less ram area than designed for
    >>> small["refused"] is not None, small["stable"]
    (True, False)
    """
    from ridelab.analysis import stability_margins

    g, th1 = config.controller, config.actuator.alpha
    box = {"actuator.Ps": (0.8, 1.2), "actuator.kv": (0.9, 1.1), "actuator.A": (0.95, 1.05),
           "theta1": (g.theta_min / th1, g.theta_max / th1)}  # fmt: skip
    margins: dict[str, Any] = {}  # StabilityMargins, or "failed: ..."
    small: dict[str, dict[str, Any]] = {}
    for name in ROBUST_SYSTEMS:
        try:
            ctrl = _made_or_make(made, name, config, design, use_cache)
            margins[name] = stability_margins(config, ctrl, ROBUST_PARAMS, box=box)
        except RidelabError as exc:
            margins[name] = f"failed: {exc}"
            continue
        plant = {"actuator.A": config.actuator.A * SMALL_RAM}
        row: dict[str, Any] = {"refused": None}
        try:
            simulate(config, ctrl, "bump", t_end=3.0, plant=plant)
        except SimulationError as exc:
            row["refused"] = str(exc)
        try:
            res = simulate(config, ctrl, "bump", t_end=3.0, plant=plant, allow_unstable=True)
            sim = res.metrics["sim"]
            row["stable"] = sim["stable"]
            row["peak_travel_ratio"] = sim["limits"]["travel"]["worst_ratio"]
            row["limits_exceeded"] = [k for k, v in sim["limits"].items() if v["exceeded"]]
            row["verdict"] = verdict_label(sim["verdict"], sim["reasons"])
        except SimulationError as exc:  # diverged even when allowed: that is the result
            row.update(stable=False, diverged=str(exc), limits_exceeded=[])
        small[name] = row
    ratios = np.linspace(0.7, 1.3, 25)
    arc = margins.get("arc")
    smap = None if isinstance(arc, str) or arc is None else arc.stability_map(
        "actuator.Ps", "actuator.A", ratios, ratios)  # fmt: skip
    return {"margins": margins, "map": smap, "small_ram": small}


def seed_summary(
    table1_seeds: pd.DataFrame,
    keys: Sequence[str] = TABLE_KEYS,
    *,
    columns: Sequence[str] | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Mean and standard deviation over seeds of each RMS value (``rms_{key}``), or of the
    given ``columns``, per system (in the order the systems first appear).

    Parameters
    ----------
    table1_seeds
        Table I over seeds (``Reproduction.table1_seeds``): ``system`` and ``rms_*``
        columns.
    keys
        Body keys of the ``rms_{key}`` columns (m, rad, m/s², rad/s²).
    columns
        Columns to summarise instead of ``rms_{key}``.

    Examples
    --------
    >>> import pandas as pd
    >>> seeds = pd.DataFrame({"system": ["passive", "passive", "arc", "arc"],
    ...                       "rms_z": [0.010, 0.014, 0.006, 0.008]})       # m
    >>> mean, std = seed_summary(seeds, ["z"])
    >>> mean["rms_z"].round(4).to_dict(), std["rms_z"].round(4).to_dict()
    ({'passive': 0.012, 'arc': 0.007}, {'passive': 0.0028, 'arc': 0.0014})
    """
    cols = list(columns) if columns is not None else [f"rms_{k}" for k in keys]
    grouped = table1_seeds.groupby("system", sort=False)[cols]
    return grouped.mean(), grouped.std(ddof=1)
