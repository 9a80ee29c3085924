"""Issue 21, hardening round 3: a user's code, arrays, files and sizes at ridelab's edges.

One test (or parametrised family) per class of the issue. Each was seen failing on the
code before the fix: a traceback (exit 1 / a non-RidelabError), a silent wrong result, or a
hang. User code is always reached through ``ridelab.controllers._user`` (one boundary), so
these tests drive it through every path that calls it: the CLI, ``simulate`` on both
paths, ``check_controller`` and the registry's factory call. The environments' classes are
in ``test_envs_hardening.py``, the design cache's and the design/model mismatch's in
``test_design_hardening.py``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import ridelab
from faults import one_line_error
from ridelab.cli import main
from ridelab.config import load_config
from ridelab.controllers import ARC, LinearController, SampledController, make_controller
from ridelab.errors import ConfigError, ControllerError, RidelabError, SimulationError

QUARTER = "sun2013-quarter"
SENSORS = ["zc1_dot"]

# A plugin module: factories and sampled laws that go wrong in every way the issue lists.
PLUGIN = textwrap.dedent(
    """
    import numpy as np
    from ridelab.controllers import SampledController

    def raises_runtime(cfg): raise RuntimeError("factory boom")
    def raises_key(cfg): raise KeyError("k")
    def returns_none(cfg): return None
    def exits(cfg): raise SystemExit(0)

    class Law(SampledController):
        mode = "ok"
        def step(self, t, y, state):
            m = self.mode
            if m == "runtime": raise RuntimeError("step boom")
            if m == "key": raise KeyError("x")
            if m == "type": raise TypeError("t")
            if m == "value": raise ValueError("v")
            if m == "none": return None
            if m == "bare": return np.zeros(1)
            if m == "string": return ("a", state)
            if m == "strings": return (np.array(["a"]), state)
            if m == "complex": return (np.zeros(1) + 1j, state)
            if m == "nan": return (np.full(1, np.nan), state)
            if m == "shape": return (np.zeros((1, 1)), state)
            return np.zeros(1), state

    def law(mode):
        def factory(cfg):
            s = Law(rate=1000.0, sensors=["zc1_dot"], n_corners=1)
            s.mode = mode
            return s
        return factory

    for _m in ("runtime", "key", "type", "value", "none", "bare", "string", "strings",
               "complex", "nan", "shape"):
        globals()["step_" + _m] = law(_m)
    """
)

STEP_MODES = {
    "runtime": "raised RuntimeError: step boom",
    "key": "raised KeyError",
    "type": "raised TypeError",
    "value": "raised ValueError",
    "none": "returned None; it must return a pair",
    "bare": "returned ndarray",
    "string": "returned a string 'a'",
    "strings": "returned strings",
    "complex": "returned complex forces",
    "nan": "returned non-finite forces",
    "shape": "returned an array of shape (1, 1)",
}


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    (tmp_path / "bad_plugin.py").write_text(PLUGIN, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    yield "bad_plugin"
    sys.modules.pop("bad_plugin", None)


def _cli(argv: list[str], capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = int(exc.code)
    return code, capsys.readouterr().err


# -- plugins and factories: any failure is one line naming the controller ----------------------
@pytest.mark.parametrize(
    ("name", "fragment"),
    [
        ("os:system", "its factory (called as factory(config)) raised TypeError"),
        ("math:sqrt", "raised TypeError: must be real number, not Config"),
        (":", "a plugin is written 'module:factory'"),
        ("math:", "a plugin is written 'module:factory'"),
        ("ridelab.controllers:LinearController", "raised TypeError: LinearController"),
        ("bad_plugin:raises_runtime", "raised RuntimeError: factory boom"),
        ("bad_plugin:raises_key", "raised KeyError: 'k'"),
        ("bad_plugin:returns_none", "returned NoneType, not a Controller"),
        ("bad_plugin:exits", "raised SystemExit: 0"),
    ],
)
def test_a_broken_factory_is_one_line_exit_2(plugin, capsys, name, fragment):
    code, err = _cli(["simulate", "--config", QUARTER, "--controller", name, "--t-end", "0.1"],
                     capsys)  # fmt: skip
    assert code == 2
    line = one_line_error(err)
    assert fragment in line and repr(name) in line


def test_a_broken_factory_from_the_api_chains_the_original(plugin):
    with pytest.raises(ControllerError, match="factory boom") as info:
        make_controller("bad_plugin:raises_runtime", load_config(QUARTER))
    assert isinstance(info.value.__cause__, RuntimeError)
    assert isinstance(info.value, ConfigError)  # what plugin errors were before: still caught


def test_systemexit_from_a_plugin_does_not_end_ridelab_with_success(plugin, tmp_path):
    # before: exit 0, no output, no error; in a real process, as a user would meet it
    proc = subprocess.run(
        [sys.executable, "-m", "ridelab.cli", "simulate", "--config", QUARTER,
         "--controller", "bad_plugin:exits", "--t-end", "0.1"],
        capture_output=True, text=True, env=os.environ.copy(), timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "raised SystemExit: 0" in one_line_error(proc.stderr)


def test_debug_shows_the_users_traceback(plugin, capsys):
    code, err = _cli(["--debug", "simulate", "--config", QUARTER, "--controller",
                      "bad_plugin:raises_runtime", "--t-end", "0.1"], capsys)  # fmt: skip
    assert code == 2
    assert err.startswith("ridelab: error: ")
    assert "RuntimeError: factory boom" in err and "Traceback" in err
    assert "bad_plugin.py" in err  # the user's own frame, so they can fix it


# -- a sampled law's step: every way of going wrong, on both paths and in check_controller -------
@pytest.mark.parametrize("mode", sorted(STEP_MODES))
def test_a_broken_step_is_one_line_exit_2(plugin, capsys, mode):
    code, err = _cli(["simulate", "--config", QUARTER, "--controller", f"bad_plugin:step_{mode}",
                      "--t-end", "0.1"], capsys)  # fmt: skip
    assert code == 2, err
    line = one_line_error(err)
    assert STEP_MODES[mode] in line and "step(t=0 s, y, state)" in line


@pytest.mark.parametrize("mode", ["nan", "runtime", "complex"])
def test_a_broken_step_on_the_scipy_path(plugin, mode):
    # before: scipy's "y0 must be finite" (nan) or the raw exception
    ctrl = make_controller(f"bad_plugin:step_{mode}", load_config(QUARTER))
    with pytest.raises(ControllerError, match=STEP_MODES[mode]):
        ridelab.simulate(QUARTER, ctrl, "bump", t_end=0.1, method="scipy")


def test_check_controller_reports_a_broken_step(plugin):
    ctrl = make_controller("bad_plugin:step_complex", load_config(QUARTER))
    report = ridelab.check_controller(ctrl, QUARTER, raise_on_failure=False)
    assert not report.passed and "complex forces" in report.problems[0]


class _Lying(SampledController):
    """A state the engine must record (state_names) that is not numbers."""

    state_names = ("estimate",)

    def reset(self, rng):
        return np.zeros(1)

    def step(self, t, y, state):
        return np.zeros(1), "not an array"


def test_a_state_that_is_not_numbers_is_named():
    ctrl = _Lying(rate=1000.0, sensors=SENSORS, n_corners=1)
    with pytest.raises(ControllerError, match="returned a state that is not an array"):
        ridelab.simulate(QUARTER, ctrl, "bump", t_end=0.1)


class _Command:
    """A bare ``command`` law (scipy only) returning what it is told to."""

    def __init__(self, value):
        self.value = value

    name, n_corners, actuation = "bare", 1, "force"

    def command(self, t, x, f, state):
        if isinstance(self.value, Exception):
            raise self.value
        return self.value, np.zeros(0)

    def describe(self):
        return {"name": self.name}


@pytest.mark.parametrize(
    ("value", "fragment"),
    [
        (RuntimeError("command boom"), "raised RuntimeError: command boom"),
        (np.array([np.nan]), "non-finite forces"),
        (np.array([1.0j]), "complex forces"),
        (np.zeros(3), "an array of shape (3,)"),
    ],
)
def test_a_broken_bare_command_law_is_named(value, fragment):
    from ridelab.controllers import Controller

    class Bare(_Command, Controller):
        pass

    with pytest.raises(ControllerError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        ridelab.simulate(QUARTER, Bare(value), "bump", t_end=0.05, method="scipy")


# -- compiled_step ----------------------------------------------------------------------------
def _compiled(fn):
    class Law(SampledController):
        compiled_step = fn

    return Law(rate=1000.0, sensors=SENSORS, n_corners=1)


def test_compiled_step_with_the_wrong_signature_is_one_line():
    import numba

    @numba.njit
    def two_args(t, y):  # pragma: no cover - compiled
        pass

    def not_compiled(t, y, state, u):
        u[:] = 0.0

    # before: a numba TypingError from inside the driver
    with pytest.raises(ControllerError, match="does not run as compiled_step"):
        ridelab.simulate(QUARTER, _compiled(two_args), "bump", t_end=0.05)
    with pytest.raises(ControllerError, match="must be a numba @njit function"):
        ridelab.simulate(QUARTER, _compiled(not_compiled), "bump", t_end=0.05)


def test_compiled_step_writing_nan_is_the_laws_fault_not_an_instability():
    import numba

    @numba.njit
    def nan_after_10ms(t, y, state, u):  # pragma: no cover - compiled
        u[0] = np.nan if t >= 0.01 else 0.0

    # before: "the run diverged (non-finite state); the closed loop is unstable"
    with pytest.raises(ControllerError, match=r"compiled_step\(t=0.01 s.*non-finite forces"):
        ridelab.simulate(QUARTER, _compiled(nan_after_10ms), "bump", t_end=0.05)


# -- constructors and arguments: user arrays ----------------------------------------------------
def test_force_loop_arguments_are_checked():
    cfg = load_config("sun2013")
    arc = make_controller("arc", cfg)
    with pytest.raises(ConfigError, match="virtual must be a Controller, got str"):
        ARC(arc.vehicle, arc.actuator, cfg.controller, virtual="garbage")
    H, P = arc.H, arc.P
    for bad, fragment in (
        (np.full_like(P, np.nan), "non-finite"),
        (P + np.triu(np.ones_like(P), 1), "symmetric"),
        (-P, "positive definite"),
        (P[:3, :3], "must be 14 x 14"),
        (P.astype(complex), "real"),
    ):
        with pytest.raises(ConfigError, match=fragment):
            ARC.from_design(arc.vehicle, arc.actuator, cfg.controller, H, bad)


@pytest.mark.parametrize(
    ("D", "fragment"),
    [
        (np.array([[object()]]), "D must be a matrix of numbers"),
        ([["a"]], "D must be a matrix of numbers"),
        ([[1.0j]], "D must be real"),
        ([[1.0, 2.0], [3.0]], "D must be a matrix of numbers"),
    ],
)
def test_linear_controller_refuses_matrices_that_are_not_numbers(D, fragment):
    with pytest.raises(ConfigError, match=fragment):
        LinearController([], np.zeros((0, 1)), np.zeros((1, 0)), D, SENSORS)


@pytest.mark.parametrize("overrides", [[("vehicle.M", 1.0)], "vehicle.M=1", 5])
def test_overrides_must_be_a_mapping(overrides):
    with pytest.raises(ConfigError, match="overrides must be a mapping"):
        load_config("sun2013", overrides)


# -- files: bounded reads of regular files only --------------------------------------------------
@pytest.mark.parametrize("kind", ["device", "fifo", "directory", "too-large"])
def test_input_files_are_regular_and_bounded(tmp_path, capsys, monkeypatch, kind):
    import ridelab._files as files

    if kind == "device":
        path = Path("/dev/zero")  # before: read without bound until the OOM killer came
    elif kind == "fifo":
        path = tmp_path / "pipe"
        os.mkfifo(path)  # before: open() blocked forever
    elif kind == "directory":
        path = tmp_path
    else:
        path = tmp_path / "big.csv"
        path.write_text("x,left,right\n" + "0,0,0\n" * 100, encoding="utf-8")
        monkeypatch.setattr(files, "MAX_INPUT_BYTES", 64)
    for argv in (
        ["simulate", "--road", "file", "--road-file", str(path), "--t-end", "0.1"],
        ["simulate", "--config", str(path), "--t-end", "0.1"],
        ["sweep", str(path), "--out", str(tmp_path / "out")],
    ):
        code, err = _cli(argv, capsys)
        assert code == 2, argv
        line = one_line_error(err)
        assert "not a regular file" in line or "larger than" in line, line


# -- sizes: refused up front, never a hang -------------------------------------------------------
@pytest.mark.parametrize("t_end", ["1e308", "inf"])
def test_absurd_run_length_is_one_line(capsys, t_end):
    code, err = _cli(["simulate", "--controller", "passive", "--t-end", t_end], capsys)
    assert code == 2
    line = one_line_error(err)
    assert "t_end" in line


def test_absurd_run_length_from_the_api():
    with pytest.raises(SimulationError, match="output rows"):
        ridelab.simulate("sun2013", "passive", "bump", t_end=1e308)


def test_a_study_too_large_is_refused_when_loaded(tmp_path, capsys):
    study = tmp_path / "huge.toml"
    study.write_text(
        'controllers = ["passive"]\nt_end = 0.5\n[random]\nn = 1000000000000\n'
        '"vehicle.M" = {uniform = [1100.0, 1300.0]}\n',
        encoding="utf-8",
    )
    code, err = _cli(["sweep", str(study), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    assert "more than the 1,000,000 one study may have" in one_line_error(err)
    assert not (tmp_path / "out").exists()


class _Sky(SampledController):
    def step(self, t, y, state):
        return -2500.0 * y, state


@pytest.mark.parametrize(("method", "fragment"), [("fast", "compiled_step"), ("scipy", "fast")])
def test_a_sample_rate_the_path_cannot_honour_is_refused(method, fragment):
    # before: 1e7 Python calls (fast) or 1e7 LSODA restarts (scipy): a hang
    ctrl = _Sky(rate=1e7, sensors=SENSORS, n_corners=1)
    with pytest.raises(SimulationError, match=f"more than the .* this path allows.*{fragment}"):
        ridelab.simulate(QUARTER, ctrl, "bump", t_end=1.0, method=method)


def test_a_long_run_says_what_it_is_doing(tmp_path, capsys, monkeypatch):
    import ridelab.cli as cli

    monkeypatch.setattr(cli, "LONG_RUN_ROWS", 1000)
    code, err = _cli(["simulate", "--t-end", "2", "--out", str(tmp_path / "o")], capsys)
    assert code == 0
    assert "ridelab: a long run: 2,001 output rows; simulating and writing timeseries.csv" in err


# -- a killed writer's temporary files are gone after the next writer ------------------------------
def test_a_killed_writers_temporary_files_are_removed(tmp_path):
    from ridelab._files import output_lock

    out = tmp_path / "study"
    (out / "figures").mkdir(parents=True)
    left = [out / ".vs_vehicle_M.png.k3j2x9ab.tmp", out / "figures" / ".box.png.abcdefgh.tmp"]
    kept = [out / "user.tmp", out / ".hidden", out / "figures" / "box.png"]
    for p in left + kept:
        p.write_bytes(b"x")
    with output_lock(out):
        pass
    assert not any(p.exists() for p in left)
    assert all(p.exists() for p in kept)


def test_every_user_code_error_is_a_ridelab_error():
    # the contract the CLI relies on for exit 2
    assert issubclass(ControllerError, RidelabError)


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--theta-points", "1000000000"], "theta_points must be in [2, 1000]"),
        (["--tol", "1e-300"], "tol must be in [1e-09, 0.1)"),
    ],
)
def test_robustness_sizes_that_never_end_are_refused(tmp_path, capsys, extra, fragment):
    # before: 1e9 eigenvalue checks per point, or a bisection that float cannot finish
    argv = ["robustness", "--controller", "arc", "--param", "actuator.Ps", *extra,
            "--out", str(tmp_path / "out")]  # fmt: skip
    code, err = _cli(argv, capsys)
    assert code == 2
    assert fragment in one_line_error(err)


# -- a user's Road is user code too ---------------------------------------------------------------
def _road(mode: str):
    from ridelab.roads import Road

    class Flat(Road):
        def displacement(self, t):
            t = np.asarray(t, dtype=float)
            if mode == "raise":
                raise RuntimeError("road boom")
            if mode == "nan":
                return np.full((t.size, 1), np.nan)
            if mode == "shape":
                return np.zeros((t.size, 3))
            if mode == "complex":
                return np.zeros((t.size, 1)) + 1j
            return np.zeros((t.size, 1))

    return Flat(n_wheels=1)


@pytest.mark.parametrize("method", ["fast", "scipy"])
@pytest.mark.parametrize(
    ("mode", "fragment"),
    [
        ("raise", "raised RuntimeError: road boom"),
        ("nan", "returned non-finite values"),  # before: "the run diverged ... unstable"
        ("shape", "returned an array of shape"),  # before: accepted on the fast path
        ("complex", "returned [[0.+1.j]"),  # before: a numba TypingError (scipy)
    ],
)
def test_a_broken_user_road_is_one_line(method, mode, fragment):
    from ridelab.errors import RoadError

    with pytest.raises(RoadError, match=re.escape("road 'Flat': displacement(t) ")) as info:
        ridelab.simulate(QUARTER, "passive", _road(mode), t_end=0.05, method=method)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_a_good_user_road_runs_as_before():
    res = ridelab.simulate(QUARTER, "passive", _road("ok"), t_end=0.05)
    assert np.all(res.x == 0.0)
