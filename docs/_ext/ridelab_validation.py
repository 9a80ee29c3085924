"""The validation page, generated from the numbers the tests record: ``.. ridelab-validation::``.

Tests that take the ``record_check`` fixture (``tests/conftest.py``) record the figure they
assert on, its tolerance and what it is checked against. At ``builder-inited`` this runs
exactly those tests (``RIDELAB_VALIDATION_ONLY=1 pytest tests``) with
``RIDELAB_VALIDATION_JSON`` pointing at a file under the build directory; a failing test, or
a run that records nothing, fails the build. Set ``RIDELAB_VALIDATION_JSON`` to an existing
file (from a pytest run of your own) to render that instead of running the tests.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from _rst import GeneratedDirective, escape, literal
from sphinx.application import Sphinx
from sphinx.errors import ExtensionError
from sphinx.util import logging

logger = logging.getLogger(__name__)

AREAS = {
    "test_simulation.py": "Simulation engine",
    "test_synthesis.py": "H-infinity synthesis and norms",
    "test_output_feedback.py": "Output-feedback H-infinity",
    "test_baselines.py": "Classical baselines",
    "test_analysis.py": "Frequency responses and random-road RMS",
    "test_metrics.py": "Comfort metrics (ISO 2631-1)",
    "test_roads.py": "Roads (ISO 8608)",
}


def run_checks(app: Sphinx) -> None:
    if app.builder.name == "linkcheck":  # checks links only: nothing to measure
        app.env.ridelab_validation = []  # type: ignore[attr-defined]
        return
    given = os.environ.get("RIDELAB_VALIDATION_JSON")
    if given and Path(given).is_file():
        path = Path(given)
        logger.info(f"validation: rendering {path} (RIDELAB_VALIDATION_JSON)")
    else:
        root = Path(app.srcdir).parent
        path = Path(app.outdir).parent / "validation.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        env = {**os.environ, "RIDELAB_VALIDATION_ONLY": "1", "RIDELAB_VALIDATION_JSON": str(path)}
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"]
        logger.info("validation: running the tests that record checks: " + " ".join(cmd))
        proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise ExtensionError(
                "validation: the recording tests failed:\n" + proc.stdout[-4000:] + proc.stderr
            )
    data = json.loads(path.read_text(encoding="utf-8"))
    checks = data.get("checks", [])
    bad = [c["test"] for c in checks if c.get("outcome") != "passed"]
    if not checks or bad:
        raise ExtensionError(f"validation: no checks recorded, or tests not passed: {bad}")
    app.env.ridelab_validation = checks  # type: ignore[attr-defined]


def _number(x: float) -> str:
    return "0" if x == 0 else f"{x:.3g}"


def _margin(measured: float, tolerance: float) -> str:
    if measured == 0:
        return "exact"
    return f"{tolerance / measured:.3g}x"


class ValidationDirective(GeneratedDirective):
    def lines(self) -> list[str]:
        checks = getattr(self.env, "ridelab_validation", [])
        groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for c in checks:
            groups[c["test"].split("::")[0].split("/")[-1]].append(c)
        n_tests = len({c["test"] for c in checks})
        out = [
            f"{len(checks)} recorded figures from {n_tests} test cases, all passed in the run "
            "that built this page. *Measured* is the number the test's assertion compares with "
            "*tolerance*; *margin* is tolerance / measured.",
            "",
        ]
        order = [f for f in AREAS if f in groups] + sorted(set(groups) - set(AREAS))
        for module in order:
            title = AREAS.get(module, module)
            out += [title, "-" * len(title), "", f"From ``tests/{module}``.", ""]
            out += [
                ".. list-table::",
                "   :header-rows: 1",
                "   :class: ridelab-table",
                "   :widths: 36 30 10 10 8",
                "",
                "   * - check",
                "     - checked against",
                "     - measured",
                "     - tolerance",
                "     - margin",
            ]
            for c in groups[module]:
                test = c["test"].split("::", 1)[1]
                out += [
                    f"   * - {escape(c['quantity'])} ({literal(test)})",
                    f"     - {escape(c['reference'])}",
                    f"     - {_number(c['measured'])}",
                    f"     - {escape(c['bound'])} {_number(c['tolerance'])}",
                    f"     - {_margin(c['measured'], c['tolerance'])}",
                ]
            out.append("")
        return out


def _always_reread(app: Sphinx, env: Any, added: Any, changed: Any, removed: Any) -> list[str]:
    """The generated pages are read again on every build (their sources are not files)."""
    return [d for d in ("validation/index", "api/cli", "api/config") if d in env.found_docs]


def setup(app: Sphinx) -> dict[str, Any]:
    app.connect("builder-inited", run_checks)
    app.connect("env-get-outdated", _always_reread)
    app.add_directive("ridelab-validation", ValidationDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
