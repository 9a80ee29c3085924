"""Metrics reference generated from the key table: ``.. ridelab-metrics::``.

One table per top-level section of ``metrics.json`` (``ridelab.metrics._keys.SECTIONS``, in
the file's order), one row per entry of :data:`ridelab.metrics.METRIC_KEYS`: the dotted key,
unit, meaning and how it is computed, so the page and the code cannot drift
(``tests/test_metric_keys.py`` checks the table against what runs write). Text in backticks
is code: a public name (``ridelab.<module>.<name>`` in that module's ``__all__``) is linked,
anything else is set as a literal, and so are the metrics and config keys the text names.
"""

from __future__ import annotations

import importlib
import re
from typing import Any

from _rst import GeneratedDirective, escape, literal
from sphinx.application import Sphinx

_PUBLIC = re.compile(r"ridelab\.(\w+)\.(\w+)")


# a metrics.json key or a config key named in running text (``sim.limits.spool``,
# ``vehicle.y_max``): set as a literal like the keys in the first column
_KEY = re.compile(
    r"\b((?:rms|peak|suspension|actuator|theta_hat|sim|comfort|road_holding|effort|axes"
    r"|vehicle|validity|controller)(?:\.[\w*<>\[\]]+)+)"
)


def _escaped(text: str) -> str:
    """``escape`` that keeps the single spaces at the ends (the text sits between code)."""
    if not text.strip():
        return " " if text else ""
    lead = " " if text[:1].isspace() else ""
    tail = " " if text[-1:].isspace() else ""
    return lead + escape(text) + tail


def _plain(text: str) -> str:
    parts = _KEY.split(text)
    return "".join(literal(p) if i % 2 else _escaped(p) for i, p in enumerate(parts))


def _code(name: str) -> str:
    m = _PUBLIC.fullmatch(name)
    if m:
        module = importlib.import_module(f"ridelab.{m.group(1)}")
        if m.group(2) in getattr(module, "__all__", ()):
            return f":py:obj:`~{name}`"
    return literal(name)


def cell(text: str) -> str:
    """One table cell from an entry's text: backticked spans as code, the rest escaped."""
    parts = text.split("`")
    if len(parts) % 2 == 0:
        raise ValueError(f"unbalanced backticks in {text!r}")
    return "".join(_code(p) if i % 2 else _plain(p) for i, p in enumerate(parts)).strip()


def _unit(unit: str) -> str:
    return "\\-" if unit == "-" else literal(unit)


def page_lines() -> list[str]:
    """The reST of the reference: the notation, then one table per section."""
    from ridelab.metrics import METRIC_KEYS
    from ridelab.metrics._keys import PLACEHOLDERS, SECTIONS

    out = ["Placeholders in a key stand for its variable parts:", ""]
    for name, (_, what) in PLACEHOLDERS.items():
        out += [f"* {literal(f'<{name}>')}: {escape(what)};"]
    out += [
        "* ``[corner]``: a list with one entry per corner, in corner order (FL FR RL RR, "
        "front rear, or one entry for the quarter car);",
        "* ``[]``: any other list.",
        "",
    ]
    sections = list(dict.fromkeys(k.section for k in METRIC_KEYS))
    unknown = [s for s in sections if s not in SECTIONS]
    if unknown:
        raise ValueError(f"sections without a description in SECTIONS: {unknown}")
    for section in sections:
        title = literal(section)
        out += [f".. _metrics-{section.replace('_', '-')}:", "", title, "-" * len(title), ""]
        out += [
            cell(SECTIONS[section]),
            "",
            ".. list-table::",
            "   :header-rows: 1",
            "   :class: ridelab-table",
            "   :widths: 22 8 35 35",
            "",
            "   * - key",
            "     - unit",
            "     - meaning",
            "     - how it is computed",
        ]
        for key in METRIC_KEYS:
            if key.section != section:
                continue
            out += [
                f"   * - {literal(key.path)}",
                f"     - {_unit(key.unit)}",
                f"     - {cell(key.meaning)}",
                f"     - {cell(key.how)}",
            ]
        out.append("")
    return out


class MetricsDirective(GeneratedDirective):
    def lines(self) -> list[str]:
        return page_lines()


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("ridelab-metrics", MetricsDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
