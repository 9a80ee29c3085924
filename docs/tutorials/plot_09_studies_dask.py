"""
Studies embedded and on a Dask cluster
======================================

:func:`ridelab.sweep` runs a study's runs on one of two schedulers and returns the same
table from both:

* ``scheduler="embedded"`` (the default): local worker processes (loky), no server,
  nothing to install;
* ``scheduler="dask"``: a ``dask.distributed`` cluster
  (``pip install "ridelab[distributed]"``). This is a ``LocalCluster`` that ridelab starts,
  or the cluster at ``address="tcp://host:8786"``, whose workers must have ridelab
  installed.

Either way the parent process solves one design per distinct design config. It then sends
chunks of runs to the workers, with only each design's ``H`` and ``P``. From the command
line::

    ridelab sweep examples/theta_monte_carlo.toml --out out/mc                      # embedded
    ridelab sweep examples/theta_monte_carlo.toml --out out/mc --scheduler dask     # LocalCluster
    ridelab sweep examples/theta_monte_carlo.toml --out out/mc --scheduler dask \\
        --address tcp://scheduler:8786                                              # a cluster

This page runs ``examples/theta_monte_carlo.toml`` in miniature: 4 random cars instead of
500, 2 s instead of 10 s. It runs once on two embedded workers and once on a one-worker
``LocalCluster`` that the page starts itself, as you would start a cluster elsewhere.
"""

# %%
# The study as a mapping (the same fields as the TOML file). ARC and backstepping are
# designed for the nominal car; the bulk-modulus parameter ``theta1`` and the body mass
# change the simulated plant only (``plant_only``). Each car has its own random road, and
# both controllers drive it, so the comparison is paired.
import time

import matplotlib.pyplot as plt
from dask.distributed import LocalCluster

import ridelab

study = ridelab.load_study(
    {
        "name": "theta_mc_tutorial",
        "config": "sun2013",
        "controllers": ["arc", "backstepping"],
        "t_end": 2.0,
        "output_dt": 1e-3,
        "seed": 2013,
        "plant_only": ["theta1", "vehicle.M"],
        "road": {"name": "random", "method": "white-velocity"},
        "random": {
            "n": 4,
            "theta1": {"uniform": [0.67e12, 2.68e12]},
            "vehicle.M": {"uniform": [1100.0, 1300.0]},
            "road.seed": {"integers": [0, 2147483647]},
        },
    }
)
print(
    f"{study.name}: {study.n} random cars x {len(study.controllers)} controllers, seed {study.seed}"
)
for key, dist in study.random:
    print(f"    {key}: {dist}")

# %%
# Embedded: two worker processes (they stay alive a few minutes for the next study).
t0 = time.perf_counter()
embedded = ridelab.sweep(study, workers=2)
t_embedded = time.perf_counter() - t0
cols = ["sample", "controller", "theta1", "vehicle.M", "seed", "status", "rms.z", "rms.z_acc"]
print(f"embedded: {len(embedded)} runs in {t_embedded:.1f} s")
print(embedded[cols].to_string(index=False))

# %%
# Dask: a tiny ``LocalCluster`` (one worker, two threads, in this process), reached by its
# address as a remote cluster would be. ``processes=False`` keeps this page runnable as a
# plain script: worker *processes* are started by spawning, which imports the main script
# again, so a script that starts them must keep its work under
# ``if __name__ == "__main__":``. That includes ``sweep(study, scheduler="dask",
# workers=2)`` without an address, which starts and closes a process cluster itself. Start
# the workers of a real cluster with ``OMP_NUM_THREADS=1`` and ``OPENBLAS_NUM_THREADS=1``,
# as ridelab starts its own: a worker runs one simulation per thread, and BLAS threads would
# compete for its cores.
t0 = time.perf_counter()
with LocalCluster(
    n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
) as cluster:
    print("scheduler at", cluster.scheduler_address)
    on_dask = ridelab.sweep(study, scheduler="dask", address=cluster.scheduler_address)
t_dask = time.perf_counter() - t0
print(f"dask: {len(on_dask)} runs in {t_dask:.1f} s (including the cluster's start)")

# %%
# The two tables are the same, number for number: every random draw comes from the study's
# seed, never from where or in which order a run was made.
print(f"{embedded.shape[1]} columns, identical on both schedulers: {embedded.equals(on_dask)}")

fig, ax = plt.subplots(figsize=(6, 3.4))
for i, (name, rows) in enumerate(embedded.groupby("controller")):
    ax.plot(rows["theta1"], rows["rms.z"] * 1e3, "o", color=f"C{i}", ms=8, label=f"{name}")
    dask_rows = on_dask[on_dask["controller"] == name]
    ax.plot(dask_rows["theta1"], dask_rows["rms.z"] * 1e3, "x", color="k", ms=6)
ax.plot([], [], "x", color="k", label="same runs on Dask")
ax.set_xlabel("true theta1 of the simulated car (N/m$^5$)")
ax.set_ylabel("RMS heave (mm)")
ax.set_title("ARC vs backstepping, 4 random cars x 2 s")
ax.legend(fontsize="small")
fig.tight_layout()
