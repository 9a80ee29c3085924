"""Screenshots of the built site in a real headless browser, to look at.

    python docs/_tools/screenshots.py [docs/_build/html] [--out docs/_build/screenshots]

Takes the landing page, a tutorial, the validation page, an API page and the study-file and
scorecard references (PNG, 1280 px wide); ``--page NAME=FILE`` adds any HTML file (a
bench's ``scorecard.html``). The
browser: Playwright's own Chromium if it is installed (``playwright install chromium``,
which downloads it), else a system Chromium or Chrome (``apt-get install chromium``)
driven through Playwright, else that browser's own ``--headless --screenshot``. With no
browser at all it says so and exits 0 having written nothing (exit 3 with ``--require``).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

PAGES = {
    "index": "index.html",
    "tutorial": "generated/tutorials/plot_01_first_run.html",
    "validation": "validation/index.html",
    "api": "api/generated/ridelab.simulation.html",
    "study-file": "api/study-file.html",
    "scorecard-keys": "api/scorecard.html",
}
WIDTH, HEIGHT = 1280, 1600
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def system_browser() -> str | None:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def _with_playwright(pages: dict[str, Path], out: Path) -> list[Path] | None:
    try:
        from playwright.sync_api import Error, sync_playwright
    except ImportError:
        return None
    written = []
    with sync_playwright() as p:
        browser = None
        for kwargs in ({}, {"executable_path": system_browser()}):
            if "executable_path" in kwargs and not kwargs["executable_path"]:
                continue
            try:
                browser = p.chromium.launch(**kwargs)  # type: ignore[arg-type]
                break
            except Error:
                continue
        if browser is None:
            return None
        page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
        for name, html in pages.items():
            page.goto(html.resolve().as_uri())
            page.wait_for_load_state("load")
            path = out / f"{name}.png"
            page.screenshot(path=str(path), full_page=False)
            written.append(path)
        browser.close()
    return written


def _with_cli(pages: dict[str, Path], out: Path) -> list[Path] | None:
    exe = system_browser()
    if exe is None:
        return None
    written = []
    for name, html in pages.items():
        path = out / f"{name}.png"
        size, uri = f"--window-size={WIDTH},{HEIGHT}", html.resolve().as_uri()
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", size,
               f"--screenshot={path}", uri]  # fmt: skip
        subprocess.run(cmd, check=True, capture_output=True, timeout=120)
        if not path.is_file():
            raise RuntimeError(f"{exe} wrote no screenshot for {html}")
        written.append(path)
    return written


def take(site: Path, out: Path, extra: dict[str, Path] | None = None) -> list[Path] | None:
    """The screenshots written, or None when no browser could be started."""
    pages = {name: site / rel for name, rel in PAGES.items()} | dict(extra or {})
    missing = [str(p) for p in pages.values() if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"build the site first; missing {missing}")
    out.mkdir(parents=True, exist_ok=True)
    return _with_playwright(pages, out) or _with_cli(pages, out)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("site", nargs="?", default="docs/_build/html")
    ap.add_argument("--out", default="docs/_build/screenshots")
    ap.add_argument("--require", action="store_true", help="exit 3 when no browser is found")
    ap.add_argument("--page", action="append", default=[], metavar="NAME=FILE",
                    help="also take FILE (any HTML page) as NAME.png")  # fmt: skip
    args = ap.parse_args(argv)
    extra = {}
    for item in args.page:
        name, sep, file = item.partition("=")
        if not sep or not name or not file:
            ap.error(f"--page takes NAME=FILE, got {item!r}")
        extra[name] = Path(file)
    written = take(Path(args.site), Path(args.out), extra)
    if written is None:
        print("no headless browser found (Playwright's Chromium or a system Chromium): "
              "no screenshots taken", file=sys.stderr)  # fmt: skip
        return 3 if args.require else 0
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
