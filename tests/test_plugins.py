"""Controllers from other packages: the ``ridelab.controllers`` entry-point group and
``module:factory`` strings, from the API, the CLI and a study file."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ridelab.cli import main
from ridelab.controllers import available_controllers, make_controller, needs_design
from ridelab.errors import ConfigError
from ridelab.simulation import simulate

PLUGIN = textwrap.dedent(
    '''
    """A third-party package offering a skyhook through ridelab's plugin interface."""
    import numpy as np
    from ridelab.controllers import LinearController
    from ridelab.vehicles import build_vehicle

    def make_sky(config):
        m = build_vehicle(config).n_corners
        names = [f"zc{i + 1}_dot" for i in range(m)]
        return LinearController(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)),
                                -1800.0 * np.eye(m), names, name="demo-sky")

    def broken(config):
        return "not a controller"
    '''
)


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """An installed-looking distribution: a module plus a .dist-info with entry points."""
    (tmp_path / "ridelab_demo_plugin.py").write_text(PLUGIN)
    info = tmp_path / "ridelab_demo_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: ridelab-demo-plugin\nVersion: 0.1\n"
    )
    (info / "entry_points.txt").write_text(
        "[ridelab.controllers]\n"
        "demo-sky = ridelab_demo_plugin:make_sky\n"
        "demo-missing = ridelab_demo_plugin:no_such_factory\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def _reference(config="sun2013-quarter"):
    m = 1 if "quarter" in config else 4
    return -1800.0 * np.eye(m)


def test_entry_point_plugin_is_found_listed_and_runs(plugin_dir):
    assert "demo-sky" in available_controllers()
    assert needs_design("demo-sky") is False
    ctrl = make_controller("demo-sky", __import__("ridelab").load_config("sun2013-quarter"))
    np.testing.assert_array_equal(ctrl.D, _reference())
    res = simulate("sun2013-quarter", "demo-sky", "bump", t_end=2.0)
    ref = simulate("sun2013-quarter", "passive", "bump", t_end=2.0)
    assert res.controller == "demo-sky" and np.max(np.abs(res.f)) > 0
    assert res.metrics["peak"]["z_acc"] != ref.metrics["peak"]["z_acc"]


def test_module_factory_string_runs_from_the_api(plugin_dir):
    a = simulate("sun2013", "ridelab_demo_plugin:make_sky", "bump", t_end=2.0)
    b = simulate("sun2013", "demo-sky", "bump", t_end=2.0)
    np.testing.assert_array_equal(a.f, b.f)


def test_plugin_errors_are_one_line(plugin_dir):
    cfg = __import__("ridelab").load_config("sun2013")
    with pytest.raises(ConfigError, match="returned str, not a Controller"):
        make_controller("ridelab_demo_plugin:broken", cfg)
    with pytest.raises(ConfigError, match="failed to load"):
        make_controller("demo-missing", cfg)
    with pytest.raises(ConfigError, match="cannot import module 'no_such_pkg'"):
        make_controller("no_such_pkg:f", cfg)
    with pytest.raises(ConfigError, match=r"unknown controller 'sky'.*skyhook.*demo-sky"):
        make_controller("sky", cfg)


def test_plugins_from_the_cli(plugin_dir, tmp_path, capsys):
    assert main(["controllers", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert "demo-sky" in listed and "arc" in listed
    out = tmp_path / "run"
    code = main(["simulate", "--controller", "ridelab_demo_plugin:make_sky", "--t-end", "2",
                 "--out", str(out)])  # fmt: skip
    assert code == 0 and (out / "timeseries.csv").exists()
    assert main(["simulate", "--controller", "demo-sky", "--t-end", "2", "--json"]) == 0
    assert main(["simulate", "--controller", "nope:nothing", "--t-end", "1"]) == 2
    assert "cannot import module 'nope'" in capsys.readouterr().err


def test_plugins_from_a_study_file(plugin_dir, tmp_path):
    """A study naming a plugin by entry point and by module:factory, run by the CLI in a
    fresh process whose workers import the plugin from PYTHONPATH."""
    study = tmp_path / "plugin_study.toml"
    study.write_text(
        textwrap.dedent(
            """
            name = "plugins"
            config = "sun2013-quarter"
            controllers = ["demo-sky", "ridelab_demo_plugin:make_sky", "passive"]
            t_end = 2.0
            output_dt = 1e-3
            metrics = ["peak.*"]
            [road]
            name = "bump"
            """
        )
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin_dir), *sys.path])}
    out = tmp_path / "study"
    proc = subprocess.run(
        [sys.executable, "-m", "ridelab.cli", "sweep", str(study), "--out", str(out),
         "--workers", "1"],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    import pandas as pd

    table = pd.read_csv(next(out.glob("*.csv")))
    by = table.set_index("controller")["peak.z_acc"]
    assert set(by.index) == {"demo-sky", "ridelab_demo_plugin:make_sky", "passive"}
    assert by["demo-sky"] == by["ridelab_demo_plugin:make_sky"] != by["passive"]
