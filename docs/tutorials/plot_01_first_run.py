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
import numpy as np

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
# ARC cuts the peak heave, the paper's aim, yet its ISO 2631-1 a_w comes out a little
# *higher* than passive's. This is not a defect of either number. The paper designs its H∞
# gain for the body's displacements (heave, pitch, roll), and holding the body down moves
# its acceleration from below 2 Hz, where the Wk weighting of ISO 2631-1 counts about half,
# to 2-8 Hz, where it counts fully. The spectrum of the CG acceleration shows the move:
for name, res in runs.items():
    acc = res.columns["z_acc"]
    power = np.abs(np.fft.rfft(acc)) ** 2
    freq = np.fft.rfftfreq(acc.size, res.t[1] - res.t[0])
    low = power[freq < 2.0].sum() / power.sum()
    mid = power[(freq >= 2.0) & (freq < 8.0)].sum() / power.sum()
    rms = np.sqrt(np.mean(acc**2))
    print(
        f"{name:8s} unweighted RMS {rms:.3f} m/s^2: {100 * low:4.1f} % of it below 2 Hz, "
        f"{100 * mid:4.1f} % in 2-8 Hz"
    )

# %%
# So the unweighted RMS falls a little and the weighted one rises: a comfort controller
# weighs Wk in its design (``hinf-comfort``, ``arc-comfort`` in :doc:`../../controllers`).
# The bench (:doc:`plot_11_bench`) scores comfort by a_w for that reason.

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
