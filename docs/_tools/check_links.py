"""Check the internal links of a built site, offline: every relative ``href``/``src`` must
name a file that exists, and every ``#fragment`` an ``id`` in its target page.

    python docs/_tools/check_links.py docs/_build/html

Links with a scheme (``https:``, ``mailto:``) are external and not checked here; check them
with Sphinx's ``linkcheck`` builder where there is internet (see the README). Exit status 1
when a link is broken, each one printed as ``page: link (why)``.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.links: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        for key in ("id", "name"):
            if a.get(key) and (key == "id" or tag == "a"):
                self.ids.add(a[key] or "")
        if tag in ("a", "link") and a.get("href"):
            self.links.append(a["href"] or "")
        if tag in ("img", "script", "iframe") and a.get("src"):
            self.links.append(a["src"] or "")


def _parse(path: Path, cache: dict[Path, _Page]) -> _Page:
    if path not in cache:
        page = _Page()
        page.feed(path.read_text(encoding="utf-8", errors="replace"))
        cache[path] = page
    return cache[path]


def broken_links(root: Path) -> list[str]:
    """``["page: link (why)", ...]`` for every broken internal link under ``root``."""
    root = root.resolve()
    cache: dict[Path, _Page] = {}
    broken = []
    for html in sorted(p for p in root.rglob("*.html") if "_static" not in p.parts):
        page = _parse(html, cache)
        for link in page.links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith(("javascript:", "data:")):
                continue
            target = html if not parts.path else (html.parent / unquote(parts.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            where = f"{html.relative_to(root)}: {link}"
            if not target.is_file():
                broken.append(f"{where} (no such file)")
                continue
            if parts.fragment and target.suffix == ".html":
                if unquote(parts.fragment) not in _parse(target, cache).ids:
                    broken.append(f"{where} (no id {parts.fragment!r} in {target.name})")
    return broken


def main(argv: list[str]) -> int:
    root = Path(argv[0] if argv else "docs/_build/html")
    if not (root / "index.html").is_file():
        print(f"{root}/index.html not found: build the site first", file=sys.stderr)
        return 2
    broken = broken_links(root)
    for line in broken:
        print(line)
    n_pages = len(list(root.rglob("*.html")))
    print(f"{len(broken)} broken internal links in {n_pages} pages", file=sys.stderr)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
