"""
First run: simulate, read the metrics, look at the result
=========================================================

Drive the paper's full car over its bump road (Sun, Gao & Yao 2013, eq. 18) with the
passive suspension and with the adaptive robust controller (ARC), then compare what
``metrics.json`` reports. Everything is in SI units.
"""

# %%
# A configuration is a frozen, validated set of parameters. ``sun2013`` is the paper's
# full car; dotted overrides change any key (see the configuration reference).
import matplotlib.pyplot as plt

import ridelab

cfg = ridelab.load_config("sun2013")
print(cfg.vehicle.M, "kg body,", cfg.actuator.Ps, "Pa supply pressure")

# %%
# The H-infinity virtual-force gain is solved once by LMIs, certified independently and
# cached on disk; ``summary()`` says what the certificate checked.
design = ridelab.load_or_design(cfg)
print(design.summary())

# %%
# One result type for every run. ``t_end`` is short: the bump arrives at 1 s.
runs = {
    name: ridelab.simulate(cfg, name, "bump", t_end=3.0, design=design)
    for name in ("passive", "arc")
}

# %%
# ``metrics`` is the ``metrics.json`` contract: RMS and peak of the body motion, ISO 2631-1
# comfort, road holding, actuator effort, and the run's validity verdict: ``valid``,
# ``caution`` (an assumption strained, the result still meaningful) or ``invalid``, each
# reason with its measured figure in ``m["sim"]["reasons"]``.
for name, res in runs.items():
    m = res.metrics
    print(
        f"{name:8s} peak heave {m['peak']['z'] * 1e3:6.2f} mm, "
        f"a_w at the CG {m['comfort']['seats']['cg']['a_w']:.3f} m/s^2, "
        f"verdict {m['sim']['verdict']}"
    )

# %%
# The time series are columns of the result (``res.to_frame()`` gives the CSV table).
fig, ax = plt.subplots(figsize=(7, 3.2))
for name, res in runs.items():
    ax.plot(res.t, res.columns["z"] * 1e3, label=name)
ax.set_xlabel("time (s)")
ax.set_ylabel("body heave z (mm)")
ax.set_title("Bump response of the full car")
ax.legend()
fig.tight_layout()
