"""A half car's virtual-force design as the pitch-plane projection of its full car's design.

A half car that lumps the two corners of each axle (masses, springs, dampers, tyres summed;
two cylinders in parallel as one actuator) moves exactly like its full car on a symmetric
road when the full car's CG is on its centre line (c = d): the symmetric motions are then an
invariant subspace. The half car's own H-infinity design is not the full car's gain on that
subspace (its LMIs weigh heave and pitch only, and its disturbance and force constraints are
per axle), so the two closed loops differ by about 20 % peak heave on a bump.
``design.source = "full-car"`` designs on the full car instead and projects:

* the embedding ``S`` (2n_full x 2n_half): ``z, theta`` as they are, ``phi = 0``, both wheels
  of an axle at the axle's wheel displacement, the same for the rates;
* the axle force is the sum of its corners' forces: ``H_half = Sigma H_full S`` with
  ``Sigma`` (2 x 4) summing FL+FR and RL+RR;
* the Lyapunov function restricted to the subspace: ``P_half = S' P_full S``; with it the
  force loop's ``Bp' P x`` term of each axle equals that of each of its corners, which is
  what the lumped actuator's step 2 needs (``docs/decisions.md``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ridelab.config import Config
from ridelab.errors import ConfigError
from ridelab.synthesis._design import Design
from ridelab.synthesis._request import DesignRequest, FromConfig, _frozen
from ridelab.vehicles import Vehicle, build_vehicle

__all__ = ["half_force_limit", "pitch_plane_maps", "project_to_half_car", "unfold_half_car"]


def unfold_half_car(config: Config) -> Config:
    """The full car whose pitch-plane projection is the half car ``config``.

    Each axle of the half car becomes two equal corners at ``-c`` (left) and ``+d`` (right)
    with half the axle's unsprung mass, spring, damper and tyre; its actuator becomes two
    cylinders (area A/2, leakage Ctp/2, theta1 = alpha doubled, d_amp halved, the same mu
    so kv = mu/alpha halves), the controller's theta bounds and theta0 double and the paper
    adaptation gain r is multiplied by 8; the force limit per corner is half the axle's.
    The LMIs only use the vehicle, ``controller.sigma`` and ``design``; the rest is unfolded
    so the full config describes the same car.

    Parameters
    ----------
    config : Config
        A half car (``vehicle.model = "half"``).

    Raises
    ------
    ConfigError
        ``config`` is not a half car.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> half = load_config("sun2013-half")
    >>> full = unfold_half_car(half)
    >>> full.vehicle.model, full.vehicle.n_corners
    ('full', 4)
    >>> full.actuator.A == half.actuator.A / 2, full.vehicle.M == half.vehicle.M     # m², kg
    (True, True)
    """
    v = config.vehicle
    if v.model != "half":
        raise ConfigError(
            f"design.source = 'full-car' applies to a half car (vehicle.model = 'half'), "
            f"got vehicle.model = {v.model!r}; use design.source = 'own'"
        )

    def split(values: tuple[float, ...]) -> tuple[float, ...]:
        front, rear = values
        return (front / 2, front / 2, rear / 2, rear / 2)

    vehicle = dataclasses.replace(
        v, model="full", m_u=split(v.m_u), k_s=split(v.k_s), b_s=split(v.b_s), k_t=split(v.k_t)
    )
    act = config.actuator
    actuator = dataclasses.replace(
        act, A=act.A / 2, Ctp=act.Ctp / 2, alpha=2 * act.alpha, d_amp=act.d_amp / 2
    )
    ctl = config.controller
    controller = dataclasses.replace(
        ctl, theta_min=2 * ctl.theta_min, theta_max=2 * ctl.theta_max, theta0=2 * ctl.theta0,
        r=ctl.r * 8,
    )  # fmt: skip
    fl = config.design.force_limit
    design = dataclasses.replace(
        config.design, force_limit=None if fl is None else fl / 2, source="own"
    )
    return dataclasses.replace(
        config, vehicle=vehicle, actuator=actuator, controller=controller, design=design,
        name=f"{config.name} (unfolded to a full car)",
    )  # fmt: skip


def half_force_limit(force_limit: float | FromConfig | None) -> float | FromConfig | None:
    """A per-axle force limit (N) as the per-corner one of its two cylinders (None, or
    :data:`FROM_CONFIG` as they are)."""
    if isinstance(force_limit, (int, float)):
        return force_limit / 2
    return force_limit


def pitch_plane_maps(half: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """``(S, Sigma)``: the full car's state on the half car's symmetric motion (14 x 8), and
    the axle sums of the full car's corner forces (2 x 4)."""
    if half.n_corners != 2:
        raise ConfigError(f"pitch_plane_maps needs a half car, got {half.n_corners} corners")
    q = np.zeros((7, 4))
    q[0, 0] = q[1, 1] = 1.0  # z, theta; phi = 0
    q[3, 2] = q[4, 2] = 1.0  # front wheels at y_F
    q[5, 3] = q[6, 3] = 1.0  # rear wheels at y_R
    S = np.kron(np.eye(2), q)
    Sigma = np.kron(np.eye(2), np.ones((1, 2)))
    return S, Sigma


def project_to_half_car(full: Design, half: Vehicle | Config) -> Design:
    """The full car's design ``full`` projected onto the half car ``half``.

    H, P (and X = P^-1) are the half car's; ``max_real_eig`` is that of the half car's
    closed loop ``Ap + Bp H``, and the design is certified only when the full car's was and
    that loop is Hurwitz. gamma, the H-infinity norm and the LMI residuals are the full
    car's certificate (on the full car); the space margins are the smaller of an axle's two
    corners and the force margins their sum (an axle's force bound is the sum of its
    corners').

    Parameters
    ----------
    full : Design
        A design of the full car that :func:`unfold_half_car` makes of ``half``.
    half : Vehicle or Config
        The half car.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.synthesis import load_or_design
    >>> half = load_config("sun2013-half")
    >>> d = project_to_half_car(load_or_design(unfold_half_car(half)), half)
    >>> d.H.shape, d.certified, d.max_real_eig < 0
    ((2, 8), True, True)
    """
    car = half if isinstance(half, Vehicle) else build_vehicle(half)
    S, Sigma = pitch_plane_maps(car)
    H = Sigma @ full.H @ S
    P = S.T @ full.P @ S
    P = 0.5 * (P + P.T)
    max_eig = float(np.max(np.linalg.eigvals(car.Ap + car.Bp @ H).real))
    failures = list(full.failures)
    if not max_eig < 0:
        failures.append(f"the projected gain is not Hurwitz on the half car ({max_eig:.3g} 1/s)")
    fm, sm = np.asarray(full.force_margins), np.asarray(full.space_margins)
    request = DesignRequest(
        model="half",
        state_labels=tuple(car.state_labels),
        Ap=_frozen(car.Ap),
        Bp=_frozen(car.Bp),
        Bw=_frozen(car.Bw),
        C1=_frozen(car.C1),
        C2=_frozen(car.C2),
        options=full.options.replace(
            force_limit=None if full.force_limit is None else 2 * full.force_limit
        ),
        projected_from=full.key,
        vehicle=car.params,
    )
    solution = dataclasses.replace(full.solution, H=H, P=P, X=np.linalg.inv(P))
    certificate = dataclasses.replace(
        full.certificate,
        max_real_eig=max_eig,
        failures=tuple(failures),
        space_margins=tuple(np.minimum(sm[0::2], sm[1::2]).tolist()) if sm.size == 4 else (),
        force_margins=tuple((fm[0::2] + fm[1::2]).tolist()) if fm.size == 4 else (),
        gain_norm=float(np.linalg.norm(H, 2)),
        h_max=float(np.max(np.abs(H))),
    )
    return Design(request, solution, certificate, from_cache=full.from_cache)
