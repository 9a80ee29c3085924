"""
Reproduce the paper: Fig. 3 and Table I
=======================================

The full reproduction of Sun, Gao & Yao (2013) is one command::

    ridelab reproduce --out results          # about 90 runs, report.md and report.html
    ridelab reproduce --quick --out results  # a shortened scenario

or, from Python, :func:`ridelab.experiments.reproduce_sun2013` with a
:class:`~ridelab.experiments.Scenario` (its defaults are the full reproduction)::

    from ridelab.experiments import Scenario, reproduce_sun2013

    small = Scenario(t_bump=2.0, t_random=1.0, seeds=(1,), masses=(1200.0,), n_theta=2,
                     real_preset=None)
    rep = reproduce_sun2013(ridelab.load_config("sun2013"), small)
    rep.table1  # Table I as a DataFrame; rep.bump are the runs of Figs. 3-4

This page does not call it: even that smallest scenario makes 36 runs and designs every
controller of the comparison next to Table I. The output-feedback H-infinity baseline alone
takes 10-25 s to solve on a 2-core machine when the design cache is empty, which it is on
every CI build; the runs themselves take about 3 s. So this page is **reduced**: it makes
only the six runs behind Fig. 3 and Table I, the same way ``reproduce`` makes them and at
the same lengths: the bump for 5 s and the paper's random road for 10 s (seed 1). Its
Table I is therefore the reproduction's Table I. The numbers are ridelab's own; none is
quoted from the paper.
"""

# %%
# The paper's three systems share one H-infinity design of the virtual force, solved (or
# read from the design cache) once.
import matplotlib.pyplot as plt
import pandas as pd

import ridelab
from ridelab.experiments import SYSTEMS
from ridelab.metrics import verdict_label

cfg = ridelab.load_config("sun2013")
design = ridelab.load_or_design(cfg)
print(SYSTEMS, "- design certified:", design.certified)

# %%
# Fig. 3: the body's heave, pitch and roll on the paper's bump (eq. 18: 4 cm under the
# left wheels, 3 cm under the right ones, met at 1 s).
bump = {name: ridelab.simulate(cfg, name, "bump", t_end=5.0, design=design) for name in SYSTEMS}

fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
panels = [("z", 1e3, "heave z (mm)"), ("theta", 1e3, "pitch (mrad)"), ("phi", 1e3, "roll (mrad)")]
for ax, (key, scale, label) in zip(axes, panels, strict=True):
    for name, res in bump.items():
        ax.plot(res.t, res.columns[key] * scale, label=name, lw=1)
    ax.set_ylabel(label)
axes[0].set_title("Fig. 3 (ridelab): body motion on the bump")
axes[0].legend(ncol=3, fontsize="small")
axes[-1].set_xlabel("time (s)")
fig.tight_layout()

# %%
# Table I: RMS body motion and acceleration on the paper's random road (integrated white
# noise, ``G0 = 256e-6`` m^3 at ``V = 20`` m/s), and each active system's change against
# passive, in per cent (positive = better).
road = {"method": "white-velocity", "seed": 1}
runs = {
    name: ridelab.simulate(cfg, name, "random", t_end=10.0, design=design, road_options=road)
    for name in SYSTEMS
}
quantities = {
    "z": "heave (m)",
    "theta": "pitch (rad)",
    "phi": "roll (rad)",
    "z_acc": "heave acc. (m/s^2)",
    "theta_acc": "pitch acc. (rad/s^2)",
    "phi_acc": "roll acc. (rad/s^2)",
}
passive = runs["passive"].metrics["rms"]
table = pd.DataFrame(
    {name: [res.metrics["rms"][k] for k in quantities] for name, res in runs.items()},
    index=list(quantities.values()),
)
for name in SYSTEMS[1:]:
    rms = runs[name].metrics["rms"]
    table[f"{name} vs passive (%)"] = [100 * (1 - rms[k] / passive[k]) for k in quantities]
print(table.to_string(float_format=lambda v: f"{v:.4g}"))

# %%
# Each run carries a validity verdict (``metrics["sim"]["verdict"]``): ``valid``,
# ``caution`` (an assumption strained, the result still meaningful) or ``invalid``, with
# its reasons measured (``metrics["sim"]["reasons"]``). ``reproduce`` says under each table
# what the verdicts mean for the comparison, and repeats Table I over five seeds and on a
# stationary ISO 8608 road.
for name, res in runs.items():
    sim = res.metrics["sim"]
    print(f"{name:13s} stable {sim['stable']}, {verdict_label(sim['verdict'], sim['reasons'])}")
