"""The ``sun2013`` preset stays bit-for-bit reproducible as the plant grows options.

The digests were recorded on the engine before the credible-plant elements (unilateral
tyres, bump stops, the ``sun2013-real`` preset, ISO 8855 outputs) existed; every one of them
is off in ``sun2013``, so the runs must not change by a single bit. A digest covers the
state, its derivative, the applied and virtual forces, the valve command and theta_hat.
Regenerate only for a deliberate, documented change of the replication default.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import ridelab

GOLDEN = {
    "bump/passive": "a566b9b5b06c999dee73c7fa45954bc0",
    "bump/ideal": "2ac4eaf1860ade49d11cf7d5ce1f72cc",
    "bump/backstepping": "f1791f1c37d38774c066bdd07f94105a",
    "bump/arc": "1a562af7ead05c9e3b4570d518f994e7",
    "bump/skyhook": "bd845fe522924aad0b415ce85086780a",
    "bump/lqg": "80add5eb5468859bd439fb9f168d11f8",
    "random/passive": "0a83a46b1ccb7322e5eaecd4326c9494",
    "random/ideal": "0c76193bb85e095419d41b6e6b27df75",
    "random/backstepping": "a93d1c4df97530ea93bd1d0c6fea4a0c",
    "random/arc": "c09f94e22e1f0ade725df0686f2eefa0",
    "random/skyhook": "97c3ed2cfea107def02e84426dddb7be",
    "random/lqg": "140025e1532a1239848a15bc7a6afb90",
}


def digest(result: ridelab.SimResult) -> str:
    h = hashlib.sha256()
    for name in ("x", "x_dot", "f", "fa", "u", "theta_hat"):
        h.update(np.ascontiguousarray(getattr(result, name)).tobytes())
    return h.hexdigest()[:32]


@pytest.mark.parametrize("key", sorted(GOLDEN))
def test_sun2013_runs_are_unchanged_bit_for_bit(key):
    road, controller = key.split("/")
    kw = {"t_end": 2.0} if road == "random" else {}
    assert digest(ridelab.simulate("sun2013", controller, road, **kw)) == GOLDEN[key]
