"""The documentation site builds warning-free, and what it generates is complete.

One build per session (``sphinx-build -W --keep-going``, nitpicky), run when the ``docs``
extra is installed (``[test]`` includes it): it executes every tutorial and the tests that
record the validation numbers. The checks then read the built HTML: every name of every
public ``__all__`` is documented, every internal link and anchor resolves, the CLI, config
and validation pages list what they are generated from.
"""

from __future__ import annotations

import importlib
import inspect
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
def site(tmp_path_factory, request):
    """The built site (``sphinx-build -W --keep-going -b html``) in a temporary folder.

    The validation page renders the checks this session already recorded when the whole
    suite ran before it (``conftest.recorded_checks``: these tests are ordered last);
    otherwise the build runs the recording tests itself."""
    from conftest import recorded_checks

    out = tmp_path_factory.mktemp("docs") / "html"
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
           str(DOCS), str(out)]  # fmt: skip
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("RIDELAB_VALIDATION_JSON", None)
    checks = recorded_checks(request.session)
    if checks is not None:
        given = out.parent / "validation.json"
        given.write_text(json.dumps(checks, indent=1), encoding="utf-8")
        env["RIDELAB_VALIDATION_JSON"] = str(given)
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
    from conftest import MIN_VALIDATION_TESTS

    assert len({c["test"] for c in checks}) >= MIN_VALIDATION_TESTS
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
    # issue 29's: benchmark your controller, and train an RL policy
    "benchmark your controller": "benchmark your controller",
    "RL training": "train a policy",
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


# -- file formats, navigation, landing, API pages (issue 29) -------------------------------
def test_format_pages_have_every_key_the_code_accepts(site):
    """Each format page is generated from the table its parser checks names against; this
    reads the built pages, so a key the code accepts but the page lost fails here."""
    from ridelab.benchmark._scorecard_keys import PLACEHOLDERS, SCORECARD_KEYS
    from ridelab.benchmark._suite import SUITE_SECTIONS, TOLERANCE_KEYS
    from ridelab.roads import ROADS
    from ridelab.studies._schema import DERIVED_PARAMETERS, DISTRIBUTIONS, TOP_KEYS

    def literals(page: str) -> str:
        # the keys are code literals in the tables: a key named by a common word ("name",
        # "n", "road") must be found as one, not as a word of the prose
        return (site / "api" / page).read_text(encoding="utf-8")

    def literal_in(key: str, html: str) -> bool:
        import html as html_lib

        return f'<span class="pre">{html_lib.escape(key, quote=False)}</span>' in html

    study = literals("study-file.html")
    for key in (*TOP_KEYS, *DISTRIBUTIONS, *DERIVED_PARAMETERS):
        assert literal_in(key, study), f"study-file page lacks {key}"
    suite, suite_text = literals("suite-file.html"), _text(site / "api" / "suite-file.html")
    for table, keys in SUITE_SECTIONS.items():
        if table:
            assert f"[{table}]" in suite_text, table
        for k in keys:
            assert literal_in(k.name, suite), (table, k.name)
            assert k.meaning.split("`")[0][:20] in suite_text, (table, k.name)
    for key in TOLERANCE_KEYS:
        assert literal_in(key, suite), key
    card = literals("scorecard.html")
    for k in SCORECARD_KEYS:
        assert literal_in(k.name, card), k.name
    for name in PLACEHOLDERS:
        assert literal_in(f"<{name}>", card), name
    roads = _text(site / "api" / "roads.html")
    import ridelab_formats

    classes = ridelab_formats.road_classes()
    assert set(classes) == set(ROADS)
    html = (site / "api" / "roads.html").read_text(encoding="utf-8")
    for name, cls in classes.items():
        # the road's own section of the page ("start" is a word of other sections too)
        section = html[html.index(f'<section id="{name}"') :]
        section = section[: section.index("</section>")]
        # every keyword of the class but the three each road gets from the run (ROADS says so)
        for option in inspect.signature(cls).parameters:
            if option not in ("vehicle", "t_end", "dt"):
                assert f'<span class="pre">{option}' in section, f"road {name}: no {option}"
    from ridelab.roads._file import DISTANCE_COLUMNS, TIME_COLUMNS

    accepted = (f"distance-based {', '.join(DISTANCE_COLUMNS)}; time-based "
                f"{', '.join(TIME_COLUMNS)}")  # fmt: skip
    assert accepted in roads
    assert "distance-based" in roads and "time-based" in roads
    assert "speed_profile" in roads and "vehicle.V" in roads
    assert "vehicle.V" in _text(site / "api" / "config.html")


# Pages that describe the implementation for contributors, where module names are the
# subject: the architecture, the paper's decisions, the engine's plant elements and the
# changelog's history of internal changes. Everything else is public text.
IMPLEMENTATION_PAGES = ("architecture.html", "decisions.html", "plant-elements.html",
                        "api/changelog.html")  # fmt: skip
_FILE = r"(?!\.(?:py|png|json|toml|csv|html|md|txt)\b)"
_PRIVATE = re.compile(
    # pkg.mod._private[.name] (ridelab.studies._schema, roads._file) or a bare
    # _private.name (_engine.ELEMENT_SUBSTEPS); a file name (_schema.py) is a pointer to
    # the source, not a name
    rf"\b(?:[a-z]\w*\.)+_[a-z]\w*\b{_FILE}(?:\.\w+)*|(?<![\w./])_[a-z]\w*{_FILE}\.[A-Za-z]\w*"
)


def test_no_private_names_in_public_pages(site):
    found = {}
    for page in site.rglob("*.html"):
        rel = page.relative_to(site).as_posix()
        if rel.startswith("_") or rel in IMPLEMENTATION_PAGES:
            continue
        raw = re.sub(r"<(script|style)\b.*?</\1>", "", page.read_text("utf-8"), flags=re.S)
        names = set(_PRIVATE.findall(_text_of(raw)))
        if names:
            found[rel] = sorted(names)
    assert not found, f"private names in public pages: {found}"


def _text_of(raw: str) -> str:
    import html as html_lib

    return " ".join(html_lib.unescape(re.sub(r"<[^>]+>", " ", raw)).split())


def test_private_name_pattern_catches_what_the_issue_found():
    for leak in ("_engine.ELEMENT_SUBSTEPS", "roads._file", "ridelab.studies._schema"):
        assert _PRIVATE.search(f"see {leak} here"), leak
    for fine in ("ridelab/config/_schema.py", "ridelab.roads.make_road", "sim.limits.travel"):
        assert not _PRIVATE.search(f"see {fine} here"), fine


NAV = ["Getting started", "Tutorials", "User guide", "API", "CLI", "Config", "Validation",
       "Changelog"]  # fmt: skip


def test_top_bar_is_fixed_and_landing_page_shows(site):
    index = (site / "index.html").read_text("utf-8")
    nav = index[index.find('class="bd-navbar-elements') :]
    nav = nav[: nav.find("</ul>")]
    labels = [_text_of(a) for a in re.findall(r"<a [^>]*>(.*?)</a>", nav, re.S)]
    assert labels == NAV, labels
    text = _text_of(index)
    png = site / "_images" / "landing.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert 'src="_images/landing.png"' in index
    import ridelab

    for needed in ('pip install . && ridelab reproduce --out results',
                   'pip install ".[test]" && pytest', f"ridelab {ridelab.__version__}",
                   "How to cite", "10.1109/TCST.2012.2237174", "Changelog"):  # fmt: skip
        assert needed in text, needed
    cff = (ROOT / "CITATION.cff").read_text("utf-8")
    assert f'version: "{ridelab.__version__}"' in cff and "10.1109/TCST.2012.2237174" in cff


def test_api_index_summarises_each_module_and_parameters_show_types(site):
    index = _text(site / "api" / "index.html")
    for module in ridelab_api.public_api():
        doc = importlib.import_module(module).__doc__ or ""
        first = " ".join(doc.strip().split("\n\n")[0].split())
        assert first.split(". ")[0][:40].replace("``", "") in index, module
    page = (site / "api" / "generated" / "ridelab.simulation.html").read_text("utf-8")
    # numpydoc renders "t_end : float" as the name and a classifier span
    assert re.search(r"<strong>t_end</strong>.*?classifier\">float<", page, re.S)
    assert re.search(r"<strong>road</strong>.*?classifier\">str \| Road<", page, re.S)


def test_validation_page_has_a_plot_per_area_and_no_file_titles(site):
    import ridelab_validation

    page = (site / "validation" / "index.html").read_text("utf-8")
    data = json.loads((site.parent / "validation.json").read_text(encoding="utf-8"))
    areas = {c["test"].split("::")[0].split("/")[-1] for c in data["checks"]}
    for module in areas:
        title = ridelab_validation.AREAS[module]
        assert f"{Path(module).stem}.png" in page, module
        assert re.search(rf"<h2>{re.escape(title)}", page.replace("&amp;", "&")), title
    assert not re.search(r"<h2>test_\w+\.py", page)


def test_rendered_tutorials_hide_formatter_comments_and_state_their_numbers(site):
    gallery = site / "generated" / "tutorials"
    for page in gallery.glob("plot_*.html"):
        assert "fmt: skip" not in page.read_text("utf-8"), page.name
    robustness = _text(gallery / "plot_06_robustness.html")
    assert re.search(r"arc\s+Ps: unstable past \+\d\.\d\d %", robustness)
    assert "arc-robust" in robustness
    first = _text(gallery / "plot_01_first_run.html")
    assert "ISO 2631-1 a_w comes out a little" in first and "below 2 Hz" in first
