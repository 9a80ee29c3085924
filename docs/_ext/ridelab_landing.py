"""The landing page's figure, drawn from a run at build time: ``generated/landing.png``.

The paper's car over the paper's bump, passive and with ARC: a sketch of the car on the
road, the body's heave, and the comparison ridelab reports, trade-off included (ARC cuts
the body's motion, the paper's aim, and its ISO 2631-1 weighted acceleration is higher).
The numbers on it are the run's, so the picture cannot drift from the code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sphinx.application import Sphinx
from sphinx.util import logging

logger = logging.getLogger(__name__)

CONTROLLERS = (("passive", "passive", "0.45"), ("arc", "ARC (the paper)", "C0"))
T_END = 3.0


def draw(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Circle, FancyBboxPatch

    import ridelab

    cfg = ridelab.load_config("sun2013")
    design = ridelab.load_or_design(cfg)
    runs = {
        c: ridelab.simulate(cfg, c, "bump", t_end=T_END, design=design) for c, *_ in CONTROLLERS
    }

    fig = plt.figure(figsize=(12.0, 3.6), layout="constrained")
    grid = fig.add_gridspec(1, 3, width_ratios=[1.25, 1.5, 1.25])
    sketch, trace, bars = (fig.add_subplot(g) for g in grid)

    # -- the car on the bump (schematic; the road is the bump's own profile) ---------------
    x = np.linspace(-1.0, 5.0, 400)
    road = np.where((x > 2.2) & (x < 3.0), 0.25 * (1 - np.cos(2 * np.pi * (x - 2.2) / 0.8)) / 2, 0)
    sketch.fill_between(x, road - 0.3, road, color="0.8", lw=0)
    sketch.plot(x, road, color="0.3", lw=1.2)
    for wx in (0.3, 2.0):
        sketch.add_patch(Circle((wx, 0.22), 0.22, color="0.15"))
        zz = np.linspace(0.45, 0.95, 9)
        sketch.plot(wx + 0.06 * np.where(np.arange(9) % 2, 1, -1), zz, color="0.35", lw=1)
        sketch.add_patch(
            FancyBboxPatch(
                (wx + 0.18, 0.5), 0.12, 0.35, boxstyle="round,pad=0.01", color="C0", alpha=0.8
            )
        )
    sketch.add_patch(
        FancyBboxPatch((-0.2, 0.95), 2.7, 0.45, boxstyle="round,pad=0.05", color="0.55")
    )
    sketch.text(1.15, 1.17, "7-DOF full car", ha="center", va="center", color="white", fontsize=9)
    sketch.annotate(
        "bump",
        (2.6, 0.26),
        (3.4, 0.75),
        fontsize=9,
        arrowprops={"arrowstyle": "->", "color": "0.3"},
    )
    sketch.text(2.45, 0.62, "electro-\nhydraulic\nactuator", fontsize=7, color="C0", va="center")
    sketch.set_xlim(-0.5, 4.5)
    sketch.set_ylim(-0.3, 1.6)
    sketch.set_aspect("equal")
    sketch.axis("off")
    sketch.set_title(f"sun2013 at {cfg.vehicle.V:g} m/s over the paper's bump", fontsize=10)

    # -- what it does: the body's acceleration ---------------------------------------------
    for c, label, color in CONTROLLERS:
        res = runs[c]
        trace.plot(res.t, 1e3 * res.to_frame()["z"], color=color, lw=1.2, label=label)
    trace.set_xlabel("time (s)")
    trace.set_ylabel("body heave at the centre of gravity (mm)")
    trace.set_xlim(0.0, T_END)
    trace.legend(frameon=False, fontsize=9)
    trace.grid(alpha=0.3)

    # -- the comparison it reports -------------------------------------------------------
    names = ["peak heave\n(cm)", "peak roll\n(deg)", "RMS heave\n(cm)", "ISO 2631\na_w (m/s²)"]
    width = 0.38
    for i, (c, label, color) in enumerate(CONTROLLERS):
        m = runs[c].metrics
        values = [
            100 * m["peak"]["z"],
            np.degrees(m["peak"]["phi"]),
            100 * m["rms"]["z"],
            m["comfort"]["seats"]["cg"]["a_w"],
        ]
        pos = np.arange(len(names)) + (i - 0.5) * width
        bars.bar(pos, values, width, color=color, label=label)
        for p, v in zip(pos, values, strict=True):
            bars.text(p, v, f"{v:.2f}", ha="center", va="bottom", fontsize=7)
    bars.set_xticks(np.arange(len(names)), names, fontsize=8)
    bars.set_title("what ridelab reports: the trade-off", fontsize=10)
    bars.spines[["top", "right"]].set_visible(False)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def make_figure(app: Sphinx) -> None:
    if app.builder.name == "linkcheck":
        return
    path = Path(app.srcdir) / "generated" / "landing.png"
    logger.info(f"landing: drawing {path.name} from a run")
    draw(path)


def setup(app: Sphinx) -> dict[str, Any]:
    app.connect("builder-inited", make_figure)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
