"""
A car that could exist: a sized actuator, unilateral tyres, bump stops
======================================================================

The paper's actuator cannot be built for its car. Its ram (60 cm^2 at 5 MPa) could hold
30 kN, while the controller asks for about 500 N, so the valve must pass hundreds of litres
per minute. The ``sun2013-real`` preset keeps the paper's car, its H-infinity design and
its force-loop gains. It replaces the actuator by one sized for the car: a 1.5 cm^2 ram at
20 MPa, a 25 L/min servo valve with 1 mm of spool travel and a 100 Hz spool
(:doc:`/actuator-sizing`). It also switches on the plant elements a real car has: tyres
that cannot pull, and bump and rebound stops (:doc:`/plant-elements`).

Two short runs below: ARC with each actuator on an ISO 8608 class C road, and a wheel's
contact force on class D, where the wheels leave the road.
"""

# %%
# The two presets differ in the actuator and the plant elements only.
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import ridelab
from ridelab.experiments import baseline_comparison
from ridelab.metrics import G_STANDARD, dynamic_tyre_load

paper = ridelab.load_config("sun2013")
real = ridelab.load_config("sun2013-real")
for cfg in (paper, real):
    a, v = cfg.actuator, cfg.vehicle
    print(f"{cfg.name}: ram {a.A * 1e4:.2f} cm^2 at {a.Ps / 1e6:.0f} MPa, Ps A {a.max_force:.0f} N")
    print(f"    spool limit {a.xv_max} m, tyre {v.tyre}, bump stop at {v.bump_stop} m")

# %%
# The same stationary class C road for both cars (``band-limited``: the ISO 8608 spectrum
# inside its band at any integration step, with the left and right tracks' isotropic
# coherence, as ``ridelab reproduce`` makes it), 10 s at 20 m/s.
# :func:`~ridelab.experiments.baseline_comparison` reads what tells a buildable actuator
# from one that is not: peak spool opening, valve flow, supply power and load pressure.
car = ridelab.build_vehicle(paper)
iso = {"dt": 1e-3, "seed": 1, "method": "band-limited", "coherence": "isotropic"}
road_c = ridelab.make_road("random", car, t_end=10.0, road_class="C", **iso)
rows = []
for cfg in (paper, real):
    table = baseline_comparison(
        cfg, {"class C": road_c}, t_end=10.0, controllers=("passive", "arc")
    )
    table.insert(0, "config", cfg.name)
    rows.append(table)
table = pd.concat(rows, ignore_index=True)
arc = table[table["system"] == "arc"].set_index("config")
passive = table[table["system"] == "passive"].set_index("config")
effort = pd.DataFrame(
    {
        "peak force (N)": arc["peak_force"],
        "peak spool (mm)": arc["peak_valve"] * 1e3,
        "spool / travel limit": arc["peak_valve_ratio"],
        "peak flow (L/min)": arc["peak_flow"] * 6e4,
        "peak supply power (kW)": arc["peak_supply_power"] / 1e3,
        "peak load pressure / Ps": arc["peak_pressure_ratio"],
        "a_w at the CG (m/s^2)": arc["a_w_cg"],
        "a_w vs passive (%)": arc["a_w_cg_vs_passive_pct"],
        "RMS heave vs passive (%)": 100 * (1 - arc["rms_z"] / passive["rms_z"]),
    }
)
print(effort.T.to_string(float_format=lambda v: f"{v:.3g}"))

# %%
# About the same forces (the gain is the same H-infinity design) for a hundredth of the
# spool opening, a fortieth of the flow and a tenth of the supply power: the paper's valve
# would need some 25 mm of spool travel (its model has no limit), the sized one uses a fifth
# of its 1 mm. Comfort is the same with either actuator: ARC's gain is in the body's motion
# (RMS heave two fifths below passive), while the ISO 2631-1 a_w it gives is 2-3 % above
# passive's. Every run's verdict (``valid``) is ``caution`` and names the other difference:
# for a fraction of a per cent of the run the paper's linear tyre pulls a wheel down, which
# no real tyre does, where the real car's wheel leaves the road. Both stay far below the 5 %
# up to which a linear and a unilateral tyre agree on comfort and road holding
# (docs/decisions.md), so the comparison holds.
print(table[["config", "system", "valid"]].to_string(index=False))

# %%
# Class D: the front-left wheel's contact force with the unilateral tyre, ``N = W + dF``
# (static load plus dynamic load, never below zero), against the same car with a linear
# tyre (``plant={"vehicle.tyre": "linear"}``), whose "contact force" goes negative.
# 5 s with ARC.
road_d = ridelab.make_road("random", ridelab.build_vehicle(real), t_end=5.0, road_class="D", **iso)
flying = ridelab.simulate(real, "arc", road_d, t_end=5.0)
pulling = ridelab.simulate(real, "arc", road_d, t_end=5.0, plant={"vehicle.tyre": "linear"})
W = flying.vehicle.static_wheel_loads(G_STANDARD)
rh = flying.metrics["road_holding"]
print(f"static wheel loads W: {np.round(W)} N")
print(f"time in the air per wheel (s): {rh['lift_off_time']}")
print(f"fast-engine steps refined for the tyres and stops: {flying.info['n_element_steps']}")

# %%
# Zoom on the longest flight: the unilateral tyre's force stays at zero while the wheel is
# in the air, then the wheel lands; the linear tyre would have pulled it down instead.
N_flying = W[0] + dynamic_tyre_load(flying)[:, 0]
N_pulling = W[0] + dynamic_tyre_load(pulling)[:, 0]
air = np.flatnonzero(N_flying <= 0.0)
runs = np.split(air, np.flatnonzero(np.diff(air) > 1) + 1)  # contiguous flights
longest = max(runs, key=len)
t_mid = flying.t[longest].mean()
print(f"longest flight: {len(longest)} ms from t = {flying.t[longest[0]]:.3f} s")

fig, ax = plt.subplots(figsize=(7, 3.4))
ax.plot(pulling.t, N_pulling / 1e3, "--", color="C0", lw=1.2, label="linear tyre (pulls)")
ax.plot(flying.t, N_flying / 1e3, color="C1", lw=1.8, label="unilateral tyre")
ax.fill_between(
    flying.t,
    0,
    1,
    where=N_flying <= 0,
    transform=ax.get_xaxis_transform(),
    color="C1",
    alpha=0.15,
    lw=0,
    label="wheel in the air",
)
ax.axhline(0.0, color="k", lw=0.6)
ax.set_xlim(t_mid - 0.15, t_mid + 0.15)
ax.set_xlabel("time (s)")
ax.set_ylabel("front-left contact force (kN)")
ax.set_title("sun2013-real, ARC, ISO 8608 class D at 20 m/s")
ax.legend(fontsize="small", loc="upper right")
fig.tight_layout()
