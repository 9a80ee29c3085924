"""CLI reference generated from the argparse parser: ``.. ridelab-cli::``.

Walks :func:`ridelab.cli.build_parser` (the parser ``ridelab`` itself runs): the usage,
description and every option of the program and of each subcommand, with its metavar,
choices, default and help, so the page cannot drift from ``ridelab --help``.
"""

from __future__ import annotations

import argparse
from typing import Any

from _rst import GeneratedDirective, escape, literal
from sphinx.application import Sphinx


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, Any]]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                out.append((name, helps.get(name, ""), sub))
    return out


def _flags(action: argparse.Action) -> str:
    if action.option_strings:
        names = ", ".join(action.option_strings)
    else:
        names = action.metavar or action.dest
    if action.nargs == 0:
        return names
    metavar = action.metavar
    if metavar is None and action.choices is None:
        metavar = action.dest.upper()
    if action.option_strings and metavar:
        if isinstance(metavar, tuple):
            metavar = " ".join(metavar)
        if action.nargs in ("+", "*"):
            metavar = f"{metavar} [{metavar} ...]"
        names = f"{names} {metavar}"
    return names


def _option_rows(parser: argparse.ArgumentParser) -> list[list[str]]:
    rows = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction | argparse._HelpAction):
            continue
        if action.help == argparse.SUPPRESS:
            continue
        help_text = (action.help or "").replace("%(prog)s", parser.prog)
        if "%(default)s" in help_text:
            help_text = help_text.replace("%(default)s", str(action.default))
        choices = ", ".join(map(str, action.choices)) if action.choices else ""
        default = ""
        if action.default not in (None, argparse.SUPPRESS, False) and action.nargs != 0:
            default = (
                repr(action.default) if not isinstance(action.default, str) else (action.default)
            )
        if isinstance(action, argparse._VersionAction):
            help_text = help_text or "print the version and exit"
        rows.append(
            [
                literal(_flags(action)),
                ", ".join(literal(c) for c in choices.split(", ")) if choices else "",
                literal(default),
                escape(help_text),
            ]
        )
    return rows


def _table(rows: list[list[str]]) -> list[str]:
    lines = [
        ".. list-table::",
        "   :header-rows: 1",
        "   :class: ridelab-table",
        "   :widths: 30 20 15 35",
        "",
        "   * - option",
        "     - choices",
        "     - default",
        "     - meaning",
    ]
    for row in rows:
        lines.append(f"   * - {row[0]}")
        lines += [f"     - {cell}" for cell in row[1:]]
    return [*lines, ""]


def _usage(parser: argparse.ArgumentParser) -> list[str]:
    usage = parser.format_usage().strip()
    return [".. code-block:: text", "", *[f"   {line}" for line in usage.splitlines()], ""]


class CliDirective(GeneratedDirective):
    def lines(self) -> list[str]:
        from ridelab.cli import build_parser

        parser = build_parser()
        out = [*_usage(parser)]
        if parser.description:
            out += [escape(parser.description), ""]
        out += _table(_option_rows(parser))
        if parser.epilog:
            out += [escape(parser.epilog), ""]
        for name, help_text, sub in _subcommands(parser):
            title = f"ridelab {name}"
            out += [f".. _cli-{name}:", "", title, "-" * len(title), ""]
            if help_text:
                out += [escape(help_text[0].upper() + help_text[1:]) + ".", ""]
            out += _usage(sub)
            if sub.description and sub.description != help_text:
                out += [escape(sub.description), ""]
            out += _table(_option_rows(sub))
            if sub.epilog:
                out += [escape(sub.epilog), ""]
        return out


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("ridelab-cli", CliDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
