"""
Benchmark your controller
=========================

Write a controller, bench it against ARC and the references on a car that could exist,
and read the scorecard: :func:`ridelab.bench` runs the suite's cars, roads and tolerance
draws through the study machinery and scores every run (``ridelab bench`` does the same
from the command line). This tutorial uses the ``quick`` suite so that it runs in seconds;
``suite="standard"`` (the default) is the verdict.
"""

# %%
# A skyhook that a car can have: the body's absolute velocity is not measurable, so it is
# estimated from the corner accelerometers by a leaky integrator (time constant 1 s, which
# forgets the accelerometers' bias), sampled at 200 Hz. The state of the law is the four
# velocity estimates.
import matplotlib.pyplot as plt
import numpy as np

import ridelab
from ridelab.controllers import SampledController


class EstimatedSkyhook(SampledController):
    def __init__(self, config, c_sky=6000.0, tau=1.0, rate=200.0):
        m = config.vehicle.n_corners
        super().__init__(rate, [f"zc{i + 1}_acc" for i in range(m)], m, name="est-skyhook")
        self.c_sky, self.leak = c_sky, np.exp(-1.0 / (tau * rate))

    def reset(self, rng):
        return np.zeros(self.n_corners)  # velocity estimates (m/s)

    def step(self, t, y, state):
        v = self.leak * state + y / self.rate  # integrate the acceleration, forget slowly
        return -self.c_sky * v, v


# %%
# Bench it: the class is a factory (``EstimatedSkyhook(config)`` is called for each car of
# the suite). The references run beside it; every run is a row of ``card.table``.
card = ridelab.bench({"est-skyhook": EstimatedSkyhook}, suite="quick")
for entry in card.controllers:
    print(entry["headline"])

# %%
# How to read a headline, the bench's verdict in one sentence:
#
# * *beats arc on comfort at no worse travel and tyre load on k of n scenarios*: on k
#   scenarios every run was valid, the wheels stayed on the road, a_w was below ARC's and
#   the RMS travel and tyre load were within 2 % of ARC's (the suite's ``no_worse``);
# * *valid on x of y runs*: the verdicts of every run, none dropped; a refused, failed or
#   invalid run makes its scenario a loss, which scores -1;
# * *k of n tolerance draws stable and valid*: the same controller, designed for the
#   nominal car, on cars whose supply pressure, valves, ram area, mass and hydraulics are
#   drawn within their tolerances; below 90 % it is ranked after every controller that
#   is not;
# * *index* and *rank*: the weighted score in [-1, 1] (passive near 0) the ranking uses.

# %%
# What the law reads: its signals are measurable (no privileged ones), and as a sampled
# law it met the suite's sensor noise, bias and 1 ms delay. ARC reads the full state.
mine = card.controller("est-skyhook")
print(
    "est-skyhook reads",
    mine["sensing"]["real"]["signals"],
    "privileged:",
    mine["sensing"]["real"]["privileged"] or "none",
    "suite noise:",
    mine["sensing"]["real"]["suite_noise"],
)
print("arc reads privileged", card.controller("arc")["sensing"]["real"]["privileged"][:4], "...")

# %%
# Scenario by scenario, against ARC: a_w, RMS travel and RMS tyre load relative to ARC's on
# the same car and road (below 1 is better), and the run's verdict.
for e in mine["scenarios"]:
    r = e["vs_baseline"]
    print(
        f"{e['scenario']:10s} {e['verdict']:8s} a_w x{r['a_w']:.2f}  travel x{r['travel_rms']:.2f}"
        f"  tyre x{r['tyre_rms']:.2f}  beats ARC: {e['beats_baseline']}"
    )

# %%
# Comfort against road holding, every controller on every scenario, relative to passive
# (the scorecard's ``pareto.png`` shows the same with travel beside it).
fig, ax = plt.subplots(figsize=(6, 4))
for entry in card.controllers:
    xs = [e["vs_passive"]["tyre_rms"] for e in entry["scenarios"]]
    ys = [e["vs_passive"]["a_w"] for e in entry["scenarios"]]
    ax.scatter(xs, ys, label=entry["name"])
ax.axhline(1, color="grey", lw=0.8)
ax.axvline(1, color="grey", lw=0.8)
ax.set_xlabel("RMS dynamic tyre load / passive's")
ax.set_ylabel("a_w / passive's")
ax.legend(fontsize=8)
fig.tight_layout()

# %%
# A law that cheats does not win. A skyhook of 200 kN s/m holds the body still by asking
# for more force than the sized actuator has (Ps A = 3 kN): its runs are invalid (the force
# beyond the actuator, the wheels in the air), each a loss, and it ranks below ARC however
# good its a_w looks.
card2 = ridelab.bench({"pin": lambda cfg: EstimatedSkyhook(cfg, c_sky=2e5)}, suite="quick")
pin, arc = card2.controller("pin"), card2.controller("arc")
print(pin["headline"])
print("pin ranks", pin["rank"], "ARC ranks", arc["rank"])

# %%
# ``ridelab.bench(..., out="out/bench")`` writes ``scorecard.json`` / ``.md`` / ``.html``;
# ``keep_runs=True`` adds every run's ``timeseries.csv`` and ``metrics.json``, and
# ``ridelab bench --compare A.json B.json --out board`` ranks scorecards of one suite
# together. The rules and the suite's format are in :doc:`/bench`.
