"""Studies: study-file validation, expansion, embedded vs Dask identity, faults, resume.

Studies here are small (<= 10 runs of 1-2 s) so that the file stays well under two minutes
on the 2-core CI machine, Dask cluster start-up and worker restarts included. Results of two
schedulers, or of an interrupted and an uninterrupted study, are compared *exactly*: the
same runs execute the same code on the same inputs, so any difference is a bug (there is
no tolerance to state).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import logging
import math
import pickle
import tomllib
from pathlib import Path

import pandas as pd
import pytest
from joblib.externals.loky.process_executor import BrokenProcessPool

import ridelab
from ridelab.errors import StudyError
from ridelab.reporting.study_summary import sweep
from ridelab.studies import load_study
from ridelab.studies._runner import _Chunk, _execute
from ridelab.studies._spec import dumps_toml
from ridelab.studies._worker import run_chunk

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
MC = EXAMPLES / "theta_monte_carlo.toml"
MASS = EXAMPLES / "mass_study.toml"


def small_mc(**overrides):
    """The Monte Carlo example cut down: 5 random cars x 2 controllers, 1 s runs."""
    return load_study(MC, overrides={"random.n": 5, "t_end": 1.0, **overrides})


@pytest.fixture(scope="module")
def dask_address():
    distributed = pytest.importorskip("dask.distributed")
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,  # a worker must be killable without killing the test process
            dashboard_address=None,
            silence_logs=logging.CRITICAL,
        ) as cluster,
        distributed.Client(cluster),
    ):
        yield cluster.scheduler_address


@pytest.fixture(scope="module")
def reference():
    """The small Monte Carlo, embedded, uninterrupted: the table others must reproduce."""
    return sweep(small_mc(), workers=2, chunk_size=2)


# -- the study file ---------------------------------------------------------------------
def test_examples_load_and_expand():
    mass = load_study(MASS)
    assert mass.n_runs == 3 and mass.controllers == ("arc",)
    assert [dict(r.values)["vehicle.M"] for r in mass.runs()] == [1100.0, 1200.0, 1300.0]
    assert mass.plant_only == ("vehicle.M",) and mass.config.vehicle.M == 1200.0
    mc = load_study(MC)
    assert mc.n_runs == 1000 and mc.controllers == ("arc", "backstepping")
    assert mc.roads[0].name == "random" and mc.t_end == 10.0


def test_mass_study_is_plant_only_mass_change():
    # Each row must be the direct simulation of the design model (1200 kg) on a plant of the
    # row's mass: the study adds bookkeeping, never different numbers. Not bit for bit: a
    # loky worker runs with BLAS limited to one thread, so matrix products (the loop's
    # discretisation) sum in another order (measured 1.2e-14 relative on rms.z on an AMD
    # EPYC, 0 where the test was written). 1e-9 is far above that and far below what another mass
    # or design changes (the three masses differ by > 1e-2 relative).
    df = sweep(MASS, workers=2)
    assert list(df["status"]) == ["ok"] * 3
    cfg = ridelab.load_config("sun2013")
    for M in (1100.0, 1300.0):
        res = ridelab.simulate(cfg, "arc", "bump", t_end=5.0, plant={"vehicle.M": M})
        row = df[df["vehicle.M"] == M].iloc[0]
        assert row["rms.z"] == pytest.approx(res.metrics["rms"]["z"], rel=1e-9, abs=0)
        assert row["suspension.max_ratio"] == pytest.approx(
            res.metrics["suspension"]["max_ratio"], rel=1e-9, abs=0
        )
    # the mass really reached the plant: three different responses
    assert df["rms.z"].nunique() == 3


def test_theta1_keeps_the_valve_constant():
    study = small_mc()
    kv = study.config.actuator.kv
    for run in study.runs():
        theta1 = dict(run.values)["theta1"]
        plant = study.inputs(run).plant_overrides
        assert plant["actuator.alpha"] == theta1 and plant["actuator.mu"] == theta1 * kv
        # the plant's valve constant mu / alpha is the design's, to one rounding (2.2e-16)
        assert plant["actuator.mu"] / plant["actuator.alpha"] == pytest.approx(kv, rel=3e-16)
        assert study.inputs(run).design_overrides == {}  # plant only: design untouched
    # and it reaches the simulated plant: kv fixed, alpha changed
    cfg = ridelab.apply_overrides(study.config, study.inputs(study.runs()[0]).plant_overrides)
    assert cfg.actuator.kv == pytest.approx(kv, rel=3e-16) and cfg.actuator.alpha != 2.3e12


def test_draws_are_paired_seeded_and_independent_of_n():
    study = small_mc()
    runs = study.runs()
    assert [r.run_id for r in runs] == list(range(10))
    for a, b in zip(runs[::2], runs[1::2], strict=True):  # arc, backstepping of one car
        assert (a.controller, b.controller) == ("arc", "backstepping")
        assert a.values == b.values and a.sample == b.sample
    assert len({r.values for r in runs}) == 5  # five different cars/roads
    bigger = small_mc(**{"random.n": 8}).runs()
    assert [r.values for r in bigger[:10]] == [r.values for r in runs]
    other = small_mc(seed=7).runs()
    assert other[0].values != runs[0].values
    lo, hi = 0.67e12, 2.68e12
    assert all(lo <= dict(r.values)["theta1"] < hi for r in load_study(MC).runs())


def test_resolved_study_round_trips(tmp_path):
    study = small_mc()
    text = study.to_toml()
    tomllib.loads(text)  # valid TOML
    path = tmp_path / "study.toml"
    path.write_text(text)
    again = load_study(path)
    assert again.hash == study.hash
    assert [r.values for r in again.runs()] == [r.values for r in study.runs()]
    assert load_study(MC, overrides={"t_end": 2.0}).hash != load_study(MC).hash
    assert dumps_toml({"a": {"b": {"x": 1.5}}, "grid": {"k.j": [1, 2]}}).count("[a]") == 0


def _study(**doc):
    base = {"controllers": ["arc"], "t_end": 1.0}
    base.update(doc)
    return base


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        (_study(colour="red"), r"unknown study key 'colour'"),
        (_study(_faults={"fail": [0]}), r"unknown study key '_faults'"),  # no test hooks
        (_study(grid={"vehicle.MM": [1.0]}), r"grid\.vehicle\.MM: unknown key .*known keys"),
        (_study(grid={"wheel.M": [1.0]}), r"grid\.wheel\.M: unknown key"),
        (_study(grid={"vehicle.M": []}), r"grid\.vehicle\.M is empty"),
        (_study(grid={"vehicle.M": [-5.0]}), r"grid\.vehicle\.M: vehicle\.M must be > 0"),
        (_study(random={"n": 3, "vehicle.M": {"gauss": [1.0, 2.0]}}), r"unknown distribution"),
        (_study(random={"n": 3, "vehicle.M": {"uniform": [1300.0, 1100.0]}}), r"low < high"),
        (_study(random={"n": 3, "vehicle.M": {"uniform": [1100.0]}}), r"random\.vehicle\.M"),
        (_study(random={"n": 3, "vehicle.M": {"normal": [1200.0, 0.0]}}), r"std > 0"),
        (_study(random={"n": 3, "vehicle.M": [1100.0, 1200.0]}), r"one distribution"),
        (_study(random={"n": 0, "vehicle.M": {"uniform": [1.0, 2.0]}}), r"random\.n .*>= 1"),
        (_study(random={"n": -2, "vehicle.M": {"uniform": [1.0, 2.0]}}), r"random\.n .*>= 1"),
        (_study(random={"vehicle.M": {"uniform": [1.0, 2.0]}}), r"random\.n is missing"),
        (_study(random={"n": 4}), r"no distributions"),
        (_study(controllers=["arc", "lqr2"]), r"controllers\[1\]: unknown controller 'lqr2'"),
        (_study(controllers=[]), r"controllers must not be empty"),
        (_study(road={"name": "gravel"}), r"road\.name: unknown road 'gravel'"),
        (_study(road={"name": "bump", "hieght_left": 0.1}), r"road: .*hieght_left"),
        (_study(plant_only=["vehicle.M"]), r"plant_only\[0\]: 'vehicle\.M' is not swept"),
        (
            _study(grid={"controller.h": [1.0, 2.0]}, plant_only=["controller.h"]),
            r"plant_only\[0\]: 'controller\.h' is not a property of the car",
        ),
        (
            _study(grid={"theta1": [1e12], "actuator.alpha": [2e12]}),
            r"do not also sweep actuator\.alpha",
        ),
        (
            _study(grid={"vehicle.M": [1.0]}, random={"n": 2, "vehicle.M": {"uniform": [1, 2]}}),
            r"already swept in \[grid\]",
        ),
        (_study(t_end=0.0), r"t_end must be a number > 0"),
        (_study(config="no-such-preset"), r"config: unknown preset"),
    ],
)
def test_study_validation_errors(doc, match):
    with pytest.raises(StudyError, match=match):
        load_study(doc)


def test_metric_names_are_checked_before_running(tmp_path):
    with pytest.raises(StudyError, match=r"metrics\[1\]: 'rms\.zz' matches no metric"):
        sweep(_study(metrics=["rms.z", "rms.zz"]), workers=1, out=tmp_path / "o")
    assert not (tmp_path / "o").exists()  # refused before anything was written
    df = sweep(_study(metrics=["rms.z", "suspension"], controllers=["passive"]), workers=1)
    metric_cols = list(df.columns[df.columns.get_loc("error") + 1 :])
    assert metric_cols[0] == "rms.z" and "suspension.max_ratio" in metric_cols
    # what was asked for, plus the validity columns every table carries
    validity = {"sim.verdict", "sim.valid", "sim.stable"} | {
        f"sim.limits.{k}.exceeded"
        for k in ("travel", "force", "spool", "lift_off", "stop_contact", "valve_saturation")
    }
    assert validity <= set(metric_cols)
    assert all(c == "rms.z" or c.startswith("suspension.") or c in validity for c in metric_cols)


# -- execution ---------------------------------------------------------------------------
def test_embedded_and_dask_give_identical_tables(reference, dask_address, tmp_path):
    emb_out, dask_out = tmp_path / "emb", tmp_path / "dask"
    emb = sweep(small_mc(), out=emb_out, workers=2, chunk_size=3, plots=False)
    dsk = sweep(
        small_mc(), out=dask_out, scheduler="dask", address=dask_address, chunk_size=2,
        plots=False,
    )  # fmt: skip
    assert len(emb) == 10 and (emb["status"] == "ok").all()
    pd.testing.assert_frame_equal(emb, dsk, check_exact=True)
    pd.testing.assert_frame_equal(emb, reference, check_exact=True)  # chunking is irrelevant
    assert (emb_out / "results.csv").read_bytes() == (dask_out / "results.csv").read_bytes()
    back = pd.read_parquet(emb_out / "results.parquet")
    pd.testing.assert_frame_equal(back, emb, check_exact=True, check_dtype=False)
    # the table carries what identifies each run
    for col in ("run_id", "sample", "controller", "road", "theta1", "vehicle.M", "road.seed"):
        assert col in emb
    assert (emb["seed"] == emb["road.seed"]).all()
    assert "sim.wall_s" not in emb  # timing is not a result


def test_injected_failures_are_recorded_and_the_study_completes(tmp_path, run_faults):
    run_faults(fail=[3, 7])
    df = sweep(small_mc(), out=tmp_path / "o", workers=2, chunk_size=2)
    assert list(df["run_id"]) == list(range(10))
    failed = df[df["status"] == "failed"]
    assert list(failed["run_id"]) == [3, 7]
    assert failed["error"].str.contains("injected failure of run").all()
    assert failed["rms.z"].isna().all()
    assert (df.loc[df["status"] == "ok", "error"].isna()).all()
    summary = (tmp_path / "o" / "summary.md").read_text()
    assert "## Failures" in summary and "injected failure" in summary


def test_a_run_that_cannot_be_made_is_refused_alone():
    # vehicle.M ~ N(1200, 2000) kg: some draws are negative masses (a ConfigError in the run:
    # refused, as ridelab declines to simulate such a car; tests/test_studies_every_run.py)
    doc = _study(
        controllers=["passive"], seed=3, random={"n": 8, "vehicle.M": {"normal": [1200.0, 2000.0]}},
        plant_only=["vehicle.M"],
    )  # fmt: skip
    df = sweep(doc, workers=2)
    neg = df["vehicle.M"] <= 0
    assert neg.any() and (~neg).any()  # seed 3 draws both kinds (deterministic)
    assert (df.loc[neg, "status"] == "refused").all()
    assert df.loc[neg, "error"].str.contains("vehicle.M must be > 0").all()
    assert set(df.loc[neg, "reason"]) == {"ConfigError: vehicle.M must be > # (kg), got #"}
    assert (df.loc[~neg, "status"] == "ok").all()


def _crash_study(tmp_path: Path, run_faults, run_ids: list[int]):
    marker = tmp_path / "markers"
    run_faults(crash_once=run_ids, marker_dir=marker)
    return small_mc(), marker


def test_dask_worker_killed_mid_study(reference, dask_address, tmp_path, run_faults):
    study, marker = _crash_study(tmp_path, run_faults, [4])
    df = sweep(study, scheduler="dask", address=dask_address, chunk_size=2)
    assert (marker / "crashed-4").exists()  # a worker process really died on run 4
    assert list(df["run_id"]) == list(range(10)) and (df["status"] == "ok").all()
    cols = [c for c in reference.columns if c != "error"]
    pd.testing.assert_frame_equal(df[cols], reference[cols], check_exact=True)


def test_embedded_worker_killed_mid_study(reference, tmp_path, run_faults):
    study, marker = _crash_study(tmp_path, run_faults, [1, 8])
    df = sweep(study, workers=2, chunk_size=2)
    assert (marker / "crashed-1").exists() and (marker / "crashed-8").exists()
    assert list(df["run_id"]) == list(range(10)) and (df["status"] == "ok").all()
    cols = [c for c in reference.columns if c != "error"]
    pd.testing.assert_frame_equal(df[cols], reference[cols], check_exact=True)


class _ScriptedPool:
    """A pool run in-process whose workers die on chosen run ids: with ``attributes_losses``
    False (like loky) a death fails every chunk in flight; with True (like Dask) only the
    chunk that caused it."""

    name = "scripted"
    parallelism = 2
    max_inflight = 4

    def __init__(self, poison, *, attributes_losses, max_attempts, error=None):
        self.poison, self.error = set(poison), error
        self.attributes_losses, self.max_attempts = attributes_losses, max_attempts
        self.pending, self.submitted = [], 0

    def submit(self, payload):
        fut = cf.Future()
        self.pending.append((fut, pickle.loads(payload)))
        self.submitted += 1
        return fut

    def wait(self, futures):
        todo = [(f, t) for f, t in self.pending if not f.done()]
        self.pending = []
        bad = [f for f, t in todo if any(r.run_id in self.poison for r in t.runs)]
        for f, task in todo:
            if self.error is not None:
                f.set_exception(self.error)
            elif bad and (f in bad or not self.attributes_losses):
                f.set_exception(BrokenProcessPool("a worker process died"))
            else:
                f.set_result(run_chunk(task))
        return [f for f in futures if f.done()]

    @staticmethod
    def is_loss(exc):
        return isinstance(exc, BrokenProcessPool)

    def abort(self, futures):
        pass


@pytest.mark.parametrize("attributes_losses", [False, True])
def test_a_run_that_always_kills_its_worker_is_isolated_and_recorded(attributes_losses):
    study = load_study(
        _study(
            controllers=["passive"],
            t_end=0.2,
            grid={"vehicle.M": [1000.0 + 20 * i for i in range(12)]},
        )
    )
    pool = _ScriptedPool({5}, attributes_losses=attributes_losses, max_attempts=2)
    rows, ticks = [], []
    chunks = [_Chunk(tuple(study.runs()[i : i + 4])) for i in range(0, 12, 4)]
    _execute(pool, study, chunks, {}, rows.extend, ticks.append)
    assert sorted(r["run_id"] for r in rows) == list(range(12)) and sum(ticks) == 12
    status = {r["run_id"]: r["status"] for r in rows}
    assert status.pop(5) == "failed" and set(status.values()) == {"ok"}
    (dead,) = [r for r in rows if r["run_id"] == 5]
    assert dead["error"].startswith("WorkerLost: the worker process died 2 times")
    assert pool.submitted < 30  # bounded: 3 chunks, retries, then 4 singletons


def test_a_task_error_that_is_no_worker_loss_stops_the_study():
    study = load_study(_study(controllers=["passive"], t_end=0.2))
    pool = _ScriptedPool(
        set(), attributes_losses=True, max_attempts=1, error=ImportError("no ridelab")
    )
    with pytest.raises(StudyError, match=r"failed outside any run .*ImportError: no ridelab"):
        _execute(pool, study, [_Chunk(tuple(study.runs()))], {}, [].extend, lambda n: None)


def test_resume_after_interrupt_finishes_without_duplicates(reference, tmp_path):
    out = tmp_path / "o"

    def interrupt(done, total):  # Ctrl-C as soon as the first chunk is on disk
        if done > 0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(small_mc(), out=out, workers=2, chunk_size=2, progress=interrupt, plots=False)
    parts = sorted((out / "parts").glob("part-*.jsonl"))
    stored = [json.loads(line)["run_id"] for p in parts for line in p.read_text().splitlines()]
    assert 0 < len(stored) < 10 and not (out / "results.parquet").exists()

    with pytest.raises(StudyError, match="already holds results of this study"):
        sweep(small_mc(), out=out, workers=2)
    with pytest.raises(StudyError, match="holds results of another study"):
        sweep(small_mc(t_end=2.0), out=out, workers=2, resume=True)

    seen = []
    df = sweep(
        small_mc(), out=out, workers=2, chunk_size=2, resume=True, plots=False,
        progress=lambda done, total: seen.append((done, total)),
    )  # fmt: skip
    assert seen[0] == (len(stored), 10) and seen[-1] == (10, 10)
    all_ids = [
        json.loads(line)["run_id"]
        for p in (out / "parts").glob("part-*.jsonl")
        for line in p.read_text().splitlines()
    ]
    assert sorted(all_ids) == list(range(10))  # every run stored once, none run twice
    pd.testing.assert_frame_equal(df, reference, check_exact=True)
    # resuming a finished study changes nothing
    again = sweep(small_mc(), out=out, workers=2, resume=True, plots=False)
    pd.testing.assert_frame_equal(again, reference, check_exact=True)


def test_outputs_of_a_study(tmp_path):
    out = tmp_path / "o"
    df = sweep(small_mc(**{"random.n": 3}), out=out, workers=2)
    for name in ("results.parquet", "results.csv", "study.toml", "summary.md", "box.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "vs_theta1.png").exists() and (out / "vs_vehicle_M.png").exists()
    csv = pd.read_csv(out / "results.csv")
    assert list(csv["run_id"]) == list(range(6)) and list(csv.columns) == list(df.columns)
    assert math.isclose(csv["rms.z"].iloc[0], df["rms.z"].iloc[0], rel_tol=0, abs_tol=0)
    assert load_study(out / "study.toml").hash == small_mc(**{"random.n": 3}).hash
    text = (out / "summary.md").read_text()
    assert "`theta1`" in text and "plant only" in text and "`rms.z`" in text


def test_sweep_argument_errors():
    with pytest.raises(StudyError, match="resume needs out"):
        sweep(_study(), resume=True)
    with pytest.raises(StudyError, match="unknown scheduler 'ray'"):
        sweep(_study(), scheduler="ray")
    with pytest.raises(StudyError, match="workers must be an integer >= 1"):
        sweep(_study(), workers=0)
    with pytest.raises(StudyError, match="address is for scheduler 'dask'"):
        sweep(_study(), address="tcp://127.0.0.1:8786")


def test_monte_carlo_example_with_20_cars():
    # The shipped Monte Carlo at full run length (10 s) with n = 20 instead of 500 (~3 s).
    df = sweep(load_study(MC, overrides={"random.n": 20}), workers=2)
    assert len(df) == 40 and (df["status"] == "ok").all()
    arc = df[df["controller"] == "arc"].reset_index(drop=True)
    bs = df[df["controller"] == "backstepping"].reset_index(drop=True)
    assert (arc["theta1"] == bs["theta1"]).all() and (arc["road.seed"] == bs["road.seed"]).all()
    # theta_hat stays in the adaptation bounds in every ARC run (projection, spec Sec. 3)
    assert arc["theta_hat.final"].between(0.67e12, 2.68e12).all()


def test_the_documented_defaults_are_the_parsers():
    """The study-file reference shows STUDY_KEYS' defaults; a study of no keys but the ones
    that have none must come out with exactly those (a parser default changed without its
    table entry fails here)."""
    import tomllib

    from ridelab.studies._schema import DEFAULT_SUMMARY_METRICS, STUDY_KEYS

    default = {k.name: k.default for k in STUDY_KEYS}
    s = load_study({})
    toml = {name: tomllib.loads(f"v = {default[name]}")["v"]
            for name in ("config", "controllers", "seed", "t_end", "output_dt",
                         "allow_unstable", "metrics", "plant_only")}  # fmt: skip
    assert s.config.name == toml["config"]
    assert list(s.controllers) == toml["controllers"]
    assert (s.seed, s.t_end, s.output_dt) == (toml["seed"], toml["t_end"], toml["output_dt"])
    assert s.allow_unstable is toml["allow_unstable"]
    assert list(s.metrics) == toml["metrics"] and list(s.plant_only) == toml["plant_only"]
    assert s.dt is None and default["dt"] == "output_dt"
    assert s.name == "study" and default["name"] == "the file's stem"  # a mapping's stem
    assert [r.name for r in s.roads] == [tomllib.loads(f"v = {default['road']}")["v"]["name"]]
    assert tuple(s.summary_metrics) == DEFAULT_SUMMARY_METRICS
    assert s.n == 1 and not s.grid and not s.random
