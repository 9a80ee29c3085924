"""
Bring your own controller
=========================

Two ways to write a law that runs on the same compiled engine as the built-in controllers:
a :class:`~ridelab.controllers.LinearController` (continuous output feedback on named
sensors) and a :class:`~ridelab.controllers.SampledController` (any law under a zero-order
hold). :func:`ridelab.check_controller` compares one against the scipy reference before you
trust it in a long study.
"""

# %%
# A skyhook damper as a linear law: ``u = -2500 zc_dot`` (N), the body's vertical velocity
# above each corner, with no controller state.
import matplotlib.pyplot as plt
import numpy as np

import ridelab
from ridelab.controllers import LinearController, SampledController

corners = ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"]
sky = LinearController(
    A=np.zeros((0, 0)),
    B=np.zeros((0, 4)),
    C=np.zeros((4, 0)),
    D=-2500.0 * np.eye(4),
    sensors=corners,
)
check = ridelab.check_controller(sky, "sun2013", t_end=1.0)
print("linear skyhook agrees with the scipy reference:", check.passed)


# %%
# The same law sampled at 200 Hz, written as plain Python: ``step`` takes the measurement
# and the controller's state and returns the force and the new state (controllers are
# pure, so runs parallelise safely).
class SampledSkyhook(SampledController):
    def step(self, t, y, state):
        return -2500.0 * y, state


sampled = SampledSkyhook(rate=200.0, sensors=corners, n_corners=4)

# %%
# Both run on the bump; compare them with the passive car.
runs = {
    "passive": ridelab.simulate("sun2013", "passive", "bump", t_end=3.0),
    "linear skyhook": ridelab.simulate("sun2013", sky, "bump", t_end=3.0),
    "sampled skyhook (200 Hz)": ridelab.simulate("sun2013", sampled, "bump", t_end=3.0),
}
for name, res in runs.items():
    print(f"{name:26s} RMS body acceleration {res.metrics['rms']['z_acc']:.3f} m/s^2")

fig, ax = plt.subplots(figsize=(7, 3.2))
for name, res in runs.items():
    ax.plot(res.t, res.columns["z_acc"], label=name, lw=1)
ax.set_xlim(0.8, 2.5)
ax.set_xlabel("time (s)")
ax.set_ylabel("heave acceleration (m/s$^2$)")
ax.legend()
fig.tight_layout()
