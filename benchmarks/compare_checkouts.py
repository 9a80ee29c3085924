"""Bit for bit between two checkouts on one machine: a refactor's behaviour check.

Not a benchmark and not a test (a float compared exactly is only meaningful on one machine
with one set of libraries): a restructuring that keeps the arithmetic must give the same
bytes, and this shows it. Runs a representative set in each checkout (its ``src`` first on
``PYTHONPATH``): every controller kind on the full and quarter cars, bump and random roads,
plant mismatch (the inexact valve path), flying wheels and stops, Python, noisy and compiled
sampled laws, force loops over linear and sampled virtual laws, the scipy reference path,
and the environments (ideal and force-loop, single and vector, delay, noise, preview,
randomisation); then compares every array with ``np.array_equal`` and prints those that
differ with their largest difference relative to the array's peak. Exit status 1 if any
differs.

Run from the repository root::

    git worktree add /tmp/ref 18bea6b              # the checkout to compare with
    python benchmarks/compare_checkouts.py /tmp/ref
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile


def snapshot(out_path: str) -> None:
    """Run the set in this process's ridelab and save every array to ``out_path``."""
    import numpy as np
    from numba import njit

    import ridelab
    from ridelab.config import load_config
    from ridelab.controllers import (
        ARC,
        Backstepping,
        LinearController,
        SampledController,
        make_controller,
    )
    from ridelab.sensors import SensorNoise

    R: dict = {}
    ZC = ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"]

    def save(name, res):
        for a in ("x", "f", "u", "fa", "theta_hat", "e1", "road"):
            try:
                v = getattr(res, a)
            except Exception:
                continue
            if v is not None:
                R[f"{name}.{a}"] = np.asarray(v)
        for k in (
            "n_element_steps",
            "n_switch_steps",
            "n_relinearised",
            "n_samples",
            "n_saturated",
        ):
            if k in res.info:
                R[f"{name}.info.{k}"] = np.asarray(res.info[k])

    def sky_filtered(c=2000.0, fc=20.0):
        a = 2 * np.pi * fc
        return LinearController(
            -a * np.eye(4), a * np.eye(4), -c * np.eye(4), np.zeros((4, 4)), ZC, name="sky-filtered"
        )

    class SampledSky(SampledController):
        def __init__(self, rate, c=2000.0, fc=20.0, **kw):
            super().__init__(rate, ZC, 4, **kw)
            self.Ad = np.exp(-2 * np.pi * fc / rate)
            self.c = c

        def reset(self, rng):
            return np.zeros(4)

        def step(self, t, y, state):
            return -self.c * state, self.Ad * state + (1.0 - self.Ad) * y

    @njit
    def _sky_step(t, y, state, u):
        for i in range(4):
            u[i] = -2000.0 * state[i]
            state[i] = 0.8 * state[i] + 0.2 * y[i]

    class CompiledSky(SampledController):
        compiled_step = _sky_step

        def reset(self, rng):
            return np.zeros(4)

    class WheelAcc(SampledController):
        def step(self, t, y, state):
            return -20.0 * np.asarray(y), state

    rnd = {"road_class": "D", "seed": 5}
    for car in ("sun2013", "sun2013-quarter"):
        for ctrl in ("passive", "ideal", "lqr", "arc", "backstepping", "skyhook"):
            for road, ro in (("bump", None), ("random", rnd)):
                save(
                    f"{car}.{ctrl}.{road}",
                    ridelab.simulate(car, ctrl, road, road_options=ro, t_end=1.0),
                )
    # plant mismatch: the inexact valve path
    save(
        "mismatch.arc",
        ridelab.simulate(
            "sun2013", "arc", "random", road_options=rnd, t_end=1.0, plant={"actuator.Ps": 4.5e6}
        ),
    )
    save(
        "mismatch.bs",
        ridelab.simulate(
            "sun2013", "backstepping", "bump", t_end=1.0, plant={"actuator.A": 0.0062}
        ),
    )
    # flying wheels and stops
    q = load_config("sun2013-quarter", {"vehicle.tyre": "unilateral"})
    save(
        "fly.quarter",
        ridelab.simulate(
            q,
            "passive",
            "bump",
            road_options={"height_left": 0.0, "height_right": 0.0},
            t_end=0.3,
            x0=np.array([0.03, 0.03, 0.0, 0.0]),
            dt=1e-5,
        ),
    )
    ROUGH = {"vehicle.tyre": "unilateral", "vehicle.bump_stop": 0.03, "vehicle.rebound_stop": 0.03}
    cfg = load_config("sun2013", ROUGH)
    road = ridelab.make_road(
        "random",
        ridelab.build_vehicle(cfg),
        t_end=0.6,
        dt=1e-3,
        road_class="D",
        method="harmonic",
        seed=3,
        coherence="isotropic",
    )
    for ctrl in ("passive", "arc", "ideal", "lqg"):
        save(f"rough.{ctrl}", ridelab.simulate(cfg, ctrl, road, t_end=0.6))
    save(
        "rough.wheelacc",
        ridelab.simulate(
            cfg,
            WheelAcc(rate=1000.0, sensors=["y1_acc", "y2_acc", "y3_acc", "y4_acc"], n_corners=4),
            road,
            t_end=0.6,
        ),
    )
    # sampled laws
    save("sampled.py", ridelab.simulate("sun2013", SampledSky(500.0), "bump", t_end=1.0))
    noise = SensorNoise(std={"zc1_dot": 0.01}, bias={"zc2_dot": 0.002}, tau={"zc3_dot": 2e-3})
    save(
        "sampled.noise",
        ridelab.simulate(
            "sun2013",
            SampledSky(500.0, delay=1e-3, noise=noise),
            "random",
            road_options=rnd,
            t_end=1.0,
            seed=4,
        ),
    )
    save(
        "sampled.compiled",
        ridelab.simulate("sun2013", CompiledSky(1000.0, ZC, 4), "bump", t_end=1.0),
    )
    # force loops with a sampled and with a dynamic linear virtual law
    arc = make_controller("arc", load_config("sun2013"))
    save(
        "fl.arc.linear",
        ridelab.simulate(
            "sun2013",
            ARC(arc.vehicle, arc.actuator, arc.gains, sky_filtered(), None),
            "bump",
            t_end=1.0,
        ),
    )
    save(
        "fl.bs.sampled",
        ridelab.simulate(
            "sun2013",
            Backstepping(arc.vehicle, arc.actuator, arc.gains, SampledSky(200.0), None),
            "bump",
            t_end=1.0,
        ),
    )
    save(
        "fl.arc.sampled.rough",
        ridelab.simulate(
            cfg, ARC(arc.vehicle, arc.actuator, arc.gains, SampledSky(200.0), None), road, t_end=0.6
        ),
    )
    save(
        "fl.arc.compiled.mismatch",
        ridelab.simulate(
            "sun2013",
            ARC(arc.vehicle, arc.actuator, arc.gains, CompiledSky(1000.0, ZC, 4), None),
            "random",
            road_options=rnd,
            t_end=1.0,
            plant={"actuator.Ps": 4.5e6},
        ),
    )

    # the scipy reference path
    for car in ("sun2013", "sun2013-quarter"):
        for ctrl in ("passive", "ideal", "lqr", "arc", "backstepping"):
            save(
                f"scipy.{car}.{ctrl}",
                ridelab.simulate(car, ctrl, "bump", t_end=1.0, method="scipy"),
            )
    save(
        "scipy.sampled.noise",
        ridelab.simulate(
            "sun2013",
            SampledSky(500.0, delay=1e-3, noise=noise),
            "bump",
            t_end=0.5,
            seed=4,
            method="scipy",
        ),
    )
    save(
        "scipy.fl.arc.linear",
        ridelab.simulate(
            "sun2013",
            ARC(arc.vehicle, arc.actuator, arc.gains, sky_filtered(), None),
            "bump",
            t_end=0.5,
            method="scipy",
        ),
    )
    save("scipy.rough.arc", ridelab.simulate(cfg, "arc", road, t_end=0.3, method="scipy"))

    # environments
    from ridelab.envs import SuspensionEnv, SuspensionVectorEnv

    def roll(name, env, n, actions):
        obs, _ = env.reset(seed=3)
        o, r, te, tr = [obs], [], [], []
        rng = np.random.default_rng(1)
        for _ in range(n):
            a = (
                np.zeros(env.action_space.shape)
                if actions == "zero"
                else rng.uniform(-0.5, 0.5, env.action_space.shape)
            )
            obs, rew, term, trunc, info = env.step(a)
            o.append(obs)
            r.append(rew)
            te.append(term)
            tr.append(trunc)
            if not isinstance(env, SuspensionVectorEnv) and (term or trunc):
                R[f"env.{name}.info"] = np.array(
                    [v for v in info.values() if np.isscalar(v)], float
                )
                break
        R[f"env.{name}.obs"] = np.array(o)
        R[f"env.{name}.rew"] = np.array(r)
        R[f"env.{name}.term"] = np.array(te)
        R[f"env.{name}.trunc"] = np.array(tr)

    for act in ("force", "arc", "backstepping"):
        for a in ("zero", "random"):
            roll(f"{act}.{a}", SuspensionEnv("sun2013", actuation=act, episode_s=0.5), 60, a)
    roll(
        "force.delay.noise",
        SuspensionEnv(
            "sun2013",
            episode_s=0.5,
            delay=0.005,
            road_class="D",
            sensors=["s1", "s2", "s3", "s4", "z_acc"],
            noise=SensorNoise(std={"s1": 1e-3}, tau={"z_acc": 2e-3}),
            preview=2,
        ),
        60,
        "random",
    )
    roll(
        "arc.delay.quarter",
        SuspensionEnv(
            "sun2013-quarter",
            actuation="arc",
            episode_s=0.5,
            delay=0.005,
            randomize={"actuator.Ps": {"uniform": [4.4e6, 4.9e6]}},
        ),
        60,
        "random",
    )
    roll(
        "vec",
        SuspensionVectorEnv(
            3, "sun2013", episode_s=0.2, randomize={"vehicle.M": {"uniform": [1100.0, 1300.0]}}
        ),
        50,
        "random",
    )
    roll("vec.fixed", SuspensionVectorEnv(4, "sun2013-quarter", episode_s=0.2), 30, "random")

    np.savez(out_path, **R)


def _run(tree: str, out: str) -> None:
    env = {**os.environ, "PYTHONPATH": os.path.join(os.path.abspath(tree), "src")}
    subprocess.run([sys.executable, __file__, "--snapshot", out], env=env, check=True)


def main() -> int:
    import numpy as np

    if len(sys.argv) == 3 and sys.argv[1] == "--snapshot":
        snapshot(sys.argv[2])
        return 0
    if len(sys.argv) not in (2, 3):
        print(__doc__.split("Run from")[0].strip(), file=sys.stderr)
        print("usage: compare_checkouts.py REFERENCE_TREE [TREE]", file=sys.stderr)
        return 2
    ref = sys.argv[1]
    mine = sys.argv[2] if len(sys.argv) == 3 else os.path.dirname(os.path.dirname(__file__))
    with tempfile.TemporaryDirectory() as tmp:
        a, b = os.path.join(tmp, "ref.npz"), os.path.join(tmp, "mine.npz")
        _run(ref, a)
        _run(mine or ".", b)
        A, B = np.load(a), np.load(b)
        differ = 0
        for k in sorted(set(A) | set(B)):
            if k not in A or k not in B:
                print(f"only in {'the reference' if k in A else 'this tree'}: {k}")
                differ += 1
            elif A[k].shape != B[k].shape or not np.array_equal(A[k], B[k]):
                a, b = A[k].astype(float), B[k].astype(float)  # booleans and integers too
                if a.shape != b.shape:
                    print(f"differs: {k} (shape {a.shape} vs {b.shape})")
                else:
                    peak = float(np.max(np.abs(a))) if a.size else 0.0
                    d = float(np.max(np.abs(a - b))) / peak if peak > 0 else float("nan")
                    print(f"differs: {k} (max |diff| / peak = {d:.3g})")
                differ += 1
        print(f"{len(A)} arrays, {differ} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
