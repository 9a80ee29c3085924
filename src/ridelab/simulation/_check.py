"""``check_controller``: test a controller before a long study, in the spirit of
Gymnasium's ``check_env``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ridelab.config import Config, load_config
from ridelab.controllers import Controller, Law, LinearLaw, SampledLaw, fast_refusal, law_of
from ridelab.errors import ControllerError, RidelabError, SimulationError
from ridelab.sensors import sensor_set
from ridelab.simulation._api import simulate
from ridelab.simulation._engine import user_reset, user_step
from ridelab.simulation._result import CSV_COLUMNS, SimResult
from ridelab.simulation._sampled_law import preview_of
from ridelab.vehicles import build_vehicle

__all__ = ["ControllerCheck", "check_controller"]


@dataclass
class ControllerCheck:
    """What :func:`check_controller` found.

    Attributes
    ----------
    kind : the label of the typed law the engine runs (``linear | sampled | force_loop |
        continuous``; ``invalid`` for a law it has no model of, see ``problems``).
    fast : whether the compiled engine runs the controller as it defines itself.
    fast_vs_reference : worst difference of any output column between the fast and the
        scipy path, relative to that column's peak (nan if not compared).
    worst_column : the column where it occurs.
    problems : what failed (empty when the controller passed).
    notes : what was checked and skipped.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> from ridelab.simulation import check_controller
    >>> chk = check_controller(make_controller("skyhook", load_config("sun2013")), "sun2013")
    >>> chk.kind, chk.fast, chk.passed, chk.problems
    ('linear', True, True, [])
    """

    kind: str
    fast: bool
    fast_vs_reference: float = float("nan")
    worst_column: str = ""
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.problems


def _worst(a: SimResult, b: SimResult) -> tuple[float, str]:
    worst = (0.0, "")
    for name in CSV_COLUMNS:
        peak = float(np.max(np.abs(b.columns[name])))
        if peak > 0:
            worst = max(worst, (float(np.max(np.abs(a.columns[name] - b.columns[name]))) / peak,
                                name))  # fmt: skip
    return worst


def check_controller(
    controller: Controller,
    config: Config | str | Path = "sun2013",
    *,
    t_end: float = 1.0,
    road: str = "bump",
    tolerance: float = 1e-5,
    seed: int = 0,
    raise_on_failure: bool = True,
    **simulate_options: Any,
) -> ControllerCheck:
    """Check a controller against the contract on the car of ``config``.

    Checks, in order: the engine can tell what the controller is and whether the fast path
    honours it (:func:`ridelab.controllers.fast_refusal`); output sizes and sensors fit the
    car; a sampled law's ``step`` returns a finite force of the right shape; a run on
    ``road`` is finite and repeats bit for bit from the same ``seed``; the compiled run
    agrees with the scipy reference to ``tolerance`` of each output column's peak.

    Parameters
    ----------
    controller
        The controller to check.
    config
        The car (a :class:`~ridelab.config.Config`, preset name or TOML file).
    t_end
        Length of the test runs (s).
    tolerance
        Allowed fast-vs-reference difference, relative to each column's peak.
    raise_on_failure
        Raise a :class:`~ridelab.errors.SimulationError` naming the first problem (default);
        otherwise return the report with ``problems`` filled in.
    **simulate_options
        Passed to :func:`ridelab.simulate` (``design=``, ``plant=``, ``output_dt=`` ...).
    road
        Road name of the test runs (built with ``road_options`` from ``simulate_options``).
    seed
        Seed of the test runs (a sampled law's streams and sensor noise).

    Examples
    --------
    >>> import numpy as np
    >>> from ridelab.controllers import LinearController
    >>> sky = LinearController([], np.zeros((0, 1)), np.zeros((1, 0)), [[-2000.0]],
    ...                        ["zc1_dot"], name="skyhook")
    >>> check_controller(sky, "sun2013-quarter").passed
    True
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    car = build_vehicle(cfg)
    why = fast_refusal(controller)
    try:
        offer: Law | None = law_of(controller)
    except SimulationError:  # a law the engine has no model of: the refusal says which
        offer = None
    report = ControllerCheck(kind=offer.label if offer else "invalid", fast=why is None)
    if offer is None and why is not None:
        report.problems.append(why)
    elif why is not None:
        report.notes.append(f"fast path refused: {why}")
    if controller.n_corners != car.n_corners:
        report.problems.append(
            f"the controller has {controller.n_corners} outputs, the car {car.n_corners}"
        )
    sensors = getattr(controller, "sensors", None)
    if sensors is not None and not report.problems:
        try:
            s = sensor_set(car, sensors)
            if isinstance(offer, LinearLaw):
                offer.law.sensor_set(car)
            report.notes.append(f"sensors: {', '.join(s.names)}")
            if any(s.privileged):
                priv = [n for n, p in zip(s.names, s.privileged, strict=True) if p]
                report.notes.append(f"privileged (not measurable on a car): {', '.join(priv)}")
        except RidelabError as exc:
            report.problems.append(str(exc))
    if isinstance(offer, SampledLaw) and not report.problems:
        sampled = offer.law
        try:
            state = user_reset(sampled, np.random.default_rng(seed))
            pv = preview_of(sampled)
            p = s.size + (pv.size(car) if pv is not None else 0)  # the preview follows
            for y in (np.zeros(p), np.random.default_rng(seed).normal(size=p)):
                _, state = user_step(sampled, 0.0, y, state, (car.n_corners,))
        except ControllerError as exc:
            report.problems.append(str(exc))
    if not report.problems:
        opts = {"t_end": t_end, "seed": seed, **simulate_options}
        methods = ("fast", "scipy") if report.fast else ("scipy",)
        runs = {}
        for method in methods:
            try:
                runs[method] = simulate(cfg, controller, road, method=method, **opts)
            except RidelabError as exc:
                report.problems.append(f"{method} run failed: {exc}")
        first = runs.get(methods[0])
        if first is not None:
            if not all(np.all(np.isfinite(v)) for v in first.columns.values()):
                report.problems.append("a run produced non-finite outputs")
            again = simulate(cfg, controller, road, method=methods[0], **opts)
            if not all(np.array_equal(first.columns[k], again.columns[k]) for k in CSV_COLUMNS):
                report.problems.append(
                    f"two {methods[0]} runs with seed {seed} differ: the controller is not "
                    "deterministic (keep all randomness in reset(rng) / the run's seed)"
                )
        if "fast" in runs and "scipy" in runs:
            err, col = _worst(runs["fast"], runs["scipy"])
            report.fast_vs_reference, report.worst_column = err, col
            if err > tolerance:
                report.problems.append(
                    f"fast and scipy paths differ by {err:.2e} of the peak of column {col} "
                    f"(tolerance {tolerance:g}): the compiled law is not the defined one"
                )
    if raise_on_failure and report.problems:
        raise SimulationError(
            f"controller {getattr(controller, 'name', '?')!r} failed check_controller: "
            f"{report.problems[0]}"
        )
    return report
