"""Shared helper: parse generated reStructuredText inside a directive."""

from __future__ import annotations

from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles


class GeneratedDirective(SphinxDirective):
    """A directive whose body is reST text made by :meth:`lines`."""

    def lines(self) -> list[str]:
        raise NotImplementedError

    def run(self) -> list[nodes.Node]:
        node = nodes.section()
        node.document = self.state.document
        source = self.get_source_info()[0]
        content = StringList(self.lines(), source=source)
        nested_parse_with_titles(self.state, content, node)
        return node.children


def escape(text: str) -> str:
    """Text safe inside a reST paragraph or table cell (one line, no markup)."""
    text = " ".join(str(text).split())
    for ch in "\\*`|_":
        text = text.replace(ch, "\\" + ch)
    return text


def literal(text: str) -> str:
    return f"``{text}``" if text else ""


def always_reread(app: Any, pages: tuple[str, ...]) -> None:
    """Read ``pages`` again on every build: their sources are the code (a table, a parser),
    not the files Sphinx watches, so an incremental build would keep them stale."""

    def outdated(app: Any, env: Any, added: Any, changed: Any, removed: Any) -> list[str]:
        return [d for d in pages if d in env.found_docs]

    app.connect("env-get-outdated", outdated)
