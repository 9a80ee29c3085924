"""Cars stepped by the engine's own kernel (``simulation._kernel.run_force_loop``): those
whose electrohydraulic actuators track the agent's force through the paper's force loop
(ARC or backstepping), and those whose plant has elements the linear batch does not model
(unilateral tyres, bump and rebound stops; ``simulation._plant_elements``), with ideal
actuators or a force loop.

:class:`EngineBatch` is N such cars behind the interface of the ideal linear cars' batch
(``envs._batch.Batch``), so the single environment (N = 1) and the vector environment drive
them alike, step for step. One compiled call (``envs._engine_kernel.step_engine_cars``)
advances every car, in parallel; a car it cannot finish -- its theta_hat drifted by
``RELIN_TOL`` and its loop must be re-formed about the new estimate, or a wheel left the
road in a flight pattern whose matrices are not formed yet (matrix exponentials, in scipy;
formed once per loop and shared by its cars) -- is taken on here from the step where it
stopped, as ``simulate`` does, by the same compiled ``advance_car`` and ``finish_car``."""

from __future__ import annotations

from typing import Any

import numpy as np

from ridelab.actuators import ElectroHydraulic, build_actuator
from ridelab.config import Config
from ridelab.controllers import ARC, Backstepping
from ridelab.controllers._linear_loop import valve_law_cancels
from ridelab.envs import _engine_kernel as EG
from ridelab.envs import _kernel as EK
from ridelab.envs._batch import EnvSpec, EpisodeCost, _Policy, episode_road
from ridelab.errors import InvariantError, SimulationError
from ridelab.sensors import sensor_set
from ridelab.simulation import _kernel as K
from ridelab.simulation._api import INEXACT_VALVE_SUBSTEPS
from ridelab.simulation._engine import DIVERGENCE_FACTOR, law_record
from ridelab.simulation._linear import closed_loop, discretise
from ridelab.simulation._plant_elements import (
    ELEMENT_SUBSTEPS,
    SWITCH_SUBSTEPS,
    _element_args,
    form_missing_pattern,
)
from ridelab.vehicles import build_vehicle, plant_elements

__all__ = ["EngineBatch"]

_VALVE_KEYS = ("actuator.A", "actuator.Ps", "actuator.mu", "actuator.alpha",
               "actuator.spool_tau", "actuator.xv_max", "theta1", "kv")  # fmt: skip
"""Config keys (and the studies' derived ``theta1``, ``kv``) that change what
``valve_law_cancels`` compares: a plant drawn with one has another valve than the design's."""


class EngineBatch:
    """``n`` cars the engine's kernel steps (see the module docstring), scored with the
    reward's effective ``weights`` (``envs._make.effective_weights``); ``serial``: the
    one-car kernel (no threads). A force loop (``actuation="arc" | "backstepping"``) is
    designed on the env's config; each car's plant is its episode's (domain-randomised)
    config, so randomised actuator keys are plant errors the loop must survive. The
    interface is ``envs._batch.Batch``'s: ``obs`` (n, n_obs), ``reset_car``,
    ``observe_all``, ``step``, ``status``, ``info_terms``, ``info_arrays``,
    ``episode_a_w``, ``replay_record``, ``frame_state``."""

    def __init__(self, spec: EnvSpec, n: int, weights: np.ndarray, *, serial: bool = False) -> None:
        from ridelab.metrics._iso2631 import weighting_sos

        self.spec = spec
        self.n = n
        car = build_vehicle(spec.config)
        self.m = m = car.n_corners
        self.policy = _Policy(spec.control_rate, spec.sensors, m, noise=spec.noise,
                              name="agent")  # fmt: skip
        self.controller: ARC | Backstepping | None = None
        self.valve = spec.actuation != "force"
        if self.valve:
            cls = ARC if spec.actuation == "arc" else Backstepping
            actuator = build_actuator(spec.config)
            if actuator.is_ideal:
                raise SimulationError(
                    f"actuation {spec.actuation!r} needs actuator.kind = electrohydraulic"
                )
            if not isinstance(actuator, ElectroHydraulic):
                raise InvariantError("the only non-ideal actuator")
            self.controller = cls(car, actuator, spec.config.controller, self.policy, None)
        sens = sensor_set(car, spec.sensors)
        self.std, self.bias, _ = spec.noise.resolve(sens.names)
        self.noisy = bool(np.any(self.std > 0))
        p = sens.size
        self.n_obs = p + m * spec.preview
        # the shapes of every car's loop, from the spec's car (randomisation keeps them)
        hyd0 = build_actuator(spec.config)
        probe = self._loop(car, hyd0, self._theta0())
        self.q = self._substeps(hyd0)
        self.h_in = spec.h / self.q
        d = discretise(probe, self.h_in)
        law = law_record(probe) if self.valve else K.no_law()
        ns = probe.n_states
        n_phys = spec.n_steps + int(spec.preview_steps[-1] if spec.preview else 0)
        n_nodes = n_phys * self.q + 1  # the road at every integration step's node
        self.n_nodes = n_nodes
        hermite = episode_road(spec, car, 1.0, spec.road_class, 0).velocity(np.zeros(1))
        n_u = m if self.valve else 0
        z = np.zeros
        self.cars = EG.EngCars(
            S=z((n, ns)), TH=z((n, 1)), K=z(n, dtype=np.int64), W=z((n, n_nodes, m)),
            Wd=z((n, n_nodes if hermite is not None else 0, m)), hv=z((n, m)),
            hv_old=z((n, m)), prev=z((n, m)), rate=z(n),
            Z=z((n, weighting_sos("Wk", spec.physics_rate).shape[0], 2)),
            terms=z((n, EK.N_TERMS)), aw2_sum=z(n), samples=z(n, dtype=np.int64),
            noise=z((n, p)), obs=z((n, self.n_obs), dtype=np.float32),
            out=z((n, spec.n_sub + 1, ns)), out_th=z((n, spec.n_sub + 1)),
            out_u=z((n, spec.n_sub + 1, n_u)), counters=z((n, 3), dtype=np.int64),
            stop=np.full(n, -1, dtype=np.int64), stage=z(n, dtype=np.int64),
        )  # fmt: skip
        self.obs, self.terms = self.cars.obs, self.cars.terms
        # residual channels: the valves', then the plant elements' (2m) where a car may
        # have them; a car without has zero rows there (its residual is zero: exact)
        na = d.Gn1T.shape[0]
        if not probe.n_p and spec.draws_elements:
            na += 2 * m
        # the flight patterns (2^m with unilateral tyres: a wheel each) at three step levels;
        # one, unused, on a linear car (its n_pe = 0 rows of elements: the step's matrices)
        flies = spec.config.vehicle.tyre == "unilateral" or "vehicle.tyre" in spec.randomize
        table = plant_elements(car).table
        n_pat = 2**m if flies else 1
        lv = (n, 3, n_pat)
        self.mats = EG.EngMats(
            h=self.h_in, PhiT=z((n, *d.PhiT.shape)), GT=z((n, *d.GT.shape)),
            Gn1T=z((n, na, ns)), Gn2T=z((n, na, ns)), GhT=z((n, *d.GhT.shape)),
            KT=z((n, *law.KT.shape)), KET=z((n, *law.KET.shape)), prm=z((n, len(law.prm))),
            YsT=z((n, ns, p)), YwT=z((n, m, p)), YhT=z((n, m, p)), YqT=z((n, 2 * m, p)),
            f_max=np.full(n, np.inf), PE=z((n, *table.shape)), n_pe=z(n, dtype=np.int64),
            TT=z((n, m, car.n_dof)), PhiA=z((*lv, ns, ns)), GA=z((*lv, *d.GT.shape)),
            Gn1A=z((*lv, na, ns)), Gn2A=z((*lv, na, ns)),
            GhA=z((*lv, *d.GhT.shape)), have=z(lv, dtype=np.int64),
            miss=z((n, 1), dtype=np.int64), acc_q=z((n, 2 * m)),
        )  # fmt: skip
        self.law = EG.EngLaw(law.m, law.n_read, law.n_road, law.f_off, law.v_off,
                             law.relin_tol, car.n_body, na - 2 * m, ELEMENT_SUBSTEPS,
                             SWITCH_SUBSTEPS)  # fmt: skip
        sos = np.ascontiguousarray(weighting_sos("Wk", spec.physics_rate))
        z_acc = sensor_set(car, ["z_acc"])
        n_acc = z_acc.Cx.shape[1] + 2 * m
        self.rows = EK.TermRows(z((n, n_acc)), z((n, m, car.n_dof)), z((n, m)), z((n, m)),
                                z(n), z(n), sos)  # fmt: skip
        if spec.force_limit is None:
            raise InvariantError("EnvSpec.__post_init__ fills it in")
        inv = 1.0 / spec.observation_scales() if spec.normalize else np.zeros(0)
        self.ctl = EG.EngCtl(
            spec.n_sub, spec.n_steps, spec.delay_steps, self.q, float(spec.force_limit),
            weights, bool(spec.terminate_on_travel), spec.preview_steps,
            inv.astype(np.float32), self.valve,
        )  # fmt: skip
        self.rewards = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.outcome = EK.Outcome(self.rewards, self.terminated, self.truncated)
        self.kernel = EG.step_engine_car if serial else EG.step_engine_cars
        self._entry: Any = None
        self.cost = EpisodeCost(spec, n)
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.roads: list[Any] = [None] * n
        self.configs: list[Config] = [spec.config] * n
        self.plants: list[Any] = [None] * n  # (car, hydraulics or None) of each episode
        self.loops: list[Any] = [None] * n  # each car's closed loop now
        self.elements: list[K.Elements | None] = [None] * n  # the loop's shared patterns

    # -- the loops -----------------------------------------------------------------------
    def _substeps(self, hyd: Any) -> int:
        """Integration steps per physics step: as ``simulate`` takes them, 1 where the force
        loop's valve inversion is exact on the plant, else ``INEXACT_VALVE_SUBSTEPS`` (the
        valve's load dependence is then integrated explicitly: 1.5e-3 of peak at 1 ms) --
        for every car where the randomisation may draw another valve than the design's."""
        if self.controller is None:
            return 1
        if not valve_law_cancels(hyd, self.controller):
            return INEXACT_VALVE_SUBSTEPS
        drawn = [k for k in self.spec.randomize if k in _VALVE_KEYS]
        return INEXACT_VALVE_SUBSTEPS if drawn else 1

    def _theta0(self) -> float:
        return float(self.controller.gains.theta0) if self.controller is not None else 1.0

    def _loop(self, car: Any, hyd: Any, theta: float) -> Any:
        if self.controller is not None:
            return closed_loop(car, hyd, self.controller, theta)
        return closed_loop(car, None, self.policy, 0.0)  # the held force is the input

    def _form(self, c: int, theta: float) -> None:
        """Car ``c``'s loop about ``theta`` (theta_hat), its matrices into the batch's."""
        car, hyd = self.plants[c]
        h = self.h_in
        loop = self._loop(car, hyd, theta)
        d = discretise(loop, h)
        M = self.mats
        na = d.Gn1T.shape[0]
        M.PhiT[c], M.GT[c], M.GhT[c] = d.PhiT, d.GT, d.GhT
        M.Gn1T[c], M.Gn2T[c] = 0.0, 0.0
        M.Gn1T[c, :na], M.Gn2T[c, :na] = d.Gn1T, d.Gn2T
        law = law_record(loop) if self.valve else K.no_law()
        M.KT[c], M.KET[c], M.prm[c] = law.KT, law.KET, law.prm
        if loop.Y is None:
            raise InvariantError("the agent is a sampled law: Y is its read-out")
        Ys, Yw, Yh = loop.Y
        M.YsT[c], M.YwT[c], M.YhT[c] = Ys.T, Yw.T, Yh.T
        self.loops[c] = loop
        Yq = loop.Yq
        M.YqT[c] = 0.0 if Yq is None else Yq.T
        M.have[c], M.miss[c] = 0, 0
        M.n_pe[c] = self.m if loop.n_p else 0
        shared = _element_args(car, loop, h) if loop.n_p else None  # memoised per loop
        self.elements[c] = shared
        if shared is not None:
            M.PE[c], M.TT[c] = plant_elements(car).table, car.T
            for P in np.flatnonzero(shared.have[0]):
                self._copy_pattern(c, shared, int(P))

    def _copy_pattern(self, c: int, shared: K.Elements, P: int) -> None:
        """Flight pattern ``P`` of car ``c``'s loop, from the loop's shared tables (formed
        once for all the runs and cars of that loop) into the car's."""
        M = self.mats
        na = shared.Gn1A.shape[2]
        M.PhiA[c, :, P], M.GA[c, :, P], M.GhA[c, :, P] = (shared.PhiA[:, P], shared.GA[:, P],
                                                          shared.GhA[:, P])  # fmt: skip
        M.Gn1A[c, :, P], M.Gn2A[c, :, P] = 0.0, 0.0
        M.Gn1A[c, :, P, :na], M.Gn2A[c, :, P, :na] = shared.Gn1A[:, P], shared.Gn2A[:, P]
        M.have[c, :, P] = 1  # after the matrices

    # -- episodes ------------------------------------------------------------------------
    def reset_car(self, c: int, rng: np.random.Generator) -> None:
        """Draw car ``c``'s episode (its config and road) and start it at rest."""
        spec, cars = self.spec, self.cars
        self.rngs[c] = rng
        cfg, road_class, road_seed = spec.draw(rng)
        car = build_vehicle(cfg)
        hyd = None
        if self.valve:
            hyd = build_actuator(cfg)
            if not isinstance(hyd, ElectroHydraulic):
                raise InvariantError("the force loop's plant needs hydraulics")
            self.mats.f_max[c] = DIVERGENCE_FACTOR * hyd.params.Ps * hyd.params.A
        self.configs[c], self.plants[c] = cfg, (car, hyd)
        t_nodes = np.arange(self.n_nodes) * self.h_in
        road = episode_road(spec, car, float(t_nodes[-1]), road_class, road_seed)
        self.roads[c] = road
        cars.W[c] = road.displacement(t_nodes)
        if cars.Wd.shape[1]:  # a closed-form slope: cubic Hermite, as simulate
            cars.Wd[c] = road.velocity(t_nodes)
        cars.TH[c, 0] = self._theta0()
        self._form(c, cars.TH[c, 0])
        loop = self.loops[c]
        cars.S[c] = 0.0
        if loop.n_l:  # lagged sensors start settled on their initial signal
            sens = sensor_set(car, spec.sensors)
            _, _, tau = spec.noise.resolve(sens.names)
            y0 = sens.measure(np.zeros(car.n_states), np.zeros(self.m), cars.W[c, 0])
            cars.S[c, loop.n_read : loop.n_read + loop.n_l] = y0[tau > 0]
        cars.K[c] = 0
        cars.hv[c] = cars.hv_old[c] = cars.prev[c] = 0.0
        cars.Z[c] = 0.0
        cars.aw2_sum[c], cars.samples[c] = 0.0, 0
        z_acc = sensor_set(car, ["z_acc"])
        R = self.rows
        R.acc_row[c] = np.concatenate([z_acc.Cx[0], z_acc.DF[0], z_acc.Dw[0]])
        R.T[c], R.tyre[c] = car.T, np.asarray(car.params.k_t, dtype=float)
        R.W0[c], R.y_max[c] = car.static_wheel_loads(), float(car.params.y_max)
        R.unilateral[c] = 1.0 if cfg.vehicle.tyre == "unilateral" else 0.0
        self.mats.acc_q[c] = z_acc.Dq[0]
        self._draw_noise(c)
        self.cost.reset(c)

    def _draw_noise(self, c: int) -> None:
        """Car ``c``'s measurement noise of the next observation (one draw per period)."""
        self.cars.noise[c] = self.bias
        if self.noisy:
            rng = self.rngs[c]
            if rng is None:
                raise InvariantError("a car is reset before it is observed")
            self.cars.noise[c] += self.std * rng.standard_normal(len(self.std))

    def observe_all(self, active: np.ndarray) -> None:
        for c in map(int, np.flatnonzero(active)):
            EG.observe_car(c, self.cars, self.mats, self.law, self.ctl)

    def step(self, actions: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Apply ``actions`` (n, m) to the active cars for one control period; the rewards
        (n,), 0 where inactive (as are their terminated and truncated flags)."""
        a = np.ascontiguousarray(actions, dtype=np.float64).reshape(self.n, self.m)
        on = np.ascontiguousarray(active, dtype=np.bool_).reshape(self.n)
        if self.noisy:  # the measurement at the end of this period (else the bias, as set)
            for c in map(int, np.flatnonzero(on)):
                self._draw_noise(c)
        args = (self.cars, self.mats, self.law, self.rows, self.ctl, on, a, self.outcome)
        if self._entry is None:  # the records fixed, a and on of one type: bind once
            self._entry = K.entry_point(self.kernel, args)
        self._entry(*args)
        for c in map(int, np.flatnonzero(self.cars.stop >= 0)):
            self._finish(c)  # a re-linearisation or a flight pattern to form first
        self.cost.settle(self.rewards, self.terminated, on)
        return self.rewards

    def _finish(self, c: int) -> None:
        """Car ``c``'s period from where the kernel left it: form the flight pattern a wheel
        needs, or re-form its loop about the drifted theta_hat, go on, and score it."""
        cars, M = self.cars, self.mats
        k, stage = int(cars.stop[c]), int(cars.stage[c])
        while True:
            if M.miss[c, 0]:  # a wheel left the road in a pattern not formed yet
                P = int(M.miss[c, 0]) - 1
                shared = self.elements[c]
                if shared is None:
                    raise InvariantError("only a car with elements flies")
                if not shared.have[0, P]:
                    shared.miss[0] = P + 1
                    car, _ = self.plants[c]
                    form_missing_pattern(car, self.loops[c], self.h_in, shared)
                self._copy_pattern(c, shared, P)
                M.miss[c, 0] = 0
            else:  # theta_hat drifted: re-linearise about it
                self._form(c, float(cars.TH[c, 0]))
            k = EG.advance_car(c, cars, M, self.law, self.ctl, k, stage)
            if k < 0:
                break
            stage = int(cars.stage[c])
        EG.finish_car(c, cars, M, self.law, self.rows, self.ctl, self.outcome)

    def status(self) -> tuple[np.ndarray, np.ndarray]:
        """(terminated, truncated) (n,) of the last :meth:`step`."""
        return self.terminated, self.truncated

    def info_terms(self, c: int) -> dict[str, float]:
        t = self.terms[c]
        info = {
            "aw2": float(t[EK.T_AW2]), "travel2": float(t[EK.T_TRAVEL2]),
            "tyre2": float(t[EK.T_TYRE2]), "power": float(t[EK.T_POWER]),
            "action_rate2": float(t[EK.T_RATE]),
            "travel_max": float(t[EK.T_TRAVEL_MAX]), "lift_off": bool(t[EK.T_LIFT] > 0.5),
            "t": float(self.cars.K[c] * self.spec.h),
        }  # fmt: skip
        if self.valve:
            info["theta_hat"] = float(self.cars.TH[c, 0])
        return info

    def info_arrays(self) -> dict[str, np.ndarray]:
        """:meth:`info_terms` of every car at once: one array (n,) per key."""
        t = self.terms
        info = {
            "aw2": t[:, EK.T_AW2].copy(), "travel2": t[:, EK.T_TRAVEL2].copy(),
            "tyre2": t[:, EK.T_TYRE2].copy(), "power": t[:, EK.T_POWER].copy(),
            "action_rate2": t[:, EK.T_RATE].copy(), "travel_max": t[:, EK.T_TRAVEL_MAX].copy(),
            "lift_off": t[:, EK.T_LIFT] > 0.5, "t": self.cars.K * self.spec.h,
        }  # fmt: skip
        if self.valve:
            info["theta_hat"] = self.cars.TH[:, 0].copy()
        return info

    def episode_a_w(self, c: int) -> float:
        """ISO 2631-1 a_w at the CG over the episode so far (m/s^2)."""
        cars = self.cars
        return float(np.sqrt(cars.aw2_sum[c] / max(int(cars.samples[c]), 1)))

    def replay_record(self, c: int) -> tuple[np.ndarray, np.ndarray]:
        """(car ``c``'s loop state, its car's first; the force it holds, or with a force
        loop the command it tracks, over this period (N)), as
        :meth:`ridelab.envs._batch.Batch.replay_record`."""
        return self.cars.S[c].copy(), self.cars.hv[c].copy()

    def replay_controller(self, held_law: Any) -> Any:
        """The env's force loop (its class and gains, designed on the env's config) tracking
        ``held_law``, for ``simulate`` to replay an episode with; ``held_law`` itself with
        ideal actuators."""
        cfg = self.spec.config
        if not self.valve:
            return held_law
        cls = ARC if self.spec.actuation == "arc" else Backstepping
        actuator = build_actuator(cfg)
        if not isinstance(actuator, ElectroHydraulic):
            raise InvariantError("a force-loop env's config has hydraulics (checked at init)")
        return cls(build_vehicle(cfg), actuator, cfg.controller, held_law, None)

    def frame_state(self, c: int) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
        """(car, positions q, road under the wheels, actuator force / limit) of car ``c``."""
        cars = self.cars
        car, _ = self.plants[c]
        k = min(int(cars.K[c]) * self.q, self.n_nodes - 1)
        if self.valve:
            nx = self.law.f_off
            force = cars.S[c, nx : nx + self.m]
        else:
            force = cars.hv[c]
        return car, cars.S[c, : car.n_dof].copy(), cars.W[c, k].copy(), force / self.ctl.limit
