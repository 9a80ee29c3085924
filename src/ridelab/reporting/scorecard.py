"""``ridelab.bench``: run a bench suite and write its scorecard (``scorecard.json``,
``scorecard.md``, a self-contained ``scorecard.html`` with its figures, the PNGs beside
them), and the leaderboard of several scorecards (:func:`write_leaderboard`).

The scorecard's numbers are the benchmark layer's (:mod:`ridelab.benchmark`); this module
only lays them out. Every file of a scorecard appears together or not at all
(:func:`ridelab._files.staged_output`).
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ridelab.benchmark import Scorecard, compare, replay, replay_runs, run_bench

__all__ = [
    "bench",
    "scorecard_blocks",
    "scorecard_markdown",
    "write_leaderboard",
    "write_scorecard",
    "write_scorecard_files",
]

FIGURES = ("criteria.png", "pareto.png", "robustness.png")
SHOWN = (
    "a_w",
    "a_w_seat",
    "vdv",
    "travel_rms",
    "tyre_rms",
    "lift_off",
    "force_peak",
    "supply_mean",
)


def bench(
    controllers: Any = None,
    suite: Any = "standard",
    *,
    out: str | Path | None = None,
    keep_runs: bool = False,
    workers: int | None = None,
    scheduler: str = "embedded",
    address: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    use_cache: bool = True,
) -> Scorecard:
    """Bench ``controllers`` on ``suite`` beside its references; the :class:`Scorecard`,
    and with ``out`` its files.

    The arguments are :func:`ridelab.benchmark.run_bench`'s, plus ``keep_runs``: also write
    every run's ``timeseries.csv`` and ``metrics.json`` under ``out/runs/CAR/SCENARIO/
    CONTROLLER/`` (a tolerance draw under ``out/runs/CAR/tolerance/draw-NNN/CONTROLLER/``),
    so that anyone can recompute a number of the scorecard. The runs are made again in
    this process with the bench's own inputs (same numbers, bit for bit on one machine).

    Examples
    --------
    >>> import ridelab
    >>> tiny = {"suite": "tiny", "version": 1, "t_end": 1.0, "references": ["passive", "arc"],
    ...         "cars": {"q": {"config": "sun2013-quarter"}},
    ...         "scenarios": {"bump": {"road": "bump", "options": {"start": 0.2}}}}
    >>> card = ridelab.bench("lqr", tiny, workers=1)
    >>> card.ranking
    ['lqr', 'passive', 'arc']
    """
    from ridelab.errors import BenchError

    if keep_runs and out is None:
        raise BenchError("keep_runs needs out, the folder to write the runs into")
    card = run_bench(
        controllers,
        suite,
        out=out,
        workers=workers,
        scheduler=scheduler,
        address=address,
        resume=resume,
        progress=progress,
        use_cache=use_cache,
    )
    if out is not None:
        write_scorecard(card, out, keep_runs=keep_runs, workers=workers, use_cache=use_cache)
    return card


def write_scorecard(
    card: Scorecard,
    out: str | Path,
    *,
    keep_runs: bool = False,
    workers: int | None = None,
    use_cache: bool = True,
) -> list[Path]:
    """Write ``scorecard.json``, ``scorecard.md``, ``scorecard.html`` and the figures (and
    with ``keep_runs`` every run's files) into ``out``, all together or none."""
    from ridelab._files import staged_output

    with staged_output(out, writer="ridelab bench", config_hash=card.data["suite"]["hash"]) as st:
        write_scorecard_files(card, st.dir)
        if keep_runs:
            if card.studies is None:
                from ridelab.errors import BenchError

                raise BenchError("keep_runs needs a scorecard from a bench run, not from a file")
            _keep_runs(card, st.dir / "runs", workers=workers, use_cache=use_cache)
    return st.published


def write_scorecard_files(card: Scorecard, folder: Path) -> list[Path]:
    """``scorecard.json``, ``.md``, ``.html`` and the figures into ``folder`` (a staging
    folder: the caller publishes them together)."""
    folder.mkdir(parents=True, exist_ok=True)
    figures = _figures(card)
    written = [folder / "scorecard.json", folder / "scorecard.md", folder / "scorecard.html"]
    written[0].write_text(card.to_json())
    written[1].write_text(scorecard_markdown(card, figures=FIGURES))
    written[2].write_text(scorecard_html(card, figures))
    for name, png in figures.items():
        (folder / name).write_bytes(png)
        written.append(folder / name)
    return written


def scorecard_blocks(card: Scorecard, link: str) -> list[tuple[Any, ...]]:
    """Report blocks (:mod:`ridelab.reporting.report_render`) of a scorecard: the suite,
    every controller's headline and the ranking, with the path of the full page."""
    s = card.data["suite"]
    blocks: list[tuple[Any, ...]] = [
        ("h2", f"Bench: the controllers on suite {s['name']} v{s['version']} ({s['hash']})"),
        ("p", f"{s['description']} Invalid, refused and failed runs count as losses; the "
              f"rules and every scenario are on the scorecard (`{link}`, with "
              "`scorecard.json` and `scorecard.md` beside it)."),
        ("table", RANK_HEAD, _ranking_rows(card)),
    ]  # fmt: skip
    blocks += [("p", c["headline"]) for c in card.controllers]
    return blocks


def _keep_runs(card: Scorecard, folder: Path, *, workers: int | None, use_cache: bool) -> None:
    """Every run's files under ``folder``, written by the study workers (embedded, local: the
    files land here whatever scheduler ran the bench), one task per bench study."""
    import cloudpickle

    from ridelab.studies._backends import EmbeddedBackend

    studies, factories = card.studies
    backend = EmbeddedBackend(workers)
    futures = [
        backend.submit_call(_write_kept, cloudpickle.dumps((task, str(folder))))
        for task in replay(studies, factories, use_cache=use_cache)
    ]
    for fut in futures:
        fut.result()


def _write_kept(payload: bytes) -> int:
    """In a worker: run one bench study's runs again and write each one's files (a refused
    run: ``refused.txt`` with why, where its files would be)."""
    import pickle

    from ridelab.reporting._run_files import write_run

    (bench_study, runs, designs, factories), folder = pickle.loads(payload)
    n = 0
    for where, res in replay_runs(bench_study, runs, designs, factories):
        path = Path(folder).joinpath(*where)
        if isinstance(res, Exception):
            path.mkdir(parents=True, exist_ok=True)
            (path / "refused.txt").write_text(f"{type(res).__name__}: {res}\n")
        else:
            write_run(res, path)
        n += 1
    return n


def write_leaderboard(scorecards: Sequence[Any], out: str | Path) -> Scorecard:
    """Merge scorecards of one suite (:func:`ridelab.benchmark.compare`) and write
    ``leaderboard.json`` / ``leaderboard.md`` / ``leaderboard.html`` into ``out``."""
    from ridelab._files import staged_output

    board = compare(scorecards)
    figures = _figures(board)
    with staged_output(
        out, writer="ridelab bench --compare", config_hash=board.data["suite"]["hash"]
    ) as st:
        (st.dir / "leaderboard.json").write_text(board.to_json())
        (st.dir / "leaderboard.md").write_text(
            scorecard_markdown(board, figures=(), title="Leaderboard")
        )
        (st.dir / "leaderboard.html").write_text(scorecard_html(board, figures, "Leaderboard"))
    return board


# -- text -------------------------------------------------------------------------------------
def _f(x: Any, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def _ranking_rows(card: Scorecard) -> list[list[str]]:
    rows = []
    for c in card.controllers:
        k = c["counts"]
        rob = "; ".join(
            f"{r['stable_valid']}/{r['draws']} ({car})" for car, r in c["robustness"].items()
        )
        rows.append(
            [
                str(c["rank"]),
                c["name"] + (" (ref)" if c["reference"] else ""),
                _f(c["index"]),
                f"{c['beats_baseline']}/{c['n_scenarios']}",
                f"{k['valid']}/{k['caution']}/{k['invalid']}/{k['refused'] + k['failed']}",
                rob or "–",
                _privileged(c),
            ]
        )
    return rows


def _privileged(c: dict[str, Any]) -> str:
    signals = sorted({s for info in c["sensing"].values() for s in info.get("privileged", [])})
    if not signals:
        return "none"
    return ", ".join(signals[:6]) + (" …" if len(signals) > 6 else "")


RANK_HEAD = [
    "rank",
    "controller",
    "index",
    "beats baseline",
    "valid/caution/invalid/refused",
    "robust (stable and valid draws)",
    "privileged signals",
]


def _md_table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def scorecard_markdown(
    card: Scorecard, *, figures: Sequence[str] = FIGURES, title: str = "Scorecard"
) -> str:
    """The scorecard as Markdown: the suite, the headlines, the ranking, the rules, and per
    controller every scenario's criteria relative to passive and the baseline."""
    d = card.data
    s = d["suite"]
    base = s["baseline"]
    lines = [
        f"# {title}: suite {s['name']} v{s['version']} ({s['hash']})",
        "",
        s["description"],
        "",
        "## Headlines",
        "",
    ]
    lines += [f"- {c['headline']}" for c in card.controllers]
    lines += ["", "## Ranking", "", *_md_table(RANK_HEAD, _ranking_rows(card))]
    lines += [
        "",
        "Weights of the index: " + ", ".join(f"{k} {v:g}" for k, v in s["weights"].items()) + ".",
    ]
    lines += ["", "## Rules", ""] + [f"- **{k}**: {v}" for k, v in d["rules"].items()]
    lines += [
        f"- **sensing**: a controller that samples its sensors meets noise "
        f"{s['sensing']['noise']}, bias {s['sensing']['bias']} (by unit) and a "
        f"{s['sensing']['delay']:g} s delay; continuous laws read their signals "
        "exactly. Privileged signals (not measurable on a car) are listed per controller."
    ]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    head, rows = verdict_matrix(card)
    lines += ["", "## Verdicts at a glance", "", MATRIX_KEY, "", *_md_table(head, rows)]
    lines += ["", "## Criteria (all better lower)", ""]
    lines += _md_table(
        ["key", "unit", "meaning", "from metrics.json"],
        [[k, v["unit"], v["meaning"], v["source"]] for k, v in d["criteria"].items()],
    )
    for c in card.controllers:
        lines += ["", f"## {c['rank']}. {c['name']}", "", c["headline"], ""]
        if c["not_made_for"]:
            lines += [f"Not benched on car {car}: {why}" for car, why in c["not_made_for"].items()]
            lines.append("")
        head, rows = _scenario_table(c, base)
        lines += _md_table(head, rows)
        for car, r in c["robustness"].items():
            w = r["worst"]
            params = ", ".join(f"{k} = {_f(v, 4)}" for k, v in w["parameters"].items())
            lines += [
                "",
                f"Tolerance box on {car}: {r['stable_valid']} of {r['draws']} draws "
                f"stable and valid ({_counts_text(r['verdicts'])}); "
                f"worst: draw {w['sample']}, {w['verdict']}"
                + (f" ({w['reason']})" if w["reason"] else "")
                + f", a_w {_f(w['a_w'])} m/s^2, at {params}.",
            ]
    return "\n".join(lines) + "\n"


def _scenario_table(c: dict[str, Any], base: str) -> tuple[list[str], list[list[str]]]:
    """A controller's scenarios, one row each: verdict, runs, the shown criteria, ratios."""
    head = ["car", "scenario", "verdict", "runs ok", *SHOWN, "a_w / passive", f"a_w / {base}",
            f"beats {base}"]  # fmt: skip
    rows = [
        [e["car"], e["scenario"], _verdict_text(e), f"{e['ok']}/{e['runs']}",
         *[_f(e["criteria"][k]) for k in SHOWN], _f(e["vs_passive"]["a_w"]),
         _f(e["vs_baseline"]["a_w"]), _f(e["beats_baseline"])]
        for e in c["scenarios"]
    ]  # fmt: skip
    return head, rows


def _verdict_text(e: dict[str, Any]) -> str:
    return str(e["verdict"]) + (f" ({', '.join(e['reasons'])})" if e["reasons"] else "")


def _counts_text(verdicts: dict[str, int]) -> str:
    return ", ".join(f"{n} {v}" for v, n in verdicts.items())


def scorecard_html(card: Scorecard, figures: dict[str, bytes], title: str = "Scorecard") -> str:
    """A self-contained HTML page: the Markdown's content, the figures embedded."""
    d = card.data
    s = d["suite"]
    esc = html.escape
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>{esc(title)}: {esc(s['name'])} v{s['version']}</title>",
        "<style>body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;"
        "padding:0 1em;color:#222}table{border-collapse:collapse;margin:1em 0;font-size:13px}"
        "td,th{border:1px solid #ccc;padding:3px 6px;text-align:right}th{background:#f3f3f3}"
        "td:nth-child(-n+2){text-align:left}.loss{background:#fde2e2}.caution{background:#fff4d6}"
        "img{max-width:100%}li{margin:.3em 0}</style></head><body>",
        f"<h1>{esc(title)}: suite {esc(s['name'])} v{s['version']} "
        f"<small>({esc(s['hash'])})</small></h1><p>{esc(s['description'])}</p>",
        "<h2>Headlines</h2><ul>",
    ]
    parts += [f"<li>{esc(c['headline'])}</li>" for c in card.controllers]
    parts += ["</ul><h2>Ranking</h2>", _html_table(RANK_HEAD, _ranking_rows(card))]
    parts.append(
        "<p>Weights of the index: "
        + esc(", ".join(f"{k} {v:g}" for k, v in s["weights"].items()))
        + ".</p>"
    )
    parts.append(
        "<h2>Rules</h2><ul>"
        + "".join(f"<li><b>{esc(k)}</b>: {esc(v)}</li>" for k, v in d["rules"].items())
        + "</ul>"
    )
    for name, png in figures.items():
        b64 = base64.b64encode(png).decode()
        parts.append(
            f"<h2>{esc(name[:-4])}</h2><img alt='{esc(name)}' src='data:image/png;base64,{b64}'>"
        )
    head, rows = verdict_matrix(card)
    parts.append("<h2>Verdicts at a glance</h2><p>" + esc(MATRIX_KEY) + "</p>"
                 "<div style='overflow-x:auto'>" + _html_table(head, rows) + "</div>")  # fmt: skip
    parts.append("<h2>Verdicts per scenario</h2>")
    for c in card.controllers:
        parts.append(f"<h3>{c['rank']}. {esc(c['name'])}</h3><p>{esc(c['headline'])}</p>")
        head, rows = _scenario_table(c, s["baseline"])
        classes = [
            "loss" if e["loss"] else ("caution" if e["verdict"] == "caution" else "")
            for e in c["scenarios"]
        ]
        parts.append(_html_table(head, rows, classes))
    parts.append("<h2>Criteria (all better lower)</h2>")
    parts.append(
        _html_table(
            ["key", "unit", "meaning", "from metrics.json"],
            [[k, v["unit"], v["meaning"], v["source"]] for k, v in d["criteria"].items()],
        )
    )
    parts.append("</body></html>\n")
    return "".join(parts)


MATRIX_KEY = (
    "Each cell: the scenario's verdict (V valid, C caution, I invalid, R refused, F failed; "
    "the worst of its seeds), a_w relative to the baseline's on the same car and road, and "
    "* where the controller beats the baseline (lower a_w at no worse travel and tyre load)."
)
_LETTER = {"valid": "V", "caution": "C", "invalid": "I", "refused": "R", "failed": "F"}


def verdict_matrix(card: Scorecard) -> tuple[list[str], list[list[str]]]:
    """Controllers by rank down, every (car, scenario) across: the verdict at a glance."""
    columns: list[tuple[str, str]] = []
    for c in card.controllers:
        for e in c["scenarios"]:
            if (e["car"], e["scenario"]) not in columns:
                columns.append((e["car"], e["scenario"]))
    head = ["controller", *[f"{car}/{scenario}" for car, scenario in columns]]
    rows = []
    for c in card.controllers:
        cells = {(e["car"], e["scenario"]): e for e in c["scenarios"]}
        row = [c["name"]]
        for key in columns:
            e = cells.get(key)
            if e is None:
                row.append("–")  # not made for this car
                continue
            ratio = e["vs_baseline"]["a_w"]
            text = _LETTER.get(e["verdict"], "?")
            if ratio is not None and not e["loss"]:
                text += f" {ratio:.2f}"
            row.append(text + ("*" if e["beats_baseline"] else ""))
        rows.append(row)
    return head, rows


def _html_table(
    head: Sequence[str], rows: Sequence[Sequence[str]], classes: Sequence[str] = ()
) -> str:
    esc = html.escape
    out = ["<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in head) + "</tr>"]
    for i, r in enumerate(rows):
        cls = f" class='{classes[i]}'" if i < len(classes) and classes[i] else ""
        out.append(f"<tr{cls}>" + "".join(f"<td>{esc(str(v))}</td>" for v in r) + "</tr>")
    return "".join(out) + "</table>"


# -- figures ----------------------------------------------------------------------------------
def _figures(card: Scorecard) -> dict[str, bytes]:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = {}
    for name, draw in (
        ("criteria.png", _criteria_bars),
        ("pareto.png", _pareto),
        ("robustness.png", _robustness_hist),
    ):
        fig = draw(card)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
        plt.close(fig)
        out[name] = buf.getvalue()
    return out


def _colours(card: Scorecard) -> dict[str, Any]:
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10")
    return {c["name"]: cmap(i % 10) for i, c in enumerate(card.controllers)}


def _common_scenarios(card: Scorecard) -> set[tuple[str, str]]:
    """The (car, scenario) pairs every controller ran without a loss: the set on which their
    means compare like with like (a controller's own non-lost set would leave out exactly
    the hard roads it lost)."""
    sets = [
        {(e["car"], e["scenario"]) for e in c["scenarios"] if not e["loss"]}
        for c in card.controllers
    ]
    return set.intersection(*sets) if sets else set()


def _criteria_bars(card: Scorecard) -> Any:
    """Per criterion, each controller's geometric-mean ratio to passive over the scenarios no
    controller lost (the peak force, which passive does not have, as a mean in N); each
    controller's losses are counted above its bar."""
    import matplotlib.pyplot as plt

    keys = ("a_w", "a_w_seat", "vdv", "travel_rms", "tyre_rms", "force_peak")
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), constrained_layout=True)
    colours = _colours(card)
    names = [c["name"] for c in card.controllers]
    common = _common_scenarios(card)
    for ax, key in zip(axes.flat, keys, strict=True):
        unit = card.data["criteria"][key]["unit"]
        ratio = key != "force_peak"
        for i, c in enumerate(card.controllers):
            cells = [e for e in c["scenarios"] if (e["car"], e["scenario"]) in common]
            if ratio:
                vals = [e["vs_passive"][key] for e in cells if e["vs_passive"][key]]
                value = math.exp(sum(math.log(v) for v in vals) / len(vals)) if vals else 0.0
            else:
                vals = [e["criteria"][key] for e in cells if e["criteria"][key] is not None]
                value = sum(vals) / len(vals) if vals else 0.0
            losses = sum(e["loss"] for e in c["scenarios"])
            ax.bar(i, value, color=colours[c["name"]])
            if losses:
                ax.annotate(f"{losses} lost", (i, value), ha="center", va="bottom", fontsize=7,
                            color="red")  # fmt: skip
        if ratio:
            ax.axhline(1.0, color="grey", lw=0.8)
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
        what = f"{key} / passive's" if ratio else f"{key} ({unit})"
        ax.set_title(what, fontsize=9)
    fig.suptitle(
        f"Criteria by controller on the {len(common)} scenarios no controller lost (lower is "
        "better; ratios: geometric mean; red: each controller's lost scenarios, not shown)"
    )
    return fig


def _pareto(card: Scorecard) -> Any:
    """a_w against RMS tyre load and against RMS travel, each relative to passive on the same
    car and scenario; losses drawn as crosses."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5), constrained_layout=True)
    colours = _colours(card)
    for ax, key, label in (
        (axes[0], "tyre_rms", "RMS dynamic tyre load / passive's"),
        (axes[1], "travel_rms", "RMS travel / passive's"),
    ):
        for c in card.controllers:
            xs: list[float] = []
            ys: list[float] = []
            lx: list[float] = []
            ly: list[float] = []
            for e in c["scenarios"]:
                x, y = e["vs_passive"][key], e["vs_passive"]["a_w"]
                if x is None or y is None:
                    continue
                (lx if e["loss"] else xs).append(x)
                (ly if e["loss"] else ys).append(y)
            ax.scatter(xs, ys, s=18, color=colours[c["name"]], label=c["name"], alpha=0.8)
            if lx:
                ax.scatter(lx, ly, s=30, marker="x", color=colours[c["name"]])
        ax.axhline(1.0, color="grey", lw=0.8)
        ax.axvline(1.0, color="grey", lw=0.8)
        ax.set_xlabel(label)
        ax.set_ylabel("a_w / passive's")
    axes[0].legend(fontsize=8)
    n_lost = sum(e["loss"] for c in card.controllers for e in c["scenarios"])
    fig.suptitle(
        f"Comfort against road holding and travel, every car and scenario (x: a lost "
        f"scenario, {n_lost} in all; lower left is better)"
    )
    return fig


def _robustness_hist(card: Scorecard) -> Any:
    """a_w over the tolerance draws per controller; failed draws counted in the legend."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 5), constrained_layout=True)
    colours = _colours(card)
    any_draws = False
    every = [v for c in card.controllers for r in c["robustness"].values() for v in r["a_w"]
             if v is not None]  # fmt: skip
    bins: Any = 20
    if every and max(every) > min(every):
        import numpy as np

        bins = np.linspace(min(every), max(every), 41)  # one set of bins: comparable counts
    for c in card.controllers:
        for car, r in c["robustness"].items():
            vals = [v for v in r["a_w"] if v is not None]
            bad = r["draws"] - r["stable_valid"]
            any_draws = True
            ax.hist(
                vals,
                bins=bins,
                histtype="step",
                lw=1.5,
                color=colours[c["name"]],
                label=f"{c['name']} ({car}): {r['stable_valid']}/{r['draws']} stable and valid"
                + (f", {bad} not" if bad else ""),
            )
    if not any_draws:
        ax.text(0.5, 0.5, "this suite has no tolerance box", ha="center", transform=ax.transAxes)
    ax.set_xlabel("a_w at the centre of gravity (m/s^2) over the tolerance draws")
    ax.set_ylabel("draws")
    ax.legend(fontsize=8)
    ax.set_title(
        "Robustness: comfort over the tolerance box (refused and invalid draws in the legend)"
    )
    return fig
