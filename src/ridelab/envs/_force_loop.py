"""One car whose electrohydraulic actuators track the agent's force through the paper's
force loop (ARC or backstepping), stepped by the engine's own force-loop kernel."""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from ridelab.actuators import ElectroHydraulic, build_actuator
from ridelab.config import Config
from ridelab.controllers import ARC, Backstepping
from ridelab.envs import _kernel as EK
from ridelab.envs._batch import EnvSpec, _Policy
from ridelab.errors import InvariantError, SimulationError
from ridelab.sensors import sensor_set
from ridelab.simulation import _kernel as K
from ridelab.simulation._engine import DIVERGENCE_FACTOR, law_record
from ridelab.simulation._linear import closed_loop, discretise
from ridelab.vehicles import build_vehicle

__all__ = ["ForceLoopCar"]


@njit(cache=True, nogil=True)
def _terms_from_rows(
    out: np.ndarray, W: np.ndarray, n_rows: int, f_off: int, rows: EK.TermRows, Z: np.ndarray,
    terms: np.ndarray,
) -> None:  # fmt: skip
    """Reward terms of the physics samples ``n_rows`` of ``out`` (the force is the state f,
    ``f_off`` on), with the term rows of :func:`ridelab.envs._kernel.sample_terms`."""
    m = W.shape[1]
    for j in range(terms.shape[0]):
        terms[j] = 0.0
    terms[EK.T_FINITE] = 1.0
    for k in range(n_rows):
        EK.sample_terms(out[k], out[k, f_off : f_off + m], W[k], rows, 0, Z, terms)
    for j in (EK.T_AW2, EK.T_TRAVEL2, EK.T_TYRE2, EK.T_POWER):
        terms[j] /= n_rows
    for r in range(out.shape[1]):
        if not np.isfinite(out[n_rows - 1, r]):
            terms[EK.T_FINITE] = 0.0


class ForceLoopCar:
    """The single environment's car with ``actuation="arc" | "backstepping"``: the force
    loop is designed on the env's config; the plant is the episode's (domain-randomised)
    config, so randomised actuator keys are plant errors the loop must survive."""

    def __init__(self, spec: EnvSpec) -> None:
        from ridelab.metrics._iso2631 import weighting_sos

        self.spec = spec
        car = build_vehicle(spec.config)
        self.m = car.n_corners
        cls = ARC if spec.actuation == "arc" else Backstepping
        actuator = build_actuator(spec.config)
        if actuator.is_ideal:
            raise SimulationError(
                f"actuation {spec.actuation!r} needs actuator.kind = electrohydraulic"
            )
        if not isinstance(actuator, ElectroHydraulic):
            raise InvariantError("the only non-ideal actuator")
        law = _Policy(spec.control_rate, spec.sensors, self.m, noise=spec.noise, name="agent")
        self.controller = cls(car, actuator, spec.config.controller, law, None)
        sens = sensor_set(car, spec.sensors)
        self.std, self.bias, _ = spec.noise.resolve(sens.names)
        self.n_obs = sens.size + self.m * spec.preview
        self.obs = np.zeros((1, self.n_obs), dtype=np.float32)
        self.sos = np.ascontiguousarray(weighting_sos("Wk", spec.physics_rate))
        self.roads: list[Any] = [None]
        self.configs: list[Config] = [spec.config]
        self.terms = np.zeros((1, EK.N_TERMS))
        w = spec.reward
        self.weights = np.array([w.comfort, w.travel, w.tyre, w.power, w.rate])

    def reset_car(self, c: int, rng: np.random.Generator) -> None:
        from ridelab.roads import make_road

        spec = self.spec
        self.rng = rng
        cfg, road_class, road_seed = spec.draw(rng)
        self.configs[0] = cfg
        car = build_vehicle(cfg)
        hyd = build_actuator(cfg)
        if not isinstance(hyd, ElectroHydraulic):
            raise InvariantError("the force loop's plant needs hydraulics")
        self.car, self.hyd = car, hyd
        n_nodes = spec.n_steps + 1 + int(spec.preview_steps[-1] if spec.preview else 0)
        t_nodes = np.arange(n_nodes) * spec.h
        road = make_road("random", car, t_end=float(t_nodes[-1]), dt=spec.h, seed=road_seed,
                         method=spec.road_method, road_class=road_class)  # fmt: skip
        self.roads[0] = road
        self.W = np.ascontiguousarray(road.displacement(t_nodes))
        self.th = np.array([self.controller.gains.theta0])
        self._form(float(self.th[0]))
        self.s = np.zeros(self.loop.n_states)
        if self.loop.n_l:
            sens = sensor_set(car, spec.sensors)
            _, _, tau = spec.noise.resolve(sens.names)
            y0 = sens.measure(np.zeros(car.n_states), np.zeros(self.m), self.W[0])
            self.s[self.loop.n_read : self.loop.n_read + self.loop.n_l] = y0[tau > 0]
        self.k = 0
        self.hv = np.zeros(self.m)
        self.prev = np.zeros(self.m)
        self.Z = np.zeros((self.sos.shape[0], 2))
        self.aw2_sum, self.samples = 0.0, 0
        z_acc = sensor_set(car, ["z_acc"])
        self.rows = EK.TermRows(
            np.concatenate([z_acc.Cx[0], z_acc.DF[0], z_acc.Dw[0]])[None],
            np.ascontiguousarray(car.T)[None], np.asarray(car.params.k_t, dtype=float)[None],
            car.static_wheel_loads()[None], np.array([float(car.params.y_max)]), self.sos,
        )  # fmt: skip
        self._noise()

    def _form(self, theta: float) -> None:
        self.loop = closed_loop(self.car, self.hyd, self.controller, theta)
        self.step_rec = discretise(self.loop, self.spec.h).step(self.spec.h)
        self.law = law_record(self.loop)
        if self.loop.Y is None:
            raise InvariantError("the agent is a sampled virtual law: Y is its read-out")
        Ys, Yw, Yh = self.loop.Y
        YsT, YwT, YhT = (np.ascontiguousarray(M.T) for M in (Ys, Yw, Yh))
        self.Y = (YsT, YwT, YhT)

    def _noise(self) -> None:
        self.noise = self.bias.copy()
        if np.any(self.std > 0):
            self.noise += self.std * self.rng.standard_normal(len(self.std))

    def observe_all(self, active: np.ndarray) -> None:
        y = np.zeros(len(self.std))
        K.measure(self.s, self.W[self.k], self.hv, *self.Y, np.zeros_like(y), np.zeros_like(y),
                  np.zeros_like(y), y)  # fmt: skip
        y += self.noise
        prev = [self.W[min(self.k + d, len(self.W) - 1)] for d in self.spec.preview_steps]
        self.obs[0] = np.concatenate([y, *prev]).astype(np.float32)

    def step(self, actions: np.ndarray, active: np.ndarray) -> np.ndarray:
        spec = self.spec
        a = np.clip(np.asarray(actions, dtype=float).reshape(self.m), -1.0, 1.0)
        limit = spec.force_limit
        if limit is None:
            raise InvariantError("EnvSpec.__post_init__ fills it in")
        old = self.hv
        self.prev = self.hv / limit
        self.hv = a * limit
        n_sub, k0 = spec.n_sub, self.k
        d_steps = spec.delay_steps
        final = k0 + n_sub >= spec.n_steps
        W = np.ascontiguousarray(self.W[k0 : k0 + n_sub + 1])
        road = K.Road(W, np.zeros((0, self.m)))
        out = np.empty((n_sub + 1, self.loop.n_states))
        out[0] = self.s
        counters = np.zeros(3, dtype=np.int64)
        outs = K.Outputs(1, out, np.empty(n_sub + 1), np.empty((n_sub + 1, self.m)), counters)
        k = 0
        # the first d_steps still track the previous action (the actuation delay)
        for stop, held in ((d_steps, old), (n_sub, self.hv)):
            while k < stop:
                k = K.run_force_loop(
                    self.s, self.th, k, stop, n_sub, k0 * spec.h, self.step_rec, road,
                    self.law, K.no_elements(self.loop.n_states, self.m), outs, held,
                )  # fmt: skip
                if k < stop:  # theta_hat drifted: re-linearise and go on
                    self._form(float(self.th[0]))
        rows = n_sub + (1 if final else 0)
        _terms_from_rows(out, W, rows, self.loop.n_x, self.rows, self.Z, self.terms[0])
        self.aw2_sum += self.terms[0, EK.T_AW2] * rows
        self.samples += rows
        self.k = k0 + n_sub
        self._noise()
        self.observe_all(active)
        t = self.terms[0]
        t[EK.T_RATE] = np.mean((a - self.prev) ** 2)
        return np.array([EK.reward(t, self.weights)])

    def status(self) -> tuple[np.ndarray, np.ndarray]:
        finite = self.terms[0, EK.T_FINITE] > 0.5 and np.all(np.isfinite(self.s))
        over = self.spec.terminate_on_travel and self.terms[0, EK.T_TRAVEL_MAX] > 1.0
        f_max = DIVERGENCE_FACTOR * self.hyd.params.Ps * self.hyd.params.A
        diverged = bool(np.max(np.abs(self.s[self.loop.n_x : self.loop.n_x + self.m])) > f_max)
        terminated = (not finite) or bool(over) or diverged
        truncated = (not terminated) and self.k >= self.spec.n_steps
        return np.array([terminated]), np.array([truncated])

    def info_terms(self, c: int) -> dict[str, float]:
        t = self.terms[0]
        return {
            "aw2": float(t[EK.T_AW2]), "travel2": float(t[EK.T_TRAVEL2]),
            "tyre2": float(t[EK.T_TYRE2]), "power": float(t[EK.T_POWER]),
            "action_rate2": float(t[EK.T_RATE]),
            "travel_max": float(t[EK.T_TRAVEL_MAX]), "lift_off": bool(t[EK.T_LIFT] > 0.5),
            "t": float(self.k * self.spec.h), "theta_hat": float(self.th[0]),
        }  # fmt: skip

    def episode_a_w(self, c: int) -> float:
        return float(np.sqrt(self.aw2_sum / max(self.samples, 1)))
