"""The reproduction report's content: one list of blocks (headings, paragraphs, tables,
figures; see :mod:`~ridelab.reporting.report_render`) from a reproduction, its figures and
any extra blocks, with every number in its text computed from the runs. It writes
nothing."""

from __future__ import annotations

import platform
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ridelab import __version__
from ridelab.config import config_to_dict
from ridelab.experiments import DECISIONS, Reproduction
from ridelab.reporting.sun2013_figures import FIGURES
from ridelab.reporting.sun2013_tables import (
    _fmt,
    _seed_rows,
    baseline_rows,
    real_rows,
    robustness_rows,
    stationary_rows,
    table1_rows,
    verdict_sentence,
)

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["random_walk_ms"]

_BASELINES_TEXT = (
    "The paper's systems next to ridelab's baselines (skyhook, groundhook, hybrid, LQR, LQG "
    "on realistic sensors, output-feedback H∞ on deflections and accelerometers, LQ with "
    "0.2 s of road preview, constrained MPC without and with that preview), each run "
    "on the Table I road and on a stationary ISO 8608 road of the same length. RMS heave "
    "acceleration, ISO 2631-1 weighted a_w at the CG and the worst corner's RMS dynamic tyre "
    "load (fraction of static), in brackets the change against passive (positive = better); "
    "suspension use as a fraction of y_max; *valid* names whatever makes a run doubtful on a "
    "real car (travel beyond y_max, wheel lift-off, a saturated valve). The baselines drive "
    "ideal force actuators; backstepping and ARC drive the electrohydraulic valves."
)


_ROAD_WORDS = {
    "band-limited": "the ISO 8608 spectrum inside its band 0.011–2.83 1/m, nothing below, only "
    "interpolation images above, the same road at any integration step",
    "harmonic": "a sum of sines inside ISO 8608's band on the 1 ms grid",
    "filtered": "low-cut filtered white noise: not band-limited above, its velocity depends on "
    "the integration step",
    "white-velocity": "the paper's integrated white noise",
}
"""What each random-road generator is, in the report's words."""


def random_walk_ms(G0: float, V: float, T: float, n0: float = 0.1) -> float:
    """Mean square elevation (m²) after T seconds of the white-velocity road: the velocity's
    one-sided PSD 4 pi² n0² G0 V (m²/s²/Hz) integrated as a random walk, S T / 2."""
    return 2.0 * np.pi**2 * n0**2 * G0 * V * T


def _pct(table: pd.DataFrame, config: str, road: str, system: str, key: str) -> float:
    sel = table[(table["config"] == config) & (table["road"] == road)
                & (table["system"] == system)]  # fmt: skip
    return float(sel[key].iloc[0]) if len(sel) and key in sel else float("nan")


def _robustness_blocks(rep: Reproduction, figures: dict[str, list[Path]]) -> list[tuple]:
    rob = rep.robustness
    b: list[tuple] = [("h2", "Robustness — stability margins of the force loops")]
    b.append(("p", (
        "The interval of each plant parameter (as a ratio to the value the controller "
        "believes) over which the linearised closed loop stays stable for every θ̂ in the "
        "adaptation bounds (bisection to 1e-4; `ridelab robustness` for any controller); the "
        "box is Ps ±20 %, kv ±10 %, A ±5 %. The paper's loops cancel the hydraulic stiffness "
        "with the design's valve, so a small valve-gain error (Ps, kv, A) destabilises them; "
        "θ1 and M do not. `arc-robust` is the variant of docs/decisions.md."
    )))  # fmt: skip
    b.append(("table", *robustness_rows(rob)))
    rows = []
    for name, r in rob["small_ram"].items():
        refused = "refused (unstable)" if r.get("refused") else "runs"
        run = ("diverged" if r.get("diverged") else
               f"{r.get('verdict', '')} (stable={r.get('stable')})")  # fmt: skip
        rows.append([name, refused, run])
    b.append(("h3", "The ram 8 % smaller than believed"))
    b.append(("p", "Run as a user would: `simulate` refuses an unstable loop; with "
              "`allow_unstable` the run is kept and its verdict is *invalid*, with the "
              "reasons measured, never a result."))  # fmt: skip
    b.append(("table", ["system", "simulate", "run with allow_unstable"], rows))
    if "robustness_map" in figures:
        b.append(("img", figures["robustness_map"][0],
                  "ARC: max Re eig over supply pressure and ram area (ratios to the design's); "
                  "black line: the stable boundary."))  # fmt: skip
    return b


def _stationary_blocks(rep: Reproduction) -> list[tuple]:
    sc, v = rep.scenario, rep.config.vehicle
    if rep.stationary is None:
        return []
    from ridelab.roads import PAPER_G0

    T = sc.t_random
    ms = random_walk_ms(PAPER_G0, v.V, T)
    text = (
        f"The same systems on a stationary road: ISO 8608 class {sc.baseline_road_class} from "
        f"the `{sc.stationary_method}` generator ({_ROAD_WORDS.get(sc.stationary_method, '')}), "
        "left and right tracks with the isotropic-surface coherence, "
        f"{rep.stationary['seed'].nunique()} seeds × {T:g} s; "
        "mean ± standard deviation over seeds, in brackets the change of the mean against "
        "passive (positive = better), led by what a passenger and the road holding feel "
        "(ISO 2631-1 a_w, dynamic tyre load). Displacement RMS on the paper's road is not "
        "stationary because its white-velocity elevation is a random walk: the mean square "
        f"road level grows in proportion to the time driven (2π² n0² G0 V T = {ms:.3g} m² "
        f"after T = {T:g} s, {4 * ms:.3g} m² after {4 * T:g} s), so the RMS displacement of a "
        "car that follows it grows like √T while its accelerations do not."
    )
    return [
        ("h3", f"Table I on a stationary road (ISO 8608 class {sc.baseline_road_class})"),
        ("p", text),
        ("table", *stationary_rows(rep.stationary)),
        ("p", verdict_sentence(rep.stationary)),
    ]


def _real_blocks(rep: Reproduction) -> list[tuple]:
    b: list[tuple] = [("h2", "A car that could exist: the paper's actuator against "
                             f"{rep.scenario.real_preset}")]  # fmt: skip
    if rep.real is None or rep.real_config is None:
        b.append(("p", f"Not made: {rep.real_skipped or 'no comparison in this run'}."))
        return b
    t, paper, real = rep.real, rep.config, rep.real_config
    pa, ra = paper.actuator, real.actuator
    xv = "no limit" if ra.xv_max is None else f"x_v,max = {ra.xv_max * 1e3:g} mm"
    bw = "no lag" if ra.spool_tau == 0 else f"{1.0 / (2 * np.pi * ra.spool_tau):.3g} Hz"
    q_open = ra.kv * (ra.xv_max or 0.0) * np.sqrt(ra.Ps) * 6e4
    rv = real.vehicle
    stops = ", ".join(f"{k} stop at {getattr(rv, k + '_stop')} m" for k in ("bump", "rebound")
                      if getattr(rv, k + "_stop") is not None) or "no stops"  # fmt: skip
    b.append(("p", (
        f"The paper's actuator (`{paper.name}`: A = {pa.A * 1e4:.3g} cm², Ps = "
        f"{pa.Ps / 1e6:.3g} MPa, Ps·A = {pa.max_force / 1e3:.3g} kN, no spool limit or lag) "
        f"against `{real.name}`, the same car with an actuator sized for it "
        f"(docs/actuator-sizing.md): A = {ra.A * 1e4:.3g} cm², Ps = {ra.Ps / 1e6:.3g} MPa, "
        f"Ps·A = {ra.max_force / 1e3:.3g} kN, {xv}, spool bandwidth {bw}, "
        f"{q_open:.3g} L/min at full opening and no load; its car has {rv.tyre} tyres and "
        f"{stops}. Each config's ARC and backstepping are its own (θ bounds from its V_t, the "
        "same H∞ gain). The passive rows have no actuator: what differs between their two "
        "configs is the plant's contact and stops alone. Flow and power are the valve's "
        "(Q = kv x_v √(Ps − sgn(x_v) P_L), supply Ps·Σ|Q|)."
    )))  # fmt: skip
    b.append(("table", *real_rows(t)))
    b.append(("p", verdict_sentence(t)))
    roads = list(dict.fromkeys(t["road"]))
    random_roads = [r for r in roads if r != "bump"]

    def peak(cfg: str, key: str, system: str = "arc") -> float:
        sel = t[(t["config"] == cfg) & (t["system"] == system) & (t["status"] == "ok")]
        return float(sel[key].max()) if len(sel) else float("nan")

    def change(cfg: str, system: str, key: str) -> str:
        vals = [_pct(t, cfg, r, system, f"{key}_vs_passive_pct") for r in random_roads]
        return " / ".join(f"{v:+.1f} %" for v in vals)

    on = " / ".join(r.removeprefix("ISO 8608 ") for r in random_roads)
    key = "max_tyre_load_rms_ratio"
    ratios = [_pct(t, real.name, r, "passive", key) / _pct(t, paper.name, r, "passive", key)
              for r in random_roads]  # fmt: skip
    passive_change = " / ".join(f"{100 * (1 - q):+.1f} %" for q in ratios)

    b.append(("p", (
        "What changes. (1) Effort: over these roads the paper's ARC opens its spool up to "
        f"{peak(paper.name, 'peak_valve') * 1e3:.3g} mm and passes up to "
        f"{peak(paper.name, 'peak_flow') * 6e4:.3g} L/min per valve, "
        f"{peak(paper.name, 'peak_supply_power') / 1e3:.3g} kW of supply power for the four, "
        f"with load pressures of at most {peak(paper.name, 'peak_pressure_ratio'):.1%} of Ps; "
        f"on `{real.name}` it uses at most {peak(real.name, 'peak_valve_ratio'):.0%} of its "
        f"spool travel, {peak(real.name, 'peak_flow') * 6e4:.3g} L/min and "
        f"{peak(real.name, 'peak_supply_power') / 1e3:.3g} kW, with P_L up to "
        f"{peak(real.name, 'peak_pressure_ratio'):.0%} of Ps. (2) Comfort, a_w at the CG "
        f"against passive on {on} (positive = better): ARC "
        f"{change(paper.name, 'arc', 'a_w_cg')} with the paper's actuator, "
        f"{change(real.name, 'arc', 'a_w_cg')} on `{real.name}`; backstepping "
        f"{change(paper.name, 'backstepping', 'a_w_cg')} and "
        f"{change(real.name, 'backstepping', 'a_w_cg')}. With a spool that lags, the force "
        "loop no longer cancels the ram's flow A·Δẏ at once: the RMS force error of "
        f"backstepping (no robust term) grows to {peak(real.name, 'rms_e1', 'backstepping'):.3g}"
        f" N, ARC's to {peak(real.name, 'rms_e1'):.3g} N (paper's actuator: "
        f"{peak(paper.name, 'rms_e1', 'backstepping'):.3g} and {peak(paper.name, 'rms_e1'):.3g}"
        f" N). (3) Tyre load, worst wheel's RMS / static against passive on {on}: ARC "
        f"{change(paper.name, 'arc', 'max_tyre_load_rms_ratio')} with the paper's actuator, "
        f"{change(real.name, 'arc', 'max_tyre_load_rms_ratio')} on `{real.name}`; the "
        f"passive car alone: {passive_change} (positive = smaller) with the real car's "
        "contact and stops."
    )))  # fmt: skip
    if rep.real_margins:
        found = [m for per in rep.real_margins.values() for m in per.values()]
        params = list(dict.fromkeys(k for m in found if isinstance(m, dict) for k in m))
        rows = []
        for cfg_name, per in rep.real_margins.items():
            for system, m in per.items():
                cells = ([m] * len(params) if isinstance(m, str) else
                         [f"[{m[k][0]:.3g}, {m[k][1]:.3g}]" for k in params])  # fmt: skip
                rows.append([system, cfg_name, *cells])
        b.append(("p", (
            "(4) Valve tolerances: the interval of each valve-gain parameter (ratio to the "
            "value the controller believes, searched within [0.5, 1.5]) over which the "
            "linearised loop stays stable. The force loop cancels the ram's hydraulic "
            "stiffness α A² through the valve; a valve-gain error leaves a fraction of it as "
            f"a negative spring: {pa.alpha * pa.A**2 / 1e6:.3g} MN/m per corner with the "
            f"paper's actuator, {ra.alpha * ra.A**2 / 1e6:.3g} MN/m on `{real.name}`."
        )))  # fmt: skip
        b.append(("table", ["system", "config", *params], rows))
    return b


def _comfort_blocks(rep: Reproduction, freq_plot: Path) -> tuple[list[tuple], Any]:
    """Comfort (ISO 2631-1), road holding and effort on the Table I runs, the frequency
    responses (``freq_plot``: their Bode plot, already written), and the findings they
    support, computed here rather than asserted."""
    from ridelab.analysis import frequency_response
    from ridelab.metrics import improvement_table

    table = improvement_table(rep.random)
    header = ["metric", *table.columns]
    rows = [
        [name, *(_fmt(v) for v in row)]
        for name, row in zip(table.index, table.to_numpy(), strict=True)
    ]
    band = np.geomspace(2.0, 8.0, 25)
    resp = {
        name: frequency_response(rep.config, name, freqs=np.r_[0.05, band], design=rep.design)
        for name in ("passive", "ideal")
    }
    low = {name: float(r.magnitude("deflection1", "heave")[0]) for name, r in resp.items()}
    gain_2_8 = float(
        np.mean(resp["ideal"].magnitude("heave_acc", "heave")[1:])
        / np.mean(resp["passive"].magnitude("heave_acc", "heave")[1:])
    )
    pct = table["arc vs passive (%)"]
    susp = {k: v.metrics["suspension"]["max_ratio"] for k, v in rep.random.items()}
    lift = {k: v.metrics["road_holding"]["lift_off_any"] for k, v in rep.random.items()}
    findings = (
        "What these numbers say. (1) The H∞ gain feeds back absolute body position, so the "
        "active car does not follow slow changes of the road: a slow lift of all four wheels "
        f"(0.05 Hz) leaves a suspension deflection of {low['ideal']:.2f} m per m of lift with "
        f"the ideal H∞ force against {low['passive']:.3f} m/m passive. On the paper's "
        "white-velocity road, whose elevation wanders without bound, the active cars' "
        "suspension use therefore grows with run length (peak / y_max here: "
        + ", ".join(f"{k} {v:.0%}" for k, v in susp.items())
        + "). (2) Between 2 and 8 Hz the ideal H∞ loop transmits "
        f"{gain_2_8:.2f} times the passive car's heave acceleration per unit road heave (mean "
        "over the band, see the frequency plot); on the Table I road ARC changes the ISO "
        f"2631-1 weighted vertical a_w at the CG by {pct['comfort.seats.cg.a_w']:+.1f} % and "
        f"roll a_w by {pct['comfort.rotation.roll.a_w']:+.1f} % (positive = better). "
        "(3) Wheel lift-off (dynamic tyre load above the static load) occurs on "
        "this road: " + ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in lift.items()) + "."
    )
    blocks = [
        ("h3", "Comfort, road holding and effort on the Table I runs"),
        ("p", "ISO 2631-1 frequency-weighted RMS a_w and VDV (Wk vertical at the CG and above "
              "each corner; We for pitch and roll), dynamic tyre load against the static wheel "
              "load, and actuator energy. Improvement columns: positive = smaller = better."),
        ("table", header, rows),
        ("p", findings),
        ("img", freq_plot, "Road-to-body transmissibility: passive, ideal H∞ and the "
                               "linearised ARC loop; shaded 4-8 Hz."),
    ]  # fmt: skip
    return blocks, table


def _decision_effects(rep: Reproduction) -> dict[str, str]:
    """What each decision changes, measured on this run where it can be."""
    from ridelab.roads import PAPER_G0, classify_G0

    d, c = rep.design, rep.config
    th_p, th_n = rep.adaptation["paper"].theta_hat, rep.adaptation["normalised"].theta_hat
    ok = rep.mismatch[rep.mismatch["status"] == "ok"]
    summary = []
    criteria = (
        ("bump_peak_z", "peak heave on the bump"),
        ("random_rms_z_acc", "RMS heave acceleration on the random road"),
        ("random_rms_e1", "RMS force-tracking error on the random road"),
    )
    for col, what in criteria:
        best = ok.loc[ok.groupby("theta1")[col].idxmin(), "system"]
        counts = best.value_counts()
        summary.append(
            f"{what}: lower for "
            + ", ".join(f"{s} at {n} of {len(best)}" for s, n in counts.items())
            + " θ1 values"
        )
    return {
        "force_limit": f"this design: γ = {d.gamma:.4g}, |H|max = {d.h_max:.3g}, certified = "
        f"{d.certified}; without the constraint the LMIs return no usable gain.",
        "theta0": f"θ0 = {c.controller.theta0:.4g} against the plant's θ1 = "
        f"{c.actuator.alpha:.4g}: backstepping runs with a "
        f"{abs(1 - c.controller.theta0 / c.actuator.alpha):.0%} model error by design (see the "
        "θ1-mismatch study).",
        "backstepping": "the comparison isolates what adaptation and the robust term add.",
        "road_class": f"G0 = {PAPER_G0:g} m³ is ISO 8608 class {classify_G0(PAPER_G0)}.",
        "adaptation": f"over the bump run θ̂1 changed by {abs(th_p[-1] - th_p[0]) / th_p[0]:.1e} "
        f"(relative) with the paper's r, and by {abs(th_n[-1] - th_n[0]) / th_n[0]:.1%} with "
        f"normalised adaptation (towards θ1 = {c.actuator.alpha:.3g}).",
        "sqrt": "with g instead of √g the valve law would not be dimensionally consistent.",
        "saturation": "flow_saturated in every run: "
        + ", ".join(f"{k}: {v.metrics['actuator']['flow_saturated']}" for k, v in rep.bump.items()),
        "disturbance": f"design.disturbance = {c.design.disturbance!r} here.",
        "d_rounding": f"d_amp = {c.actuator.d_amp:g} N/s: a disturbance of at most "
        f"{c.actuator.d_amp:g} N per second of force error, negligible next to the forces.",
        "valve_constant": f"kv = {c.actuator.kv:.5g} in every plant of the study.",
        "spool": f"spool_tau = {c.actuator.spool_tau:g} s, xv_max = {c.actuator.xv_max} here; "
        "peak ARC opening "
        f"{max(rep.bump['arc'].metrics['actuator']['peak_valve']) * 1e3:.3g} mm on the bump.",
        "white_noise": f"Table I uses the {rep.scenario.road_method} road, "
        f"{rep.scenario.t_random:g} s, seeds {list(rep.scenario.seeds)}.",
        "tyre": f"vehicle.tyre = {c.vehicle.tyre!r} here; lift-off on the bump: "
        + ", ".join(
            f"{k}: {v.metrics['sim']['limits']['lift_off']['exceeded']}"
            for k, v in rep.bump.items()
        )
        + ".",
        "stops": "bump/rebound stops at "
        f"{c.vehicle.bump_stop} / {c.vehicle.rebound_stop} m here; peak suspension travel on "
        "the bump "
        + ", ".join(
            f"{k}: {max(v.metrics['suspension']['peak']) * 1e3:.3g} mm" for k, v in rep.bump.items()
        )
        + f" (y_max = {c.vehicle.y_max * 1e3:g} mm).",
        "static_loads": "static wheel loads "
        + ", ".join(f"{w:.1f}" for w in rep.bump["passive"].vehicle.static_wheel_loads())
        + " N (corner order).",
        "_mismatch": "Across the true θ1 (the controllers keep θ0): " + "; ".join(summary),
    }


def _blocks(rep: Reproduction, figures: dict[str, list[Path]], extras: list[tuple]) -> list[tuple]:
    d, c, sc = rep.design, rep.config, rep.scenario
    effects = _decision_effects(rep)
    b: list[tuple] = [("h1", "Reproduction of Sun, Gao & Yao (2013)")]
    b.append((
        "p",
        "W. Sun, H. Gao, B. Yao, *Adaptive robust vibration control of full-car active "
        "suspensions with electrohydraulic actuators*, IEEE TCST 21(6):2417-2422, 2013. "
        "The paper's figures and Table I numbers are not in our copy of it, so every number "
        "here is computed by ridelab; none is quoted from the paper.",
    ))  # fmt: skip
    b.append(("h2", "What was run"))
    b.append((
        "p",
        f"ridelab {__version__} on Python {platform.python_version()}, preset "
        f"`{c.name}`. {rep.n_runs} simulations with the compiled engine (1 ms step and "
        f"output): the bump (paper eq. 18; 4 cm left, 3 cm right, rear delayed by (a+b)/V) "
        f"for {sc.t_bump:g} s; the random road ({sc.road_method}, G0 = 256e-6 m³, V = "
        f"{c.vehicle.V:g} m/s) for {sc.t_random:g} s with seeds {list(sc.seeds)}; ARC on "
        f"plants with M = {', '.join(f'{m:g}' for m in sc.masses)} kg; backstepping and ARC "
        f"on plants with {len(rep.mismatch) // 2} values of the true θ1. Design "
        f"{rep.timings.get('design_s', 0):.2f} s, runs {rep.timings.get('runs_s', 0):.2f} s.",
    ))  # fmt: skip
    b.append(("h2", "H∞ design"))
    b.append((
        "table",
        ["quantity", "value"],
        [
            ["status / certified", f"{d.status} / {d.certified}"],
            ["γ (LMI bound)", _fmt(d.gamma)],
            [f"closed-loop H∞ norm ϖ → z1 ({d.hinf_method})", _fmt(d.closed_loop_hinf)],
            ["γ / norm (conservatism)", _fmt(d.gamma / d.closed_loop_hinf, 3)],
            ["max |H| (SI)", _fmt(d.h_max, 3)],
            ["cond(X)", _fmt(d.cond_X, 3)],
            ["max Re eig(Ap + Bp H) (1/s)", _fmt(d.max_real_eig)],
            ["force limit (N) / disturbance", f"{d.force_limit} / {d.disturbance}"],
            ["solver, solve time", f"{d.solver}, {d.solve_time_s:.3f} s"],
        ],
    ))  # fmt: skip
    b.append(("h2", "Table I — RMS on the random road"))
    b.append(
        ("p", f"Seed {sc.seeds[0]}; in brackets the change against passive (positive = better).")
    )
    b.append(("table", *table1_rows(rep.table1)))
    b.append(("p", verdict_sentence(rep.table1)))
    b.append(("h3", "Table I over seeds"))
    b.append(("p", "Is the ranking robust to the road realisation? Mean ± standard deviation over "
              f"{len(sc.seeds)} seeds, and how often each system was best."))  # fmt: skip
    b.append(("table", *_seed_rows(rep)))
    b.append(("p", verdict_sentence(rep.table1_seeds)))
    b += _stationary_blocks(rep)
    if rep.robustness is not None:
        b += _robustness_blocks(rep, figures)
    if rep.baselines is not None:
        b.append(("h2", "Baselines — every controller on the Table I road and a stationary road"))
        b.append(("p", _BASELINES_TEXT))
        b.append(("table", *baseline_rows(rep.baselines)))
        b.append(("p", verdict_sentence(rep.baselines)))
    b += _real_blocks(rep)
    for block in extras:
        b.append(block)
    b.append(("h2", "Figures"))
    for name, (_, caption) in FIGURES.items():
        b.append(("img", figures[name][0], caption))
    b.append(("h3", "θ1 mismatch"))
    b.append(("p", effects["_mismatch"] + "."))
    cols = ["theta1", "system", "bump_peak_z", "random_rms_z_acc", "random_rms_e1", "valid",
            "status"]  # fmt: skip
    mm = rep.mismatch.reindex(columns=cols)
    b.append(("table", cols, [[_fmt(v) for v in row] for row in mm.itertuples(index=False)]))
    b.append(("p", verdict_sentence(rep.mismatch.reindex(columns=["verdict", "reasons", "status"]))
              + " (Each row is the worse of its bump and random-road runs.)"))  # fmt: skip
    b.append(("h2", "Where this differs from the paper"))
    rows = [[dec.title, dec.paper, dec.ridelab, f"`{dec.parameter}`", effects[dec.key]]
            for dec in DECISIONS]  # fmt: skip
    b.append(
        ("table", ["decision", "the paper", "ridelab", "parameter", "what it changes here"], rows)
    )
    b.append(("h2", "Every parameter"))
    params = []
    for section, table in config_to_dict(c).items():
        if section == "name":
            continue
        params += [[f"{section}.{k}", _fmt(v, 6) if not isinstance(v, list) else str(v)]
                   for k, v in table.items()]  # fmt: skip
    b.append(("table", ["key", "value (SI)"], params))
    return b
