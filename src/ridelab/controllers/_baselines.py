"""Classical baselines, each a :class:`~ridelab.controllers.LinearController`.

``skyhook``, ``groundhook`` and ``hybrid`` are static dampers on absolute velocities,
``lqr`` a static full-state feedback and ``lqg`` a dynamic output feedback (LQR plus a
steady-state Kalman filter) on realistic sensors only. All are *active* (ideal force)
versions: the controller output is the actuator force ``F`` (N) itself, applied by an ideal
actuator, with no passivity constraint. Parameters come from the config sections
``[skyhook] [groundhook] [hybrid] [lqr] [lqg]`` (:mod:`ridelab.config._schema`), and every
law works on the full, half and quarter car (the sensor names scale with the number of
corners m).

Sign conventions (:class:`~ridelab.vehicles.Vehicle`): ``F_i > 0`` pushes the body up and
the wheel down at corner i, so it enters the body's equations with ``+L_i^T F_i`` and the
wheel's with ``-F_i``; ``zc_i = L_i q_body`` is the body displacement above corner i and
``y_i`` the wheel displacement (both up).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg

from ridelab.config import Config
from ridelab.config._schema import LQGParams, LQRParams
from ridelab.controllers._linear_law import LinearController
from ridelab.errors import ConfigError
from ridelab.sensors import sensor_set
from ridelab.vehicles import Vehicle, build_vehicle

__all__ = [
    "ISO8608_N0",
    "groundhook",
    "hybrid",
    "kalman_gain",
    "lqg",
    "lqg_controller",
    "lqg_sensors",
    "lqr",
    "lqr_controller",
    "lqr_cost",
    "lqr_gain",
    "road_intensity",
    "skyhook",
]

ISO8608_N0 = 0.1
"""Reference spatial frequency of ISO 8608 (cycles/m)."""


def _names(prefix: str, m: int, suffix: str = "") -> list[str]:
    return [f"{prefix}{i + 1}{suffix}" for i in range(m)]


def _static(D: np.ndarray, sensors: list[str], name: str) -> LinearController:
    m, p = D.shape
    return LinearController(np.zeros((0, 0)), np.zeros((0, p)), np.zeros((m, 0)), D, sensors,
                            name=name)  # fmt: skip


def _damper_law(vehicle: Vehicle, c_sky: float, c_ground: float, name: str) -> LinearController:
    """``u_i = -c_sky zc_i' + c_ground y_i'`` on ``zc1_dot..zcm_dot, y1_dot..ym_dot``."""
    m = vehicle.n_corners
    eye = np.eye(m)
    D = np.hstack([-c_sky * eye, c_ground * eye])
    return _static(D, [*_names("zc", m, "_dot"), *_names("y", m, "_dot")], name)


# -- skyhook / groundhook / hybrid ------------------------------------------------------
def skyhook(config: Config, *, design: Any = None, use_cache: bool = True) -> LinearController:
    """Active skyhook damper ``u_i = -c_sky zc_i'`` at each corner (``[skyhook] c_sky``).

    Karnopp, Crosby & Harwood (1974), "Vibration control using semi-active force
    generators", ASME J. Eng. Ind. 96(2): a damper between the body and an inertial
    reference ("the sky"). Here the ideal-force (active) version, without the semi-active
    clipping. ``zc_i' = L_i q_body'`` is the absolute vertical velocity of the body above
    corner i: sensors ``zc1_dot..zcm_dot``, which are *privileged* (an absolute velocity
    needs an inertial reference; on a car it comes from integrating the corner
    accelerometers, whose drift a real implementation high-passes away).

    Sign: the body at corner i moving up (``zc_i' > 0``) gets ``F_i < 0``, a force down,
    i.e. a damper ``c_sky`` to the sky; the wheel gets the opposite reaction.
    """
    vehicle = build_vehicle(config)
    m = vehicle.n_corners
    return _static(-config.skyhook.c_sky * np.eye(m), _names("zc", m, "_dot"), "skyhook")


def groundhook(config: Config, *, design: Any = None, use_cache: bool = True) -> LinearController:
    """Active groundhook damper ``u_i = +c_ground y_i'`` at each corner (``[groundhook]``).

    Valasek, Novak, Sika & Vaculin (1997), "Extended ground-hook - new concept of
    semi-active control of truck's suspension", Vehicle System Dynamics 27(5-6): a damper
    between each wheel and the ground, for road holding (tyre load). Active version;
    sensors ``y1_dot..ym_dot``, the wheels' absolute velocities (*privileged*; in practice
    from wheel-hub accelerometers).

    Sign: the wheel's equation is ``m_u,i y_i'' = ... - F_i`` (a positive force pushes the
    wheel down), so ``F_i = +c_ground y_i'`` gives ``m_u,i y_i'' = ... - c_ground y_i'``: a
    damper from the wheel to the ground, dissipating ``c_ground y_i'^2 >= 0``. The body gets
    the reaction ``+L_i^T F_i``.
    """
    vehicle = build_vehicle(config)
    m = vehicle.n_corners
    return _static(config.groundhook.c_ground * np.eye(m), _names("y", m, "_dot"), "groundhook")


def hybrid(config: Config, *, design: Any = None, use_cache: bool = True) -> LinearController:
    """Hybrid ``u_i = alpha (-c_sky zc_i') + (1 - alpha) (c_ground y_i')`` (``[hybrid]``).

    Ahmadian & Pare (2000), "A quarter-car experimental analysis of alternative semiactive
    control methods", J. Intell. Mater. Syst. Struct. 11(8); Goncalves & Ahmadian (2003),
    "A hybrid control policy for semi-active vehicle suspensions", Shock and Vibration
    10(1): a blend of skyhook (comfort, ``alpha = 1``) and groundhook (road holding,
    ``alpha = 0``). Active version; sensors ``zc1_dot..zcm_dot, y1_dot..ym_dot``
    (privileged absolute velocities, see :func:`skyhook` and :func:`groundhook`).
    """
    p = config.hybrid
    vehicle = build_vehicle(config)
    return _damper_law(vehicle, p.alpha * p.c_sky, (1.0 - p.alpha) * p.c_ground, "hybrid")


# -- LQR ----------------------------------------------------------------------------------
def tyre_load_rows(vehicle: Vehicle) -> np.ndarray:
    """``(m, 2n)``: ``k_t,i y_i / W_i``, the dynamic tyre load over the lever-rule wheel load
    at each corner (the road taken as 0; on the deviation from static equilibrium, as the
    preview and MPC laws use it, exactly the dynamic load)."""
    nb, m = vehicle.n_body, vehicle.n_corners
    rows = np.zeros((m, vehicle.n_states))
    rows[:, nb : nb + m] = np.diag(
        np.asarray(vehicle.params.k_t) / vehicle.lever_rule_wheel_loads()
    )
    return rows


def lqr_cost(vehicle: Vehicle, params: LQRParams) -> tuple[np.ndarray, np.ndarray]:
    """``(Cz, Dz)`` of the LQR performance output ``z = Cz x + Dz F``.

    ``z = [sqrt(q_comfort) a_body; sqrt(q_travel) s / y_max; sqrt(q_tyre) k_t y / W_stat;
    sqrt(r_force) F]`` with ``a_body`` the body accelerations ``z'', theta'', phi''``
    (rows of ``Ap``, ``Bp``: they depend on the force, hence the cross term ``N``), ``s``
    the suspension deflections, ``k_t y_i / W_stat,i`` the dynamic tyre load relative to
    the lever-rule wheel load (``Vehicle.lever_rule_wheel_loads``: a fixed scale; the road
    taken as 0 in the design) and ``F`` the forces (N).
    """
    n, nb, m, ns = vehicle.n_dof, vehicle.n_body, vehicle.n_corners, vehicle.n_states
    y_max = vehicle.params.y_max
    tyre = tyre_load_rows(vehicle)
    Cz = np.vstack(
        [
            math.sqrt(params.q_comfort) * vehicle.Ap[n : n + nb],
            math.sqrt(params.q_travel) * vehicle.C2 / y_max,
            math.sqrt(params.q_tyre) * tyre,
            np.zeros((m, ns)),
        ]
    )
    Dz = np.vstack(
        [
            math.sqrt(params.q_comfort) * vehicle.Bp[n : n + nb],
            np.zeros((2 * m, m)),
            math.sqrt(params.r_force) * np.eye(m),
        ]
    )
    return Cz, Dz


def lqr_gain(
    vehicle: Vehicle, params: LQRParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The LQR gain of ``vehicle`` for the weights ``params``: ``(K, X, Q, R, N)``.

    Minimises ``integral of (x'Qx + 2 x'N F + F'R F) dt`` with ``Q = Cz'Cz``, ``R = Dz'Dz``,
    ``N = Cz'Dz`` (:func:`lqr_cost`) for ``x' = Ap x + Bp F`` (the standard regulator: the
    road is 0 in the design). ``X`` is the stabilising solution of the Riccati equation
    ``Ap'X + X Ap - (X Bp + N) R^-1 (Bp'X + N') + Q = 0`` (``scipy.linalg.
    solve_continuous_are``) and ``K = R^-1 (Bp'X + N')``; the law is ``F = -K x``.

    Raises
    ------
    ConfigError
        If the Riccati equation has no stabilising solution for these weights.
    """
    Cz, Dz = lqr_cost(vehicle, params)
    Q, R, N = Cz.T @ Cz, Dz.T @ Dz, Cz.T @ Dz
    A, B = vehicle.Ap, vehicle.Bp
    try:
        X = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(
            f"lqr: the control Riccati equation failed ({exc}); check [lqr]"
        ) from None
    K = np.linalg.solve(R, B.T @ X + N.T)
    if not np.all(np.isfinite(K)) or np.max(np.linalg.eigvals(A - B @ K).real) >= 0:
        raise ConfigError("lqr: the Riccati solution does not stabilise the car; check [lqr]")
    return K, X, Q, R, N


def lqr_controller(vehicle: Vehicle, params: LQRParams, name: str = "lqr") -> LinearController:
    """The static full-state feedback ``F = -K x`` of :func:`lqr_gain` on sensor ``"x"``."""
    K = lqr_gain(vehicle, params)[0]
    return _static(-K, ["x"], name)


def lqr(config: Config, *, design: Any = None, use_cache: bool = True) -> LinearController:
    """Full-state LQR ``F = -K x`` with the weights of ``[lqr]`` (see :func:`lqr_gain`).

    Kalman (1960), "Contributions to the theory of optimal control", Bol. Soc. Mat.
    Mexicana 5; for suspensions Hrovat (1997), "Survey of advanced suspension developments
    and related optimal control applications", Automatica 33(10), whose cost (body
    acceleration, suspension travel, tyre load, force) this is. The sensor is the full
    state ``"x"``, which is *privileged* (absolute positions and velocities of body and
    wheels): a full-information benchmark; :func:`lqg` is its realistic counterpart.
    """
    return lqr_controller(build_vehicle(config), config.lqr)


# -- LQG ----------------------------------------------------------------------------------
def lqg_sensors(m: int) -> list[str]:
    """The realistic sensors of ``lqg``: ``s1..sm, zc1_acc..zcm_acc, f1..fm``."""
    return [*_names("s", m), *_names("zc", m, "_acc"), *_names("f", m)]


def road_intensity(vehicle: Vehicle, params: LQGParams) -> float:
    """Intensity ``W`` (m^2/s) of the white road velocity at each wheel,
    ``E[v(t) v(t')] = W delta(t - t')``, of an ISO 8608 road ``Gd(n) = G0 (n/n0)^-2`` at
    speed V: the one-sided velocity PSD is ``4 pi^2 n0^2 G0 V``, so ``W = 2 pi^2 n0^2 G0 V``."""
    return 2.0 * math.pi**2 * ISO8608_N0**2 * params.road_G0 * vehicle.params.V


def kalman_gain(
    vehicle: Vehicle, params: LQGParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The steady-state Kalman filter of ``lqg``: ``(L, P, G, W, V)``.

    Model. The road is integrated white noise, ``w' = v`` with ``v`` white of intensity
    ``W`` (:func:`road_intensity`) at each wheel (the wheels taken as independent).
    Rather than augmenting the state with ``w`` (a constant road height is unobservable
    from deflections and accelerations, so the augmented model is not detectable), the
    filter estimates the car's deviation from its static equilibrium on the current road,
    ``x~ = x + Ap^-1 Bw w`` (``x_eq(w) = -Ap^-1 Bw w``). Exactly,
    ``x~' = Ap x~ + Bp F + G v`` with ``G = Ap^-1 Bw``: the road velocity is the process
    noise. The measurements ``y = Cx x + DF F + Dw w`` (``Dw = 0`` for these sensors) read
    ``Cx x~ + DF F - Cx Ap^-1 Bw w``; the last term is 0 for the quarter and half car
    (the static deflections of a road shift are 0, the accelerations of an equilibrium are
    0) and, on the full car, the static warp of the suspension by a non-planar road, which
    the design treats as part of the measurement noise (it ignores it). Measurement noise
    is white and independent of ``v``, of intensity ``std^2 / (2 bandwidth)`` per sensor.

    ``P`` solves the filter Riccati equation ``Ap P + P Ap' - P Cx' V^-1 Cx P + G W G' = 0``
    (the dual of the LQR one), ``L = P Cx' V^-1``.

    Raises
    ------
    ConfigError
        If (Ap, Cx) is not detectable or the filter Riccati equation fails.
    """
    m = vehicle.n_corners
    sens = sensor_set(vehicle, lqg_sensors(m))
    A, C = vehicle.Ap, sens.Cx
    G = np.linalg.solve(A, vehicle.Bw)
    W = road_intensity(vehicle, params) * np.eye(m)
    std = np.concatenate(
        [np.full(m, params.s_std), np.full(m, params.acc_std), np.full(m, params.f_std)]
    )
    V = np.diag(std**2 / (2.0 * params.bandwidth))
    _check_detectable(A, C)
    try:
        P = scipy.linalg.solve_continuous_are(A.T, C.T, G @ W @ G.T, V)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(
            f"lqg: the Kalman filter Riccati equation failed ({exc}); check [lqg]"
        ) from None
    L = P @ C.T @ np.linalg.inv(V)
    if not np.all(np.isfinite(L)) or np.max(np.linalg.eigvals(A - L @ C).real) >= 0:
        raise ConfigError(
            "lqg: the Kalman filter Riccati solution gives an unstable filter; check [lqg]"
        )
    return L, P, G, W, V


def _check_detectable(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> None:
    """PBH test: every eigenvalue of A with Re >= 0 must be observable through C."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if lam.real < -tol * max(1.0, abs(lam)):
            continue
        pbh = np.vstack([A - lam * np.eye(n), C])
        if np.linalg.matrix_rank(pbh, tol=tol * np.linalg.norm(pbh)) < n:
            raise ConfigError(
                f"lqg: the car's mode at {lam:.4g} 1/s is unstable and unobservable from the "
                "sensors (deflections, corner accelerations, forces): no Kalman filter exists"
            )


def lqg_controller(
    vehicle: Vehicle, lqr_params: LQRParams, lqg_params: LQGParams, name: str = "lqg"
) -> LinearController:
    """LQR on the Kalman estimate: ``xh' = Ap xh + Bp F + L (y - Cx xh - DF F)``,
    ``F = -K xh``, as the dynamic LinearController ``A = Ap - Bp K - L (Cx - DF K)``,
    ``B = L``, ``C = -K``, ``D = 0`` on :func:`lqg_sensors`."""
    K = lqr_gain(vehicle, lqr_params)[0]
    L = kalman_gain(vehicle, lqg_params)[0]
    names = lqg_sensors(vehicle.n_corners)
    sens = sensor_set(vehicle, names)
    Ac = vehicle.Ap - vehicle.Bp @ K - L @ (sens.Cx - sens.DF @ K)
    m, p = vehicle.n_corners, sens.size
    return LinearController(Ac, L, -K, np.zeros((m, p)), names, name=name)


def lqg(config: Config, *, design: Any = None, use_cache: bool = True) -> LinearController:
    """LQG: the LQR of ``[lqr]`` (:func:`lqr_gain`) on a steady-state Kalman estimate of the
    state (:func:`kalman_gain`, noise model from ``[lqg]``) from realistic sensors only:
    suspension deflections ``s1..sm``, corner accelerometers ``zc1_acc..zcm_acc`` and the
    actuator forces ``f1..fm`` (none privileged).

    Kalman & Bucy (1961), "New results in linear filtering and prediction theory", ASME J.
    Basic Eng. 83; Athans (1971), "The role and use of the stochastic linear-quadratic-
    Gaussian problem in control system design", IEEE TAC 16(6); for suspensions Hrovat
    (1997), Automatica 33(10). By the separation principle the closed loop has the
    eigenvalues of ``Ap - Bp K`` and ``Ap - L Cx`` (on the design car).
    """
    return lqg_controller(build_vehicle(config), config.lqr, config.lqg)
