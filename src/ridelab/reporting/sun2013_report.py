"""The reproduction report: tables (CSV + Markdown), figures, ``report.md`` and a
self-contained ``report.html`` (figures embedded), written atomically into one folder.

The report is built once as a list of blocks (:mod:`~ridelab.reporting.sun2013_blocks`,
its tables from :mod:`~ridelab.reporting.sun2013_tables`) and rendered twice
(:mod:`~ridelab.reporting.report_render`), so the Markdown and the HTML always say the same
thing; this module writes the files.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

from ridelab._files import atomic_write_text
from ridelab.config import config_to_dict
from ridelab.reporting.report_render import md_table, render_html, render_md
from ridelab.reporting.sun2013_blocks import _blocks, _comfort_blocks
from ridelab.reporting.sun2013_blocks import random_walk_ms as random_walk_ms
from ridelab.reporting.sun2013_figures import FIGURES, _pyplot, drawing_tasks, figure_paths
from ridelab.reporting.sun2013_tables import baseline_rows, robustness_rows, table1_rows

__all__ = ["OUTPUT_FILES", "write_reproduction"]

OUTPUT_FILES = (
    "report.md",
    "report.html",
    "table1.csv",
    "table1.md",
    "table1_seeds.csv",
    "theta1_mismatch.csv",
    "comfort.csv",
    "baselines.csv",
    "baselines.md",
    "stationary.csv",
    "real_actuator.csv",
    "robustness.csv",
    "robustness_map.png",
    "frequency_response.png",
    "frequency_response.csv",
    *(f"{name}.{ext}" for name in FIGURES for ext in ("png", "pdf")),
)
"""Every file ``write_reproduction`` writes (plus optional comfort / frequency outputs)."""


def write_reproduction(
    rep: Any,
    out_dir: str | Path,
    *,
    extras: list[tuple[Any, ...]] | None = None,
    scorecard: Any = None,
    workers: int | None = None,
) -> list[Path]:
    """Write tables, figures, ``report.md`` and ``report.html`` of a reproduction.

    Everything is written into a fresh staging folder inside ``out_dir`` and moved into
    place only when all of it is written, with ``manifest.json`` naming every file and the
    hash of the configuration and scenario (files of an earlier reproduction that this one
    does not write are removed). ``out_dir`` is locked meanwhile: a concurrent writer fails
    with an OutputError, so two reproductions never mix; a failure (a full disk) leaves
    ``out_dir`` as it was.

    Parameters
    ----------
    rep : Reproduction
    out_dir : output folder (created).
    extras : further report blocks (e.g. a comfort table), inserted after Table I.
    scorecard : a bench :class:`~ridelab.benchmark.Scorecard` (``ridelab reproduce``: the
        paper's controllers on the standard suite): its files go to ``bench/`` with the
        rest, and the report gains its headlines and ranking.
    workers : how many processes share the drawing (None: the cores; 1: all here).

    Returns
    -------
    The paths written.
    """
    from ridelab._files import staged_output
    from ridelab._fork import checked_processes

    workers = checked_processes(workers, "workers")  # before anything is written
    with staged_output(
        out_dir, writer="ridelab reproduce", config_hash=reproduction_hash(rep)
    ) as stage:
        blocks = list(extras or [])
        if scorecard is not None:
            from ridelab.reporting.scorecard import scorecard_blocks, write_scorecard_files

            blocks += scorecard_blocks(scorecard, "bench/scorecard.html")
            written_bench = write_scorecard_files(scorecard, stage.dir / "bench")
        else:
            written_bench = []
        written = _write_reproduction_files(rep, stage.dir, blocks, workers) + written_bench
    return [stage.final(p) for p in written]


def reproduction_hash(rep: Any) -> str:
    """Hash of what a reproduction was made from: its configuration and scenario."""
    import dataclasses

    from ridelab._files import config_hash

    scenario = rep.scenario
    if dataclasses.is_dataclass(scenario) and not isinstance(scenario, type):
        scenario = dataclasses.asdict(scenario)
    return config_hash({"config": config_to_dict(rep.config), "scenario": scenario})


def _write_reproduction_files(
    rep: Any, out: Path, extras: list[tuple[Any, ...]] | None, workers: int | None = None
) -> list[Path]:
    written: list[Path] = []
    table_text = md_table(*table1_rows(rep.table1))
    for name, df in (("table1", rep.table1), ("table1_seeds", rep.table1_seeds),
                     ("theta1_mismatch", rep.mismatch)):  # fmt: skip
        written.append(atomic_write_text(out / f"{name}.csv", df.to_csv(index=False)))
    written.append(atomic_write_text(out / "table1.md", table_text + "\n"))
    for name, df, why in (
        ("stationary", rep.stationary, "no stationary-road runs in this reproduction"),
        ("real_actuator", rep.real, f"not made: {rep.real_skipped}"),
    ):
        text = df.to_csv(index=False) if df is not None else f"status\n{why}\n"
        written.append(atomic_write_text(out / f"{name}.csv", text))
    if rep.baselines is not None:
        written.append(atomic_write_text(out / "baselines.csv", rep.baselines.to_csv(index=False)))
        written.append(
            atomic_write_text(out / "baselines.md", md_table(*baseline_rows(rep.baselines)) + "\n")
        )
    # every drawing (the figures, the stability map, the frequency report) shared out over
    # the cores: they are most of the writing time
    from ridelab._fork import run_shared
    from ridelab.reporting.frequency_plot import FREQUENCY_FILES, write_frequency_report

    tasks = drawing_tasks(rep, out)
    figures = figure_paths(out)
    for paths in figures.values():
        written += paths
    if rep.robustness is not None:
        from ridelab.reporting.robustness import plot_stability_map

        rob_path = out / "robustness_map.png"
        arc = rep.robustness["margins"].get("arc")
        tasks.append((0.25, partial(plot_stability_map, arc, rep.robustness["map"], rob_path,
                                    message="no map: the ARC margins failed")))  # fmt: skip
        figures = {**figures, "robustness_map": [rob_path]}
        written.append(rob_path)
        header, rows = robustness_rows(rep.robustness)
        csv = "\n".join(",".join(f'"{c}"' for c in r) for r in [header, *rows]) + "\n"
        written.append(atomic_write_text(out / "robustness.csv", csv))
    tasks.append((1.45, partial(write_frequency_report, rep.config, out,
                                controllers=("passive", "ideal", "arc"))))  # fmt: skip
    # matplotlib imported here, before the fork: each child inherits it (about 0.4 s a
    # process otherwise, on the first figure it draws)
    _pyplot()
    run_shared(tasks, processes=workers)
    freq_paths = [out / name for name in FREQUENCY_FILES]
    comfort_blocks, comfort = _comfort_blocks(rep, freq_paths[0])
    written.append(atomic_write_text(out / "comfort.csv", comfort.to_csv()))
    written += freq_paths
    blocks = _blocks(rep, figures, comfort_blocks + (extras or []))
    written.append(atomic_write_text(out / "report.md", render_md(blocks, out)))
    written.append(atomic_write_text(out / "report.html", render_html(blocks)))
    return written
