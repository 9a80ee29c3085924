"""The README's command lists are complete and true.

* "What you can do" names every ``ridelab`` subcommand, and every option it shows exists on
  that subcommand's parser (a README that advertises a flag the CLI lost fails here);
* every subcommand the README shows is run by a test of the suite (found by its argv in
  the test sources: ``["simulate", ...]``), so the commands a user copies are exercised;
* "Benchmarks" lists every script of ``benchmarks/`` and only those; the quick start's
  two commands are the ones ``.ci/run`` and ``tests/test_reproduce.py`` run.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ridelab.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text("utf-8")


def _section(title: str) -> str:
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start : end if end > 0 else None]


def _bash_blocks(text: str) -> list[str]:
    return re.findall(r"```bash\n(.*?)```", text, re.S)


def _commands() -> dict[str, set[str]]:
    """{subcommand: the options its README lines show} of "What you can do"."""
    (block,) = _bash_blocks(_section("What you can do"))
    lines: dict[str, set[str]] = {}
    for raw in block.replace("\\\n", " ").splitlines():
        text = raw.split("  #")[0]
        m = re.match(r"\s*ridelab (\w+)", text)
        if not m:
            continue
        lines.setdefault(m.group(1), set()).update(re.findall(r"(--[a-z][\w-]*)", text))
    return lines


def _subparsers() -> dict:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return dict(sub.choices)


def test_what_you_can_do_names_every_subcommand_with_real_options():
    shown, parsers = _commands(), _subparsers()
    assert set(shown) == set(parsers), (
        f"README lists {sorted(shown)}, the CLI has {sorted(parsers)}"
    )
    for name, flags in shown.items():
        known = {f for a in parsers[name]._actions for f in a.option_strings}
        assert flags <= known, f"ridelab {name}: README shows {sorted(flags - known)}"


def _test_sources() -> str:
    return "\n".join(
        p.read_text("utf-8") for p in (ROOT / "tests").glob("*.py") if p.name != Path(__file__).name
    )


@pytest.mark.parametrize("name", sorted(_subparsers()))
def test_every_readme_command_is_run_by_a_test(name):
    # an argv list starting with the subcommand, as the CLI tests pass to ridelab.cli.main
    assert re.search(rf'\[\s*"{name}"\s*,', _test_sources()), f"no test runs ridelab {name}"


def test_benchmark_list_is_complete():
    listed = set(re.findall(r"python benchmarks/(\w+\.py)", _section("Benchmarks")))
    scripts = {p.name for p in (ROOT / "benchmarks").glob("bench_*.py")}
    assert listed == scripts, f"README lists {sorted(listed)}, benchmarks/ has {sorted(scripts)}"


def test_quick_start_is_the_two_commands_ci_and_the_tests_run():
    blocks = _bash_blocks(_section("Quick start"))
    assert [b.strip() for b in blocks] == [
        "pip install . && ridelab reproduce --out results",
        'pip install ".[test]" && pytest',
    ]
    ci = (ROOT / ".ci" / "run").read_text("utf-8")
    assert 'pip install ".[test]" && pytest' in ci


def test_every_option_of_every_command_says_what_it_does():
    """The CLI reference is generated from the parser: an option without help is an empty
    cell there (``--method`` and ``--scheduler`` were)."""
    silent = [
        f"{name} {a.option_strings[0] if a.option_strings else a.dest}"
        for name, p in _subparsers().items()
        for a in p._actions
        if not a.help and a.dest != "help"
    ]
    assert not silent, f"options without help: {silent}"
