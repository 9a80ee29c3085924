"""The code in the docs runs: every ``python`` block of the pages below, in order, in one
namespace per page (a broken example fails here, not in a user's hands)."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAGES = ["controllers.md", "rl.md", "getting-started.md"]


def _blocks(page: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", (DOCS / page).read_text("utf-8"), re.S)


@pytest.mark.parametrize("page", PAGES)
def test_every_python_block_of_the_page_runs(page, tmp_path, capsys):
    blocks = _blocks(page)
    assert len(blocks) >= {"controllers.md": 5, "rl.md": 3, "getting-started.md": 2}[page], (
        f"{page} lost its examples"
    )
    # one script file per page, so numba's cache=True has a file to sit beside
    script = tmp_path / f"docs_{page.replace('.', '_')}.py"
    script.write_text("\n\n".join(blocks), "utf-8")
    runpy.run_path(str(script), run_name="__docs__")
    printed = capsys.readouterr().out.split()
    assert "False" not in printed, f"an example printed False: {printed}"
