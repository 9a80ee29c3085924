"""
Robustness: how far may the plant move?
=======================================

:func:`ridelab.analysis.stability_margins` bisects, one plant parameter at a time, for the
ratio to its nominal value at which the linearised closed loop loses stability, with the
controller kept as designed for the nominal car. Here: backstepping, the paper's ARC and
``arc-robust`` (ARC with a force loop certified robust, ridelab's fix) against errors in the
supply pressure ``Ps`` and the ram area ``A`` of the electrohydraulic actuators.

The key number: **the paper's ARC sits on its stability boundary.** Its force loop loses
stability at a few per cent of error in ``Ps`` or ``A`` (the figures printed below,
computed when this page was built), well inside what a supply pressure or a ram's
tolerance will be on a real car; ``arc-robust`` keeps the same virtual force and moves the
boundary out by an order of magnitude.
"""

# %%
import matplotlib.pyplot as plt

import ridelab
from ridelab.analysis import stability_margins

cfg = ridelab.load_config("sun2013")
design = ridelab.load_or_design(cfg)
margins = {
    name: stability_margins(cfg, name, ["actuator.Ps", "actuator.A"], design=design)
    for name in ("backstepping", "arc", "arc-robust")
}
for name, m in margins.items():
    print(f"--- {name}")
    print(m.summary())

# %%
# The same in one line each: how far from nominal each loop stays stable. An end at the
# edge of the searched range (0.5 or 1.5) is not a boundary: the loop is stable beyond it.


def reach(pm, side):
    ratio, bound = (pm.upper, pm.upper_bound) if side == "upper" else (pm.lower, pm.lower_bound)
    text = f"{100 * (ratio - 1):+.2f} %"
    return f"unstable past {text}" if bound == "instability" else f"stable to {text} (range end)"


for name, m in margins.items():
    ps, area = m.params
    print(f"{name:13s} Ps: {reach(ps, 'upper')};  A: {reach(area, 'lower')}")

# %%
# Why: ARC's force loop cancels the actuator's hydraulic stiffness with the *design*
# valve (its ``Ps``, ``A`` and valve constant). A plant with more flow gain than designed
# for (a higher supply pressure, or a ram area smaller relative to it) keeps a negative
# hydraulic spring on every wheel, about 8e7 N/m per unit of mismatch, which only the force
# loop holds back: at a few per cent a wheel-hop mode (11 to 16 Hz here) crosses into the
# right half-plane. ``arc-robust`` cancels a de-rated stiffness and adds integral action on
# the force error, and is certified over a box of Ps +-20 %, kv +-10 %, A +-5 %
# (:mod:`ridelab.controllers`); its only boundary left in the searched range is a ram about a
# quarter too small.
#
# Each margin is an interval of ratios: inside it the loop is stable at every estimate it
# was linearised at (ARC's adaptation may move its estimate over its bounds). An end at 0.5
# or 1.5 is the edge of the searched range, not a boundary. ``ridelab robustness --confirm``
# also simulates the plant at each boundary to confirm it.
fig, ax = plt.subplots(figsize=(6, 3.0))
for i, (name, m) in enumerate(margins.items()):
    for j, pm in enumerate(m.params):
        y = 2 * j + 0.4 * i
        label = name if j == 0 else None
        ax.plot([pm.lower, pm.upper], [y, y], lw=6, color=f"C{i}", label=label)
ax.set_yticks([2 * j + 0.4 for j in range(2)], ["Ps", "A"])
ax.axvline(1.0, color="k", lw=0.8)
ax.set_xlabel("plant value / nominal value (stable interval)")
ax.legend(loc="lower right")
fig.tight_layout()
