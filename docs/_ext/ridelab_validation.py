"""The validation page, generated from the numbers the tests record: ``.. ridelab-validation::``.

Tests that take the ``record_check`` fixture (``tests/conftest.py``) record the figure they
assert on, its tolerance and what it is checked against. At ``builder-inited`` this starts
exactly those tests (``RIDELAB_VALIDATION_ONLY=1 pytest tests``) in a child process, with
``RIDELAB_VALIDATION_JSON`` pointing at a file under the build directory, so they run while
sphinx-gallery runs the tutorials; before the sources are read it waits for them. A failing
test, or a run that records nothing, fails the build. Set ``RIDELAB_VALIDATION_JSON`` to an
existing file (from a pytest run of your own) to render that instead of running the tests.
"""

from __future__ import annotations

import atexit
import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from _rst import GeneratedDirective, always_reread, escape, literal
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
    "test_plant_elements.py": "Unilateral tyres and bump/rebound stops",
    "test_real_preset.py": "The real car (sun2013-real): spool lag, valves and travel limits",
}
"""A section title for each test file that records checks: what its checks are about. A
file that records checks without a title here fails the build (a section must be named
for what it checks, not for its file)."""


def start_checks(app: Sphinx) -> None:
    """At ``builder-inited``, before the tutorials run: start the recording tests in a child
    process (or take the given file), so they run beside the tutorials (two cores: the
    build's longest two parts overlap). :func:`collect_checks` waits for them."""
    app.ridelab_validation_run = None  # type: ignore[attr-defined]
    if app.builder.name == "linkcheck":  # checks links only: nothing to measure
        return
    given = os.environ.get("RIDELAB_VALIDATION_JSON")
    if given and Path(given).is_file():
        logger.info(f"validation: rendering {given} (RIDELAB_VALIDATION_JSON)")
        app.ridelab_validation_run = (Path(given), None, None)  # type: ignore[attr-defined]
        return
    root = Path(app.srcdir).parent
    path = Path(app.outdir).parent / "validation.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    env = {**os.environ, "RIDELAB_VALIDATION_ONLY": "1", "RIDELAB_VALIDATION_JSON": str(path)}
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"]
    logger.info("validation: running the tests that record checks: " + " ".join(cmd))
    log = path.with_suffix(".log").open("w", encoding="utf-8")  # closed by collect_checks
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT)
    # a build that fails before collect_checks (a tutorial raised at builder-inited, where
    # no build-finished event follows) leaves no recording tests running behind it
    atexit.register(_stop, proc)
    app.ridelab_validation_run = (path, proc, log)  # type: ignore[attr-defined]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        proc.wait()


def collect_checks(app: Sphinx, env: Any, docnames: list[str]) -> None:
    """Before the sources are read: wait for the recording tests and load what they wrote;
    a failing test, or a run that records nothing, fails the build."""
    run = getattr(app, "ridelab_validation_run", None)
    if run is None:
        env.ridelab_validation = []
        return
    path, proc, log = run
    if proc is not None:
        proc.wait()
        log.close()
        app.ridelab_validation_run = (path, None, None)  # type: ignore[attr-defined]
        if proc.returncode != 0:
            out = path.with_suffix(".log").read_text(encoding="utf-8")
            raise ExtensionError("validation: the recording tests failed:\n" + out[-4000:])
    data = json.loads(path.read_text(encoding="utf-8"))
    checks = data.get("checks", [])
    bad = [c["test"] for c in checks if c.get("outcome") != "passed"]
    if not checks or bad:
        raise ExtensionError(f"validation: no checks recorded, or tests not passed: {bad}")
    env.ridelab_validation = checks


def _number(x: float) -> str:
    return "0" if x == 0 else f"{x:.3g}"


def _margin(measured: float, tolerance: float) -> str:
    """tolerance / measured, short enough for its column (``363x``, ``3.9e5x``)."""
    if measured == 0:
        return "exact"
    ratio = tolerance / measured
    if ratio < 1000:
        return f"{ratio:.3g}x"
    mantissa, exponent = f"{ratio:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}x"


def plot_area(checks: list[dict[str, Any]], path: Path, title: str) -> None:
    """One row per check: the tolerance band (0 to the tolerance) and the measured figure,
    on a log scale shared by the area's checks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measured = [c["measured"] for c in checks]
    tols = [c["tolerance"] for c in checks]
    positive = [v for v in measured + tols if v > 0]
    low = min(positive) / 30 if positive else 1e-16
    high = max(positive) * 3 if positive else 1.0
    fig, ax = plt.subplots(figsize=(8.0, 0.32 * len(checks) + 0.9), layout="constrained")
    for i, c in enumerate(checks):
        ax.barh(i, c["tolerance"] - low, left=low, height=0.6, color="C2", alpha=0.25, lw=0)
        x = c["measured"] if c["measured"] > 0 else low
        ax.plot(x, i, "o" if c["measured"] > 0 else ">", color="C0", ms=5)
    ax.set_xscale("log")
    ax.set_xlim(low, high)
    ax.set_yticks(range(len(checks)), [_short(c["quantity"]) for c in checks], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("measured (dot) within tolerance (band), in each check's own unit", fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _short(text: str, n: int = 70) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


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
        unnamed = sorted(set(groups) - set(AREAS))
        if unnamed:
            raise ExtensionError(f"validation: name the section of {unnamed} in AREAS")
        figures = Path(self.env.srcdir) / "generated" / "validation"
        for module in [f for f in AREAS if f in groups]:
            title = AREAS[module]
            png = figures / f"{Path(module).stem}.png"
            plot_area(groups[module], png, title)
            out += [title, "-" * len(title), "", f"From ``tests/{module}``.", ""]
            out += [
                f".. figure:: /generated/validation/{png.name}",
                f"   :alt: measured against tolerance, {title}",
                "   :class: ridelab-validation-plot",
                "",
                "   Each check's measured figure (dot) inside its tolerance band (shaded, "
                "up to the tolerance); an exact check sits at the left edge.",
                "",
            ]
            out += [
                ".. list-table::",
                "   :header-rows: 1",
                "   :class: ridelab-table",
                "   :widths: 34 30 10 14 12",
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


def setup(app: Sphinx) -> dict[str, Any]:
    # before sphinx-gallery's builder-inited (500), which runs the tutorials
    app.connect("builder-inited", start_checks, priority=400)
    app.connect("env-before-read-docs", collect_checks)
    always_reread(app, ("validation/index", "api/cli", "api/config"))
    app.add_directive("ridelab-validation", ValidationDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
