"""Every key of ``metrics.json``: its unit, what it means and how it is computed.

:data:`METRIC_KEYS` is the one table of the keys that :attr:`SimResult.metrics
<ridelab.simulation.SimResult.metrics>` (and so ``metrics.json``) holds; the metrics
reference page of the documentation is generated from it, and ``tests/test_metric_keys.py``
checks that every key a run writes has exactly one entry here and that every entry is
written by some run. A new metric is documented by adding its entry.

A ``path`` is the key's dotted path from the top of ``metrics.json``, with the variable parts
written as placeholders (:data:`PLACEHOLDERS`):

* ``<seat>``, ``<axis>``, ``<when>``: one key of a mapping (``comfort.seats.<seat>.a_w``
  stands for ``comfort.seats.cg.a_w``, ``comfort.seats.FL.a_w`` ...);
* ``[corner]``: a list with one entry per corner, in corner order (FL FR RL RR for the full
  car, front rear for the half car, one entry for the quarter car);
* ``[]``: any other list (``sim.reasons[].code``).

:func:`metric_key` resolves a concrete path in the form a study table names its columns
(list entries numbered from 1: ``suspension.peak.1`` is FL), a path that names a whole list
(``suspension.rms``), a ``*`` for a mapping's key as :func:`~ridelab.metrics.metric_value`
takes it, or an entry's own ``path``.
"""

from __future__ import annotations

import difflib
import functools
import re
from dataclasses import dataclass

from ridelab.errors import InvariantError, RidelabError

__all__ = ["METRIC_KEYS", "PLACEHOLDERS", "SECTIONS", "MetricKey", "metric_key"]


@dataclass(frozen=True)
class MetricKey:
    """One key of ``metrics.json``.

    Attributes
    ----------
    path : dotted path with placeholders for the variable parts (see
        :mod:`ridelab.metrics` and the metrics reference page), e.g.
        ``"comfort.seats.<seat>.a_w"`` or ``"effort.force_peak[corner]"``.
    unit : SI unit (``"m/s^2"``, ``"J"`` ...), ``"-"`` for a dimensionless number, ``"bool"``,
        ``"str"``, or ``"varies"`` where another key names it (``sim.reasons[].unit``).
    meaning : what an engineer reads the value as (one sentence).
    how : how it is computed: the formula and the function that computes it.

    Examples
    --------
    >>> key = metric_key("effort.mech_power_mean")
    >>> key.unit, key.section
    ('W', 'effort')
    """

    path: str
    unit: str
    meaning: str
    how: str

    @property
    def section(self) -> str:
        """The top-level key of ``metrics.json`` the entry lives under (``"comfort"`` ...)."""
        return self.path.split(".", 1)[0].split("[", 1)[0]


PLACEHOLDERS: dict[str, tuple[str, str]] = {
    "seat": (r"[^.\[\]]+", "a seat point: cg and the corner names by default, or the seats= given"),
    "axis": (r"pitch|roll|\*", "pitch or roll (where the model has that rotation)"),
    "when": (r"start|final|\*", "start (at the initial estimate) or final (at the last one)"),
}
"""``{name: (regular expression, what it stands for)}`` of the ``<name>`` placeholders."""

SECTIONS: dict[str, str] = {
    "rms": "RMS of the body motion over every output sample (`ridelab.metrics.contract_metrics`).",
    "peak": "Largest magnitude of the body motion over every output sample "
    "(`ridelab.metrics.contract_metrics`).",
    "suspension": "Suspension deflection T q against the travel y_max "
    "(`ridelab.metrics.contract_metrics`).",
    "actuator": "Actuator use, the contract's summary (`ridelab.metrics.contract_metrics`); "
    "the effort section has the full picture.",
    "theta_hat": "The force loop's adaptive estimate of the hydraulic parameter theta1 "
    "(`ridelab.metrics.contract_metrics`).",
    "sim": "How the run was made and whether it is valid: stability, physical limits, verdict "
    "(`ridelab.metrics.contract_metrics`, `ridelab.metrics.run_verdict`).",
    "comfort": "ISO 2631-1 ride comfort at seat points and of the body's rotations "
    "(`ridelab.metrics.comfort_metrics`).",
    "road_holding": "Dynamic tyre load against the static wheel load "
    "(`ridelab.metrics.road_holding_metrics`).",
    "effort": "Actuator effort: force, valve opening, load pressure, flow, power and energy "
    "(`ridelab.metrics.effort_metrics`).",
    "axes": "The sign convention of the body angles in this file (`ridelab.simulation.SimResult`).",
}
"""``{top-level key: what it holds}``, in the order of ``metrics.json``."""


def _body(stat: str, func: str) -> tuple[MetricKey, ...]:
    """The six body-motion keys of ``rms`` or ``peak``."""
    what = "RMS" if stat == "rms" else "largest magnitude of the"
    motion = (
        ("z", "m", "body heave at the CG (from static equilibrium)"),
        ("theta", "rad", "body pitch angle; 0 for a model without pitch (the quarter car)"),
        ("phi", "rad", "body roll angle; 0 for a model without roll (half and quarter car)"),
        ("z_acc", "m/s^2", "vertical body acceleration at the CG, unweighted "
         "(the ISO 2631-1 figure is comfort.seats.cg.a_w)"),
        ("theta_acc", "rad/s^2", "body pitch acceleration, unweighted; 0 without pitch"),
        ("phi_acc", "rad/s^2", "body roll acceleration, unweighted; 0 without roll"),
    )  # fmt: skip
    source = {
        "z": "the `z` column (`SimResult.columns`)",
        "theta": "the `theta` column",
        "phi": "the `phi` column",
        "z_acc": "the `z_acc` column: the body rows of `q'' = [Ap Bp] [x; F] + Bw w` with the "
        "applied forces, plus the tyre and stop element forces where modelled",
        "theta_acc": "the `theta_acc` column (as `z_acc`)",
        "phi_acc": "the `phi_acc` column (as `z_acc`)",
    }
    return tuple(
        MetricKey(
            f"{stat}.{name}",
            unit,
            f"{what[0].upper()}{what[1:]} {text}.",
            f"`{func}` over the whole output grid (t = 0 to t_end) of {source[name]}.",
        )
        for name, unit, text in motion
    )


def _vibration(
    prefix: str, unit: str, vdv_unit: str, signal: str, source: str
) -> tuple[MetricKey, ...]:
    """The keys of one :func:`~ridelab.metrics.vibration_summary` (a seat or a rotation):
    ``signal`` names what was weighted, ``source`` how the weighted signal is made."""
    return (
        MetricKey(f"{prefix}.a_w", unit,
                  f"ISO 2631-1 frequency-weighted RMS {signal}: the basic comfort figure "
                  "of that axis.",
                  f"`ridelab.metrics.a_w` (square root of the mean squared sample) of {source}; "
                  "the filter starts at rest at t = 0."),
        MetricKey(f"{prefix}.vdv", vdv_unit,
                  f"Vibration dose value of the weighted {signal}: the fourth-power measure "
                  "that counts shocks more than a_w does and grows with the exposure time.",
                  "(sum of a_w(t)^4 / fs)^(1/4), the rectangle rule (`ridelab.metrics.vdv`)."),
        MetricKey(f"{prefix}.mtvv", unit,
                  f"Maximum transient vibration value of the weighted {signal}: its largest "
                  "1 s running RMS (the overall RMS for a run shorter than 1 s).",
                  "`ridelab.metrics.mtvv` with tau = 1 s, rectangular windows (ISO 2631-1 "
                  "eq. 3)."),
        MetricKey(f"{prefix}.crest_factor", "-",
                  "Peak over RMS of the weighted signal: above 9 the RMS alone understates "
                  "its shocks.",
                  "max|a_w(t)| / a_w (`ridelab.metrics.crest_factor`); 0 for a zero signal."),
        MetricKey(f"{prefix}.mtvv_ratio", "-",
                  "MTVV over a_w: above 1.5 the RMS alone understates the transients.",
                  "mtvv / a_w; 0 where a_w = 0 (`ridelab.metrics.vibration_summary`)."),
        MetricKey(f"{prefix}.vdv_ratio", "-",
                  "VDV over a_w T^(1/4): above 1.75 the RMS alone understates the shocks.",
                  "vdv / (a_w T^(1/4)) with T = (N - 1) / fs; 0 where a_w = 0 "
                  "(`ridelab.metrics.vibration_summary`)."),
        MetricKey(f"{prefix}.basic_method_ok", "bool",
                  "Whether the basic RMS evaluation describes the signal (ISO 2631-1 clause "
                  "6.3.3); if not, read vdv and mtvv too.",
                  "crest_factor <= 9 and mtvv_ratio <= 1.5 and vdv_ratio <= 1.75 "
                  "(`ridelab.metrics.vibration_summary`)."),
    )  # fmt: skip


_LIMITS = "`ridelab.metrics.run_metrics`"

METRIC_KEYS: tuple[MetricKey, ...] = (
    # -- contract: rms, peak ---------------------------------------------------------------
    *_body("rms", "ridelab.metrics.rms"),
    *_body("peak", "ridelab.metrics.peak"),
    # -- contract: suspension --------------------------------------------------------------
    MetricKey("suspension.peak[corner]", "m",
              "Largest suspension deflection (compression or extension) at each corner, to "
              "compare with the travel y_max.",
              "`ridelab.metrics.peak` of T q (`SimResult.deflection`) per corner."),
    MetricKey("suspension.rms[corner]", "m",
              "RMS suspension deflection at each corner: how much of the travel the road "
              "uses on average.",
              "`ridelab.metrics.rms` of T q (`SimResult.deflection`) per corner."),
    MetricKey("suspension.limit", "m",
              "The suspension travel y_max the deflections are judged against (one value "
              "for every corner).",
              "`vehicle.y_max` of the simulated plant."),
    MetricKey("suspension.max_ratio", "-",
              "Largest deflection over y_max, worst corner: above 1 the suspension went "
              "beyond its travel (the same number as sim.limits.travel.worst_ratio).",
              "max(suspension.peak) / y_max."),
    MetricKey("suspension.stop_contact_fraction", "-",
              "Fraction of the run with some suspension on a bump or rebound stop; 0 without "
              "modelled stops.",
              "sim.limits.stop_contact.time_fraction: the mean over output samples of 'any "
              "corner has T q <= -bump_stop or T q >= rebound_stop'."),
    # -- contract: actuator ----------------------------------------------------------------
    MetricKey("actuator.peak_force[corner]", "N",
              "Largest actuator force at each corner; 0 for the passive car (the same "
              "numbers as effort.force_peak).",
              "`ridelab.metrics.peak` of `SimResult.f` per corner."),
    MetricKey("actuator.peak_valve[corner]", "m",
              "Largest spool opening at each corner (the spool state where the spool lags); "
              "0 without valves (the same numbers as effort.valve_peak).",
              "`ridelab.metrics.peak` of `SimResult.u` per corner."),
    MetricKey("actuator.flow_saturated", "bool",
              "Whether some integration step found a valve with no pressure drop left in its "
              "commanded direction; a spool resting at its travel limit xv_max does not "
              "count (that is sim.limits.spool).",
              "`info['n_saturated'] > 0`: integration steps (fast path) or right-hand-side "
              "evaluations (scipy path) where the valve command or the plant flow saw "
              "Ps - sgn(u) f / A at or below zero (1e-9 Ps for the command)."),
    # -- contract: theta_hat ---------------------------------------------------------------
    MetricKey("theta_hat.initial", "N/m^5",
              "The force loop's estimate of the hydraulic parameter theta1 = 4 beta_e / V_t "
              "at the start of the run; 0 for runs without valves.",
              "`SimResult.theta_hat` at the first output sample (controller.theta0 for ARC)."),
    MetricKey("theta_hat.final", "N/m^5",
              "The force loop's estimate of theta1 at the end of the run: how far the "
              "adaptation moved it; 0 for runs without valves.",
              "`SimResult.theta_hat` at the last output sample."),
    # -- contract: sim ---------------------------------------------------------------------
    MetricKey("sim.t_end", "s", "Time of the last output sample: the run's length.",
              "t[-1] of the output grid."),
    MetricKey("sim.dt", "s",
              "Integration step: the fast engine's step h (output_dt or a divisor of it; the "
              "engine splits the steps on which a tyre or stop element acts further), or the "
              "output step on the scipy path.",
              "`info['dt']` set by `ridelab.simulation.simulate`: its dt=, by default "
              "output_dt, or output_dt / 10 where the valve law does not cancel (the "
              "controller's valve model other than the plant's, a spool lag, a travel limit)."),
    MetricKey("sim.n_steps", "-",
              "Integration steps of the fast engine, or right-hand-side evaluations on the "
              "scipy (LSODA) path: not comparable between the two methods.",
              "(n_out - 1) * substeps on the fast path; the sum of LSODA's nfev on the scipy "
              "path (`info['n_steps']`)."),
    MetricKey("sim.wall_s", "s",
              "Wall-clock time of the integration alone (design, kernel compilation and "
              "metrics excluded); depends on the machine, not a result.",
              "`time.perf_counter()` around the integration in "
              "`ridelab.simulation.simulate`."),
    MetricKey("sim.method", "str",
              "The integrator: 'fast' (compiled exponential integrator) or 'scipy' (LSODA "
              "reference).",
              "The method= of `ridelab.simulation.simulate`."),
    MetricKey("sim.stable", "bool",
              "Whether the linearised closed loop is stable at the initial estimate and, for "
              "an adaptive force loop, at the final one; None where there is no continuous "
              "linear loop (a sampled or bare law).",
              "sim.stability.start.stable and sim.stability.final.stable; None when not "
              "assessed."),
    MetricKey("sim.stability.<when>.assessed", "bool",
              "Whether the run has a continuous linear closed loop to assess (False for a "
              "sampled or bare law).",
              "The engine's stability check of the loop it runs; final is "
              "recomputed at the last estimate only where it moved, else it repeats start."),
    MetricKey("sim.stability.<when>.stable", "bool",
              "Whether that linearised loop is stable; None when not assessed.",
              "max Re eig(L) <= 1e-9 max(1, spectral radius of L), L the engine's own "
              "closed-loop matrix at that estimate."),
    MetricKey("sim.stability.<when>.max_real", "1/s",
              "Largest real part of the closed loop's eigenvalues: the growth rate of its "
              "least damped mode, positive when unstable; NaN when not assessed.",
              "max Re of `numpy.linalg.eig` of L."),
    MetricKey("sim.stability.<when>.frequency_hz", "Hz",
              "Frequency of that least damped mode; NaN when not assessed.",
              "|Im lambda| / (2 pi) of the eigenvalue with the largest real part."),
    MetricKey("sim.stability.<when>.states[]", "str",
              "The three states (z_dot, f1, xc1 ...) that dominate that mode: what to blame "
              "when it is unstable.",
              "Largest eigenvector entries after dividing by typical magnitudes (1e-2 for "
              "m and rad, 1e-1 for their rates, 1e3 N for forces, 1e-3 m for spools, 1 for "
              "controller states)."),
    MetricKey("sim.stability.<when>.theta_hat", "N/m^5",
              "The estimate of theta1 at which a force loop was linearised; None for other "
              "laws.",
              "controller.theta0 at start, the run's last theta_hat at final."),
    MetricKey("sim.stability.<when>.reason", "str",
              "Why the loop was not assessed; empty when it was.",
              "The engine's stability check's reason."),
    # sim.limits: each limit spelled out (their fields and what 'exceeded' means differ)
    MetricKey("sim.limits.travel.exceeded", "bool",
              "Whether some suspension went beyond its travel y_max (through a stop that is "
              "not modelled, or past the modelled ones).",
              f"Any |T q| > y_max at an output sample ({_LIMITS})."),
    MetricKey("sim.limits.travel.first_time", "s",
              "First output time with some |T q| > y_max; None if never.",
              f"t at the first such sample ({_LIMITS})."),
    MetricKey("sim.limits.travel.time_fraction", "-",
              "Fraction of the run with some corner beyond y_max.",
              f"Mean over output samples of 'any corner |T q| > y_max' ({_LIMITS})."),
    MetricKey("sim.limits.travel.worst_ratio", "-",
              "Largest deflection over y_max (the same number as suspension.max_ratio).",
              f"max |T q| / y_max over corners and time ({_LIMITS})."),
    MetricKey("sim.limits.travel.limit", "m", "The travel y_max.",
              "`vehicle.y_max` of the simulated plant."),
    MetricKey("sim.limits.force.exceeded", "bool",
              "Whether some actuator force went beyond Ps A, more than the supply pressure "
              "can push; False for a run that applied no force.",
              f"Any |f| > Ps A at an output sample ({_LIMITS})."),
    MetricKey("sim.limits.force.first_time", "s",
              "First output time with some |f| > Ps A; None if never.",
              f"t at the first such sample ({_LIMITS})."),
    MetricKey("sim.limits.force.time_fraction", "-",
              "Fraction of the run with some actuator force beyond Ps A.",
              f"Mean over output samples of 'any corner |f| > Ps A' ({_LIMITS})."),
    MetricKey("sim.limits.force.worst_ratio", "-",
              "Largest actuator force over Ps A; None for a run that applied no force.",
              f"max |f| / (Ps A) ({_LIMITS})."),
    MetricKey("sim.limits.force.limit", "N",
              "The force bound Ps A of the configured actuator (the ideal force actuator is "
              "judged against it too); None for a run that applied no force.",
              "actuator.Ps * actuator.A of the simulated plant."),
    MetricKey("sim.limits.spool.exceeded", "bool",
              "Whether some spool reached its travel limit xv_max; False without valves or "
              "without a limit.",
              "Any |u| >= xv_max (1 - 1e-12) at an output sample."),
    MetricKey("sim.limits.spool.first_time", "s",
              "First output time with some spool at its limit; None if never.",
              f"t at the first such sample ({_LIMITS})."),
    MetricKey("sim.limits.spool.time_fraction", "-",
              "Fraction of the run with some spool at its travel limit.",
              f"Mean over output samples of 'any corner |u| at xv_max' ({_LIMITS})."),
    MetricKey("sim.limits.spool.worst_ratio", "-",
              "Largest spool opening over xv_max (at most 1: the opening is clipped); None "
              "without valves or without a limit.",
              f"max |u| / xv_max ({_LIMITS})."),
    MetricKey("sim.limits.spool.limit", "m",
              "The spool travel limit xv_max; None where none is set or there are no valves.",
              "actuator.xv_max of the simulated plant."),
    MetricKey("sim.limits.lift_off.exceeded", "bool",
              "Whether a linear tyre pulled a wheel down (a total load below zero) at some "
              "sample; always False with a unilateral tyre, whose flight is modelled.",
              "Any W + k_t (yo - y) < 0 with vehicle.tyre = 'linear'."),
    MetricKey("sim.limits.lift_off.first_time", "s",
              "First output time with a wheel lifted (a linear tyre's load below zero, a "
              "unilateral tyre's at zero); None if never.",
              f"t at the first such sample ({_LIMITS})."),
    MetricKey("sim.limits.lift_off.time_fraction", "-",
              "Fraction of the run with at least one wheel lifted: the figure of the "
              "tyre_pull or flight reason.",
              "Mean over output samples of 'any wheel lifted' "
              "(W at standard gravity)."),
    MetricKey("sim.limits.lift_off.tyre", "str",
              "The tyre model, 'linear' or 'unilateral': it decides whether a lifted wheel "
              "is a limit exceeded (linear) or modelled flight (unilateral).",
              "vehicle.tyre of the simulated plant."),
    MetricKey("sim.limits.stop_contact.exceeded", "bool",
              "Always False: a modelled stop is part of the car; how long it was touched is "
              "judged by the verdict (stop_contact reason).",
              f"Constant False ({_LIMITS})."),
    MetricKey("sim.limits.stop_contact.first_time", "s",
              "First output time with some suspension on a stop; None if never.",
              "t at the first output sample with some suspension on a stop."),
    MetricKey("sim.limits.stop_contact.time_fraction", "-",
              "Fraction of the run with some suspension on a bump or rebound stop.",
              "Mean over output samples of 'any corner T q <= -bump_stop or T q >= "
              "rebound_stop'."),
    MetricKey("sim.limits.valve_saturation.exceeded", "bool",
              "Whether some valve had no pressure drop left in its commanded direction at an "
              "output sample; the spool at its limit is sim.limits.spool.",
              "Any Ps - sgn(u) f / A <= 0 with u != 0."),
    MetricKey("sim.limits.valve_saturation.first_time", "s",
              "First output time with a valve out of pressure drop; None if never.",
              f"t at the first such sample ({_LIMITS})."),
    MetricKey("sim.limits.valve_saturation.time_fraction", "-",
              "Fraction of the run with some valve out of pressure drop; not the figure of "
              "the valve_saturation reason, which also counts a spool at its limit.",
              "Mean over output samples of 'any corner Ps - sgn(u) f / A <= 0 with u != 0'."),
    # sim: verdict
    MetricKey("sim.verdict", "str",
              "The run's validity: 'valid', 'caution' (an assumption strained for a short "
              "part of the run) or 'invalid'; sim.reasons says why.",
              "The worst level of sim.reasons, 'valid' when there is none "
              "(`ridelab.metrics.run_verdict`, thresholds from the config's [validity])."),
    MetricKey("sim.reasons[].code", "str",
              "What was found: unstable, limit_cycle, travel, force, tyre_pull, flight, "
              "stop_contact, valve_saturation or law_fallback.",
              "One reason per finding, worst level first (`ridelab.metrics.run_verdict`)."),
    MetricKey("sim.reasons[].level", "str",
              "This reason's level: 'caution' or 'invalid'.",
              "unstable, limit_cycle, travel and force are invalid; tyre_pull, flight, "
              "stop_contact, valve_saturation and law_fallback are caution up to their "
              "validity.*_max "
              "fraction of the run and invalid beyond."),
    MetricKey("sim.reasons[].figure", "varies",
              "The figure measured, in sim.reasons[].unit: max Re eig (1/s) for unstable, "
              "RMS acceleration (m/s^2) for limit_cycle, the worst ratio to the bound for "
              "travel and force, the fraction of the run for the others.",
              "From sim.stability, sim.limit_cycle and sim.limits; the valve_saturation "
              "figure counts samples with no pressure drop or the spool at its limit."),
    MetricKey("sim.reasons[].threshold", "varies",
              "What the figure was judged against, in sim.reasons[].unit.",
              "0 for unstable, validity.limit_cycle_floor for limit_cycle, 1 for travel and "
              "force, validity.tyre_pull_max, flight_max, stop_contact_max, "
              "valve_saturation_max or law_fallback_max for the others."),
    MetricKey("sim.reasons[].unit", "str",
              "The unit of figure and threshold: '1/s', 'm/s^2' or '-'.",
              "Set with each reason (`ridelab.metrics.run_verdict`)."),
    MetricKey("sim.reasons[].message", "str",
              "One line saying what was found, with its figure and threshold.",
              "Set with each reason (`ridelab.metrics.run_verdict`)."),
    MetricKey("sim.reasons[].advice", "str",
              "What to change so that the run is valid.",
              "Set with each reason (`ridelab.metrics.run_verdict`)."),
    MetricKey("sim.limit_cycle.assessed", "bool",
              "Whether the end of the run could be searched for a limit cycle: the run is at "
              "least validity.limit_cycle_window long and the road is still over that window.",
              "No wheel's road input moves by more than 1 nm in the final window, which has "
              "at least 64 samples (`ridelab.metrics.limit_cycle`)."),
    MetricKey("sim.limit_cycle.why", "str",
              "Why the search was not made; empty when it was.",
              "Set by `ridelab.metrics.limit_cycle`."),
    MetricKey("sim.limit_cycle.detected", "bool",
              "Whether the run ends in a sustained oscillation on a quiet road (a limit "
              "cycle, which makes the run invalid).",
              "rms >= validity.limit_cycle_floor and decay_ratio >= 0.8 and concentration "
              ">= 0.15 (`ridelab.metrics.limit_cycle`)."),
    MetricKey("sim.limit_cycle.rms", "m/s^2",
              "RMS vertical body acceleration in the final window at the worst point (the "
              "CG or above a corner); None when not assessed.",
              "Largest RMS of the detrended `ridelab.metrics.point_acceleration` at the "
              "default seats over the last validity.limit_cycle_window seconds."),
    MetricKey("sim.limit_cycle.decay_ratio", "-",
              "RMS of the window's second half over its first at that point: 1 or more for "
              "an oscillation that does not decay; None when not assessed.",
              "sqrt(mean x^2) of the second half / of the first half of the window."),
    MetricKey("sim.limit_cycle.concentration", "-",
              "Share of that signal's power in its 10 strongest frequency bins: about 0.05 "
              "for a broadband response, most of it for a periodic one; None when not "
              "assessed.",
              "Sum of the 10 largest bins of the Hann-windowed periodogram / its total."),
    MetricKey("sim.limit_cycle.frequency_hz", "Hz",
              "Frequency of the strongest bin of that periodogram; None when not assessed.",
              "`numpy.fft.rfftfreq` at the periodogram's maximum."),
    MetricKey("sim.law_fallback_fraction", "-",
              "Fraction of the run in which the force applied came from the controller's own "
              "fallback (an MPC whose solve failed or whose bounds could not be met), not "
              "from its law; 0 for a controller without one.",
              "Mean over output samples of the controller's output column law_fallback > 0."),
    MetricKey("sim.valid", "bool",
              "Whether the verdict is not 'invalid': a 'caution' run is valid.",
              "sim.verdict != 'invalid'."),
    MetricKey("sim.design.key", "str",
              "Key of the H-infinity design passed to simulate(design=...), None for an "
              "object that is not a ridelab Design; sim.design is absent when the controller "
              "made its own.",
              "`ridelab.synthesis.check_design_model` (the request's key)."),
    MetricKey("sim.design.checked", "bool",
              "Whether that design was checked to be solved for the design model (True for "
              "a ridelab Design, False for a bare object with H and P).",
              "`ridelab.synthesis.check_design_model`."),
    # -- comfort ---------------------------------------------------------------------------
    MetricKey("comfort.standard", "str",
              "The standard the comfort figures follow: 'ISO 2631-1:1997'.",
              "A constant of `ridelab.metrics.comfort_metrics`."),
    MetricKey("comfort.fs", "Hz",
              "Sample rate of the output grid, at which the weighting filters run.",
              "1 / output step of the (uniform) grid."),
    MetricKey("comfort.seats.<seat>.x", "m",
              "Seat position forward of the CG (body axes).",
              "From seats= of `ridelab.metrics.run_metrics`; by default the CG and above each "
              "corner (`ridelab.metrics.default_seats`, read from the corner matrix L)."),
    MetricKey("comfort.seats.<seat>.y", "m",
              "Seat position to the left of the CG (body axes, ISO 8855).",
              "As comfort.seats.<seat>.x."),
    *_vibration("comfort.seats.<seat>", "m/s^2", "m/s^1.75",
                "vertical acceleration at the seat",
                "the Wk-weighted (`ridelab.metrics.weight`) vertical acceleration "
                "`z'' + x theta'' - y phi''` at the seat (`ridelab.metrics.point_acceleration`)"),
    MetricKey("comfort.seats.<seat>.reaction", "str",
              "The ISO 2631-1 Annex C comfort reaction for this seat's a_w, two labels "
              "joined by ' / ' where the standard's ranges overlap.",
              "`ridelab.metrics.comfort_reaction` of the seat's vertical a_w alone (the "
              "annex is written for the total value: comfort.a_v_reaction)."),
    *_vibration("comfort.rotation.<axis>", "rad/s^2", "rad/s^1.75",
                "pitch or roll acceleration of the body (absent without that rotation)",
                "the We-weighted (`ridelab.metrics.weight`) body acceleration `theta''` "
                "(pitch) or `phi''` (roll)"),
    MetricKey("comfort.a_v", "m/s^2",
              "Point vibration total value at the CG, combining the vertical, roll and pitch "
              "axes (ISO 2631-1 eq. 9): the run's single comfort figure.",
              "sqrt(a_wz^2 + (0.63 a_w,roll)^2 + (0.40 a_w,pitch)^2) with a_wz the "
              "Wk-weighted a_w at the CG whatever the seats, factors (m/rad) from "
              "`ridelab.metrics.SEAT_ROTATION_FACTORS` (quoted from the standard's text, not "
              "checked against a copy)."),
    MetricKey("comfort.a_v_reaction", "str",
              "The ISO 2631-1 Annex C comfort reaction for a_v ('not uncomfortable' ... "
              "'extremely uncomfortable').",
              "`ridelab.metrics.comfort_reaction` of comfort.a_v."),
    MetricKey("comfort.filter_error_db.Wk", "dB",
              "Largest magnitude error of the digital Wk filter against the analogue "
              "weighting (0.12 dB at 1 kHz; ISO 8041 allows 1 dB).",
              "`ridelab.metrics.weighting_error_db` over 0.1 Hz to min(80 Hz, 0.45 fs)."),
    MetricKey("comfort.filter_error_db.We", "dB",
              "Largest magnitude error of the digital We filter against the analogue "
              "weighting.",
              "`ridelab.metrics.weighting_error_db` over 0.1 Hz to min(80 Hz, 0.45 fs)."),
    MetricKey("comfort.filter_valid_to_hz.Wk", "Hz",
              "Highest frequency (at most 80 Hz) up to which the digital Wk stays within "
              "1 dB of the analogue one: content above it is weighted wrongly.",
              "`ridelab.metrics.weighting_valid_to_hz` (80 Hz at fs >= 500 Hz)."),
    MetricKey("comfort.filter_valid_to_hz.We", "Hz",
              "Highest frequency (at most 80 Hz) up to which the digital We stays within "
              "1 dB of the analogue one.",
              "`ridelab.metrics.weighting_valid_to_hz` (80 Hz at fs >= 500 Hz)."),
    # -- road holding ----------------------------------------------------------------------
    MetricKey("road_holding.g", "m/s^2", "Gravity used for the static wheel loads.",
              "g= of `ridelab.metrics.run_metrics` (standard gravity 9.80665 by default)."),
    MetricKey("road_holding.static_load[corner]", "N",
              "Static wheel load W of each corner, from the model's own equilibrium (the "
              "loads sum to the total weight).",
              "`Vehicle.static_wheel_loads(g)` (`ridelab.vehicles.Vehicle`)."),
    MetricKey("road_holding.dynamic_rms[corner]", "N",
              "RMS dynamic tyre load of each wheel: the load change about the static one "
              "(with a unilateral tyre it cannot fall below -W).",
              "RMS of dF = k_t (yo - y), clipped at -W for a unilateral tyre "
              "(`ridelab.metrics.dynamic_tyre_load`)."),
    MetricKey("road_holding.dynamic_peak[corner]", "N",
              "Largest dynamic tyre load change of each wheel, either sign.",
              "max |dF| (`ridelab.metrics.dynamic_tyre_load`)."),
    MetricKey("road_holding.rms_ratio[corner]", "-",
              "RMS dynamic load over the static load: the road-holding figure (smaller holds "
              "the road better).",
              "dynamic_rms / static_load."),
    MetricKey("road_holding.peak_ratio[corner]", "-",
              "Largest dynamic load over the static load: 1 or more means the wheel was "
              "unloaded completely at some instant, or pressed to twice its load.",
              "dynamic_peak / static_load."),
    MetricKey("road_holding.min_load[corner]", "N",
              "Smallest total tyre load W + dF: below zero a linear tyre pulled the wheel "
              "down, 0 is a unilateral tyre in the air.",
              "min over time of W + dF."),
    MetricKey("road_holding.lift_off[corner]", "bool",
              "Whether the wheel lifted off at some sample.",
              "Any W + dF < 0 (linear tyre) or <= 0 (unilateral tyre)."),
    MetricKey("road_holding.lift_off_time[corner]", "s",
              "Time the wheel spent lifted off.",
              "Number of lifted output samples * output step."),
    MetricKey("road_holding.max_rms_ratio", "-",
              "RMS dynamic load over static load at the worst wheel.",
              "max of rms_ratio."),
    MetricKey("road_holding.max_peak_ratio", "-",
              "Largest dynamic load over static load at the worst wheel.",
              "max of peak_ratio."),
    MetricKey("road_holding.lift_off_any", "bool",
              "Whether any wheel lifted off at some sample.",
              "Any of lift_off."),
    MetricKey("road_holding.lift_off_fraction", "-",
              "Fraction of the run with at least one wheel lifted off (the same number as "
              "sim.limits.lift_off.time_fraction at standard gravity).",
              "Mean over output samples of 'any wheel lifted'."),
    # -- effort ----------------------------------------------------------------------------
    MetricKey("effort.hydraulic", "bool",
              "Whether valves were modelled (a valve-driven loop); False for the passive car "
              "and the ideal force actuator, whose flow and supply figures are then 0.",
              "The controller's actuation is 'valve' (`info['controller']`), else any "
              "recorded u != 0."),
    MetricKey("effort.supply_pressure", "Pa",
              "Supply pressure Ps of the plant's actuator (reported for every run).",
              "actuator.Ps of the simulated plant."),
    MetricKey("effort.ram_area", "m^2",
              "Ram area A of the plant's actuator (reported for every run).",
              "actuator.A of the simulated plant."),
    MetricKey("effort.force_peak[corner]", "N", "Largest actuator force of each corner.",
              "max |f| (the same numbers as actuator.peak_force)."),
    MetricKey("effort.force_rms[corner]", "N", "RMS actuator force of each corner.",
              "RMS of f over the output samples."),
    MetricKey("effort.valve_peak[corner]", "m",
              "Largest spool opening of each corner; 0 without valves.",
              "max |u| (the same numbers as actuator.peak_valve)."),
    MetricKey("effort.valve_rms[corner]", "m",
              "RMS spool opening of each corner; 0 without valves.",
              "RMS of u over the output samples."),
    MetricKey("effort.pressure_peak[corner]", "Pa",
              "Largest load pressure of each actuator; without valves, the pressure a ram of "
              "area A would need for that force.",
              "max |f| / A."),
    MetricKey("effort.pressure_ratio_peak[corner]", "-",
              "Largest load pressure over the supply pressure: at 1 the actuator has no "
              "pressure drop left to push harder.",
              "max |f| / (A Ps)."),
    MetricKey("effort.flow_peak[corner]", "m^3/s",
              "Largest valve flow of each actuator; 0 without valves.",
              "max |Q| with Q = kv x_v sqrt(Ps - sgn(x_v) f / A), zero where the pressure drop "
              "is gone, x_v clipped at xv_max (`ridelab.metrics.valve_flow`)."),
    MetricKey("effort.flow_rms[corner]", "m^3/s",
              "RMS valve flow of each actuator; 0 without valves.",
              "RMS of Q (`ridelab.metrics.valve_flow`)."),
    MetricKey("effort.mech_power_mean", "W",
              "NET mean mechanical power of the actuators: delivered minus absorbed, "
              "negative for a loop that mostly damps (size an actuator with "
              "mech_power_positive_mean).",
              "mech_energy / (t_end - t_0)."),
    MetricKey("effort.mech_power_peak", "W",
              "Largest magnitude of the summed instantaneous mechanical power (a peak of the "
              "net total over the actuators, not of one actuator).",
              "max over time of |sum_i f_i dy_i/dt|, dy/dt the deflection rate "
              "(`SimResult.deflection_rate`)."),
    MetricKey("effort.mech_energy", "J",
              "NET mechanical work done on the car by the actuators: negative when they "
              "absorb more than they deliver.",
              "Trapezoid integral of sum_i f_i dy_i/dt over the run; f dy/dt > 0 when the "
              "actuator does work on the car (mech_energy_positive - mech_energy_absorbed)."),
    MetricKey("effort.mech_energy_positive", "J",
              "Work the actuators delivered to the car, each actuator's positive part on its "
              "own: what a non-regenerative actuator must supply.",
              "Trapezoid integral of sum_i max(f_i dy_i/dt, 0)."),
    MetricKey("effort.mech_energy_absorbed", "J",
              "Work the actuators took out of the car, a positive number: what a damper "
              "dissipates or a regenerative actuator could recover.",
              "Trapezoid integral of sum_i max(-f_i dy_i/dt, 0)."),
    MetricKey("effort.mech_power_positive_mean", "W",
              "Mean power the actuators delivered to the car (positive parts only).",
              "mech_energy_positive / (t_end - t_0)."),
    MetricKey("effort.mech_power_absorbed_mean", "W",
              "Mean power the actuators took out of the car, a positive number.",
              "mech_energy_absorbed / (t_end - t_0)."),
    MetricKey("effort.supply_power_mean", "W",
              "Mean hydraulic power drawn from a constant-pressure supply through the valves; "
              "0 without valves (passive car, ideal force actuator), whatever the force.",
              "supply_energy / (t_end - t_0)."),
    MetricKey("effort.supply_power_peak", "W",
              "Largest instantaneous hydraulic power drawn from the supply; 0 without valves.",
              "max over time of Ps sum_i |Q_i|."),
    MetricKey("effort.supply_energy", "J",
              "Hydraulic energy drawn from the supply through critically centred four-way "
              "valves, whichever way the flow goes; 0 without valves.",
              "Trapezoid integral of Ps sum_i |Q_i| (`ridelab.metrics.valve_flow`)."),
    # -- axes ------------------------------------------------------------------------------
    MetricKey("axes.convention", "str",
              "Sign convention of the body angles in this run's files: 'ridelab' or "
              "'iso8855' (the metrics are magnitudes and do not change with it).",
              "`SimResult.axes` (`SimResult.in_axes`, write_run(axes=...))."),
    MetricKey("axes.theta", "str",
              "What theta means in that convention, e.g. 'pitch, positive nose up'.",
              "Fixed words per convention (`ridelab.simulation.SimResult`)."),
    MetricKey("axes.phi", "str",
              "What phi means in that convention, e.g. 'roll, positive left side down'.",
              "Fixed words per convention (`ridelab.simulation.SimResult`)."),
)  # fmt: skip
"""Every key of ``metrics.json`` (:class:`MetricKey` entries, in the file's order); the
metrics reference page is generated from it."""

_INDEX = r"\.[1-9][0-9]*"
_TOKEN = re.compile(r"<(\w+)>|\[(?:corner)?\]")


@functools.cache
def _regex(path: str) -> re.Pattern[str]:
    """The regular expression of the concrete paths an entry's ``path`` stands for."""
    parts, pos = [], 0
    for m in _TOKEN.finditer(path):
        parts.append(re.escape(path[pos : m.start()]))
        if m.group(1) is not None:
            if m.group(1) not in PLACEHOLDERS:
                raise InvariantError(f"unknown placeholder <{m.group(1)}> in {path!r}")
            parts.append(f"(?:{PLACEHOLDERS[m.group(1)][0]})")
        else:  # a list: entries numbered from 1; a path that ends at the list names it all
            parts.append(f"(?:{_INDEX})?" if m.end() == len(path) else _INDEX)
        pos = m.end()
    parts.append(re.escape(path[pos:]))
    return re.compile("".join(parts))


def _matching(path: str) -> list[MetricKey]:
    """Every entry that ``path`` (concrete, or an entry's own spelling) resolves to."""
    exact = [k for k in METRIC_KEYS if k.path == path]
    if exact:
        return exact
    return [k for k in METRIC_KEYS if _regex(k.path).fullmatch(path)]


def metric_key(path: str) -> MetricKey:
    """The :data:`METRIC_KEYS` entry of a ``metrics.json`` key.

    Parameters
    ----------
    path
        A dotted path: concrete as a study table names its columns
        (``"comfort.seats.cg.a_w"``, ``"effort.force_peak.2"``: list entries numbered from
        1), naming a whole list (``"suspension.rms"``), with ``*`` for a mapping's key as
        :func:`~ridelab.metrics.metric_value` takes it, or an entry's own ``path``.

    Raises
    ------
    RidelabError
        No entry matches ``path`` (the message names the closest keys).

    Examples
    --------
    >>> key = metric_key("comfort.seats.cg.vdv")
    >>> key.path, key.unit
    ('comfort.seats.<seat>.vdv', 'm/s^1.75')
    >>> metric_key("effort.force_peak.2").path
    'effort.force_peak[corner]'
    >>> metric_key("sim.reasons.1.code").unit
    'str'
    >>> metric_key("comfort.seats.cg.aw")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ridelab.errors.RidelabError: 'comfort.seats.cg.aw' is not a metrics.json key ...
    """
    if not isinstance(path, str):
        raise RidelabError(f"a metrics.json key is a dotted path (str), got {path!r}")
    found = _matching(path)
    if len(found) > 1:
        raise InvariantError(f"{path!r} matches {[k.path for k in found]}: METRIC_KEYS overlap")
    if not found:
        close = difflib.get_close_matches(path, [k.path for k in METRIC_KEYS], n=3, cutoff=0.6)
        hint = f"; closest: {', '.join(close)}" if close else ""
        raise RidelabError(
            f"{path!r} is not a metrics.json key (none of the {len(METRIC_KEYS)} entries of "
            f"ridelab.metrics.METRIC_KEYS matches){hint}"
        )
    return found[0]
