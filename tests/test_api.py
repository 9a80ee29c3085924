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


# Every module whose docstrings hold examples (test_public_api_has_examples checks that
# the home module of each public function and class is one of them).
DOCTEST_MODULES = [
    "ridelab",
    "ridelab.errors",
    "ridelab._files",
    "ridelab.benchmark._scorecard_keys",
    "ridelab.config._loader",
    "ridelab.config._schema",
    "ridelab.vehicles._model",
    "ridelab.vehicles._elements",
    "ridelab.actuators._hydraulic",
    "ridelab.roads._base",
    "ridelab.roads._bump",
    "ridelab.roads._file",
    "ridelab.roads._iso8608",
    "ridelab.roads._random",
    "ridelab.roads._registry",
    "ridelab.roads._sampled",
    "ridelab.roads._speed",
    "ridelab.controllers._base",
    "ridelab.controllers._capability",
    "ridelab.simulation._prepared",
    "ridelab.controllers._laws",
    "ridelab.controllers._linear_law",
    "ridelab.controllers._registry",
    "ridelab.controllers._sampled",
    "ridelab.simulation._api",
    "ridelab.simulation._batch",
    "ridelab._fork",
    "ridelab.simulation._check",
    "ridelab.simulation._engine",
    "ridelab.simulation._bounds",
    "ridelab.simulation._warm",
    "ridelab.simulation._result",
    "ridelab.sensors._signals",
    "ridelab.sensors._noise",
    "ridelab.sensors._preview",
    "ridelab.synthesis._api",
    "ridelab.synthesis._cache",
    "ridelab.synthesis._certify",
    "ridelab.synthesis._design",
    "ridelab.synthesis._output_feedback",
    "ridelab.synthesis._of_loop",
    "ridelab.synthesis._of_norm",
    "ridelab.synthesis._of_plant",
    "ridelab.synthesis._projection",
    "ridelab.synthesis._request",
    "ridelab.synthesis._scaling",
    "ridelab.synthesis._weighted",
    "ridelab._weightings",
    "ridelab.controllers._hinf_comfort",
    "ridelab.analysis._frequency",
    "ridelab.analysis._margins",
    "ridelab.analysis._margin_records",
    "ridelab.analysis._margin_result",
    "ridelab.analysis._random_road",
    "ridelab.metrics._comfort",
    "ridelab.metrics._compare",
    "ridelab.metrics._contract",
    "ridelab.metrics._effort",
    "ridelab.metrics._iso2631",
    "ridelab.metrics._road_holding",
    "ridelab.metrics._run",
    "ridelab.metrics._keys",
    "ridelab.metrics._verdict",
    "ridelab.studies._outcomes",
    "ridelab.reporting._run_files",
    "ridelab.reporting.road_files",
    "ridelab.reporting.study_summary",
    "ridelab.reporting.study_plots",
    "ridelab.reporting.sun2013_tables",
    "ridelab.studies",
    "ridelab.studies._expand",
    "ridelab.studies._parse",
    "ridelab.studies._runner",
    "ridelab.studies._schema",
    "ridelab.studies._spec",
    "ridelab.envs",
    "ridelab.envs._batch",
    "ridelab.envs._env",
    "ridelab.envs._evaluate",
    "ridelab.envs._checks",
    "ridelab.envs._registration",
    "ridelab.envs._render",
    "ridelab.benchmark",
    "ridelab.controllers._mlp",
    "ridelab.controllers._preview",
    "ridelab.controllers._mpc",
    "ridelab.benchmark._suite",
    "ridelab.benchmark._entrants",
    "ridelab.benchmark._run",
    "ridelab.benchmark._score",
    "ridelab.benchmark._compare",
    "ridelab.reporting.scorecard",
    "ridelab.experiments._decisions",
    "ridelab.experiments._sun2013",
    "ridelab.cli",
    "ridelab.controllers._user",
]


@pytest.mark.parametrize("module", DOCTEST_MODULES)
def test_docstring_examples_run(module):
    import importlib

    mod = importlib.import_module(module)
    failures, _ = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert failures == 0


def _public_callables():
    """(dotted public name, object) of every function and class in ``ridelab.__all__`` and
    in the ``__all__`` of each public subpackage (what the API reference documents)."""
    import importlib
    import inspect
    import pkgutil

    modules = [ridelab]
    for info in pkgutil.iter_modules(ridelab.__path__):
        if not info.name.startswith("_"):
            module = importlib.import_module(f"ridelab.{info.name}")
            if hasattr(module, "__all__"):
                modules.append(module)
    for module in modules:
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.isclass(obj) or callable(obj):
                yield f"{module.__name__}.{name}", obj


def test_public_api_has_examples():
    """Issue 17: every public function and class has a numpydoc Examples section, and its
    module is one whose examples test_docstring_examples_run runs."""
    import inspect

    no_example, not_run = [], []
    for qualname, obj in _public_callables():
        doc = inspect.getdoc(obj) or ""
        if "Examples\n--------\n" not in doc or ">>>" not in doc:
            no_example.append(qualname)
        if inspect.unwrap(obj).__module__ not in DOCTEST_MODULES:
            not_run.append(f"{qualname} ({inspect.unwrap(obj).__module__})")
    assert no_example == [], f"public names without an Examples section: {no_example}"
    assert not_run == [], f"examples no doctest runs (add the module): {not_run}"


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


def test_simulate_docstring_states_the_element_substeps_it_uses():
    """``simulate``'s docstring gives the number of substeps a step with tyre contact or a
    stop is split into; it is the engine's constant, not a copy that can drift."""
    import ridelab
    from ridelab.simulation._plant_elements import ELEMENT_SUBSTEPS

    doc = " ".join((ridelab.simulate.__doc__ or "").split())
    assert f"split further (into {ELEMENT_SUBSTEPS})" in doc
