"""Issue 22: no run of a study disappears from its tables and plots.

A small Monte Carlo (2 controllers x 6 cars, 1 s on the bump) in which the simulated ram
area is drawn from {design, 8 % smaller}: ARC is unstable on the smaller ram
(tests/test_validity.py), so those ARC runs are refused as ``unstable``, and two passive runs
are made to fail (tests/faults.py). Every run must be a row with its status and verdict, the
per-group counts must add up, the failures table must hold one row per reason (not per run),
the plots must say what they rest on, and ``allow_unstable = true`` must turn the refused
runs into invalid results. Which runs are refused is computed from the drawn values, never
typed in: the draws are the study's seeded ones.
"""

from __future__ import annotations

import json
import re

import pandas as pd
import pytest

from faults import inject_run_faults, one_line_error
from ridelab.cli import main
from ridelab.errors import ConfigError, ControllerError, SimulationError, StudyError
from ridelab.metrics import LEVELS
from ridelab.reporting.study_summary import sweep
from ridelab.studies import load_study
from ridelab.studies._runner import all_failed

COUNTS = ("runs", "ok", "valid", "caution", "invalid", "refused", "failed")
SMALL_A = 0.006 * 0.92  # m^2: the ram 8 % smaller than the design's; ARC is unstable on it
FAIL = (1, 3)  # two passive runs (the controller varies fastest: odd ids are passive)


def _doc(**extra):
    doc = {
        "name": "every_run",
        "controllers": ["arc", "passive"],
        "t_end": 1.0,
        "seed": 1,
        "road": {"name": "bump", "start": 0.2},
        "random": {
            "n": 6,
            "actuator.A": {"choice": [0.006, SMALL_A]},
            "vehicle.M": {"uniform": [1150.0, 1250.0]},
        },
        "plant_only": ["actuator.A", "vehicle.M"],
        "summary_metrics": ["rms.z", "suspension.max_ratio"],
    }
    doc.update(extra)
    return doc


def _small_arc(study) -> list[int]:
    """Run ids of ARC on the small ram: the runs simulate refuses as unstable."""
    return [
        r.run_id
        for r in study.runs()
        if r.controller == "arc" and dict(r.values)["actuator.A"] == SMALL_A
    ]


@pytest.fixture(scope="module")
def refused(tmp_path_factory):
    """The study as it is (refusals, two injected failures): (study, table, out dir)."""
    study = load_study(_doc())
    small = _small_arc(study)
    assert 2 <= len(small) <= 4, small  # seed 1 draws both ram areas (deterministic)
    assert not set(FAIL) & set(small)
    out = tmp_path_factory.mktemp("refused") / "o"
    with pytest.MonkeyPatch.context() as mp:
        inject_run_faults(mp, fail=FAIL)
        df = sweep(study, out=out, workers=2, chunk_size=3)
    return study, df, out


@pytest.fixture(scope="module")
def allowed(tmp_path_factory):
    """The same study with allow_unstable = true, no injected failures."""
    study = load_study(_doc(allow_unstable=True))
    out = tmp_path_factory.mktemp("allowed") / "o"
    return study, sweep(study, out=out, workers=2), out


def _md_table(text: str, heading: str) -> list[dict[str, str]]:
    """The first Markdown table after the line starting with ``heading``, as dicts."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(heading))
    first = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("|"))
    rows = []
    for line in lines[first:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]])
    head, body = rows[0], rows[2:]  # rows[1] is the |---| line
    return [dict(zip(head, r, strict=True)) for r in body]


# -- the run table ------------------------------------------------------------------------
def test_every_run_is_a_row_with_its_status_reason_and_verdict(refused):
    study, df, out = refused
    small = _small_arc(study)
    assert list(df["run_id"]) == list(range(study.n_runs))  # every run, once
    by_id = df.set_index("run_id")
    assert set(by_id.loc[small, "status"]) == {"refused"}
    assert set(by_id.loc[small, "reason"]) == {"unstable"}
    assert by_id.loc[small, "error"].str.contains("unstable on this plant").all()
    assert set(by_id.loc[list(FAIL), "status"]) == {"failed"}
    assert set(by_id.loc[list(FAIL), "reason"]) == {
        "RuntimeError: injected failure of run # (tests/faults.py)"
    }
    ok = by_id.drop(index=[*small, *FAIL])
    assert set(ok["status"]) == {"ok"} and ok["error"].isna().all()
    assert ok["sim.verdict"].isin(LEVELS).all()
    gone = by_id.loc[[*small, *FAIL]]
    assert gone["sim.verdict"].isna().all() and gone["rms.z"].isna().all()
    # the stored table is the same, with the same columns
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == list(df.columns) and len(csv) == study.n_runs
    assert list(csv.columns[csv.columns.get_loc("seed") :][:4]) == [
        "seed", "status", "reason", "error",
    ]  # fmt: skip


def test_verdict_is_a_column_even_when_metrics_are_restricted():
    df = sweep(_doc(metrics=["rms.z"], random={"n": 1, "vehicle.M": {"uniform": [1.2e3, 1.3e3]}},
                    plant_only=["vehicle.M"], summary_metrics=["rms.z"]), workers=1)  # fmt: skip
    assert "sim.verdict" in df and df["sim.verdict"].isin(LEVELS).all()


# -- the summary's tables -------------------------------------------------------------------
def test_per_group_counts_add_up_and_name_every_outcome(refused):
    study, df, out = refused
    n_small = len(_small_arc(study))
    rows = {r["`controller`"]: r for r in _md_table((out / "summary.md").read_text(),
                                                       "## Runs per group")}  # fmt: skip
    assert set(rows) == {"arc", "passive", "**all**"}
    for name, r in rows.items():
        n = {c: int(r[c]) for c in COUNTS}
        assert n["runs"] == n["ok"] + n["refused"] + n["failed"], name
        assert n["ok"] == n["valid"] + n["caution"] + n["invalid"], name
    assert int(rows["arc"]["runs"]) == int(rows["passive"]["runs"]) == study.n
    assert int(rows["arc"]["refused"]) == n_small and int(rows["arc"]["ok"]) == 6 - n_small
    assert int(rows["passive"]["failed"]) == len(FAIL) and int(rows["passive"]["refused"]) == 0
    assert int(rows["**all**"]["runs"]) == study.n_runs == len(df)
    # the same counts, from the table itself
    verdicts = df.loc[df["status"] == "ok", "sim.verdict"].value_counts()
    assert int(rows["**all**"]["valid"]) == int(verdicts.get("valid", 0))
    assert int(rows["**all**"]["invalid"]) == int(verdicts.get("invalid", 0))


def test_failures_table_has_one_row_per_reason_with_its_count(refused):
    study, _, out = refused
    small = _small_arc(study)
    rows = _md_table((out / "summary.md").read_text(), "## Failures")
    assert [(r["status"], r["reason"], int(r["runs"])) for r in rows] == sorted(
        [
            ("refused", "unstable", len(small)),
            ("failed", "RuntimeError: injected failure of run # (tests/faults.py)", len(FAIL)),
        ],
        key=lambda t: -t[2],
    )  # one row per reason (most runs first), whatever run ids the messages name
    unstable = next(r for r in rows if r["reason"] == "unstable")
    assert unstable["groups"] == f"arc: {len(small)}"
    assert "`actuator.A` 0.00552" in unstable["parameters"]  # only the small ram
    assert unstable["run ids"] == ", ".join(str(i) for i in small)
    assert unstable["example"].startswith("SimulationError: the arc closed loop is unstable")
    injected = next(r for r in rows if r["status"] == "failed")
    assert injected["groups"] == f"passive: {len(FAIL)}"
    assert re.search(r"injected failure of run \d+", injected["example"])  # a real message
    assert "allow_unstable = true" in (out / "summary.md").read_text()


def test_statistics_say_how_many_runs_they_rest_on(refused):
    study, df, out = refused
    n_small = len(_small_arc(study))
    text = (out / "summary.md").read_text()
    stats = {r["`controller`"]: r for r in _md_table(text, "### `rms.z`")}
    assert stats["arc"]["n"] == f"{6 - n_small} of 6"
    assert stats["passive"]["n"] == f"{6 - len(FAIL)} of 6"
    arc_ok = df[(df["controller"] == "arc") & (df["status"] == "ok")]["rms.z"]
    assert float(stats["arc"]["mean"]) == pytest.approx(arc_ok.mean(), rel=1e-3)  # 4 digits
    assert "invalid ones included" in text


def test_a_comparison_states_the_runs_of_each_side(refused):
    study, df, out = refused
    n_small = len(_small_arc(study))
    rows = _md_table((out / "summary.md").read_text(), "## Compared with `arc`")
    row = next(r for r in rows if r["metric"] == "`rms.z`")
    assert row["controller"] == "`passive`"
    assert row["ok runs (this)"] == f"{6 - len(FAIL)} of 6"
    assert row["ok runs (`arc`)"] == f"{6 - n_small} of 6"
    # pairs: the same car driven by both (run ids 2k, 2k + 1), both ok
    ok = df["status"] == "ok"
    pair = df["run_id"] // 2
    both = ok.groupby(pair).transform("sum") == 2
    assert 0 < int(row["pairs"]) == both.sum() // 2 < 6
    arc = df[both & (df["controller"] == "arc")]["rms.z"].mean()
    passive = df[both & (df["controller"] == "passive")]["rms.z"].mean()
    assert row["change"] == f"{100 * (passive / arc - 1):+.1f} %"


# -- the plots --------------------------------------------------------------------------------
def test_plots_exist_and_state_what_each_group_rests_on(refused):
    study, _, out = refused
    n_small = len(_small_arc(study))
    for name in ("box", "vs_actuator_A", "vs_vehicle_M"):
        assert (out / f"{name}.png").stat().st_size > 0, name
        facts = json.loads((out / f"{name}.json").read_text())
        groups = {g["group"]: g for g in facts["groups"]}
        assert set(groups) == {"arc", "passive"}
        arc, passive = groups["arc"], groups["passive"]
        assert arc["label"] == f"arc: {6 - n_small} of 6 runs ({n_small} refused: unstable)"
        assert passive["label"].startswith(f"passive: {6 - len(FAIL)} of 6 runs (2 failed: ")
        assert (arc["runs"], arc["ok"], arc["refused"]) == (6, 6 - n_small, n_small)
        assert arc["reasons"] == {"refused": {"unstable": n_small}}
        assert arc["in_statistic"] == {"rms.z": 6 - n_small, "suspension.max_ratio": 6 - n_small}
        assert "ok runs" in facts["statistic"] and "invalid ones included" in facts["statistic"]
    assert (
        "(what each figure's groups rest on, as data: `box.json`)"
        in (out / "summary.md").read_text()
    )


def test_the_figures_drawn_on_several_processes_are_the_serial_ones(refused, tmp_path, monkeypatch):
    """make_plots draws its figures at the same time (one forked process per share): each
    PNG and sidecar is byte-identical to the one drawn alone in this process."""
    import ridelab._fork as fork
    from ridelab.reporting.study_summary import make_plots

    study, df, _ = refused
    here, apart = tmp_path / "serial", tmp_path / "shared"
    here.mkdir(), apart.mkdir()
    monkeypatch.setattr(fork, "cores", lambda: 1)  # run_shared then runs every task here
    serial = make_plots(study, df, here)
    monkeypatch.setattr(fork, "cores", lambda: 3)
    shared = make_plots(study, df, apart)
    assert [c for c, _ in serial] == [c for c, _ in shared] and len(serial) == 3
    for (_, a), (_, b) in zip(serial, shared, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
        assert a.with_suffix(".json").read_text() == b.with_suffix(".json").read_text()


# -- allow_unstable ---------------------------------------------------------------------------
def test_allow_unstable_runs_them_as_invalid_results(refused, allowed):
    study, df, out = allowed
    small = _small_arc(study)
    assert small == _small_arc(refused[0])  # the same draws: allow_unstable draws nothing
    assert (df["status"] == "ok").all()
    by_id = df.set_index("run_id")
    assert set(by_id.loc[small, "sim.verdict"]) == {"invalid"}
    assert by_id.loc[small, "reason"].str.startswith("unstable").all()
    assert (by_id.loc[small, "sim.stable"] == False).all()  # noqa: E712 (nullable boolean)
    text = (out / "summary.md").read_text()
    arc = next(r for r in _md_table(text, "## Runs per group") if r["`controller`"] == "arc")
    assert (int(arc["refused"]), int(arc["invalid"]), int(arc["ok"])) == (0, len(small), 6)
    assert "## Failures" not in text  # nothing refused or failed
    verdicts = _md_table(text, "## Invalid and caution results")
    unstable = next(r for r in verdicts if r["reason"] == "`unstable`")
    assert (unstable["verdict"], int(unstable["runs"])) == ("invalid", len(small))
    box = {g["group"]: g for g in json.loads((out / "box.json").read_text())["groups"]}
    assert box["arc"]["invalid"] == len(small) and box["arc"]["refused"] == 0
    assert box["arc"]["label"].startswith(f"arc: 6 of 6 runs ({len(small)} invalid: unstable")
    assert "allow_unstable = true" in text and study.hash != refused[0].hash


@pytest.mark.parametrize("value", ["yes", 1, 0, 1.0, ["true"]])
def test_a_bad_allow_unstable_is_refused(value):
    with pytest.raises(StudyError, match=r"allow_unstable must be true or false, got "):
        load_study(_doc(allow_unstable=value))


def test_a_bad_allow_unstable_is_one_line_exit_2_from_the_cli(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('controllers = ["arc"]\nt_end = 1.0\nallow_unstable = "yes"\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "allow_unstable must be true or false, got 'yes'" in line
    assert not (tmp_path / "o").exists()


def test_allow_unstable_round_trips_through_the_resolved_study(tmp_path):
    study = load_study(_doc(allow_unstable=True))
    path = tmp_path / "study.toml"
    path.write_text(study.to_toml())
    again = load_study(path)
    assert again.allow_unstable is True and again.hash == study.hash
    assert load_study(_doc(), overrides={"allow_unstable": "true"}).allow_unstable is True


# -- no run gave a result -------------------------------------------------------------------
def test_a_study_whose_runs_are_all_refused_says_so_and_exits_2(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(
        'controllers = ["arc"]\nt_end = 1.0\nplant_only = ["actuator.A"]\n'
        f'[grid]\n"actuator.A" = [{SMALL_A!r}, {0.9 * 0.006!r}]\n'
    )
    out = tmp_path / "o"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "every run of the study was refused (2 of 2)" in line
    assert "most common reason (2 runs): unstable" in line and "allow_unstable = true" in line
    rows = _md_table((out / "summary.md").read_text(), "## Runs per group")
    total = rows[-1]  # the grid's two ram areas are two groups, then all
    assert total["`controller`"] == "**all**"
    assert (total["runs"], total["refused"], total["ok"]) == ("2", "2", "0")

    # the CLI's --allow-unstable runs them instead: invalid results, exit 0
    capsys.readouterr()
    again = tmp_path / "o2"
    argv = ["sweep", str(path), "--out", str(again), "--workers", "1", "--allow-unstable"]
    assert main(argv) == 0
    assert "2 runs: 2 ok (0 valid, 0 caution, 2 invalid), 0 refused" in capsys.readouterr().out


def test_all_failed_counts_refused_and_failed_apart():
    df = pd.DataFrame({"status": ["failed", "failed"], "reason": ["diverged", "diverged"]})
    assert all_failed(df).startswith("every run of the study failed (2 of 2)")
    df = pd.DataFrame({"status": ["refused", "failed", "ok"], "reason": ["unstable", "x", None]})
    assert all_failed(df) is None  # one run gave a result


# -- reasons ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("exc", "status", "reason"),
    [
        (SimulationError("the arc closed loop is unstable on this plant: max Re eig +8.2 1/s"),
         "refused", "unstable"),
        (SimulationError("the arc run diverged: actuator force reached 1.2e6 N"),
         "failed", "diverged"),
        (ConfigError("vehicle.M must be > 0 (kg), got -12.5"),
         "refused", "ConfigError: vehicle.M must be > # (kg), got #"),
        (ControllerError("controller 'x': step raised ValueError: 3"),  # its own code broke
         "failed", "ControllerError: controller 'x': step raised ValueError: #"),
        (ZeroDivisionError("division by zero"), "failed", "ZeroDivisionError: division by zero"),
    ],
)  # fmt: skip
def test_failure_reasons_hold_no_per_run_numbers(exc, status, reason):
    from ridelab.studies._outcomes import failure_reason

    assert failure_reason(exc) == (status, reason)


def test_two_messages_that_differ_in_numbers_share_a_reason():
    from ridelab.studies._outcomes import failure_reason

    a = failure_reason(ConfigError("vehicle.M must be > 0 (kg), got -523.25"))
    b = failure_reason(ConfigError("vehicle.M must be > 0 (kg), got -1.5e3"))
    assert a == b


def test_tally_counts_every_row_once():
    from ridelab.studies._outcomes import COUNT_COLUMNS, tally

    assert COUNT_COLUMNS == COUNTS
    df = pd.DataFrame({
        "controller": ["a", "a", "a", "a", "b"],
        "status": ["ok", "ok", "refused", "failed", "weird"],
        "reason": [None, "valve_saturation", "unstable", "diverged", None],
        "sim.verdict": ["valid", "caution", None, None, None],
    })  # fmt: skip
    a, b = tally(df, ["controller"])
    assert a.counts() == {"runs": 4, "ok": 2, "valid": 1, "caution": 1, "invalid": 0,
                          "refused": 1, "failed": 1}  # fmt: skip
    assert b.counts()["failed"] == 1 and b.reasons["failed"] == {"status 'weird'": 1}
    assert a.describe() == (
        "a: 2 of 4 runs (1 refused: unstable; 1 failed: diverged; 1 caution: valve_saturation)"
    )


def test_a_store_of_the_previous_format_is_refused(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "store.json").write_text(json.dumps({"format": 1, "study_hash": "x"}))
    with pytest.raises(StudyError, match=r"store of format 1; this ridelab writes format 2"):
        sweep(_doc(), out=out, resume=True, workers=1)
