"""CI's guard rails, run by the README's test command (``pip install ".[test]" && pytest``).

Each gate runs its tool from the repository root as a subprocess of this interpreter and
fails with the tool's own report: ruff (lint and format), mypy over ``src/`` (configured
in ``pyproject.toml``, zero errors) and the import contracts of ``docs/architecture.md``
(``lint-imports``, contracts in ``pyproject.toml``). A gate is skipped only when its tool is
not installed (the ``test`` extra installs them all).
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINTED = ["src", "tests", "benchmarks"]
TIMEOUT_S = 900


def _need(module: str) -> None:
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed (pip install '.[test]')")


def _run(args: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )


def _report(proc: subprocess.CompletedProcess) -> str:
    return f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}".rstrip()


def test_ruff_check() -> None:
    _need("ruff")
    proc = _run(["-m", "ruff", "check", *LINTED])
    assert proc.returncode == 0, f"ruff check failed:\n{_report(proc)}"


def test_ruff_format() -> None:
    _need("ruff")
    proc = _run(["-m", "ruff", "format", "--check", *LINTED])
    assert proc.returncode == 0, f"ruff format --check failed (run ruff format):\n{_report(proc)}"


def test_mypy() -> None:
    _need("mypy")
    proc = _run(["-m", "mypy"])  # files, strictness and overrides: [tool.mypy]
    assert proc.returncode == 0, f"mypy found errors:\n{_report(proc)}"


def test_import_contracts() -> None:
    """``lint-imports`` on the checkout's ``src/`` (first on the path, so an installed copy
    of ridelab is not what gets analysed)."""
    _need("importlinter")
    env = dict(os.environ)
    paths = [str(ROOT / "src"), env.get("PYTHONPATH", "")]
    env["PYTHONPATH"] = os.pathsep.join(p for p in paths if p)
    code = "import sys; from importlinter.cli import lint_imports_command as c; sys.exit(c())"
    proc = _run(["-c", code, "--no-cache"], env=env)
    assert proc.returncode == 0, f"lint-imports: a contract is broken:\n{_report(proc)}"
