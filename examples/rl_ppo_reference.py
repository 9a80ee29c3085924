"""PPO on the full car of sun2013-real, and its table against the built-in controllers.

The reference result of docs/rl.md (not run in CI: it needs stable-baselines3, which brings
torch, and a few minutes)::

    pip install stable-baselines3
    python examples/rl_ppo_reference.py --steps 1000000 --seed 0 --out ppo-ref
    python examples/rl_ppo_reference.py --train-car real ...   # on sun2013-real itself

What it does:

1. trains PPO (Stable-Baselines3 defaults but ``n_steps=256, batch_size=1024``) on 16 cars of
   ``ridelab.envs.sb3.RidelabVecEnv``: the ``sun2013-real`` car with ideal actuators at its
   2 kN force limit, on 5 s band-limited ISO 8608 class C roads at 20 m/s, reading what a
   car can measure (deflections, their rates, corner accelerometers) over the env's fixed
   physical scales (``normalize=True``), with the env's default reward (comfort, travel and
   tyre load over passive's, so passive scores -1 a second; a wheel lifting off and an
   early end cost). The training car (``--train-car``): ``linear`` (default, the result in
   docs/rl.md, trained when the envs ran the linear car only) has sun2013-real's parameters
   with a linear tyre and no stops; ``real`` is sun2013-real itself (unilateral tyres and
   stops, which the envs now run through the engine's kernel);
2. exports the deterministic policy as an :class:`~ridelab.controllers.MLPController`
   (``ppo.npz``, ``ridelab.controllers.load_mlp`` reads it back) and runs it, like every
   other controller, through :func:`ridelab.simulate`: 3 seeds x 10 s on classes C and D
   on the training car *and* on sun2013-real itself (unilateral tyres, stops), which the
   policy never saw;
3. prints and writes (``table.csv``) a_w at the CG, travel (worst |s| / y_max), the RMS
   dynamic tyre load over the static load, the time a wheel is in the air and the verdict,
   for passive, skyhook, LQR (privileged state), ARC, hinf-comfort and the policy.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

LINEAR = {"vehicle.tyre": "linear", "vehicle.bump_stop": "none", "vehicle.rebound_stop": "none"}
SENSORS = [f"s{c}" for c in range(1, 5)] + [f"s{c}_dot" for c in range(1, 5)]
SENSORS += [f"zc{c}_acc" for c in range(1, 5)]
CONTROLLERS = ("passive", "skyhook", "lqr", "arc", "hinf-comfort")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("ppo-ref"))
    ap.add_argument("--train-car", choices=("linear", "real"), default="linear")
    args = ap.parse_args()
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecMonitor
    except ImportError:
        raise SystemExit("this example needs stable-baselines3: pip install stable-baselines3"
                         ) from None  # fmt: skip
    import pandas as pd

    import ridelab
    from ridelab.config import apply_overrides, load_config
    from ridelab.controllers import make_controller
    from ridelab.envs.sb3 import RidelabVecEnv, mlp_from_sb3

    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    train = LINEAR if args.train_car == "linear" else {}
    venv = RidelabVecEnv(16, "sun2013-real", overrides=train, sensors=SENSORS,
                         normalize=True, episode_s=5.0)  # fmt: skip
    model = PPO("MlpPolicy", VecMonitor(venv), n_steps=256, batch_size=1024, seed=args.seed,
                verbose=0)  # fmt: skip
    t0 = time.perf_counter()
    model.learn(args.steps)
    print(f"trained {args.steps} steps on the {args.train_car} car in "
          f"{time.perf_counter() - t0:.0f} s (seed {args.seed})")  # fmt: skip
    mlp = mlp_from_sb3(model, venv.venv.spec_, name="ppo")
    mlp.save(args.out / "ppo.npz")

    real = load_config("sun2013-real")
    cars = {"training car (linear tyre)": apply_overrides(real, LINEAR), "sun2013-real": real}
    rows = []
    for car_name, cfg in cars.items():
        laws = {name: make_controller(name, cfg) for name in CONTROLLERS} | {"ppo": mlp}
        for road_class in ("C", "D"):
            for name, law in laws.items():
                for seed in (1, 2, 3):
                    m = ridelab.simulate(cfg, law, "random", t_end=10.0, road_options={
                        "road_class": road_class, "method": "band-limited", "seed": seed,
                    }).metrics  # fmt: skip
                    rows.append({
                        "car": car_name, "road": road_class, "controller": name, "seed": seed,
                        "a_w": m["comfort"]["seats"]["cg"]["a_w"],
                        "travel": m["sim"]["limits"]["travel"]["worst_ratio"],
                        "tyre_rms": m["road_holding"]["max_rms_ratio"],
                        "flight": m["road_holding"]["lift_off_fraction"],
                        "verdict": m["sim"]["verdict"],
                    })  # fmt: skip
    table = pd.DataFrame(rows)
    table.to_csv(args.out / "table.csv", index=False)
    summary = table.groupby(["car", "road", "controller"], sort=False).agg(
        a_w=("a_w", "mean"), travel=("travel", "mean"), tyre_rms=("tyre_rms", "mean"),
        flight=("flight", "mean"), verdicts=("verdict", lambda v: "/".join(v)),
    )  # fmt: skip
    with pd.option_context(
        "display.width", 160, "display.max_columns", 10, "display.float_format", "{:.4f}".format
    ):
        print(summary)
    print(f"wrote {args.out / 'table.csv'} and {args.out / 'ppo.npz'}")


if __name__ == "__main__":
    main()
