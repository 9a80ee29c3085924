"""
A study: sweep a parameter
==========================

A study is a grid (and/or random draws) of dotted keys, controllers and roads, run on
local worker processes (``scheduler="embedded"``, no server) or on Dask. Here: the paper's
robustness question (its Fig. 5) in miniature — ARC designed for a 1200 kg body, driven
by cars of 1100-1300 kg (``plant_only``: the controller keeps its design).
"""

# %%
# The same fields as a study TOML file (``examples/mass_study.toml``), as a mapping.
import matplotlib.pyplot as plt

import ridelab

study = ridelab.load_study(
    {
        "name": "mass_tutorial",
        "config": "sun2013",
        "controllers": ["passive", "arc"],
        "t_end": 2.5,
        "output_dt": 1e-3,
        "plant_only": ["vehicle.M"],
        "road": {"name": "bump"},
        "grid": {"vehicle.M": [1100.0, 1200.0, 1300.0]},
    }
)
print(study.name, "-", len(study.controllers), "controllers x 3 masses")

# %%
# ``sweep`` returns one row per run (a pandas DataFrame); with ``out=`` it also streams the
# rows to disk, can ``resume``, and writes a summary with plots.
table = ridelab.sweep(study, workers=1)
cols = ["controller", "vehicle.M", "rms.z", "peak.z"]
print(table[cols].to_string(index=False))

# %%
fig, ax = plt.subplots(figsize=(6, 3.2))
for name, rows in table.groupby("controller"):
    ax.plot(rows["vehicle.M"], rows["peak.z"] * 1e3, "o-", label=name)
ax.set_xlabel("simulated body mass M (kg)")
ax.set_ylabel("peak heave (mm)")
ax.set_title("Designed for 1200 kg")
ax.legend()
fig.tight_layout()
