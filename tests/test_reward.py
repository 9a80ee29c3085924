"""The reward cannot be gamed (issue 26, item 1): probe policies in the order a suspension
engineer would put them, on the same roads, and ending an episode never paying."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from ridelab.envs import SuspensionEnv

SEEDS = (1, 2, 3, 4, 5)


def _returns(env, policy):
    out = []
    for seed in SEEDS:
        obs, _ = env.reset(seed=seed)
        total, steps, ended = 0.0, 0, False
        while True:
            obs, r, term, trunc, _ = env.step(policy(obs, steps))
            total, steps = total + r, steps + 1
            if term or trunc:
                ended = term
                break
        out.append((total, steps, ended))
    return out


@pytest.fixture(scope="module")
def probes():
    env = SuspensionEnv("sun2013-quarter", sensors=["zc1_dot"], episode_s=5.0)
    lim = env.spec_.force_limit
    return {
        "zero": _returns(env, lambda o, k: np.zeros(1, np.float32)),
        "skyhook": _returns(
            env, lambda o, k: np.clip([-1000.0 * o[0] / lim], -1, 1).astype(np.float32)
        ),
        "slam up": _returns(env, lambda o, k: np.ones(1, np.float32)),
        "slam down": _returns(env, lambda o, k: -np.ones(1, np.float32)),
        # full force flipped every 50 ms: the wheel hops off the road, travel near its ends
        "bang": _returns(env, lambda o, k: np.array([1.0 if (k // 5) % 2 else -1.0], np.float32)),
    }


def test_passive_scores_about_minus_one_per_second(probes):
    per_s = np.array([r for r, _, _ in probes["zero"]]) / 5.0
    assert np.all(np.abs(per_s + 1.0) < 0.15)  # five 5 s roads against the 60 s mean


def test_the_probes_are_in_an_engineers_order_on_every_road(probes):
    ret = {k: np.array([r for r, _, _ in v]) for k, v in probes.items()}
    assert np.all(ret["skyhook"] > ret["zero"])  # a mild skyhook beats passive
    for bad in ("slam up", "slam down", "bang"):
        assert np.all(ret[bad] < 5 * ret["zero"]), bad  # worse than five passive episodes


def test_ending_the_episode_does_not_pay(probes):
    for name in ("slam up", "slam down"):
        for total, steps, ended in probes[name]:
            assert ended and steps < 50  # the travel limit within half a second
            left = 5.0 - steps / 100.0
            assert total <= -10.0 * left  # the rest of the episode at ten times passive's


def test_the_early_end_costs_at_least_the_episodes_own_rate():
    from ridelab.envs._batch import EpisodeCost

    spec = SuspensionEnv("sun2013-quarter", episode_s=1.0).spec_
    cost = EpisodeCost(spec, 1)
    cost.reset(0)
    r = np.zeros(1)
    on, off = np.ones(1, dtype=bool), np.zeros(1, dtype=bool)
    for _ in range(49):  # 0.49 s at -50 per second: five times the termination rate
        r[0] = -0.5
        cost.settle(r, off, on)
    r[0] = -0.5
    cost.settle(r, on, on)  # ends at 0.5 s
    assert r[0] == pytest.approx(-0.5 - 50.0 * 0.5)  # the rest at its own -50 per second
    assert cost.returns[0] == pytest.approx(-50.0 * 1.0)


def test_a_wheel_off_the_road_costs_ten_times_passive_while_it_lasts():
    """The same wheel-hopping policy on the same road scored with and without the lift
    term: the difference is 10 per second of periods with a wheel's load below zero."""

    def bang(o, k):
        return np.array([1.0 if (k // 5) % 2 else -1.0], np.float32)

    out = {}
    for lift in (0.0, 10.0):
        env = SuspensionEnv("sun2013-quarter", episode_s=2.0, terminate_on_travel=False,
                            reward={"lift": lift})  # fmt: skip
        env.reset(seed=1)
        total, lifted = 0.0, 0
        for k in range(200):
            _, r, _, _, info = env.step(bang(None, k))
            total, lifted = total + r, lifted + int(info["lift_off"])
        out[lift] = (total, lifted)
    assert out[0.0][1] == out[10.0][1] > 20  # the wheel left the road in many periods
    assert out[10.0][0] - out[0.0][0] == pytest.approx(-10.0 * 0.01 * out[0.0][1], rel=1e-9)
