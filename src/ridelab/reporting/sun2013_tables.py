"""The reproduction report's tables, each as ``(header, rows)`` of strings from the
reproduction's data frames (Table I, over seeds and on a stationary road, the baselines,
the paper's actuator against a real one, the robustness margins), and the sentence on the
runs' verdicts that follows each table. :mod:`~ridelab.reporting.sun2013_blocks` places them
in the report; :mod:`~ridelab.reporting.report_render` draws them."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ridelab.experiments import Reproduction, seed_summary

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "baseline_rows",
    "real_rows",
    "robustness_rows",
    "stationary_rows",
    "table1_rows",
    "verdict_sentence",
]

_LABELS = {
    "z": "heave z (m)",
    "theta": "pitch θ (rad)",
    "phi": "roll φ (rad)",
    "z_acc": "heave acc. (m/s²)",
    "theta_acc": "pitch acc. (rad/s²)",
    "phi_acc": "roll acc. (rad/s²)",
}

_BASELINE_COLS = (
    ("rms_z_acc", "RMS heave acc. (m/s²)"),
    ("a_w_cg", "a_w CG (m/s²)"),
    ("max_tyre_load_rms_ratio", "tyre load RMS / static"),
)

_STATIONARY_ROWS = (
    ("a_w_cg", "a_w CG, vertical (m/s²)"),
    ("a_w_pitch", "a_w pitch (rad/s²)"),
    ("a_w_roll", "a_w roll (rad/s²)"),
    ("max_tyre_load_rms_ratio", "tyre load RMS / static, worst wheel"),
    *((f"rms_{key}", f"RMS {label}") for key, label in _LABELS.items()),
)
"""Rows of Table I on the stationary road: ISO 2631-1 comfort and tyre load first."""

_REAL_COLS = (
    ("peak_valve", "peak spool (mm)"),
    ("peak_flow", "peak flow (L/min)"),
    ("peak_supply_power", "peak supply power, 4 valves (kW)"),
    ("peak_pressure_ratio", "peak P_L / Ps"),
    ("peak_force", "peak force (N)"),
    ("rms_e1", "RMS force error (N)"),
    ("a_w_cg", "a_w CG (m/s²)"),
    ("max_tyre_load_rms_ratio", "tyre load RMS / static"),
)


def _fmt(v: Any, digits: int = 4) -> str:
    if isinstance(v, float | np.floating):
        return f"{v:.{digits}g}"
    return str(v)


def table1_rows(table: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Table I as header + rows: RMS per system and, for the active ones, % vs passive."""
    header = ["RMS", *table["system"].tolist()]
    rows = []
    for key, label in _LABELS.items():
        row = [label]
        for _, r in table.iterrows():
            cell = _fmt(r[f"rms_{key}"])
            imp = r.get(f"improvement_{key}_pct")
            if imp is not None and np.isfinite(imp):
                cell += f" ({imp:+.1f} %)"
            row.append(cell)
        rows.append(row)
    return header, rows


def _seed_rows(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    mean, std = seed_summary(rep.table1_seeds)
    header = ["RMS (mean ± std over seeds)", *mean.index.tolist()]
    rows = []
    for key, label in _LABELS.items():
        col = f"rms_{key}"
        rows.append(
            [label, *(f"{mean.loc[s, col]:.4g} ± {std.loc[s, col]:.2g}" for s in mean.index)]
        )
    ranking = []
    for key in _LABELS:
        col = f"rms_{key}"
        per_seed = rep.table1_seeds.pivot(index="seed", columns="system", values=col)
        best = per_seed.idxmin(axis=1)
        ranking.append(
            [_LABELS[key], ", ".join(f"{s}: {int((best == s).sum())}" for s in mean.index)]
        )
    return header, [*rows, ["**best in how many seeds**", ""], *ranking]


def robustness_rows(robustness: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """Stability intervals (ratio to nominal) per force loop and parameter, and the box."""
    from ridelab.experiments import ROBUST_PARAMS

    header = ["system", *ROBUST_PARAMS, "worst point of the box (max Re eig, 1/s)"]
    rows = []
    for name, m in robustness["margins"].items():
        if isinstance(m, str):
            rows.append([name, *["—"] * len(ROBUST_PARAMS), m])
            continue
        cells = [name]
        for key in ROBUST_PARAMS:
            p = m.param(key)
            cells.append(f"[{p.lower:.4g}, {p.upper:.4g}]")
        box = m.box
        verdict = "—" if box is None else "stable" if box.stable else "UNSTABLE"
        cells.append(verdict if box is None else f"{verdict} ({box.worst_max_real:+.3g})")
        rows.append(cells)
    return header, rows


def baseline_rows(table: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """The baseline comparison as header + rows (values with the change vs passive)."""
    header = ["road", "system", *(label for _, label in _BASELINE_COLS),
              "travel / y_max", "peak force (N)", "valid"]  # fmt: skip
    rows = []
    for r in table.to_dict("records"):
        if r.get("status") != "ok":
            rows.append([r["road"], r["system"], *["—"] * (len(header) - 3), str(r["status"])])
            continue
        cells = [r["road"], r["system"]]
        for key, _ in _BASELINE_COLS:
            pct = r.get(f"{key}_vs_passive_pct")
            ok = pct is not None and np.isfinite(pct)
            cells.append(_fmt(r[key]) + (f" ({pct:+.1f} %)" if ok else ""))
        cells += [_fmt(r["max_travel_ratio"], 3), _fmt(r["peak_force"]), str(r["valid"])]
        rows.append(cells)
    return header, rows


def verdict_sentence(table: pd.DataFrame) -> str:
    """One sentence on what the runs' validity verdicts mean for a table's comparison: how
    many runs are valid, caution and invalid (naming their reasons), and how many could not
    be made. ``table`` has one row per run with ``status``, ``verdict`` and ``reasons`` (the
    reason codes, comma-separated) columns.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"status": ["ok", "ok", "failed: x"], "verdict": ["valid", "caution",
    ...                   None], "reasons": ["", "tyre_pull", ""]})
    >>> print(verdict_sentence(t)[:76])
    Verdicts of the 3 runs: 1 valid, 1 caution (linear tyre pulling), 0 invalid,
    """
    from ridelab.metrics import REASON_NAMES

    made = table[table["status"] == "ok"]
    counts = {lv: int((made["verdict"] == lv).sum()) for lv in ("valid", "caution", "invalid")}
    parts = [f"{counts['valid']} valid"]
    for lv in ("caution", "invalid"):
        codes: list[str] = []
        for text in made.loc[made["verdict"] == lv, "reasons"]:
            codes += [c for c in str(text).split(",") if c and c not in codes]
        why = f" ({', '.join(REASON_NAMES.get(c, c) for c in codes)})" if codes else ""
        parts.append(f"{counts[lv]} {lv}{why}")
    failed = len(table) - len(made)
    text = f"Verdicts of the {len(table)} runs: {', '.join(parts)}, {failed} not made"
    if counts["invalid"]:
        meaning = (
            "the invalid rows are the model's response outside its assumptions or past "
            "the car's limits, not what a car would do: read them as such, and compare "
            "controllers on the rows that are not"
        )
    elif counts["caution"]:
        meaning = (
            "in the caution rows an assumption is strained for at most its stated "
            "fraction of the run; their figures still mean what they say, and the "
            "comparison holds"
        )
    else:
        meaning = "every comparison here is within the model's assumptions and the car's limits"
    return f"{text}: {meaning}."


def stationary_rows(table: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Table I on the stationary road: mean ± std over seeds per system, the change of the
    mean against passive in brackets, and how often each system was best."""
    from ridelab.experiments import seed_summary

    cols = [key for key, _ in _STATIONARY_ROWS]
    ok = table[table["status"] == "ok"]
    mean, std = seed_summary(ok, columns=cols)
    systems = mean.index.tolist()
    header = [f"mean ± std over {ok['seed'].nunique()} seeds", *systems]
    rows = []
    for key, label in _STATIONARY_ROWS:
        if not np.all(np.isfinite(mean[key])):
            continue  # a car without that rotation
        ref = mean.loc["passive", key] if "passive" in systems else float("nan")
        cells = [label]
        for name in systems:
            cell = f"{mean.loc[name, key]:.4g} ± {std.loc[name, key]:.2g}"
            if name != "passive" and np.isfinite(ref) and ref:
                cell += f" ({100.0 * (1.0 - mean.loc[name, key] / ref):+.1f} %)"
            cells.append(cell)
        rows.append(cells)
    ranking = []
    for key in ("a_w_cg", "max_tyre_load_rms_ratio"):
        best = ok.pivot(index="seed", columns="system", values=key).idxmin(axis=1)
        label = dict(_STATIONARY_ROWS)[key]
        ranking.append([label, ", ".join(f"{s}: {int((best == s).sum())}" for s in systems)])
    return header, [*rows, ["**best in how many seeds**", ""], *ranking]


def real_rows(table: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """The actuator comparison as header + rows: one row per (road, system, config)."""
    header = ["road", "system", "config", *(label for _, label in _REAL_COLS), "valid"]
    rows = []
    records = table.to_dict("records")
    # grouped by road, then system, the configs side by side (each in its first-seen order)
    rank = {k: {v: i for i, v in enumerate(dict.fromkeys(table[k]))}
            for k in ("road", "system", "config")}  # fmt: skip
    records.sort(key=lambda r: tuple(rank[k][r[k]] for k in ("road", "system", "config")))
    for r in records:
        if r.get("status") != "ok":
            rows.append([r["road"], r["system"], r["config"], *["—"] * len(_REAL_COLS),
                         str(r["status"])])  # fmt: skip
            continue
        cells = [r["road"], r["system"], r["config"]]
        hydraulic = r["peak_valve"] > 0.0
        for key, _ in _REAL_COLS:
            v = r[key]
            if key == "peak_valve":
                cell = "—" if not hydraulic else _fmt(v * 1e3, 3) + (
                    f" ({r['peak_valve_ratio']:.0%} of x_v,max)"
                    if np.isfinite(r["peak_valve_ratio"]) else " (no limit)")  # fmt: skip
            elif key in ("peak_flow", "peak_supply_power", "peak_pressure_ratio", "rms_e1",
                         "peak_force"):  # fmt: skip
                scale = {"peak_flow": 6e4, "peak_supply_power": 1e-3}.get(key, 1.0)
                cell = "—" if not hydraulic else _fmt(v * scale, 3)
            else:
                pct = r.get(f"{key}_vs_passive_pct")
                ok = pct is not None and np.isfinite(pct)
                cell = _fmt(v) + (f" ({pct:+.1f} %)" if ok else "")
            cells.append(cell)
        cells.append(str(r["valid"]))
        rows.append(cells)
    return header, rows
