"""The public API surface: explicit sorted __all__, lazy imports, docstring examples."""

from __future__ import annotations

import doctest
import subprocess
import sys

import pytest

import ridelab


def test_all_is_sorted_and_resolvable():
    assert ridelab.__all__ == sorted(ridelab.__all__)
    for name in ridelab.__all__:
        assert getattr(ridelab, name) is not None, name
    assert set(dir(ridelab)) == set(ridelab.__all__)
    with pytest.raises(AttributeError):
        ridelab.not_a_name  # noqa: B018


def test_import_is_light():
    code = (
        "import sys, ridelab, ridelab.cli; "
        "heavy = [m for m in ('numba', 'matplotlib', 'cvxpy', 'dask', 'pandas', 'scipy') "
        "if m in sys.modules]; print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_readme_python_example_runs(capsys):
    from pathlib import Path

    readme = (Path(__file__).parent.parent / "README.md").read_text()
    blocks = readme.split("```python\n")[1:]
    assert blocks, "the README has a Python example"
    for block in blocks:
        exec(compile(block.split("```")[0], "README.md", "exec"), {})
    assert "CERTIFIED" in capsys.readouterr().out


@pytest.mark.parametrize(
    "module",
    [
        "ridelab",
        "ridelab.errors",
        "ridelab.config._loader",
        "ridelab.config._schema",
        "ridelab.vehicles._model",
        "ridelab.vehicles._elements",
        "ridelab.actuators._hydraulic",
        "ridelab.roads._base",
        "ridelab.roads._bump",
        "ridelab.roads._iso8608",
        "ridelab.roads._random",
        "ridelab.roads._registry",
        "ridelab.roads._sampled",
        "ridelab.controllers._base",
        "ridelab.controllers._laws",
        "ridelab.controllers._linear_law",
        "ridelab.controllers._registry",
        "ridelab.controllers._sampled",
        "ridelab.simulation._api",
        "ridelab.simulation._check",
        "ridelab.simulation._engine",
        "ridelab.simulation._result",
        "ridelab.sensors._signals",
        "ridelab.sensors._noise",
        "ridelab.synthesis._api",
        "ridelab.synthesis._cache",
        "ridelab.synthesis._certify",
        "ridelab.synthesis._design",
        "ridelab.synthesis._output_feedback",
        "ridelab.synthesis._projection",
        "ridelab.synthesis._request",
        "ridelab.synthesis._scaling",
        "ridelab.analysis._frequency",
        "ridelab.analysis._margins",
        "ridelab.analysis._random_road",
        "ridelab.metrics._comfort",
        "ridelab.metrics._contract",
        "ridelab.metrics._effort",
        "ridelab.metrics._iso2631",
        "ridelab.metrics._road_holding",
        "ridelab.metrics._run",
        "ridelab.reporting._run_files",
        "ridelab.reporting.road_files",
    ],
)
def test_docstring_examples_run(module):
    import importlib

    mod = importlib.import_module(module)
    failures, _ = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert failures == 0


def test_no_bare_assert_in_the_package():
    """`python -O` strips asserts: invariants raise InvariantError (a RidelabError) instead."""
    import ast
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "src" / "ridelab"
    found = [
        f"{path.relative_to(src)}:{node.lineno}"
        for path in sorted(src.rglob("*.py"))
        for node in ast.walk(ast.parse(path.read_text("utf-8")))
        if isinstance(node, ast.Assert)
    ]
    assert found == [], f"bare asserts: {found}"
    assert issubclass(ridelab.InvariantError, ridelab.RidelabError)
