"""Which batch steps an environment's cars, and the reward's passive scales (measured by a
batch of the passive car, so they sit above both batches)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ridelab.envs import _kernel as EK
from ridelab.envs._batch import Batch, EnvSpec, RewardWeights
from ridelab.envs._engine_batch import EngineBatch
from ridelab.errors import ConfigError
from ridelab.sensors import SensorNoise

__all__ = ["effective_weights", "make_batch", "passive_scales"]

SCALE_S = 20.0
"""Length (s) of each of the zero-force episodes whose means scale the reward's terms."""
SCALE_SEEDS = (0, 1, 2)


def make_batch(spec: EnvSpec, n: int, *, serial: bool = False) -> Batch | EngineBatch:
    """The ``n`` cars of ``spec``, scored by its reward: linear cars with ideal actuators in
    one compiled call (:class:`~ridelab.envs._batch.Batch`; ``serial``: without threads),
    else stepped by the engine's kernel (:class:`~ridelab.envs._engine_batch.EngineBatch`:
    a force loop, unilateral tyres, stops)."""
    weights = effective_weights(spec)
    if spec.engine_stepped:
        return EngineBatch(spec, n, weights, serial=serial)
    return Batch(spec, n, weights, serial=serial)


def passive_scales(spec: EnvSpec) -> np.ndarray:
    """The passive car's mean ``[aw2, tr2, ty2]`` per physics step on ``spec``'s road (its
    class, method and the car's speed; no randomisation, no noise): the env's own zero-force
    run, ``SCALE_S`` s on each of ``SCALE_SEEDS``, memoised per car and road."""
    key = (repr(spec.config), spec.road_class, spec.road_method, spec.physics_rate,
           spec.control_rate, spec.road, repr(sorted(spec.road_options.items())),
           None if spec.road == "random" else spec.episode_s)  # fmt: skip
    hit = _SCALES.get(key)
    if hit is None:
        hit = _SCALES[key] = _passive_means(spec)
    return hit.copy()


_SCALES: dict[tuple, np.ndarray] = {}


def _passive_means(spec: EnvSpec) -> np.ndarray:
    # a random road: 20 s on three seeds; an event (a bump): the episode itself, once
    random = spec.road == "random"
    probe = dataclasses.replace(
        spec, actuation="force", episode_s=SCALE_S if random else spec.episode_s,
        randomize={}, noise=SensorNoise(),
        preview=0, delay=0.0, terminate_on_travel=False, sensors=("s1",),
        reward=RewardWeights(normalize=False, lift=0.0, termination=0.0),
    )  # fmt: skip
    batch = make_batch(probe, 1, serial=True)
    sums = np.zeros(3)
    periods = 0
    zero = np.zeros((1, batch.m))
    on = np.ones(1, dtype=bool)
    for seed in SCALE_SEEDS if random else SCALE_SEEDS[:1]:
        batch.reset_car(0, np.random.default_rng(seed))
        for _ in range(probe.n_steps // probe.n_sub):
            batch.step(zero, on)
            t = batch.terms[0]
            sums += (t[EK.T_AW2], t[EK.T_TRAVEL2], t[EK.T_TYRE2])
            periods += 1
    means = sums / periods
    if not np.all(np.isfinite(means)) or np.any(means <= 0):
        if random:
            where = f"on road class {spec.road_class}"
        else:
            start = getattr(batch.roads[0], "start", None)  # the event's own, defaults included
            when = f"; the event starts at {start:g} s" if start is not None else ""
            where = (
                f"on the {spec.road} within the episode ({spec.episode_s:g} s{when}: "
                "episode_s longer, or road_options start earlier)"
            )
        raise ConfigError(
            f"the passive car's reward scales are not positive ({means}) {where}, so the "
            "reward cannot be normalised by them; or use reward={'normalize': False}"
        )
    return means


def effective_weights(spec: EnvSpec) -> np.ndarray:
    """The weights the kernel's ``reward`` applies (6,): ``RewardWeights``' formula with the
    passive scales (``normalize``) and the period's length folded in."""
    w = spec.reward
    if not w.normalize:
        return np.array([w.comfort, w.travel, w.tyre, w.power, w.rate, w.lift])
    dt = 1.0 / spec.control_rate
    total = (w.comfort + w.travel + w.tyre) or 1.0
    aw2, tr2, ty2 = passive_scales(spec)
    return dt * np.array([w.comfort / (total * aw2), w.travel / (total * tr2),
                          w.tyre / (total * ty2), w.power, w.rate, w.lift])  # fmt: skip
