"""Cars stepped by the engine's own kernel (``simulation._kernel.run_force_loop``): those
whose electrohydraulic actuators track the agent's force through the paper's force loop
(ARC or backstepping), and those whose plant has elements the linear batch does not model
(unilateral tyres, bump and rebound stops; ``simulation._plant_elements``), with ideal
actuators or a force loop.

:class:`EngineBatch` is N such cars behind the interface of the ideal linear cars' batch
(``envs._batch.Batch``), so the single environment (N = 1) and the vector environment drive
them alike, step for step. The cars are stepped one after the other, not in one compiled
call: a car whose theta_hat drifts by ``RELIN_TOL`` leaves the kernel to have its loop
re-formed about the new estimate, and a car whose wheel first leaves the road leaves it to
have that flight pattern's matrices formed (matrix exponentials, in scipy); each goes on
from the step it stopped before, as ``simulate`` does."""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from ridelab.actuators import ElectroHydraulic, build_actuator
from ridelab.config import Config
from ridelab.controllers import ARC, Backstepping
from ridelab.envs import _kernel as EK
from ridelab.envs._batch import EnvSpec, EpisodeCost, _Policy, episode_road
from ridelab.errors import InvariantError, SimulationError
from ridelab.sensors import sensor_set
from ridelab.simulation import _kernel as K
from ridelab.simulation._engine import DIVERGENCE_FACTOR, law_record
from ridelab.simulation._linear import closed_loop, discretise
from ridelab.simulation._plant_elements import _element_args, form_missing_pattern
from ridelab.vehicles import build_vehicle

__all__ = ["EngineBatch"]


@njit(cache=True, nogil=True)
def _terms_from_rows(
    out: np.ndarray, F: np.ndarray, W: np.ndarray, n_rows: int, a_el: np.ndarray,
    rows: EK.TermRows, Z: np.ndarray, terms: np.ndarray,
) -> None:  # fmt: skip
    """Reward terms of the physics samples ``n_rows`` of ``out`` under the applied forces
    ``F`` (a row per sample), with the term rows of :func:`ridelab.envs._kernel.sample_terms`;
    ``a_el`` the CG acceleration the plant elements add at each sample."""
    for j in range(terms.shape[0]):
        terms[j] = 0.0
    terms[EK.T_FINITE] = 1.0
    for k in range(n_rows):
        EK.sample_terms(out[k], F[k], W[k], rows, 0, Z, terms, a_el[k])
    for j in (EK.T_AW2, EK.T_TRAVEL2, EK.T_TYRE2, EK.T_POWER):
        terms[j] /= n_rows
    for r in range(out.shape[1]):
        if not np.isfinite(out[n_rows - 1, r]):
            terms[EK.T_FINITE] = 0.0


class EngineBatch:
    """``n`` cars the engine's kernel steps (see the module docstring), scored with the
    reward's effective ``weights`` (``envs._make.effective_weights``). A force loop
    (``actuation="arc" | "backstepping"``) is designed on the env's config; each car's plant
    is its episode's (domain-randomised) config, so randomised actuator keys are plant
    errors the loop must survive. The interface is ``envs._batch.Batch``'s: ``obs``
    (n, n_obs), ``reset_car``, ``observe_all``, ``step``, ``status``, ``info_terms``,
    ``info_arrays``, ``episode_a_w``, ``replay_record``, ``frame_state``."""

    def __init__(self, spec: EnvSpec, n: int, weights: np.ndarray) -> None:
        from ridelab.metrics._iso2631 import weighting_sos

        self.spec = spec
        self.n = n
        car = build_vehicle(spec.config)
        self.m = car.n_corners
        policy = _Policy(spec.control_rate, spec.sensors, self.m, noise=spec.noise,
                         name="agent")  # fmt: skip
        controller: ARC | Backstepping | None = None
        if spec.actuation != "force":
            cls = ARC if spec.actuation == "arc" else Backstepping
            actuator = build_actuator(spec.config)
            if actuator.is_ideal:
                raise SimulationError(
                    f"actuation {spec.actuation!r} needs actuator.kind = electrohydraulic"
                )
            if not isinstance(actuator, ElectroHydraulic):
                raise InvariantError("the only non-ideal actuator")
            controller = cls(car, actuator, spec.config.controller, policy, None)
        sens = sensor_set(car, spec.sensors)
        std, bias, _ = spec.noise.resolve(sens.names)
        self.n_obs = sens.size + self.m * spec.preview
        self.obs = np.zeros((n, self.n_obs), dtype=np.float32)
        self.terms = np.zeros((n, EK.N_TERMS))
        sos = np.ascontiguousarray(weighting_sos("Wk", spec.physics_rate))
        self.cost = EpisodeCost(spec, n)
        self.cars = [
            _Car(spec, controller, policy, std, bias, sos, weights, self.obs[c], self.terms[c])
            for c in range(n)
        ]
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.roads: list[Any] = [None] * n
        self.configs: list[Config] = [spec.config] * n
        self.rewards = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)

    def reset_car(self, c: int, rng: np.random.Generator) -> None:
        self.rngs[c] = rng
        self.configs[c], self.roads[c] = self.cars[c].reset(rng)
        self.cost.reset(c)

    def observe_all(self, active: np.ndarray) -> None:
        for c in np.flatnonzero(active):
            self.cars[c].observe()

    def step(self, actions: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Apply ``actions`` (n, m) to the active cars for one control period; the rewards
        (n,), 0 where inactive (as are their terminated and truncated flags)."""
        self.rewards[:] = 0.0
        self.terminated[:] = False
        self.truncated[:] = False
        for c in np.flatnonzero(active):
            car = self.cars[c]
            self.rewards[c] = car.step(actions[c])
            self.terminated[c], self.truncated[c] = car.status()
        self.cost.settle(self.rewards, self.terminated, np.asarray(active, dtype=bool))
        return self.rewards

    def status(self) -> tuple[np.ndarray, np.ndarray]:
        """(terminated, truncated) (n,) of the last :meth:`step`."""
        return self.terminated, self.truncated

    def info_terms(self, c: int) -> dict[str, float]:
        return self.cars[c].info_terms()

    def replay_record(self, c: int) -> tuple[np.ndarray, np.ndarray]:
        """(car ``c``'s loop state, its car's first; the force it holds, or with a force
        loop the command it tracks, over this period (N)), as
        :meth:`ridelab.envs._batch.Batch.replay_record`."""
        car = self.cars[c]
        return car.s.copy(), car.hv.copy()

    def replay_controller(self, held_law: Any) -> Any:
        """The env's force loop (its class and gains, designed on the env's config) tracking
        ``held_law``, for ``simulate`` to replay an episode with; ``held_law`` itself with
        ideal actuators."""
        cfg = self.spec.config
        if self.spec.actuation == "force":
            return held_law
        cls = ARC if self.spec.actuation == "arc" else Backstepping
        actuator = build_actuator(cfg)
        if not isinstance(actuator, ElectroHydraulic):
            raise InvariantError("a force-loop env's config has hydraulics (checked at init)")
        return cls(build_vehicle(cfg), actuator, cfg.controller, held_law, None)

    def info_arrays(self) -> dict[str, np.ndarray]:
        """:meth:`info_terms` of every car: one array (n,) per key (0 for a car not yet
        reset)."""
        rows = [car.info_terms() if hasattr(car, "loop") else None for car in self.cars]
        keys = next((list(r) for r in rows if r is not None), [])
        out: dict[str, np.ndarray] = {}
        for key in keys:
            kind = bool if key == "lift_off" else float
            out[key] = np.array([r[key] if r is not None else kind() for r in rows], dtype=kind)
        return out

    def episode_a_w(self, c: int) -> float:
        return self.cars[c].episode_a_w()

    def frame_state(self, c: int) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
        """(car, positions q, road under the wheels, actuator force / limit) of car ``c``."""
        car = self.cars[c]
        limit = self.spec.force_limit
        if limit is None:
            raise InvariantError("EnvSpec.__post_init__ fills it in")
        k = min(car.k, len(car.W) - 1)
        return car.car, car.s[: car.car.n_dof].copy(), car.W[k].copy(), car.applied() / limit


class _Car:
    """One car of an :class:`EngineBatch`: its plant, road, loop (re-formed as theta_hat
    drifts), flight patterns (formed as the wheels first need them), state, filter and
    reward terms; ``obs`` and ``terms`` are its rows of the batch's arrays, written in
    place. ``controller`` is the force loop, None with ideal actuators (``policy`` is then
    the agent's law in the loop, the force it holds an input)."""

    def __init__(
        self, spec: EnvSpec, controller: ARC | Backstepping | None, policy: _Policy,
        std: np.ndarray, bias: np.ndarray, sos: np.ndarray, weights: np.ndarray,
        obs: np.ndarray, terms: np.ndarray,
    ) -> None:  # fmt: skip
        self.spec, self.controller, self.policy = spec, controller, policy
        self.valve = controller is not None
        self.m = policy.n_corners
        self.std, self.bias, self.sos, self.weights = std, bias, sos, weights
        self.inv_scale = (
            (1.0 / spec.observation_scales()).astype(np.float32) if spec.normalize else None
        )
        self.obs, self.terms = obs, terms

    def reset(self, rng: np.random.Generator) -> tuple[Config, Any]:
        """Draw the episode's car and road; returns them."""

        spec = self.spec
        self.rng = rng
        cfg, road_class, road_seed = spec.draw(rng)
        car = build_vehicle(cfg)
        hyd: ElectroHydraulic | None = None
        if self.valve:
            actuator = build_actuator(cfg)
            if not isinstance(actuator, ElectroHydraulic):
                raise InvariantError("the force loop's plant needs hydraulics")
            hyd = actuator
        self.car, self.hyd = car, hyd
        n_nodes = spec.n_steps + 1 + int(spec.preview_steps[-1] if spec.preview else 0)
        t_nodes = np.arange(n_nodes) * spec.h
        road = episode_road(spec, car, float(t_nodes[-1]), road_class, road_seed)
        self.W = np.ascontiguousarray(road.displacement(t_nodes))
        v = road.velocity(t_nodes)  # a closed-form slope: cubic Hermite, as simulate
        self.Wd = None if v is None else np.ascontiguousarray(v, dtype=float)
        theta0 = self.controller.gains.theta0 if self.controller is not None else 1.0
        self.th = np.array([theta0])
        self._form(float(self.th[0]))
        self.s = np.zeros(self.loop.n_states)
        sens = sensor_set(car, spec.sensors)
        if self.loop.n_l:
            _, _, tau = spec.noise.resolve(sens.names)
            y0 = sens.measure(np.zeros(car.n_states), np.zeros(self.m), self.W[0])
            self.s[self.loop.n_read : self.loop.n_read + self.loop.n_l] = y0[tau > 0]
        self.k = 0
        self.hv = np.zeros(self.m)
        self.hv_old = np.zeros(self.m)
        self.prev = np.zeros(self.m)
        self.Z = np.zeros((self.sos.shape[0], 2))
        self.aw2_sum, self.samples = 0.0, 0
        z_acc = sensor_set(car, ["z_acc"])
        self.acc_q = np.ascontiguousarray(z_acc.Dq[0])  # the elements' forces at the CG
        self.rows = EK.TermRows(
            np.concatenate([z_acc.Cx[0], z_acc.DF[0], z_acc.Dw[0]])[None],
            np.ascontiguousarray(car.T)[None], np.asarray(car.params.k_t, dtype=float)[None],
            car.static_wheel_loads()[None], np.array([float(car.params.y_max)]),
            np.array([1.0 if cfg.vehicle.tyre == "unilateral" else 0.0]), self.sos,
        )  # fmt: skip
        self._noise()
        return cfg, road

    def _form(self, theta: float) -> None:
        h = self.spec.h
        if self.controller is not None:
            self.loop = closed_loop(self.car, self.hyd, self.controller, theta)
            self.law = law_record(self.loop)
        else:  # ideal actuators: the agent's held force is the loop's input
            self.loop = closed_loop(self.car, None, self.policy, 0.0)
            self.law = K.no_law()
        self.step_rec = discretise(self.loop, h).step(h)
        self.el = _element_args(self.car, self.loop, h)  # flight patterns formed as needed
        if self.loop.Y is None:
            raise InvariantError("the agent is a sampled law: Y is its read-out")
        Ys, Yw, Yh = self.loop.Y
        YsT, YwT, YhT = (np.ascontiguousarray(M.T) for M in (Ys, Yw, Yh))
        self.Y = (YsT, YwT, YhT)
        # the sensors' read-out of the elements' forces (accelerometers feel a stop)
        Yq = self.loop.Yq
        self.Yq = np.ascontiguousarray(Yq) if Yq is not None and np.any(Yq) else None

    def _noise(self) -> None:
        self.noise = self.bias.copy()
        if np.any(self.std > 0):
            self.noise += self.std * self.rng.standard_normal(len(self.std))

    def _element_forces(self, X: np.ndarray, W: np.ndarray) -> np.ndarray:
        """The plant elements' residual forces ``[p_t; p_s]`` (rows, 2m) at states ``X``
        on road rows ``W`` (the engine's ``plant_residual``, every wheel's whole correction)."""
        el = self.el
        p = np.zeros((X.shape[0], 2 * self.m))
        K.plant_residual_rows(X, W, el.PE, el.TT, el.nb, p, np.zeros((0, 2 * self.m)),
                              np.zeros((X.shape[0], 0)))  # fmt: skip
        return p

    def applied(self) -> np.ndarray:
        """The actuator forces acting now (N): the hydraulic states, or the held force."""
        if self.valve:
            nx = self.loop.n_x
            return self.s[nx : nx + self.m]
        return self.hv

    def observe(self) -> None:
        y = np.zeros(len(self.std))
        w = self.W[self.k]
        K.measure(self.s, w, self.hv, *self.Y, np.zeros_like(y), np.zeros_like(y),
                  np.zeros_like(y), y)  # fmt: skip
        if self.Yq is not None:  # sensors that feel a stop's or a lifted tyre's force
            y += self.Yq @ self._element_forces(self.s[None], w[None])[0]
        y += self.noise
        rows = np.minimum(self.k + self.spec.preview_steps, len(self.W) - 1)
        prev = self.W[rows].T.reshape(-1)  # corner by corner, as RoadPreview orders them
        self.obs[:] = np.concatenate([y, prev]).astype(np.float32)
        if self.inv_scale is not None:
            self.obs *= self.inv_scale

    def step(self, action: np.ndarray) -> float:
        spec = self.spec
        a = np.clip(np.asarray(action, dtype=float).reshape(self.m), -1.0, 1.0)
        limit = spec.force_limit
        if limit is None:
            raise InvariantError("EnvSpec.__post_init__ fills it in")
        self.hv_old = old = self.hv
        self.prev = self.hv / limit
        self.hv = a * limit
        n_sub, k0 = spec.n_sub, self.k
        d_steps = spec.delay_steps
        final = k0 + n_sub >= spec.n_steps
        W = np.ascontiguousarray(self.W[k0 : k0 + n_sub + 1])
        Wd = np.zeros((0, self.m)) if self.Wd is None else self.Wd[k0 : k0 + n_sub + 1]
        road = K.Road(W, np.ascontiguousarray(Wd))
        out = np.empty((n_sub + 1, self.loop.n_states))
        out[0] = self.s
        counters = np.zeros(3, dtype=np.int64)
        n_u = self.m if self.valve else 0  # the valve commands; none without hydraulics
        outs = K.Outputs(1, out, np.empty(n_sub + 1), np.empty((n_sub + 1, n_u)), counters)
        k = 0
        # the first d_steps still under the previous action (the actuation delay)
        for stop, held in ((d_steps, old), (n_sub, self.hv)):
            while k < stop:
                k = K.run_force_loop(
                    self.s, self.th, k, stop, n_sub, k0 * spec.h, self.step_rec, road,
                    self.law, self.el, outs, held,
                )  # fmt: skip
                if k >= stop:
                    break
                if self.el.miss[0]:  # a wheel left the road: form its flight pattern
                    form_missing_pattern(self.car, self.loop, spec.h, self.el)
                else:  # theta_hat drifted: re-linearise and go on
                    self._form(float(self.th[0]))
        rows = n_sub + (1 if final else 0)
        if self.valve:
            nx = self.loop.n_x
            F = out[:, nx : nx + self.m]
        else:  # the held force; at the episode's end the one of the last step
            F = np.empty((n_sub + 1, self.m))
            F[: min(d_steps, n_sub)] = old
            F[min(d_steps, n_sub) :] = self.hv
            F[n_sub] = old if d_steps >= n_sub else self.hv
        a_el = np.zeros(n_sub + 1)
        if self.loop.n_p:
            a_el = self._element_forces(out, W) @ self.acc_q
        _terms_from_rows(out, np.ascontiguousarray(F), W, rows, a_el, self.rows, self.Z,
                         self.terms)  # fmt: skip
        self.aw2_sum += self.terms[EK.T_AW2] * rows
        self.samples += rows
        self.k = k0 + n_sub
        self._noise()
        self.observe()
        t = self.terms
        t[EK.T_RATE] = np.mean((a - self.prev) ** 2)
        return float(EK.reward(t, self.weights))

    def status(self) -> tuple[bool, bool]:
        finite = self.terms[EK.T_FINITE] > 0.5 and np.all(np.isfinite(self.s))
        over = self.spec.terminate_on_travel and self.terms[EK.T_TRAVEL_MAX] > 1.0
        diverged = False
        if self.hyd is not None:
            f_max = DIVERGENCE_FACTOR * self.hyd.params.Ps * self.hyd.params.A
            diverged = bool(np.max(np.abs(self.applied())) > f_max)
        terminated = (not finite) or bool(over) or diverged
        truncated = (not terminated) and self.k >= self.spec.n_steps
        return terminated, truncated

    def info_terms(self) -> dict[str, float]:
        t = self.terms
        info = {
            "aw2": float(t[EK.T_AW2]), "travel2": float(t[EK.T_TRAVEL2]),
            "tyre2": float(t[EK.T_TYRE2]), "power": float(t[EK.T_POWER]),
            "action_rate2": float(t[EK.T_RATE]),
            "travel_max": float(t[EK.T_TRAVEL_MAX]), "lift_off": bool(t[EK.T_LIFT] > 0.5),
            "t": float(self.k * self.spec.h),
        }  # fmt: skip
        if self.valve:
            info["theta_hat"] = float(self.th[0])
        return info

    def episode_a_w(self) -> float:
        return float(np.sqrt(self.aw2_sum / max(self.samples, 1)))
