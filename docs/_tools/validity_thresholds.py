"""The measurement behind the validity verdict's 5 % thresholds (docs/decisions.md).

The passive sun2013 car on one 10 s harmonic ISO 8608 road (seed 1, isotropic tracks), with
G0 scaled from class C's mean towards class D's, run with the paper's linear tyre and with a
unilateral one: how long the linear tyre pulls, how long the unilateral one flies, and how
far apart the two tyres' comfort, travel and road-holding figures are. Prints the table's
rows. Run: ``python docs/_tools/validity_thresholds.py`` (about 30 s).
"""

from __future__ import annotations

import ridelab
from ridelab.roads import make_road


def main() -> None:
    car = ridelab.build_vehicle(ridelab.load_config("sun2013"))
    for k in (1.5, 2.0, 2.5, 3.0, 4.0):
        road = make_road("random", car, t_end=10.0, dt=1e-3, seed=1, method="harmonic",
                         G0=256e-6 * k, coherence="isotropic")  # fmt: skip
        lin = ridelab.simulate("sun2013", "passive", road, t_end=10.0).metrics
        uni = ridelab.simulate("sun2013", "passive", road, t_end=10.0,
                               plant={"vehicle.tyre": "unilateral"}).metrics  # fmt: skip
        pull = lin["sim"]["limits"]["lift_off"]["time_fraction"]
        fly = uni["sim"]["limits"]["lift_off"]["time_fraction"]
        aw = uni["comfort"]["seats"]["cg"]["a_w"] / lin["comfort"]["seats"]["cg"]["a_w"] - 1
        tr = uni["suspension"]["max_ratio"] / lin["suspension"]["max_ratio"] - 1
        rh = uni["road_holding"]["max_rms_ratio"] / lin["road_holding"]["max_rms_ratio"] - 1
        print(f"| {k:.1f} | {pull:.1%} | {fly:.1%} | {aw:+.2%} | {tr:+.2%} | {rh:+.1%} |")


if __name__ == "__main__":
    main()
