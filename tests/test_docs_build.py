"""The documentation site builds warning-free, and what it generates is complete.

One build per session (``sphinx-build -W --keep-going``, nitpicky), run when the ``docs``
extra is installed (``[test]`` includes it): it executes every tutorial and the tests that
record the validation numbers. The checks then read the built HTML: every name of every
public ``__all__`` is documented, every internal link and anchor resolves, the CLI, config
and validation pages list what they are generated from.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

for _module in ("sphinx", "numpydoc", "myst_parser", "sphinx_gallery", "pydata_sphinx_theme",
                "sphinx_design"):  # fmt: skip
    pytest.importorskip(_module, reason='the docs extra is not installed (pip install ".[docs]")')

sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(DOCS / "_tools"))
import check_links  # noqa: E402
import ridelab_api  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def site(tmp_path_factory):
    """The built site (``sphinx-build -W --keep-going -b html``) in a temporary folder."""
    out = tmp_path_factory.mktemp("docs") / "html"
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
           str(DOCS), str(out)]  # fmt: skip
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("RIDELAB_VALIDATION_JSON", None)  # the build runs the recording tests itself
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, f"sphinx-build failed:\n{proc.stdout[-3000:]}\n{proc.stderr}"
    return out


def _text(html: Path) -> str:
    """The page's text: tags removed, entities decoded, whitespace collapsed."""
    import html as html_lib

    raw = re.sub(r"<[^>]+>", "", html.read_text(encoding="utf-8"))
    return " ".join(html_lib.unescape(raw).split())


def _ids(html: Path) -> set[str]:
    return set(re.findall(r'\bid="([^"]+)"', html.read_text(encoding="utf-8")))


def test_every_public_name_is_in_the_reference(site):
    api = ridelab_api.public_api()
    assert "ridelab" in api and len(api) > 10
    missing = []
    for module, names in api.items():
        page = site / "api" / "generated" / f"{module}.html"
        assert page.is_file(), f"no reference page for {module}"
        ids = _ids(page)
        text = page.read_text(encoding="utf-8")
        for name in names:
            if module == "ridelab":
                # the package page lists every name, linked to where it is documented
                if f">ridelab.{name}<" not in text:
                    missing.append(f"ridelab.{name}")
            elif f"{module}.{name}" not in ids:
                missing.append(f"{module}.{name}")
    assert not missing, f"not documented: {missing}"


def test_package_page_links_resolve_to_documented_objects(site):
    page = (site / "api" / "generated" / "ridelab.html").read_text(encoding="utf-8")
    import ridelab

    for name in ridelab.__all__:
        assert re.search(rf'href="[^"]*#[^"]*"[^>]*>.*?ridelab\.{re.escape(name)}<', page), name


def test_internal_links_and_anchors_resolve(site):
    assert check_links.broken_links(site) == []


def test_cli_page_has_every_subcommand_and_option(site):
    from ridelab.cli import build_parser

    text = (site / "api" / "cli.html").read_text(encoding="utf-8")
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        assert f'id="ridelab-{name}"' in text, name
        for action in p._actions:
            for flag in action.option_strings:
                assert flag in text, f"{name} {flag}"


def test_config_page_has_every_field_with_its_unit(site):
    import dataclasses

    from ridelab.config import Config

    text = _text(site / "api" / "config.html")
    cfg = Config()
    for section in Config.SECTIONS:
        for f in dataclasses.fields(getattr(cfg, section)):
            assert f"{section}.{f.name}" in text, f"{section}.{f.name}"
            unit = f.metadata.get("unit")
            if unit and unit != "-":
                assert unit in text, (section, f.name, unit)


def test_validation_page_lists_the_recorded_checks(site):
    text = (site / "validation" / "index.html").read_text(encoding="utf-8")
    data = json.loads((site.parent / "validation.json").read_text(encoding="utf-8"))
    checks = data["checks"]
    assert len({c["test"] for c in checks}) >= 10
    assert all(c["outcome"] == "passed" for c in checks)
    for c in checks:
        assert c["test"].split("::", 1)[1] in text, c["test"]


TUTORIAL_TOPICS = {
    # issue 17's list of tutorials -> a phrase of the tutorial's title (its first line)
    "reproduce the paper": "reproduce the paper",
    "simulate and read metrics": "read the metrics",
    "design an H-infinity gain and read its certificate": "read its certificate",
    "bring your own controller": "your own controller",
    "robustness margins": "robustness",
    "studies embedded and on a Dask cluster": "dask cluster",
    "RL environments": "reinforcement-learning",
    "roads and ISO 8608": "iso 8608",
    "comfort and ISO 2631": "iso 2631",
}


def _tutorial_titles() -> dict[str, str]:
    """Each tutorial's title (the first line of its docstring), lower case, by file stem."""
    import ast

    titles = {}
    for src in sorted((DOCS / "tutorials").glob("plot_*.py")):
        doc = ast.get_docstring(ast.parse(src.read_text(encoding="utf-8"))) or ""
        titles[src.stem] = doc.strip().splitlines()[0].lower() if doc.strip() else ""
    return titles


def test_every_tutorial_topic_of_issue_17_has_a_tutorial():
    titles = _tutorial_titles()
    missing = [
        topic
        for topic, phrase in TUTORIAL_TOPICS.items()
        if not any(phrase in title for title in titles.values())
    ]
    assert not missing, f"no tutorial for {missing}; titles: {sorted(titles.values())}"


def test_tutorials_ran_and_show_their_figures(site):
    gallery = site / "generated" / "tutorials"
    sources = sorted((DOCS / "tutorials").glob("plot_*.py"))
    assert len(sources) >= len(TUTORIAL_TOPICS) - 2  # some pages cover two topics
    index = (gallery / "index.html").read_text(encoding="utf-8")
    for src in sources:
        page = (gallery / f"{src.stem}.html").read_text(encoding="utf-8")
        assert "sphx-glr-single-img" in page or "sphx-glr-multi-img" in page, (
            f"{src.stem} shows no figure"
        )
        assert "sphx-glr-script-out" in page, f"{src.stem} prints nothing"
        assert "Traceback" not in page, src.stem
        assert f'href="{src.stem}.html' in index, f"{src.stem} is not in the gallery index"


TUTORIAL_BUDGET_S = 30.0
"""Most seconds one tutorial may take to run in the build: three times the ~10 s a tutorial
is written to take on the loaded 2-core CI machine (the slowest takes ~6 s there, with an
empty design cache), so only a tutorial that grew by an order of magnitude fails."""


def test_tutorials_stay_quick(site):
    # sphinx-gallery records each example's run time next to the generated page's source
    gallery_src = DOCS / "generated" / "tutorials"
    times = {}
    for src in sorted((DOCS / "tutorials").glob("plot_*.py")):
        cost = json.loads((gallery_src / f"{src.stem}.cost.json").read_text(encoding="utf-8"))
        times[src.stem] = float(cost["time"])
    slow = {name: round(t, 1) for name, t in times.items() if t > TUTORIAL_BUDGET_S}
    assert not slow, f"tutorials over {TUTORIAL_BUDGET_S:g} s: {slow} (all: {times})"


def test_guides_and_changelog_are_pages(site):
    for md in DOCS.glob("*.md"):
        assert (site / f"{md.stem}.html").is_file(), md.name
    assert "Changelog" in (site / "api" / "changelog.html").read_text(encoding="utf-8")


def test_screenshots_in_a_headless_browser(site, tmp_path):
    import screenshots

    written = screenshots.take(site, tmp_path)
    if written is None:
        pytest.skip("no headless browser here (Playwright's Chromium or a system Chromium)")
    for path in written:
        data = path.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, path


def test_api_generator_reads_all_of_each_module():
    # what the reference is generated from: exactly each public module's __all__
    for module, names in ridelab_api.public_api().items():
        assert names == list(importlib.import_module(module).__all__)
