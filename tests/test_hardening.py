"""Issue 15, hardening: no silent wrong results, no tracebacks, nothing mixed or half-written.

One test (or a parametrised family) per item of the issue, named after it. The faults come
from ``tests/faults.py`` (read-only directories, a full disk, names too long, signalled and
killed processes, a second writer), so the next interface gets the same tests for free.
Runs are short (1-2 s, tiny studies) to keep the file well under 90 s on 2 slow cores.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import warnings
from pathlib import Path

import numpy as np
import pytest

import ridelab
from faults import (
    full_disk,
    hold_output_lock,
    name_too_long,
    one_line_error,
    read_only_directory,
    run_and_signal,
    visible_lines,
    worker_pids,
)
from ridelab.cli import main
from ridelab.config import load_config
from ridelab.errors import OutputError, RidelabError, SimulationError, StudyError
from ridelab.studies import load_study


def _run(argv: list[str]) -> int:
    """main()'s exit code, or argparse's for a usage error."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def _study(path: Path, t_end: float = 0.5, extra: str = "") -> Path:
    """A tiny study file: 2 passive runs of ``t_end`` s on the bump; ``extra`` is more TOML."""
    path.write_text(
        f'controllers = ["passive"]\nt_end = {t_end!r}\n{extra}\n'
        '[grid]\n"vehicle.M" = [1100.0, 1300.0]\n',
        encoding="utf-8",
    )
    return path


def _files(directory: Path) -> set[str]:
    """The visible files of a directory tree (no lock file, no hidden leftovers)."""
    if not directory.exists():
        return set()
    return {
        p.relative_to(directory).as_posix()
        for p in directory.rglob("*")
        if p.is_file() and not any(part.startswith(".") for part in p.relative_to(directory).parts)
    }


# -- item 1: the design cache -------------------------------------------------------------
@pytest.fixture(scope="module")
def quarter_designs():
    """The quarter car's design and another car's (solved once, in the session's cache)."""
    from ridelab.synthesis import load_or_design

    base = load_or_design(load_config("sun2013-quarter"))
    other = load_or_design(load_config("sun2013-quarter", {"vehicle.M": 400.0}))
    return base, other


@pytest.mark.parametrize("edit", ["other-P", "gamma", "force_limit", "forged-checksum"])
def test_issue15_item1_edited_cache_entry_is_refused_and_recomputed(
    tmp_path, quarter_designs, edit
):
    import shutil

    from ridelab.synthesis import DesignCache, load_or_design

    design, other = quarter_designs
    config = load_config("sun2013-quarter")
    for src in DesignCache().paths(design.key):  # this test's own copy of the entry
        shutil.copy(src, tmp_path / src.name)
    npz, js = DesignCache(tmp_path).paths(design.key)
    assert load_or_design(config, cache_dir=tmp_path).from_cache  # memoised in-process now
    with np.load(npz) as f:
        arrays = {k: np.array(f[k]) for k in f.files}
    record = json.loads(js.read_text())
    if edit in ("other-P", "forged-checksum"):  # a well-formed P, of another car's design
        arrays["P"] = other.P
        np.savez(npz, **arrays)
        if edit == "forged-checksum":  # even a matching checksum does not make P fit H
            from ridelab.synthesis._cache import entry_checksum

            record["checksum"] = entry_checksum(arrays, record)
            js.write_text(json.dumps(record))
    elif edit == "gamma":
        record["solution"]["gamma"] = 1.0
        js.write_text(json.dumps(record))
    else:
        record["options"][edit] = 1e9
        js.write_text(json.dumps(record))
    with pytest.warns(UserWarning, match="design cache entry .* refused"):
        again = load_or_design(config, cache_dir=tmp_path)
    assert again.from_cache is False  # solved again ...
    assert np.allclose(again.P, design.P, rtol=1e-6) and again.gamma == pytest.approx(design.gamma)
    assert again.force_limit == design.force_limit
    with warnings.catch_warnings():  # ... and the rewritten entry is good again
        warnings.simplefilter("error")
        assert load_or_design(config, cache_dir=tmp_path).from_cache is True


# -- item 2: one writer per output directory, never a mix ----------------------------------
def test_issue15_item2_concurrent_reproduce_into_one_dir_never_mixes(tmp_path, capsys, monkeypatch):
    out = tmp_path / "results"
    out.mkdir()
    (out / "report.md").write_text("the first reproduction's report\n")

    def must_not_run(*args, **kwargs):
        raise AssertionError("the second reproduce computed before checking its --out")

    monkeypatch.setattr("ridelab.experiments.reproduce_sun2013", must_not_run)
    with hold_output_lock(out):  # the first `ridelab reproduce --out results` is running
        code = _run(["reproduce", "--quick", "--out", str(out), "--set", "vehicle.M=1300"])
    assert code == 2
    assert "being written by another ridelab process" in one_line_error(capsys.readouterr().err)
    assert _files(out) == {"report.md"}
    assert (out / "report.md").read_text() == "the first reproduction's report\n"


def test_issue15_item2_racing_writers_leave_one_consistent_run_with_its_manifest(tmp_path):
    from ridelab.reporting import write_run

    out = tmp_path / "run"
    results = [
        ridelab.simulate("sun2013", "passive", "bump", t_end=1.5),
        ridelab.simulate("sun2013", "passive", "bump", t_end=1.5, plant={"vehicle.M": 1300.0}),
    ]
    refused = []

    def writer(result) -> None:
        for _ in range(15):
            try:
                write_run(result, out)
            except OutputError as exc:
                assert "another ridelab process" in str(exc)
                refused.append(exc)

    threads = [threading.Thread(target=writer, args=(r,)) for r in results]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    metrics = json.loads((out / "metrics.json").read_text())
    (winner,) = [r for r in results if r.metrics["peak"]["z"] == metrics["peak"]["z"]]
    z = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1, usecols=1)
    assert np.max(np.abs(z)) == pytest.approx(metrics["peak"]["z"], rel=1e-8)  # the same run
    assert _files(out) == {"timeseries.csv", "metrics.json", "manifest.json"}
    from ridelab.reporting._run_files import run_hash

    manifest = json.loads((out / "manifest.json").read_text())  # naming both, with its hash
    assert set(manifest["files"]) == {"timeseries.csv", "metrics.json"}
    assert {f["config_hash"] for f in manifest["files"].values()} == {run_hash(winner)}


def test_issue15_item2_a_new_set_removes_the_files_of_the_old_one(tmp_path):
    from ridelab._files import staged_output
    from ridelab.reporting import write_run

    out = tmp_path / "out"
    with staged_output(out, writer="test", config_hash="old") as stage:
        (stage.dir / "old_figure.png").write_bytes(b"old")
        (stage.dir / "timeseries.csv").write_text("old")
    assert _files(out) == {"old_figure.png", "timeseries.csv", "manifest.json"}
    write_run(ridelab.simulate("sun2013", "passive", "bump", t_end=0.5), out)
    assert _files(out) == {"timeseries.csv", "metrics.json", "manifest.json"}


# -- item 3: studies every run of which fails ---------------------------------------------
@pytest.mark.parametrize(
    ("settings", "fragment"),
    [
        ({"t_end": 2.0005}, "whole number of output intervals"),
        ({"t_end": 1.0, "dt": 0.0003}, "whole multiple of dt"),
    ],
)
def test_issue15_item3_study_grid_every_run_would_fail_on_is_refused(
    tmp_path, capsys, settings, fragment
):
    extra = "" if "dt" not in settings else f"dt = {settings['dt']!r}"
    study = _study(tmp_path / "s.toml", t_end=settings["t_end"], extra=extra)
    with pytest.raises(StudyError, match=fragment):
        load_study(study)
    out = tmp_path / "out"
    assert _run(["sweep", str(study), "--out", str(out), "--workers", "1"]) == 2
    assert fragment in one_line_error(capsys.readouterr().err)
    assert not out.exists()


def test_issue15_item3_study_whose_runs_all_fail_exits_2(tmp_path, capsys, run_faults):
    run_faults(fail=[0, 1])
    study = _study(tmp_path / "s.toml")
    out = tmp_path / "out"
    assert _run(["sweep", str(study), "--out", str(out), "--workers", "1"]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "every run of the study failed (2 of 2)" in line and "injected failure" in line
    assert (out / "results.csv").is_file()  # the table of failures is still there to read


# -- item 4: encodings --------------------------------------------------------------------
_PRESET = (Path(ridelab.__file__).parent / "config" / "presets" / "sun2013.toml").read_text()


@pytest.mark.parametrize(
    ("kind", "data", "fragment"),
    [
        ("config", _PRESET.encode("utf-16"), "is UTF-16 text"),
        ("config", "[vehicle]\n# Radstand für Björn\nM = 1200.0\n".encode("latin-1"),
         "is not UTF-8 text: byte 0xfc at line 2, column 13"),
        ("road", "x,left,right\n0,0,0\n# Höhe\n500,0.1,0.1\n".encode("latin-1"),
         "is not UTF-8 text: byte 0xf6 at line 3, column 4"),
        ("road", bytes(range(256)) * 4, "is a binary file"),
        ("study", 'controllers = ["passive"]\n'.encode("utf-16-le"), "binary file"),
    ],
)  # fmt: skip
def test_issue15_item4_non_utf8_input_is_one_line_error(tmp_path, capsys, kind, data, fragment):
    path = tmp_path / ("in.csv" if kind == "road" else "in.toml")
    path.write_bytes(data)
    argv = {
        "config": ["simulate", "--t-end", "1", "--config", str(path)],
        "road": ["simulate", "--t-end", "1", "--road", "file", "--road-file", str(path)],
        "study": ["sweep", str(path), "--out", str(tmp_path / "out")],
    }[kind]
    assert _run(argv) == 2
    line = one_line_error(capsys.readouterr().err)
    assert fragment in line and str(path) in line and "UTF-8" in line


def test_issue15_item4_utf8_bom_is_accepted(tmp_path, capsys):
    config = tmp_path / "bom.toml"
    config.write_bytes(b"\xef\xbb\xbf" + _PRESET.encode("utf-8"))
    assert load_config(config).vehicle == load_config("sun2013").vehicle
    road = tmp_path / "road.csv"
    road.write_bytes(b"\xef\xbb\xbfx,left,right\n0,0,0\n500,0.01,0.02\n")
    argv = ["simulate", "--t-end", "1", "--config", str(config), "--road", "file",
            "--road-file", str(road)]  # fmt: skip
    assert main(argv) == 0
    assert "Traceback" not in capsys.readouterr().err


# -- item 5: OS errors on output ----------------------------------------------------------
_ROAD = ["road", "--road", "random", "--t-end", "2"]
_SIM = ["simulate", "--t-end", "1"]


@pytest.mark.parametrize("argv", [_SIM, _ROAD], ids=["simulate", "road"])
def test_issue15_item5_read_only_out_is_one_line_error(tmp_path, capsys, monkeypatch, argv):
    with read_only_directory(tmp_path / "read-only", monkeypatch) as out:
        assert _run([*argv, "--out", str(out)]) == 2
        line = one_line_error(capsys.readouterr().err)
        assert str(out) in line and ("denied" in line or "not permitted" in line)
        assert list(out.iterdir()) == []


@pytest.mark.parametrize("argv", [_SIM, _ROAD, ["reproduce", "--quick"]])
def test_issue15_item5_name_too_long_is_one_line_error(tmp_path, capsys, argv):
    assert _run([*argv, "--out", str(name_too_long(tmp_path))]) == 2
    assert "File name too long" in one_line_error(capsys.readouterr().err)


def test_issue15_item5_full_disk_in_simulate_keeps_a_runs_files_together(
    tmp_path, capsys, monkeypatch
):
    out = tmp_path / "run"
    assert main([*_SIM, "--out", str(out)]) == 0  # a complete earlier run
    before = {name: (out / name).read_bytes() for name in _files(out)}
    capsys.readouterr()
    csv_bytes = len(before["timeseries.csv"])  # (a flat road until t = 1 s: the same size)
    # the disk fills up while metrics.json is written, after the whole timeseries.csv
    full_disk(monkeypatch, tmp_path, after_bytes=csv_bytes + 1000)
    assert _run([*_SIM, "--set", "vehicle.M=1300", "--out", str(out)]) == 2
    assert "No space left on device" in one_line_error(capsys.readouterr().err)
    # the earlier run is intact: no new timeseries.csv without its metrics.json
    assert {name: (out / name).read_bytes() for name in _files(out)} == before
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_issue15_item5_full_disk_in_road_is_one_line_error(tmp_path, capsys, monkeypatch):
    out = tmp_path / "road"
    full_disk(monkeypatch, tmp_path, after_bytes=1000)
    assert _run([*_ROAD, "--out", str(out)]) == 2
    assert "No space left on device" in one_line_error(capsys.readouterr().err)
    assert _files(out) == set()


def test_issue15_item5_full_disk_in_sweep_is_one_line_error_then_resumes(
    tmp_path, capsys, monkeypatch
):
    study = _study(tmp_path / "s.toml")
    out = tmp_path / "out"
    disk = full_disk(monkeypatch, out, after_bytes=1, only="part-")  # full at the 1st result
    argv = ["sweep", str(study), "--out", str(out), "--workers", "1"]
    assert _run(argv) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "No space left on device" in line and "--resume" in line
    assert not (out / "results.csv").exists() and not (out / "results.parquet").exists()
    disk.limit = 10**9  # room again: resume finishes the study
    assert _run([*argv, "--resume"]) == 0
    assert (out / "results.csv").is_file() and (out / "results.parquet").is_file()


# -- item 6: memory -----------------------------------------------------------------------
def test_issue15_item6_run_too_big_for_memory_is_refused_up_front(capsys, monkeypatch):
    assert _run(["simulate", "--t-end", "1e6"]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "GiB of memory" in line and "1000000001 output rows" in line and "limit of 2 GiB" in line
    monkeypatch.setenv("RIDELAB_MAX_RUN_BYTES", "1e6")  # the documented limit, lowered
    with pytest.raises(SimulationError, match="more than the limit"):
        ridelab.simulate("sun2013", "passive", "bump", t_end=2.0)


# -- item 7: API misuse -------------------------------------------------------------------
_MISUSE = [
    ({"plant": [1, 2]}, "plant must be a Config, a preset name or TOML path, or a mapping"),
    ({"plant": "sun2013-half"}, "the controller is for 4 corners, the plant has 2"),
    ({"design": object(), "controller": "arc"}, "design must be a ridelab.synthesis.Design"),
    ({"road": 3}, "road must be a road name"),
    ({"t_end": True}, "t_end must be a number (s), got True"),
    ({"road_options": {"height_left": "big"}}, "option height_left must be a number"),
    ({"road_options": {"heigth_left": 0.1}}, "has no option 'heigth_left'"),
    ({"seed": -3}, "seed must be None or a non-negative integer"),
]
_MISUSE_CODE = """
import ridelab
cases = {cases}
for kwargs, fragment in cases:
    kw = dict(kwargs)
    ctrl = kw.pop("controller", "passive")
    kw.setdefault("t_end", 1.0)
    if kw.get("design") == "object":
        kw["design"] = object()
    try:
        ridelab.simulate("sun2013", ctrl, **kw)
        print("no error for", kwargs)
    except ridelab.RidelabError as exc:
        print("ok" if fragment in str(exc) else f"wrong message {{exc}}")
    except BaseException as exc:
        print("bare", type(exc).__name__, exc)
"""


@pytest.mark.parametrize(("kwargs", "fragment"), _MISUSE, ids=[str(k) for k, _ in _MISUSE])
def test_issue15_item7_api_misuse_is_a_ridelab_error(kwargs, fragment):
    kwargs = dict(kwargs)
    controller = kwargs.pop("controller", "passive")
    with pytest.raises(RidelabError) as info:
        ridelab.simulate("sun2013", controller, **{"t_end": 1.0, **kwargs})
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_issue15_item7_a_preset_name_is_a_plant_config():
    res = ridelab.simulate("sun2013-half", "passive", "bump", t_end=1.2, plant="sun2013-half")
    assert res.vehicle.n_corners == 2


def test_issue15_item7_no_bare_assert_or_exception_under_python_O():
    cases = [({**k, "design": "object"} if "design" in k else k, f) for k, f in _MISUSE]
    code = _MISUSE_CODE.format(cases=repr(cases))
    proc = subprocess.run([sys.executable, "-O", "-c", code], capture_output=True, text=True,
                          check=False, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["ok"] * len(_MISUSE), proc.stdout


# -- item 8: the scipy reference on a random road -----------------------------------------
def test_issue15_item8_scipy_reference_runs_the_passive_car_on_a_random_road(tmp_path, capsys):
    from ridelab.roads import make_road
    from ridelab.vehicles import build_vehicle

    car = build_vehicle(load_config("sun2013"))
    road = make_road("random", car, t_end=2.0, dt=1e-3, seed=5)
    # the white-velocity road is piecewise linear: every grid node is a kink
    assert len(road.breakpoints) >= 1999 and 1.0 in road.breakpoints
    out = tmp_path / "scipy"
    argv = ["simulate", "--road", "random", "--seed", "5", "--t-end", "2", "--method", "scipy",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    ref = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1, usecols=1)
    fast = ridelab.simulate("sun2013", "passive", road, t_end=2.0).x[:, 0]
    assert np.max(np.abs(ref - fast)) <= 1e-6 * np.max(np.abs(fast))


# -- item 9: --out checked first, never empty ---------------------------------------------
@pytest.mark.parametrize(
    ("argv", "compute"),
    [
        (["reproduce", "--quick"], "ridelab.experiments.reproduce_sun2013"),
        (["simulate", "--t-end", "1"], "ridelab.simulation.simulate"),
        (["freq", "--controllers", "passive"], "ridelab.analysis.frequency_response"),
    ],
    ids=["reproduce", "simulate", "freq"],
)
def test_issue15_item9_out_is_checked_before_computing(
    tmp_path, capsys, monkeypatch, argv, compute
):
    def must_not_run(*args, **kwargs):
        raise AssertionError(f"{argv[0]} computed before checking --out")

    monkeypatch.setattr(compute, must_not_run)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert _run([*argv, "--out", str(blocker)]) == 2
    assert "exists and is not a directory" in one_line_error(capsys.readouterr().err)
    assert blocker.read_text() == "x"


@pytest.mark.parametrize("argv", [_SIM, ["reproduce", "--quick"], _ROAD, ["freq"]])
def test_issue15_item9_empty_out_is_refused(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    assert _run([*argv, "--out", ""]) == 2
    err = capsys.readouterr().err
    assert "--out: expected a directory path, got an empty string" in err
    assert len(err.strip().splitlines()) == 1 and list(tmp_path.iterdir()) == []


# -- item 10: SIGTERM and a killed parent -------------------------------------------------
def _long_study(tmp_path: Path) -> Path:
    path = tmp_path / "long.toml"
    path.write_text(
        'controllers = ["passive"]\nt_end = 1.0\n[random]\nn = 4000\n'
        '"vehicle.M" = { uniform = [1100.0, 1300.0] }\n'
    )
    return path


def _running(out: Path):
    """True once the sweep has its worker and has stored a first chunk."""
    return lambda proc: bool(worker_pids(proc.pid)) and any((out / "parts").glob("part-*"))


def test_issue15_item10_sigterm_stops_the_sweep_and_its_workers(tmp_path):
    out = tmp_path / "out"
    argv = ["sweep", str(_long_study(tmp_path)), "--out", str(out), "--workers", "1"]
    got = run_and_signal(argv, sig=signal.SIGTERM, when=_running(out))
    assert got.returncode == 143
    assert got.stderr.strip() == "ridelab: terminated (SIGTERM); nothing half-written is left"
    assert got.workers and got.survivors == []
    assert not (out / "results.csv").exists()  # stored chunks stay for --resume, no table


def test_issue15_item10_workers_exit_when_the_parent_is_killed(tmp_path):
    out = tmp_path / "out"
    argv = ["sweep", str(_long_study(tmp_path)), "--out", str(out), "--workers", "1"]
    got = run_and_signal(argv, sig=signal.SIGKILL, when=_running(out), grace=5.0)
    assert got.returncode == -signal.SIGKILL
    assert got.workers and got.survivors == []


# -- item 11: Dask connect failure, progress bars -----------------------------------------
def test_issue15_item11_failed_dask_connect_leaves_no_store(tmp_path, capsys, monkeypatch):
    pytest.importorskip("dask.distributed")
    import dask.distributed

    def unreachable(*args, **kwargs):
        raise OSError("Timed out trying to connect to tcp://10.255.255.1:8786 after 30 s")

    monkeypatch.setattr(dask.distributed, "Client", unreachable)
    study, out = _study(tmp_path / "s.toml"), tmp_path / "out"
    argv = ["sweep", str(study), "--out", str(out)]
    assert _run([*argv, "--scheduler", "dask", "--address", "tcp://10.255.255.1:8786"]) == 2
    assert "cannot connect to the Dask scheduler" in one_line_error(capsys.readouterr().err)
    assert not out.exists()
    assert _run([*argv, "--workers", "1"]) == 0  # the next plain run needs no --resume


class _Terminal:
    """A stderr that says it is a terminal and records what is written to it."""

    def __init__(self) -> None:
        self.text = ""

    def write(self, s: str) -> int:
        self.text += s
        return len(s)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("terminal", [True, False], ids=["terminal", "pipe"])
def test_issue15_item11_progress_bar_is_cleared_before_an_error(
    tmp_path, capsys, monkeypatch, terminal
):
    def failing(config, scenario, progress=None, use_cache=True, workers=None):
        progress(0, 39, "bump: passive")
        progress(1, 39, "bump: backstepping")
        raise RidelabError("boom")

    monkeypatch.setattr("ridelab.experiments.reproduce_sun2013", failing)
    if terminal:
        fake = _Terminal()
        monkeypatch.setattr(sys, "stderr", fake)
    code = _run(["reproduce", "--quick", "--out", str(tmp_path / "never-written")])
    err = fake.text if terminal else capsys.readouterr().err
    assert code == 2
    if terminal:
        assert "reproduce:" in err  # the bar was shown ...
        assert visible_lines(err) == ["ridelab: error: boom"]  # ... and cleared
    else:
        assert one_line_error(err) == "ridelab: error: boom"  # no bar lines in a pipe or log
    assert not (tmp_path / "never-written").exists()


# -- item 12: stiff is not unstable; absurd inputs warn -----------------------------------
@pytest.mark.parametrize("option", ["--set", "--plant-set"])
def test_issue15_item12_tiny_mass_is_called_stiff_not_unstable(capsys, option):
    assert _run(["simulate", option, "vehicle.M=1e-300", "--t-end", "2"]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "numerically stiff, not unstable" in line and "vehicle.M = 1e-300 kg" in line
    assert "closed loop is unstable" not in line


def test_issue15_item12_road_file_with_absurd_elevations_warns(tmp_path, capsys):
    road = tmp_path / "road.csv"
    road.write_text("x,left,right\n0,0,0\n500,1e8,1e8\n")
    argv = ["simulate", "--t-end", "1", "--road", "file", "--road-file", str(road)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "ridelab: warning: road file" in err and "elevations up to 1e+08 m" in err
    assert "slopes up to" in err
    assert all(line.startswith("ridelab: warning:") for line in err.strip().splitlines())
