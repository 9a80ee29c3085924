"""
Robustness: how far may the plant move?
=======================================

:func:`ridelab.analysis.stability_margins` bisects, one plant parameter at a time, for the
ratio to its nominal value at which the linearised closed loop loses stability, with the
controller kept as designed for the nominal car. Here: backstepping and ARC against errors
in the supply pressure ``Ps`` and the ram area ``A`` of the electrohydraulic actuators.
"""

# %%
import matplotlib.pyplot as plt

import ridelab
from ridelab.analysis import stability_margins

cfg = ridelab.load_config("sun2013")
design = ridelab.load_or_design(cfg)
margins = {
    name: stability_margins(cfg, name, ["actuator.Ps", "actuator.A"], design=design)
    for name in ("backstepping", "arc")
}
for name, m in margins.items():
    print(f"--- {name}")
    print(m.summary())

# %%
# Each margin is an interval of ratios: inside it the loop is stable at every estimate it
# was linearised at (ARC's adaptation may move its estimate over its bounds). An end at 0.5
# or 1.5 is the edge of the searched range, not a boundary.
fig, ax = plt.subplots(figsize=(6, 2.8))
for i, (name, m) in enumerate(margins.items()):
    for j, pm in enumerate(m.params):
        y = 2 * j + 0.3 * i
        label = name if j == 0 else None
        ax.plot([pm.lower, pm.upper], [y, y], lw=6, color=f"C{i}", label=label)
ax.set_yticks([2 * j + 0.15 for j in range(2)], ["Ps", "A"])
ax.axvline(1.0, color="k", lw=0.8)
ax.set_xlabel("plant value / nominal value (stable interval)")
ax.legend(loc="lower right")
fig.tight_layout()
