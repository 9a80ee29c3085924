"""Every place where ridelab departs from, or fills in for, the paper (spec decisions), as
data: the reproduction report lists each one with what it changes."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DECISIONS", "Decision"]


@dataclass(frozen=True)
class Decision:
    """One departure from the paper: what the paper does, what ridelab does instead, and the
    config key (or other place) that controls it.

    Attributes
    ----------
    key : short identifier (``"force_limit"``).
    title : one-line name of the decision.
    paper : what the paper does (or leaves open).
    ridelab : what ridelab does instead, and why.
    parameter : the config key, or other place, that controls it (``"design.force_limit"``).

    Examples
    --------
    >>> d = DECISIONS[0]
    >>> d.key, d.parameter
    ('force_limit', 'design.force_limit')
    >>> d.title
    'Actuator-force constraint in the H∞ LMIs'
    """

    key: str
    title: str
    paper: str
    ridelab: str
    parameter: str


DECISIONS = (
    Decision(
        "force_limit",
        "Actuator-force constraint in the H∞ LMIs",
        "LMIs (5)-(6) only; minimising γ drives the gain H to infinity (ill-posed: the solver "
        "ends 'optimal_inaccurate' with |H| ~ 1e13).",
        "adds |Fa_i| ≤ f_max for ‖ϖ‖² ≤ σ/γ² as the LMI [[−I, √σ Y_i], [*, −f_max² X]] < 0; "
        "every design is certified independently; force_limit = none reproduces the paper's "
        "problem and is reported uncertified.",
        "design.force_limit",
    ),
    Decision(
        "theta0",
        "Initial estimate θ̂1(0)",
        "not given.",
        "the middle of the bounds, (θ1m + θ1M)/2 = 1.675e12 N/m⁵, while the true θ1 = α = "
        "2.3e12 N/m⁵.",
        "controller.theta0",
    ),
    Decision(
        "backstepping",
        "Definition of the backstepping baseline",
        "'the backstepping control technology of [30]', not restated.",
        "the same two-step design with exact-model backstepping in step 2: η = η_a with θ̂1 "
        "frozen at θ0, no adaptation and no robust term η_s.",
        "-",
    ),
    Decision(
        "road_class",
        "Road class label",
        "calls Gq(n0) = 256e-6 m³ 'grade D' (citing ISO 2631).",
        "in ISO 8608 256e-6 m³ is the geometric mean of class C (D is 1024e-6); the paper's "
        "number is kept as the replication default and ISO classes A-H are offered by name.",
        "road G0 / road_class",
    ),
    Decision(
        "adaptation",
        "Adaptation scale",
        "r = 10 with θ1 of order 1e12: θ̂1 changes by ~1e-14 of itself per second, so the ARC's "
        "advantage comes from its robust term alone.",
        "keeps the paper's gain by default and shows θ̂1; offers normalised adaptation "
        "r = r_norm θ0² / force_ref², under which θ̂1 visibly moves towards the true θ1.",
        "controller.adaptation, controller.r_norm",
    ),
    Decision(
        "sqrt",
        "Square root in the valve law",
        "eq. (1) prints g_i(·) where √g_i(·) is meant.",
        "the square root, as in eq. (12).",
        "-",
    ),
    Decision(
        "saturation",
        "Valve flow when Ps − sgn(x_v) f/A ≤ 0",
        "not discussed.",
        "no flow in that direction (never the root of a negative number), counted and reported "
        "as flow_saturated.",
        "-",
    ),
    Decision(
        "disturbance",
        "LMI disturbance input",
        "the identity (ϖ enters all states).",
        "the identity by default; the road input matrix Bw as an option.",
        "design.disturbance",
    ),
    Decision(
        "d_rounding",
        "Rounding in the disturbance d = (−1)^round(t)",
        "the rounding of halves is not specified.",
        "halves round up, so d switches sign at t = 0.5, 1.5, ...; the engine integrates "
        "each step's exact mean of d.",
        "actuator.d_amp",
    ),
    Decision(
        "valve_constant",
        "Valve constant under a bulk-modulus change",
        "gives μ = α kv and α, not kv itself.",
        "kv = μ/α is a property of the valve: the θ1-mismatch study scales μ with α so "
        "that kv stays fixed.",
        "actuator.mu, actuator.alpha",
    ),
    Decision(
        "spool",
        "Spool dynamics and travel",
        "the valve dynamics are neglected and the spool travel is unlimited.",
        "the same by default; a first-order spool lag and a travel limit are options.",
        "actuator.spool_tau, actuator.xv_max",
    ),
    Decision(
        "white_noise",
        "Random-road model",
        "integrated white noise: its displacement has unbounded low-frequency content.",
        "the paper's model is the replication default; a 'band-limited' road (the ISO line "
        "inside ISO 8608's band at any integration step, used by every stationary table and "
        "the environments), 'harmonic' and a low-cut 'filtered' generator are offered.",
        "road method",
    ),
    Decision(
        "tyre",
        "Tyre contact",
        "a linear tyre spring k_t (y − w), bilateral: it pulls the wheel down when the dynamic "
        "load exceeds the static load.",
        "the replication default; the time it pulls is measured and judged by the validity "
        "verdict (caution up to 5 % of the run, invalid beyond: validity.tyre_pull_max); a "
        "unilateral tyre (no tension: the wheel flies and lands, located as events) as an "
        "option, on in sun2013-real.",
        "vehicle.tyre",
    ),
    Decision(
        "stops",
        "Suspension stops",
        "none: suspension travel is unlimited (y_max only enters the LMIs).",
        "none by default, travel beyond y_max makes a run invalid; progressive bump and "
        "rebound stops (k p + k3 p³ + ramped damping, never pulling) as options, on in "
        "sun2013-real, their contact time judged by the validity verdict.",
        "vehicle.bump_stop, rebound_stop, stop_k, stop_k3, stop_c, stop_ramp",
    ),
    Decision(
        "static_loads",
        "Static wheel loads",
        "not stated (the model is written about static equilibrium).",
        "the model's own gravity equilibrium G1 q = weight (a lever rule is 0.7 % off on the "
        "full car); the lqr/lqg/hinf-of weights keep the lever-rule loads as a fixed scale, so "
        "their designs are unchanged.",
        "—",
    ),
)
