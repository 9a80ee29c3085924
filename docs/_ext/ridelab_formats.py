"""File-format references generated from the tables the parsers read.

* ``.. ridelab-study-file::`` — :data:`ridelab.studies._schema.STUDY_KEYS` (the keys
  ``load_study`` accepts), the distributions and derived parameters, and a shipped example;
* ``.. ridelab-suite-file::`` — ``ridelab.benchmark._suite.SUITE_SECTIONS`` (one table per
  TOML table of a suite) and the tolerance parameters, and the shipped quick suite;
* ``.. ridelab-scorecard::`` — ``ridelab.benchmark._scorecard_keys.SCORECARD_KEYS``;
* ``.. ridelab-roads::`` — every named road's options, read from its class's numpydoc
  ``Parameters`` (the keywords ``make_road`` passes on), and the road-file layouts of
  ``ridelab.roads._file``.

Each table is the one the code checks names against, so a key the parser accepts cannot be
missing here; ``tests/test_docs_build.py`` checks the built pages for every key.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

from _rst import GeneratedDirective, always_reread, literal
from ridelab_metrics import cell
from sphinx.application import Sphinx

ROOT = Path(__file__).resolve().parents[2]


def key_table(keys: Any, *, with_default: bool = True) -> list[str]:
    """A list-table of :class:`ridelab._files.FileKey` rows."""
    head = ["key", "type"] + (["default"] if with_default else []) + ["unit", "meaning"]
    widths = "20 14 16 8 42" if with_default else "34 14 10 42"
    out = [
        ".. list-table::",
        "   :header-rows: 1",
        "   :class: ridelab-table",
        f"   :widths: {widths}",
        "",
    ]
    out.append("   * - " + head[0])
    out += [f"     - {h}" for h in head[1:]]
    for k in keys:
        out.append(f"   * - {literal(k.name)}")
        out.append(f"     - {cell(k.type)}")
        if with_default:
            out.append(f"     - {literal(k.default) if k.default else ''}")
        unit = "\\-" if k.unit == "-" else cell(k.unit)
        out.append(f"     - {unit}")
        out.append(f"     - {cell(k.meaning)}")
    out.append("")
    return out


def _toml(path: Path, title: str) -> list[str]:
    return (
        [title, "", ".. code-block:: toml", ""]
        + [f"   {line}" if line else "" for line in path.read_text(encoding="utf-8").splitlines()]
        + [""]
    )


def study_lines() -> list[str]:
    from ridelab.studies._schema import DERIVED_PARAMETERS, DISTRIBUTIONS, STUDY_KEYS

    out = ["Top-level keys", "--------------", "", *key_table(STUDY_KEYS)]
    out += [
        "Distributions of ``[random]``",
        "------------------------------",
        "",
        "Each random key is ``KEY = {NAME = PARAMETERS}``:",
        "",
    ]
    out += [f"* ``{name}``: {cell(what)}" for name, what in DISTRIBUTIONS.items()] + [""]
    out += [
        "Derived parameters",
        "------------------",
        "",
        "Sweepable names that set several configuration keys at once:",
        "",
    ]
    out += [f"* ``{name}``: {cell(what)}" for name, what in DERIVED_PARAMETERS.items()] + [""]
    out += ["Example", "-------", ""]
    out += _toml(
        ROOT / "examples" / "theta_monte_carlo.toml", "``examples/theta_monte_carlo.toml``:"
    )
    return out


def suite_lines() -> list[str]:
    from ridelab.benchmark._suite import SUITE_SECTIONS, TOLERANCE_KEYS

    out: list[str] = []
    for table, keys in SUITE_SECTIONS.items():
        title = "Top-level keys" if not table else f"``[{table}]``"
        out += [title, "-" * len(title), "", *key_table(keys)]
    out += [
        "``[tolerance.parameters]``",
        "--------------------------",
        "",
        "The plant parameters the tolerance box may vary (``kv`` and ``theta1`` are the "
        "derived parameters of a study file):",
        "",
    ]
    out += [", ".join(literal(k) for k in TOLERANCE_KEYS), ""]
    shipped = ROOT / "src" / "ridelab" / "benchmark" / "suites"
    latest = sorted(shipped.glob("quick-v*.toml"))[-1]
    out += ["Example", "-------", ""]
    out += _toml(latest, f"The shipped quick suite, ``{latest.name}``:")
    return out


def scorecard_lines() -> list[str]:
    from ridelab.benchmark._scorecard_keys import PLACEHOLDERS, SCORECARD_KEYS

    out = ["Placeholders in a key stand for its variable parts; ``[]`` is a list's entry:", ""]
    out += [f"* ``<{name}>``: {cell(what)}" for name, what in PLACEHOLDERS.items()] + [""]
    return out + key_table(SCORECARD_KEYS, with_default=False)


def road_classes() -> dict[str, type]:
    """The class behind each named road, whose keywords are that road's options."""
    from ridelab.roads import BumpRoad, FileRoad, PotholeRoad, RandomRoad

    return {"bump": BumpRoad, "pothole": PotholeRoad, "random": RandomRoad, "file": FileRoad}


NOT_OPTIONS = ("vehicle", "t_end", "dt")
"""Keywords every road gets from the run, not from its options."""


def road_options(cls: type) -> list[tuple[str, str]]:
    """(name, description) of each option of a road class, from its numpydoc Parameters."""
    from numpydoc.docscrape import ClassDoc

    doc = ClassDoc(cls, config={"show_class_members": False})
    out = []
    for p in doc["Parameters"]:
        names = [n.strip() for n in p.name.split(",")]
        if all(n in NOT_OPTIONS for n in names):
            continue
        out.append((", ".join(names), " ".join(" ".join(p.desc).split())))
    return out


def roads_lines() -> list[str]:
    from ridelab.roads import ROADS

    out = [
        "The speed",
        "---------",
        "",
        "A road is defined in space and driven at the car's speed, ``vehicle.V`` (m/s, "
        "default 20 on the paper's car): ``--set vehicle.V=25`` on the command line, "
        "``load_config(..., overrides={'vehicle.V': 25.0})`` or ``simulate(config, ..., "
        "plant={'vehicle.V': 25.0})`` from Python, ``\"vehicle.V\" = [10.0, 20.0]`` in a "
        "study's ``[grid]``, ``speed = 25.0`` in a bench scenario. The bump's timing is "
        "set in seconds (``start``) at that speed. A speed that varies in a run is the "
        "road option ``speed_profile = [[t, v], ...]`` (s, m/s; linear between points, "
        "held after the last): the same road in space, driven at v(t) "
        "(:class:`~ridelab.roads.SpeedProfile`, :class:`~ridelab.roads.VaryingSpeedRoad`); "
        "the car model has no longitudinal dynamics, so braking does not pitch the body.",
        "",
        "Road options",
        "------------",
        "",
        "The keywords a named road takes, as ``road_options`` of :func:`ridelab.simulate`, "
        "the options of a study's ``[road]`` or a bench scenario's ``options``, and "
        "``--road-*`` options on the command line. Every road also takes "
        "``speed_profile`` (below).",
        "",
    ]
    classes = road_classes()
    missing = set(ROADS) - set(classes)
    if missing:
        raise ValueError(f"roads without a documented class: {sorted(missing)}")
    for name, cls in classes.items():
        title = f"``{name}``"
        out += [
            title,
            "~" * len(title),
            "",
            f"Built as :class:`~ridelab.roads.{cls.__name__}`.",
            "",
        ]
        out += [
            ".. list-table::",
            "   :header-rows: 1",
            "   :class: ridelab-table",
            "   :widths: 20 80",
            "",
            "   * - option",
            "     - meaning",
        ]
        for opt, desc in road_options(cls):
            # the description is the docstring's own reST (its literals and roles kept)
            out += [f"   * - {literal(opt)}", f"     - {desc}"]
        out.append("")
    import ridelab.roads._file as road_file

    body = inspect.cleandoc(road_file.__doc__ or "").split("\n", 1)[1]
    out += ["Road files", "----------", "", *body.splitlines(), ""]
    out += [
        "Accepted first-column names: distance-based "
        + ", ".join(literal(c) for c in road_file.DISTANCE_COLUMNS)
        + "; time-based "
        + ", ".join(literal(c) for c in road_file.TIME_COLUMNS)
        + " (case-insensitive).",
        "",
    ]
    return out


class _Directive(GeneratedDirective):
    make: Any = None

    def lines(self) -> list[str]:
        return type(self).make()


def _directive(fn: Any) -> type[GeneratedDirective]:
    return type(f"{fn.__name__}_directive", (_Directive,), {"make": staticmethod(fn)})


PAGES = (
    "api/study-file",
    "api/suite-file",
    "api/scorecard",
    "api/roads",
    "api/metrics",
)


def setup(app: Sphinx) -> dict[str, Any]:
    always_reread(app, PAGES)
    app.add_directive("ridelab-study-file", _directive(study_lines))
    app.add_directive("ridelab-suite-file", _directive(suite_lines))
    app.add_directive("ridelab-scorecard", _directive(scorecard_lines))
    app.add_directive("ridelab-roads", _directive(roads_lines))
    return {"parallel_read_safe": True, "parallel_write_safe": True}
