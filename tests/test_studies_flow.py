"""The studies flow (issue 28): a study file is parsed once into a plain description,
expansion turns it into runs, execution maps runs to rows, the table types them.

The modules of ridelab.studies are layers with no circle (the order is pinned here), and the
steps' entry points compose into exactly what ``sweep`` does, for a caller that drives the
steps itself.
"""

from __future__ import annotations

import ast
import concurrent.futures as cf
import inspect

import grimp
import pandas as pd
import pytest

from ridelab.studies import _spec, load_study, sweep
from ridelab.studies._execute import check_metric_names, execute, prepare_designs
from ridelab.studies._expand import draws, expand, iter_runs, road_spec, run_inputs
from ridelab.studies._table import build_frame
from ridelab.studies._worker import run_packed

STUDY = {
    "controllers": ["passive", "arc"],
    "roads": {"bump": {"name": "bump", "start": 0.1}, "rough": {"name": "random"}},
    "grid": {"vehicle.M": [1100.0, 1300.0]},
    "random": {"n": 2, "road.seed": {"integers": [0, 1000]}},
    "t_end": 0.3,
    "seed": 5,
}

# Each module of ridelab.studies and the modules of the package it may import: layers, from
# the shared vocabulary (_schema, _outcomes) up to the runner that calls every step. A step
# imports the products of the earlier ones (Study, Run) and what it hands its results to,
# never the runner. The description (_spec) names _expand only inside its convenience
# methods and for typing; expansion reads a study through its own RunSpace protocol, so the
# two form no circle.
MAY_IMPORT = {
    "_schema": set(),
    "_outcomes": set(),
    "_expand": {"_schema"},
    "_spec": {"_schema", "_expand"},
    "_parse": {"_schema", "_spec", "_expand"},
    "_table": {"_schema", "_outcomes", "_spec", "_expand"},
    "_store": {"_spec"},
    "_worker": {"_spec", "_expand", "_table"},
    "_backends": {"_worker"},
    "_execute": {"_schema", "_spec", "_expand", "_table", "_worker", "_backends"},
    "_runner": {
        "_parse",
        "_spec",
        "_expand",
        "_execute",
        "_backends",
        "_store",
        "_table",
        "_outcomes",
    },
}


def _studies_graph() -> dict[str, set[str]]:
    graph = grimp.build_graph("ridelab", include_external_packages=False, cache_dir=None)
    prefix = "ridelab.studies."
    return {
        m[len(prefix) :]: {
            i[len(prefix) :]
            for i in graph.find_modules_directly_imported_by(m)
            if i.startswith(prefix)
        }
        for m in graph.modules
        if m.startswith(prefix)
    }


def test_the_modules_of_studies_import_only_their_layers():
    graph = _studies_graph()
    assert set(graph) == set(MAY_IMPORT), "a new module of studies: place it in MAY_IMPORT"
    beyond = {m: sorted(graph[m] - MAY_IMPORT[m]) for m in graph if graph[m] - MAY_IMPORT[m]}
    assert beyond == {}, f"imports against the flow: {beyond}"


def test_the_description_does_not_load_its_expansion():
    """``_spec`` imports ``_expand`` only inside the conveniences and under TYPE_CHECKING:
    a Study is plain data whose module-level imports stop at the schema."""
    tree = ast.parse(inspect.getsource(_spec))
    top = [n for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom)]
    assert top and not any(getattr(n, "module", "") == "ridelab.studies._expand" for n in top)


def test_the_study_conveniences_are_the_expansion_step():
    study = load_study(STUDY)
    runs = expand(study)
    assert len(runs) == study.n_runs == 2 * 2 * 2 * 2  # grid x draws x roads x controllers
    assert study.runs() == runs == list(iter_runs(study))
    assert [r.run_id for r in runs] == list(range(study.n_runs))
    assert all(study.inputs(r) == run_inputs(study, r) for r in runs)
    assert study.draws(1) == draws(study, 1)
    assert study.road("rough") is road_spec(study, "rough")
    with pytest.raises(KeyError):
        road_spec(study, "nowhere")


class _InProcess:
    """A backend that runs each chunk in this process as it is submitted: the smallest
    thing the Backend contract of ridelab.studies._backends asks for."""

    name = "in-process"
    attributes_losses = True
    max_attempts = 1
    parallelism = 1
    max_inflight = 2

    def __init__(self) -> None:
        self.submitted = 0

    def submit(self, payload: bytes) -> cf.Future:
        self.submitted += 1
        fut: cf.Future = cf.Future()
        fut.set_result(run_packed(payload))
        return fut

    def wait(self, futures):
        return [f for f in futures if f.done()]

    @staticmethod
    def is_loss(exc: BaseException) -> bool:
        return False

    def abort(self, futures) -> None:
        pass

    def close(self) -> None:
        pass


def test_the_steps_driven_by_hand_give_the_table_sweep_gives():
    study = load_study(STUDY)
    runs = expand(study)
    designs = prepare_designs(study, runs)
    assert len(designs) == 2  # one design per vehicle.M; the passive car needs none
    check_metric_names(study, runs[0], designs)
    rows, ticks = [], []
    backend = _InProcess()
    execute(study, runs, backend, designs, rows.extend, tick=ticks.append, chunk_size=3)
    assert backend.submitted == 6 and sum(ticks) == len(runs)  # 16 runs in chunks of 3
    by_hand = build_frame(study, rows)
    swept = sweep(study, workers=1)
    assert (by_hand["status"] == "ok").all()
    # the same code on the same inputs; rtol 1e-9, not ==: the workers run BLAS on one
    # thread, this process may not, and a threaded dot product may round differently
    pd.testing.assert_frame_equal(by_hand, swept, check_exact=False, rtol=1e-9)
