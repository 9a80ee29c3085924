"""Compare built-in controllers as policies on the RL environment's scenarios.

    python examples/rl_evaluate.py

Each policy runs on the same seeded ISO 8608 roads; every episode is replayed through
``ridelab.simulate``, so the columns are the usual metrics (ISO 2631-1 a_w, road holding,
suspension use, validity).
"""

from __future__ import annotations

import numpy as np

from ridelab.envs import evaluate

ENV = "ridelab/FullCar-v0"
KW = {"episodes": 3, "seed": 0, "episode_s": 5.0}
COLUMNS = ["comfort.seats.cg.a_w", "rms.z_acc", "road_holding.max_rms_ratio",
           "suspension.max_ratio", "sim.valid"]  # fmt: skip

tables = {
    "passive": evaluate(lambda obs: np.zeros(4), ENV, sensors="x", **KW),
    "skyhook": evaluate("skyhook", ENV, sensors=[f"zc{i}_dot" for i in range(1, 5)], **KW),
    "lqr": evaluate("lqr", ENV, sensors="x", **KW),
}
for name, table in tables.items():
    print(f"{name:>8}: " + ", ".join(f"{c} {table[c].mean():.4g}" for c in COLUMNS))
