"""A report's blocks drawn as Markdown and as self-contained HTML (figures embedded):
the same list of blocks, ``("h1" | "h2" | "h3", text)``, ``("p", text)``, ``("table",
header, rows)`` and ``("img", path, caption)``, rendered twice, so the two always say the
same thing."""

from __future__ import annotations

import base64
import html
from pathlib import Path

__all__ = ["md_table", "render_html", "render_md"]


def md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def render_md(blocks: list[tuple], out: Path) -> str:
    parts = []
    for blk in blocks:
        kind = blk[0]
        if kind in ("h1", "h2", "h3"):
            parts.append("#" * int(kind[1]) + " " + blk[1])
        elif kind == "p":
            parts.append(blk[1])
        elif kind == "table":
            parts.append(md_table(blk[1], blk[2]))
        elif kind == "img":
            parts.append(f"![{blk[2]}]({Path(blk[1]).relative_to(out)})\n\n*{blk[2]}*")
    return "\n\n".join(parts) + "\n"


def _inline_md(text: str) -> str:
    """The two Markdown inlines the report uses (*em*, `code`) as HTML, text escaped."""
    import re

    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", t)
    t = re.sub(r"\*(.+?)\*", r"<em>\1</em>", t)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", t)


def render_html(blocks: list[tuple]) -> str:
    body = []
    for blk in blocks:
        kind = blk[0]
        if kind in ("h1", "h2", "h3"):
            body.append(f"<{kind}>{html.escape(blk[1])}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{_inline_md(blk[1])}</p>")
        elif kind == "table":
            head = "".join(f"<th>{_inline_md(h)}</th>" for h in blk[1])
            rows = "".join(
                "<tr>" + "".join(f"<td>{_inline_md(str(c))}</td>" for c in r) + "</tr>"
                for r in blk[2]
            )
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif kind == "img":
            data = base64.b64encode(Path(blk[1]).read_bytes()).decode("ascii")
            body.append(
                f'<figure><img alt="{html.escape(blk[2])}" src="data:image/png;base64,{data}">'
                f"<figcaption>{html.escape(blk[2])}</figcaption></figure>"
            )
    style = (
        "body{font-family:sans-serif;max-width:60rem;margin:2rem auto;line-height:1.4}"
        "table{border-collapse:collapse;margin:1rem 0;font-size:0.85rem}"
        "td,th{border:1px solid #ccc;padding:0.25rem 0.5rem;vertical-align:top}"
        "img{max-width:100%}figure{margin:1.5rem 0}figcaption{font-style:italic}"
    )
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>ridelab reproduction</title><style>{style}</style></head><body>"
        + "\n".join(body)
        + "</body></html>\n"
    )
