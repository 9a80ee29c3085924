"""A small multilayer perceptron as a sampled controller, inside the compiled loop.

A policy trained on the Gymnasium envs is a function ``obs -> action`` with ``action`` in
[-1, 1] per actuator and the force ``action x force_limit``. Exported as its weights (an
``.npz``: no torch, no stable-baselines3 at run time), :class:`MLPController` runs it as a
:class:`~ridelab.controllers.SampledController` whose law is a numba function
(``compiled_step``): the forward pass stays inside the engine's compiled loop, so a learned
policy runs at the speed of any compiled law and is benchmarked (``ridelab bench``) like
any other controller.

The network: ``h_0 = obs / obs_scale``; ``h_k = act(W_k h_{k-1} + b_k)`` for the hidden
layers (``act`` = tanh, relu or identity); the output ``a = W_L h_{L-1} + b_L`` squashed by
tanh (``squash="tanh"``) or clipped (``"clip"``) to [-1, 1]; the force ``a x force_limit``.
The weights travel in the law's state vector (read, never written), so one compiled
function serves every network.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ridelab.controllers._sampled import SampledController
from ridelab.errors import ConfigError

__all__ = ["ACTIVATIONS", "MLPController", "load_mlp"]

ACTIVATIONS = ("tanh", "relu", "identity")
"""Activations of the hidden layers."""

_SQUASHES = ("tanh", "clip")
_HEADER = 5  # n_layers, activation, squash, force_limit, n_in


@njit(cache=True)
def _mlp_step(t: float, y: np.ndarray, state: np.ndarray, u: np.ndarray) -> None:
    n_layers = int(state[0])
    act = int(state[1])
    squash = int(state[2])
    limit = state[3]
    n_in = int(state[4])
    if y.shape[0] != n_in:
        raise ValueError("the network's input size differs from the number of sensor signals")
    pos = _HEADER
    sizes = state[pos : pos + n_layers]
    pos += n_layers
    h = np.empty(n_in)
    for i in range(n_in):
        h[i] = y[i] / state[pos + i]
    pos += n_in
    prev = n_in
    for k in range(n_layers):
        n = int(sizes[k])
        out = np.empty(n)
        for j in range(n):
            acc = state[pos + n * prev + j]  # the bias, stored after the layer's W
            row = pos + j * prev
            for i in range(prev):
                acc += state[row + i] * h[i]
            out[j] = acc
        pos += n * prev + n
        if k < n_layers - 1:
            for j in range(n):
                if act == 0:
                    out[j] = np.tanh(out[j])
                elif act == 1:
                    out[j] = max(out[j], 0.0)
        h = out
        prev = n
    if u.shape[0] != prev:
        raise ValueError("the network's output size differs from the number of actuators")
    for j in range(prev):
        a = np.tanh(h[j]) if squash == 0 else min(1.0, max(-1.0, h[j]))
        u[j] = a * limit


class MLPController(SampledController):
    """A multilayer perceptron ``obs -> action`` run inside the compiled loop.

    Parameters
    ----------
    layers
        ``[(W_1, b_1), ..., (W_L, b_L)]``: ``W_k`` of shape ``(n_k, n_{k-1})``, ``b_k`` of
        shape ``(n_k,)``; ``n_0`` is the number of sensor signals, ``n_L`` the number of
        actuators.
    sensors
        Signal names (:func:`ridelab.sensors.sensor_set`), as the env's ``sensors``.
    rate
        Sample rate (Hz), as the env's ``control_rate``.
    force_limit
        Force of action 1 (N), as the env's ``force_limit``.
    activation
        Of the hidden layers: ``"tanh"`` (default, stable-baselines3's PPO), ``"relu"`` or
        ``"identity"``.
    squash
        ``"tanh"`` or ``"clip"`` (default: the env clips actions to [-1, 1]) on the output.
    obs_scale
        Divides each observation before the first layer (a fixed normalisation; default 1).
    delay, name
        As for :class:`~ridelab.controllers.SampledController`.
    preview
        The env's road preview (``EnvSpec.road_preview``) for a policy trained with
        ``preview > 0``: its heights follow the sensors in the network's input, as in the
        env's observation.

    Examples
    --------
    >>> import numpy as np
    >>> W1, b1 = np.array([[2.0, 0.0], [0.0, -1.0]]), np.zeros(2)
    >>> W2, b2 = np.array([[0.5, 0.5]]), np.array([0.1])
    >>> mlp = MLPController([(W1, b1), (W2, b2)], sensors=["s1", "s1_dot"], rate=100.0,
    ...                     force_limit=1000.0, activation="relu")
    >>> u, _ = mlp.step(0.0, np.array([0.2, -0.4]), mlp.reset(None))
    >>> u          # relu([0.4, 0.4]) -> 0.5 * 0.4 + 0.5 * 0.4 + 0.1 = 0.5 -> 500 N
    array([500.])
    """

    compiled_step = _mlp_step

    def __init__(
        self,
        layers: Sequence[tuple[Any, Any]],
        *,
        sensors: Sequence[str],
        rate: float,
        force_limit: float,
        activation: str = "tanh",
        squash: str = "clip",
        obs_scale: Any = None,
        delay: float = 0.0,
        name: str = "mlp",
        preview: Any = None,
    ) -> None:
        if activation not in ACTIVATIONS:
            raise ConfigError(
                f"activation must be one of {', '.join(ACTIVATIONS)}, got {activation!r}"
            )
        if squash not in _SQUASHES:
            raise ConfigError(f"squash must be 'tanh' or 'clip', got {squash!r}")
        if not layers:
            raise ConfigError("an MLP needs at least one layer (W, b)")
        mats: list[tuple[np.ndarray, np.ndarray]] = []
        for k, layer in enumerate(layers):
            try:
                W, b = (np.asarray(a, dtype=float) for a in layer)
            except (TypeError, ValueError):
                raise ConfigError(f"layer {k}: give (W, b) as real arrays") from None
            if W.ndim != 2 or b.shape != (W.shape[0],):
                raise ConfigError(f"layer {k}: W must be (n_out, n_in) and b (n_out,), got "
                                  f"{W.shape} and {b.shape}")  # fmt: skip
            if mats and W.shape[1] != mats[-1][0].shape[0]:
                raise ConfigError(f"layer {k}: W takes {W.shape[1]} inputs, the layer before "
                                  f"gives {mats[-1][0].shape[0]}")  # fmt: skip
            if not (np.all(np.isfinite(W)) and np.all(np.isfinite(b))):
                raise ConfigError(f"layer {k}: the weights must be finite")
            mats.append((W, b))
        n_in = mats[0][0].shape[1]
        scale = np.ones(n_in) if obs_scale is None else np.asarray(obs_scale, dtype=float)
        if scale.shape != (n_in,) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
            raise ConfigError(f"obs_scale must be {n_in} finite numbers > 0")
        limit = float(force_limit)
        if not (np.isfinite(limit) and limit > 0):
            raise ConfigError(f"force_limit must be > 0 N, got {force_limit!r}")
        super().__init__(rate, tuple(sensors), mats[-1][0].shape[0], delay=delay, name=name,
                         preview=preview)  # fmt: skip
        self.layers = [(W.copy(), b.copy()) for W, b in mats]
        self.activation, self.squash, self.force_limit = activation, squash, limit
        self.obs_scale = scale
        header = [len(mats), ACTIVATIONS.index(activation), _SQUASHES.index(squash), limit, n_in]
        parts = [np.array(header, dtype=float), np.array([W.shape[0] for W, _ in mats], float),
                 scale]  # fmt: skip
        for W, b in mats:
            parts += [W.ravel(), b]
        self._packed = np.concatenate(parts)

    def reset(self, rng: np.random.Generator | None) -> np.ndarray:
        """The packed network (the compiled law reads its weights from the state)."""
        return self._packed.copy()

    def save(self, path: str | Path) -> Path:
        """Write the network to ``path`` (``.npz``), for :func:`load_mlp`."""
        from ridelab._files import atomic_write

        arrays: dict[str, Any] = {"obs_scale": self.obs_scale}
        for k, (W, b) in enumerate(self.layers):
            arrays[f"W{k}"], arrays[f"b{k}"] = W, b
        meta = {"activation": self.activation, "squash": self.squash,
                "force_limit": self.force_limit, "rate": self.rate, "delay": self.delay,
                "sensors": list(self.sensors), "name": self.name}  # fmt: skip
        import json

        arrays["meta"] = np.array(json.dumps(meta))

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)

        return atomic_write(Path(path), write)


def load_mlp(path: str | Path, **overrides: Any) -> MLPController:
    """An :class:`MLPController` from an ``.npz`` of ``W0, b0, W1, b1, ...`` (and, when
    written by :meth:`MLPController.save`, ``obs_scale`` and ``meta``: sensors, rate,
    force limit, activation, squash); ``overrides`` give or replace any keyword of
    :class:`MLPController` (``sensors=``, ``rate=`` ...).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> mlp = MLPController([(np.eye(1), np.zeros(1))], sensors=["s1"], rate=100.0,
    ...                     force_limit=1000.0)
    >>> path = mlp.save(os.path.join(tempfile.mkdtemp(), "policy.npz"))
    >>> again = load_mlp(path)
    >>> again.sensors, again.rate, again.step(0.0, np.array([0.5]), again.reset(None))[0]
    (('s1',), 100.0, array([500.]))
    """
    import json

    try:
        with np.load(Path(path), allow_pickle=False) as data:
            files = dict(data)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read the network {str(path)!r}: {exc}") from None
    layers = []
    k = 0
    while f"W{k}" in files:
        if f"b{k}" not in files:
            raise ConfigError(f"{path}: W{k} has no b{k}")
        layers.append((files[f"W{k}"], files[f"b{k}"]))
        k += 1
    if not layers:
        raise ConfigError(f"{path}: no layers (arrays W0, b0, W1, b1 ...)")
    meta = json.loads(str(files["meta"])) if "meta" in files else {}
    kwargs: dict[str, Any] = {**meta, **overrides}
    if "obs_scale" in files and "obs_scale" not in overrides:
        kwargs["obs_scale"] = files["obs_scale"]
    missing = [k for k in ("sensors", "rate", "force_limit") if k not in kwargs]
    if missing:
        raise ConfigError(f"{path}: give {', '.join(missing)} (not stored in the file)")
    return MLPController(layers, **kwargs)
