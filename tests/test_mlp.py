"""A trained policy's network inside the compiled loop (MLPController): the same numbers as a
forward pass written here in numpy, in a step and in whole runs; saved and loaded; refused
with one line when it does not fit the car; benched like any controller."""

from __future__ import annotations

import numpy as np
import pytest

import ridelab
from ridelab.controllers import MLPController, SampledController, load_mlp
from ridelab.errors import ConfigError, ControllerError

SENSORS = ["s1", "s2", "s3", "s4", "zc1_acc", "zc2_acc", "zc3_acc", "zc4_acc"]


def _layers(sizes, seed=0):
    rng = np.random.default_rng(seed)
    return [
        (
            rng.normal(size=(sizes[i + 1], sizes[i])) / np.sqrt(sizes[i]),
            0.1 * rng.normal(size=sizes[i + 1]),
        )
        for i in range(len(sizes) - 1)
    ]


def forward(layers, obs, activation, squash, scale, limit):
    """The network by hand: hidden layers act(W h + b), the output squashed, times limit."""
    acts = {"tanh": np.tanh, "relu": lambda v: np.maximum(v, 0.0), "identity": lambda v: v}
    h = np.asarray(obs, float) / scale
    for k, (W, b) in enumerate(layers):
        h = W @ h + b
        if k < len(layers) - 1:
            h = acts[activation](h)
    a = np.tanh(h) if squash == "tanh" else np.clip(h, -1.0, 1.0)
    return a * limit


@pytest.mark.parametrize("activation", ["tanh", "relu", "identity"])
@pytest.mark.parametrize("squash", ["tanh", "clip"])
def test_compiled_forward_pass_equals_numpy(activation, squash) -> None:
    layers = _layers([8, 16, 16, 4], seed=1)
    scale = np.linspace(0.01, 2.0, 8)
    mlp = MLPController(
        layers,
        sensors=SENSORS,
        rate=100.0,
        force_limit=800.0,
        activation=activation,
        squash=squash,
        obs_scale=scale,
    )
    rng = np.random.default_rng(2)
    state = mlp.reset(None)
    for _ in range(20):
        obs = rng.normal(size=8) * scale * 3
        u, new = mlp.step(0.0, obs, state)
        assert np.allclose(
            u, forward(layers, obs, activation, squash, scale, 800.0), rtol=1e-12, atol=1e-9
        )
        assert np.array_equal(new, state)  # the weights are read, never written


class _NumpyMLP(SampledController):
    """The same network as a plain Python law: the reference for whole runs."""

    def __init__(self, layers, **kw):
        super().__init__(100.0, SENSORS, 4)
        self.layers, self.kw = layers, kw

    def step(self, t, y, state):
        return forward(self.layers, y, **self.kw), state


def test_a_run_with_the_compiled_network_equals_the_python_law() -> None:
    layers = _layers([8, 32, 4], seed=3)
    scale = np.array([0.01] * 4 + [1.0] * 4)
    mlp = MLPController(layers, sensors=SENSORS, rate=100.0, force_limit=500.0, obs_scale=scale)
    ref = _NumpyMLP(layers, activation="tanh", squash="clip", scale=scale, limit=500.0)
    a = ridelab.simulate("sun2013", mlp, "bump", t_end=2.0)
    b = ridelab.simulate("sun2013", ref, "bump", t_end=2.0)
    assert a.info["compiled_step"] and not b.info["compiled_step"]
    for col in ("z", "theta", "s1", "f1", "f4", "z_acc"):
        peak = max(np.max(np.abs(b.columns[col])), 1e-12)
        # the same law at the same samples: only the order of the sums differs (1e-12)
        assert np.max(np.abs(a.columns[col] - b.columns[col])) <= 1e-9 * peak, col


def test_save_and_load(tmp_path) -> None:
    layers = _layers([8, 4, 4], seed=4)
    mlp = MLPController(
        layers,
        sensors=SENSORS,
        rate=200.0,
        force_limit=300.0,
        activation="relu",
        squash="tanh",
        obs_scale=np.full(8, 0.5),
        delay=1e-3,
        name="trained",
    )
    path = mlp.save(tmp_path / "policy.npz")
    again = load_mlp(path)
    assert (again.name, again.rate, again.delay, again.sensors) == (
        "trained",
        200.0,
        1e-3,
        tuple(SENSORS),
    )
    obs = np.arange(8.0)
    assert np.array_equal(
        again.step(0.0, obs, again.reset(None))[0], mlp.step(0.0, obs, mlp.reset(None))[0]
    )
    # bare weights (as exported from a trained policy) need the env's sensors and rate
    np.savez(
        tmp_path / "bare.npz", W0=layers[0][0], b0=layers[0][1], W1=layers[1][0], b1=layers[1][1]
    )
    with pytest.raises(ConfigError, match="give sensors, rate, force_limit"):
        load_mlp(tmp_path / "bare.npz")
    bare = load_mlp(tmp_path / "bare.npz", sensors=SENSORS, rate=100.0, force_limit=300.0)
    assert bare.n_corners == 4


@pytest.mark.parametrize(
    ("layers", "kw", "message"),
    [
        ([(np.ones((2, 3)), np.ones(3))], {}, "b .n_out,."),
        ([(np.ones((2, 3)), np.ones(2)), (np.ones((1, 4)), np.ones(1))], {}, "takes 4 inputs"),
        ([(np.full((1, 3), np.nan), np.ones(1))], {}, "finite"),
        ([(np.ones((1, 3)), np.ones(1))], {"activation": "sigmoid"}, "activation must be"),
        ([(np.ones((1, 3)), np.ones(1))], {"obs_scale": [1.0, 0.0, 1.0]}, "obs_scale"),
        ([], {}, "at least one layer"),
    ],
)
def test_bad_networks_are_refused(layers, kw, message) -> None:
    with pytest.raises(ConfigError, match=message):
        MLPController(layers, sensors=["s1"], rate=100.0, force_limit=100.0, **kw)


def test_a_network_that_does_not_fit_the_car_is_one_error() -> None:
    mlp = MLPController(_layers([3, 4, 4]), sensors=SENSORS, rate=100.0, force_limit=100.0)
    with pytest.raises(ControllerError, match="input size differs") as info:
        ridelab.simulate("sun2013", mlp, "bump", t_end=0.5)
    assert "\n" not in str(info.value)


def test_a_network_is_benched_like_any_controller() -> None:
    from ridelab.benchmark import run_bench

    mlp = MLPController(
        _layers([2, 8, 1], seed=5),
        sensors=["s1", "zc1_acc"],
        rate=100.0,
        force_limit=500.0,
        obs_scale=[0.01, 1.0],
        name="net",
    )
    tiny = {
        "suite": "tiny",
        "version": 1,
        "t_end": 1.0,
        "references": ["passive", "arc"],
        "cars": {"q": {"config": "sun2013-quarter"}},
        "scenarios": {"bump": {"road": "bump", "options": {"start": 0.2}}},
    }
    card = run_bench({"net": mlp}, tiny, workers=1)
    entry = card.controller("net")
    assert entry["source"] == "object" and entry["counts"]["runs"] == 1
    assert entry["sensing"]["q"]["rate_hz"] == 100.0 and entry["sensing"]["q"]["privileged"] == []
