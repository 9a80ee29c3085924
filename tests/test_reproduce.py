"""`ridelab reproduce` on a shortened scenario: every file, non-empty figures, and the
paper's qualitative claims checked as numbers."""

from __future__ import annotations

import collections
import itertools

import numpy as np
import pandas as pd
import pytest

from ridelab import _fork
from ridelab.cli import main
from ridelab.config import load_config
from ridelab.experiments import DECISIONS, SYSTEMS, Scenario, reproduce_sun2013
from ridelab.reporting.sun2013_figures import FIGURES, pixel_variance
from ridelab.reporting.sun2013_report import OUTPUT_FILES

SHORT = Scenario(t_bump=3.0, t_random=2.0, seeds=(1, 2), masses=(1100.0, 1300.0), n_theta=3)


@pytest.fixture(scope="module")
def rep_progress():
    calls: list[tuple[int, int, str]] = []
    rep = reproduce_sun2013(
        load_config("sun2013"), SHORT, progress=lambda *call: calls.append(call)
    )
    return rep, calls


@pytest.fixture(scope="module")
def rep(rep_progress):
    return rep_progress[0]


def test_progress_is_reported_before_the_first_solve_and_before_every_step(rep_progress):
    rep, calls = rep_progress
    total = rep.n_runs
    # the first report comes before anything is computed, and already knows the total
    assert calls[0] == (0, total, "design: H-infinity LMIs")
    assert all(t == total for _, t, _ in calls)
    assert calls[-1][0] == total
    # every step is announced (done unchanged, its label) before it counts (done + 1); two
    # processes run steps at once, so the announcement need not come just before
    announced: collections.Counter[str] = collections.Counter()
    for prev, call in itertools.pairwise(calls):
        assert call[0] in (prev[0], prev[0] + 1)
        if call[0] == prev[0] + 1:
            assert announced[call[2]] > 0, (prev, call)
            announced[call[2]] -= 1
        else:
            announced[call[2]] += 1
    steps = [c for p, c in itertools.pairwise(calls) if c[0] == p[0] + 1]
    assert len(steps) == total


def test_the_forked_reproduction_equals_the_serial_one(rep, tmp_path, monkeypatch):
    """Half the runs in a forked child (workers=2, the default on two cores) give exactly
    the reproduction of one process: every table and every run's histories."""
    import os

    from ridelab.experiments import _sun2013

    where = tmp_path / "baselines.pid"
    real_comparison = _sun2013.baseline_comparison

    def recorded(*args, **kwargs):  # type: ignore[no-untyped-def]
        with where.open("a") as f:  # each call's process (the real actuator's calls it too)
            f.write(f"{os.getpid()}\n")
        return real_comparison(*args, **kwargs)

    def pids() -> set[int]:
        found = {int(line) for line in where.read_text().split()}
        where.unlink()
        return found

    monkeypatch.setattr(_sun2013, "baseline_comparison", recorded)
    serial = reproduce_sun2013(load_config("sun2013"), SHORT, workers=1)
    assert pids() == {os.getpid()}
    if _fork.cores() >= 2:
        forked = reproduce_sun2013(load_config("sun2013"), SHORT, workers=2)
        assert len(pids() - {os.getpid()}) == 1  # the comparison tables ran in a child
    else:  # pragma: no cover - one core: the fixture's was serial too
        forked = rep
    assert serial.n_runs == forked.n_runs == rep.n_runs
    for name in ("table1", "table1_seeds", "mismatch", "baselines", "stationary", "real"):
        a, b = getattr(serial, name), getattr(forked, name)
        if isinstance(a, pd.DataFrame):
            pd.testing.assert_frame_equal(a, b, check_exact=True)
        else:
            assert a == b
    for group in ("bump", "random", "mass", "adaptation"):
        for key, run in getattr(serial, group).items():
            other = getattr(forked, group)[key]
            for field in ("t", "x", "x_dot", "f", "u", "theta_hat"):
                np.testing.assert_array_equal(getattr(run, field), getattr(other, field))
    assert serial.robustness["small_ram"] == forked.robustness["small_ram"]
    np.testing.assert_array_equal(
        serial.robustness["map"].max_real, forked.robustness["map"].max_real
    )


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_workers_must_be_a_positive_integer(bad):
    from ridelab.errors import ConfigError

    with pytest.raises(ConfigError, match="workers must be an integer >= 1"):
        reproduce_sun2013(load_config("sun2013"), SHORT, workers=bad)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    return out


def test_every_file_is_written(written):
    for name in OUTPUT_FILES:
        path = written / name
        assert path.is_file() and path.stat().st_size > 0, name
    assert not list(written.glob(".*.tmp"))  # no temporary files left behind


def test_figures_are_not_empty(written):
    for name in FIGURES:
        # a blank canvas has variance 0; axes, text and curves give ~1e-2
        assert pixel_variance(written / f"{name}.png") > 1e-3, name
        assert (written / f"{name}.pdf").read_bytes().startswith(b"%PDF")


def test_report_lists_every_decision_and_embeds_figures(written):
    md = (written / "report.md").read_text()
    html = (written / "report.html").read_text()
    for d in DECISIONS:
        assert d.title in md and d.title in html, d.title
    assert "Where this differs from the paper" in md
    # every figure plus the frequency-response plot and the stability map, embedded:
    # readable offline
    assert html.count("data:image/png;base64,") == len(FIGURES) + 2
    for name in [*FIGURES, "frequency_response", "robustness_map"]:
        assert f"({name}.png)" in md
    assert "ISO 2631-1" in md and "lift-off" in md


def test_active_systems_reduce_bump_peaks(rep):
    passive = rep.bump["passive"].metrics["peak"]
    for name in ("backstepping", "arc"):
        peak = rep.bump[name].metrics["peak"]
        for key in ("z", "theta", "phi"):
            assert peak[key] < passive[key], (name, key)


def test_suspension_spaces_within_limit(rep):
    for name, res in rep.bump.items():
        assert res.metrics["suspension"]["max_ratio"] < 1.0, name


def test_mass_study_bounded_and_settles(rep):
    for M, res in rep.mass.items():
        assert res.config.vehicle.M == M
        assert res.metrics["peak"]["z"] < 2 * rep.bump["passive"].metrics["peak"]["z"]
        # back at rest at the end of the run: the bump's energy has been dissipated
        assert np.max(np.abs(res.x[-1])) < 1e-3 * np.max(np.abs(res.x))


def test_table1_finite_and_reproducible(rep):
    table = rep.table1
    assert list(table["system"]) == list(SYSTEMS)
    values = table.filter(like="rms_").to_numpy()
    assert np.all(np.isfinite(values)) and np.all(values > 0)
    again = reproduce_sun2013(load_config("sun2013"), SHORT).table1
    pd.testing.assert_frame_equal(table, again)  # same seed -> the same numbers, exactly
    assert set(rep.table1_seeds["seed"]) == set(SHORT.seeds)


def test_adaptation_extension_shows_the_finding(rep):
    paper, norm = rep.adaptation["paper"].theta_hat, rep.adaptation["normalised"].theta_hat
    assert abs(paper[-1] - paper[0]) < 1e-9 * paper[0]
    assert abs(norm[-1] - norm[0]) > 1e-2 * norm[0]


def test_mismatch_study_covers_the_bounds(rep):
    c = rep.config.controller
    ok = rep.mismatch[rep.mismatch["status"] == "ok"]
    assert ok["theta1"].min() == pytest.approx(c.theta_min)
    assert ok["theta1"].max() == pytest.approx(c.theta_max)
    assert set(ok["system"]) == {"backstepping", "arc"}
    assert np.all(np.isfinite(ok["random_rms_e1"]))


def test_theta1_overrides_keep_the_valve_constant():
    from ridelab.config import apply_overrides, theta1_overrides

    cfg = load_config("sun2013")
    plant = apply_overrides(cfg, theta1_overrides(cfg, 1.0e12))
    assert plant.actuator.alpha == 1.0e12
    assert plant.actuator.kv == pytest.approx(cfg.actuator.kv, rel=1e-15)


def test_decisions_page_lists_every_decision():
    from pathlib import Path

    page = (Path(__file__).parent.parent / "docs" / "decisions.md").read_text()
    for d in DECISIONS:
        assert f"| {d.title} |" in page, d.title


@pytest.mark.parametrize("preset", ["sun2013-half", "sun2013-quarter"])
def test_reproduce_runs_for_smaller_cars(preset, tmp_path):
    from ridelab.reporting.sun2013_report import write_reproduction

    short = Scenario(t_bump=2.0, t_random=1.0, seeds=(1,), masses=(250.0,), n_theta=2)
    rep = reproduce_sun2013(load_config(preset), short)
    write_reproduction(rep, tmp_path)
    for name in OUTPUT_FILES:
        assert (tmp_path / name).is_file(), name
    # the actuator comparison needs the full car: said, not left out silently
    assert rep.real is None and "is a full car" in rep.real_skipped
    assert "not made" in (tmp_path / "real_actuator.csv").read_text()
    md = (tmp_path / "report.md").read_text()
    assert "A car that could exist" in md and rep.real_skipped in md
    from ridelab.reporting.sun2013_figures import _body_panels

    # one panel per body coordinate the car has (a quarter car: heave only)
    panels = [key for key, _ in _body_panels(rep)]
    assert panels == list(rep.bump["passive"].vehicle.body_labels)
    assert pixel_variance(tmp_path / "fig3_body_motion.png") > 1e-3


def test_baseline_comparison_covers_every_controller_on_both_roads(rep, written):
    from ridelab.experiments import BASELINES

    table = rep.baselines
    assert len(table["road"].unique()) == 2
    for road, rows in table.groupby("road"):
        assert list(rows["system"]) == list(BASELINES), road
        assert set(rows["status"]) == {"ok"}, rows[["system", "status"]]
        by = rows.set_index("system")
        # the Riccati designs weight comfort: they beat passive on ISO-weighted acceleration
        for name in ("lqr", "lqg"):
            assert by.loc[name, "a_w_cg_vs_passive_pct"] > 10.0, (road, name)
        assert set(by["verdict"]) <= {"valid", "caution", "invalid"}
        assert all(v.startswith(lv) for v, lv in zip(by["valid"], by["verdict"], strict=True))
    md = (written / "report.md").read_text()
    assert "Baselines — every controller" in md and "hinf-of" in md
    assert (written / "baselines.md").read_text().count("\n") == 2 + 2 * len(BASELINES)


def test_baseline_comparison_on_the_paper_road_is_table_one_road(rep):
    """The comparison's "paper random road" is Table I's (the first seed's white-velocity
    road): its rows of Table I's systems are those runs' numbers, exactly (the same road,
    controller and length), which an exchange of the two roads would break."""
    base = rep.baselines[rep.baselines["road"] == "paper random road"].set_index("system")
    for name in SYSTEMS:
        run = rep.random[name].metrics
        assert base.loc[name, "rms_z_acc"] == run["rms"]["z_acc"], name
        assert base.loc[name, "a_w_cg"] == run["comfort"]["seats"]["cg"]["a_w"], name


def test_robustness_section_shows_margins_and_the_small_ram_failure(rep, written):
    from ridelab.experiments import ROBUST_SYSTEMS

    rob = rep.robustness
    assert set(rob["margins"]) == set(ROBUST_SYSTEMS)
    arc, bs = rob["margins"]["arc"], rob["margins"]["backstepping"]
    # the valve-gain errors bound both; backstepping is the more fragile
    assert arc.param("actuator.A").lower > 0.9 and bs.param("actuator.A").lower >= (
        arc.param("actuator.A").lower
    )
    assert arc.param("theta1").lower == 0.5 and arc.param("theta1").upper == 1.5
    for name in ("arc", "backstepping"):  # the A -8 % plant: refused, then flagged
        row = rob["small_ram"][name]
        assert row["refused"] and "unstable" in row["refused"]
        assert row["stable"] is False
    md = (written / "report.md").read_text()
    assert "Robustness — stability margins" in md and "The ram 8 % smaller" in md


def test_stationary_table_is_table1_on_the_iso_road_over_seeds(rep, written):
    """Table I's systems on ISO 8608 class C, band-limited, isotropic coherence, every seed:
    one row re-run here from a road built by hand says the table is what it claims."""
    from ridelab import simulate
    from ridelab.roads import make_road
    from ridelab.vehicles import build_vehicle

    table = rep.stationary
    assert set(table["status"]) == {"ok"}
    for seed, rows in table.groupby("seed"):
        assert list(rows["system"]) == list(SYSTEMS), seed
    assert set(table["seed"]) == set(SHORT.seeds)
    cfg = load_config("sun2013")
    road = make_road("random", build_vehicle(cfg), t_end=SHORT.t_random, dt=1e-3,
                     seed=SHORT.seeds[1], method="band-limited", road_class="C",
                     coherence="isotropic")  # fmt: skip
    res = simulate(cfg, "passive", road, t_end=SHORT.t_random)
    row = table[(table["seed"] == SHORT.seeds[1]) & (table["system"] == "passive")].iloc[0]
    # the same road and run: the same numbers, exactly
    assert row["a_w_cg"] == res.metrics["comfort"]["seats"]["cg"]["a_w"]
    assert row["max_tyre_load_rms_ratio"] == res.metrics["road_holding"]["max_rms_ratio"]
    # the baseline comparison's stationary road is the first seed's
    base = rep.baselines[rep.baselines["road"].str.contains("stationary")].set_index("system")
    first = table[table["seed"] == SHORT.seeds[0]].set_index("system")
    for name in SYSTEMS:
        assert base.loc[name, "a_w_cg"] == first.loc[name, "a_w_cg"], name
    md = (written / "report.md").read_text()
    section = md.split("### Table I on a stationary road")[1].split("\n## ")[0]
    assert "random walk" in section and "√T" in section
    # led by ISO 2631 comfort and tyre load: the first rows of its table
    lines = [ln for ln in section.splitlines() if ln.startswith("| ")]
    assert lines[1].startswith("| a_w CG") and "tyre load" in lines[4]
    csv = pd.read_csv(written / "stationary.csv")
    assert len(csv) == len(SYSTEMS) * 2  # --quick: two seeds


def test_random_walk_growth_matches_the_white_velocity_road():
    """The report's mean-square growth 2 pi^2 n0^2 G0 V T is the paper road's: its step
    increments are independent, so E[yo(T)^2] = T Var(dyo)/dt, estimated here on 2 x 1e5
    steps (relative standard error 0.3 %)."""
    from ridelab.reporting.sun2013_report import random_walk_ms
    from ridelab.roads import PAPER_G0, make_road
    from ridelab.vehicles import build_vehicle

    car = build_vehicle(load_config("sun2013"))
    dt, T = 1e-3, 100.0
    road = make_road("random", car, t_end=T, dt=dt, seed=3, method="white-velocity")
    steps = np.diff(road.profiles, axis=1)
    estimate = float(np.mean(steps**2)) / dt * T
    assert estimate == pytest.approx(random_walk_ms(PAPER_G0, car.params.V, T), rel=0.02)


def test_real_actuator_comparison(rep, written):
    """The paper's actuator against sun2013-real: every run made, the paper's ARC opens its
    spool by centimetres as the issue measured, the real one stays inside its 1 mm travel
    with a small fraction of the flow, and the passive car (no actuator) differs only where
    the real car's contact and stops act (not on the bump)."""
    t = rep.real
    assert rep.real_config is not None and rep.real_config.name == "sun2013-real"
    assert set(t["status"]) == {"ok"}
    assert set(t["config"]) == {"sun2013", "sun2013-real"}
    assert set(t["road"]) == {"bump", "ISO 8608 class C", "ISO 8608 class D"}
    by = t.set_index(["config", "road", "system"])
    paper, real = by.loc["sun2013"], by.loc["sun2013-real"]
    assert paper.loc[("bump", "arc"), "peak_valve"] > 0.01  # 12-16 mm on the bump (issue 14)
    assert paper.loc[("bump", "arc"), "peak_pressure_ratio"] < 0.02
    arc_real = real.xs("arc", level="system")
    assert np.all(arc_real["peak_valve_ratio"] < 1.0)
    assert np.all(arc_real["peak_flow"] < 0.1 * paper.xs("arc", level="system")["peak_flow"])
    assert np.all(arc_real["peak_force_ratio"] < 1.0)
    for key in ("a_w_cg", "max_tyre_load_rms_ratio"):
        # 1e-6: the real car runs the engine's path for contact and stops (held to the
        # scipy reference at 1e-6 of peak), the same motion when neither engages
        assert real.loc[("bump", "passive"), key] == pytest.approx(
            paper.loc[("bump", "passive"), key], rel=1e-6
        )
    # ... and not the same on class D, where the linear tyre would pull wheels down; the
    # unilateral one lets them fly instead, for longer than a controller designed on a car
    # in contact can be judged by: both invalid, for different reasons
    d = ("ISO 8608 class D", "passive")
    assert paper.loc[d, "verdict"] == "invalid" and "tyre pulls" in paper.loc[d, "valid"]
    assert real.loc[d, "verdict"] == "invalid" and "in the air" in real.loc[d, "valid"]
    assert real.loc[d, "max_tyre_load_rms_ratio"] < paper.loc[d, "max_tyre_load_rms_ratio"]
    # valve tolerances: the paper's ram loses stability within a few per cent of ram area,
    # the real one's ARC nowhere in [0.5, 1.5]; the same bisection as the robustness section
    margins = rep.real_margins
    paper_arc_A = margins["sun2013"]["arc"]["actuator.A"]
    assert paper_arc_A[0] == pytest.approx(
        rep.robustness["margins"]["arc"].param("actuator.A").lower, abs=1e-3
    )
    assert paper_arc_A[0] > 0.9
    real_arc = margins["sun2013-real"]["arc"]
    assert set(real_arc) == {"actuator.Ps", "actuator.A", "actuator.kv"}
    assert all(real_arc[k] == (0.5, 1.5) for k in real_arc)
    md = (written / "report.md").read_text()
    section = md.split("## A car that could exist")[1].split("\n## ")[0]
    assert "What changes." in section and "sun2013-real" in section
    assert "(4) Valve tolerances" in section
    csv = pd.read_csv(written / "real_actuator.csv")
    assert len(csv) == 2 * 3 * len(SYSTEMS)


@pytest.mark.parametrize("bad", ["0", "-2"])
def test_reproduce_workers_below_one_is_a_one_line_error_and_writes_nothing(tmp_path, capsys, bad):
    from faults import one_line_error

    out = tmp_path / "out"
    assert main(["reproduce", "--quick", "--no-bench", "--workers", bad, "--out", str(out)]) == 2
    assert f"workers must be an integer >= 1 or None, got {bad}" in one_line_error(
        capsys.readouterr().err
    )
    assert not out.exists()


def test_write_reproduction_refuses_a_bad_worker_count_before_writing(rep, tmp_path):
    from ridelab.errors import ConfigError
    from ridelab.reporting.sun2013_report import write_reproduction

    with pytest.raises(ConfigError, match="workers must be an integer >= 1"):
        write_reproduction(rep, tmp_path / "out", workers=0)
    assert not (tmp_path / "out").exists()
