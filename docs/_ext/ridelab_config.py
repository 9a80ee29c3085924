"""Config reference generated from the schema: ``.. ridelab-config::``.

One table per section of :class:`ridelab.config.Config` (``Config.SECTIONS``): every field's
dotted key, default, unit, constraint (the ``metadata`` that validation itself uses) and
meaning. The meaning is the field's docstring in ``ridelab/config/_schema.py`` where it has
one, else the comment on the key in the ``sun2013`` preset (where every key is explained).
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import re
from pathlib import Path
from typing import Any

from _rst import GeneratedDirective, escape, literal
from ridelab_api import _ABS
from sphinx.application import Sphinx

CHECKS = {"positive": "> 0", "nonneg": ">= 0", "any": "any number"}


def field_docstrings(cls: type) -> dict[str, str]:
    """``{field: docstring}`` from the string literal after each annotated field."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    out = {}
    for stmt, nxt in itertools.pairwise(body):
        if (
            isinstance(stmt, ast.AnnAssign)
            and isinstance(stmt.target, ast.Name)
            and isinstance(nxt, ast.Expr)
            and isinstance(nxt.value, ast.Constant)
            and isinstance(nxt.value.value, str)
        ):
            out[stmt.target.id] = inspect.cleandoc(nxt.value.value)
    return out


def preset_comments(preset: Path) -> dict[str, str]:
    """``{"section.key": comment}`` from the trailing comments of a preset TOML."""
    out, section = {}, ""
    for line in preset.read_text(encoding="utf-8").splitlines():
        m = re.match(r"\s*\[([\w.-]+)\]", line)
        if m:
            section = m.group(1)
            continue
        m = re.match(r"\s*(\w+)\s*=.*?#\s*(.+)$", line)
        if m and section:
            out[f"{section}.{m.group(1)}"] = m.group(2).strip()
    return out


def _meaning(comment: str, unit: str) -> str:
    """A preset comment without its leading unit (``kg, sprung mass`` -> ``sprung mass``)."""
    if unit and comment.startswith(unit + ","):
        return comment[len(unit) + 1 :].strip()
    return comment


def _default(f: dataclasses.Field) -> str:  # type: ignore[type-arg]
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return ""
    if value is None:
        return "none"
    if isinstance(value, tuple):
        value = list(value)
    return repr(value)


def _constraint(meta: dict[str, Any]) -> str:
    if "choices" in meta:
        return "one of " + ", ".join(literal(c) for c in meta["choices"])
    parts = [CHECKS.get(meta.get("check", ""), meta.get("check", ""))]
    if meta.get("corners"):
        parts.append("one per corner")
    if meta.get("optional"):
        parts.append("or none")
    return escape(", ".join(p for p in parts if p))


def section_rows(cls: type, section: str, comments: dict[str, str]) -> list[list[str]]:
    docs = field_docstrings(cls)
    rows = []
    for f in dataclasses.fields(cls):
        meta = dict(f.metadata)
        unit = meta.get("unit", "")
        key = f"{section}.{f.name}"
        if f.name in docs:  # reST already: keep its markup, on one line
            meaning = _ABS.sub(r"\\|\1\\|", " ".join(docs[f.name].split()))
        else:  # a TOML comment: plain text
            meaning = escape(_meaning(comments.get(key, ""), unit)) or "\\-"
        rows.append(
            [
                literal(key),
                literal(_default(f)),
                literal(unit) if unit and unit != "-" else ("\\-" if unit == "-" else ""),
                _constraint(meta),
                meaning,
            ]
        )
    return rows


class ConfigDirective(GeneratedDirective):
    def lines(self) -> list[str]:
        import ridelab.config
        from ridelab.config import Config

        preset = Path(ridelab.config.__file__).parent / "presets" / "sun2013.toml"
        comments = preset_comments(preset)
        defaults = Config()
        out: list[str] = []
        for section in Config.SECTIONS:
            cls = type(getattr(defaults, section))
            doc = inspect.getdoc(cls) or ""
            title = f"[{section}]"
            out += [f".. _config-{section}:", "", title, "-" * len(title), ""]
            out += [
                f"{escape(doc.split(chr(10) * 2)[0])} (:class:`ridelab.config.{cls.__name__}`).",
                "",
                ".. list-table::",
                "   :header-rows: 1",
                "   :class: ridelab-table",
                "   :widths: 18 14 10 16 42",
                "",
                "   * - key",
                "     - default",
                "     - unit",
                "     - constraint",
                "     - meaning",
            ]
            for row in section_rows(cls, section, comments):
                out.append(f"   * - {row[0]}")
                out += [f"     - {cell}" for cell in row[1:]]
            out.append("")
        return out


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("ridelab-config", ConfigDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
