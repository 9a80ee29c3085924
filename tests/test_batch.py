"""``simulate_batch``: many runs in one compiled call per thread, each equal to ``simulate``.

The reference is the one-run path: every batched run is compared with ``simulate`` of the
same arguments, run here, bit for bit (the batch rebuilds the same records from its stacks
and calls the same kernel on them, so nothing but a wrong index or a shared buffer could
make them differ, and exact equality catches both). The cases cover every runner the batch
groups (a force loop, a linear loop with and without plant elements) and the ones it leaves
alone (a sampled law), the two ways a batched run leaves the compiled call early (a flight
pattern not formed yet; theta_hat drifting out of the re-linearisation band), distinct cars
in one call, and the errors."""

from __future__ import annotations

import numpy as np
import pytest

import ridelab
from ridelab.config import apply_overrides, load_config
from ridelab.errors import RidelabError, SimulationError

ARRAYS = ("t", "x", "x_dot", "road", "f", "fa", "u", "theta_hat")
NOT_COMPARED = ("wall_s", "batch", "compile_s")  # the time a run took, and how it was run


def same_run(a: ridelab.SimResult, b: ridelab.SimResult) -> None:
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.extra.keys() == b.extra.keys()
    for name in a.extra:
        np.testing.assert_array_equal(a.extra[name], b.extra[name], err_msg=name)
    ia = {k: v for k, v in a.info.items() if k not in NOT_COMPARED}
    ib = {k: v for k, v in b.info.items() if k not in NOT_COMPARED}
    assert ia == ib


def alone(loops, roads, options, **kw):
    return [
        ridelab.simulate(lp, road=r, road_options=o, **kw)
        for lp, r, o in zip(loops, roads, options, strict=True)
    ]


@pytest.mark.parametrize(
    ("preset", "ctrl", "road", "options"),
    [
        # a force loop; three cars (masses) and four roads, so loops are shared and not
        ("sun2013", "arc", "random", {}),
        ("sun2013", "backstepping", "bump", {"start": 0.2}),
        # linear loops without plant elements: run_lti's batch
        ("sun2013", "passive", "random", {}),
        ("sun2013", "lqg", "random", {}),  # a continuous observer-based law
        ("sun2013", "hinf-of", "bump", {"start": 0.2}),  # a dynamic LinearController
        # unilateral tyres and stops on a class D road: wheels fly, patterns formed later
        ("sun2013-real", "passive", "random", {"road_class": "D", "method": "band-limited"}),
        ("sun2013-real", "arc", "random", {"road_class": "D", "method": "band-limited"}),
    ],
)
def test_batched_runs_equal_simulate_bit_for_bit(preset, ctrl, road, options):
    cfg = load_config(preset)
    loops = [ridelab.prepare(cfg, ctrl, plant={"vehicle.M": M}) for M in (1150.0, 1250.0, 1300.0)]
    per_run = [loops[j % 3] for j in range(4)]
    opts = [{**options, **({"seed": j} if road == "random" else {})} for j in range(4)]
    batch = ridelab.simulate_batch(per_run, road, road_options=opts, t_end=3.0, threads=2)
    ref = alone(per_run, [road] * 4, opts, t_end=3.0)
    for a, b in zip(ref, batch, strict=True):
        same_run(a, b)
        assert b.info["batch"] == {"runs": 4, "threads": 2}
    if preset == "sun2013-real":  # the early exits were taken: wheels flew in the batch
        assert max(b.info["n_element_steps"] for b in batch) > 0
        assert max(b.metrics["sim"]["limits"]["lift_off"]["time_fraction"] for b in batch) > 0


def test_runs_that_re_linearise_leave_the_call_and_go_on_alone():
    """Normalised adaptation on a plant with another supply pressure: theta_hat falls to
    its bound (0.4 of theta0) and the loop is re-formed on the way (measured: 7-15 times in
    2 s); the batched runs stop there, go on alone, and still equal simulate."""
    cfg = apply_overrides(load_config("sun2013"), {"controller.adaptation": "normalised"})
    ps = cfg.actuator.Ps
    loops = [ridelab.prepare(cfg, "arc", plant={"actuator.Ps": ps * f}) for f in (0.9, 1.02)]
    batch = ridelab.simulate_batch(loops, "bump", t_end=2.0)
    for lp, b in zip(loops, batch, strict=True):
        assert b.info["n_relinearised"] > 0
        same_run(ridelab.simulate(lp, road="bump", t_end=2.0), b)


def test_a_sampled_law_runs_alone_and_equals_simulate():
    """lq-preview is sampled (its driver returns to the law every sample): not batched."""
    loop = ridelab.prepare("sun2013-quarter", "lq-preview")
    batch = ridelab.simulate_batch(loop, "random", road_options=[{"seed": 1}, {"seed": 2}],
                                   seeds=[5, 6], t_end=1.0)  # fmt: skip
    for j, b in enumerate(batch):
        assert b.info["batch"] == {"runs": 1, "threads": 1}
        same_run(ridelab.simulate(loop, road="random", road_options={"seed": j + 1},
                                  seed=5 + j, t_end=1.0), b)  # fmt: skip


def test_per_run_initial_states_and_one_shared_road_object():
    cfg = load_config("sun2013-quarter")
    loop = ridelab.prepare(cfg, "ideal")
    car = ridelab.build_vehicle(cfg)
    road = ridelab.make_road("bump", car, start=0.1)
    x0 = np.zeros((3, car.n_states))
    x0[:, 0] = [0.0, 0.01, -0.02]
    batch = ridelab.simulate_batch(loop, road, x0=x0, t_end=1.0, threads=3)
    for row, b in zip(x0, batch, strict=True):
        same_run(ridelab.simulate(loop, road=road, x0=row, t_end=1.0), b)
    assert batch[1].x[0, 0] == 0.01 and batch[2].x[0, 0] == -0.02


def test_refused_runs_are_returned_or_raised_with_their_index():
    cfg = load_config("sun2013")
    ok = ridelab.prepare(cfg, "arc")
    # 8 % less ram area than the force loop believes: unstable, refused by simulate
    bad = ridelab.prepare(cfg, "arc", plant={"actuator.A": cfg.actuator.A * 0.92})
    out = ridelab.simulate_batch([ok, bad, ok], "bump", t_end=0.5, errors="return")
    assert isinstance(out[1], SimulationError) and "unstable" in str(out[1])
    same_run(ridelab.simulate(ok, road="bump", t_end=0.5), out[0])
    assert out[2].info["batch"]["runs"] == 2  # the two that could run, in one call
    with pytest.raises(SimulationError, match=r"^run 1: .*unstable"):
        ridelab.simulate_batch([ok, bad, ok], "bump", t_end=0.5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"roads": ["bump", "bump"], "seeds": [1, 2, 3]}, "one length: roads has 2, seeds has 3"),
        ({"roads": []}, "at least one run"),
        ({"threads": 0}, "threads must be an integer >= 1"),
        ({"errors": "ignore"}, "errors must be one of raise, return"),
        ({"roads": 5}, "roads must be one value or a sequence"),
    ],
)
def test_bad_arguments_get_one_line_errors(kwargs, message):
    loop = ridelab.prepare("sun2013-quarter", "passive")
    with pytest.raises(RidelabError, match=message) as err:
        ridelab.simulate_batch(loop, **{"t_end": 0.1, **kwargs})
    assert "\n" not in str(err.value)


def test_a_config_in_place_of_a_prepared_loop_is_refused():
    with pytest.raises(SimulationError, match=r"loops\[0\] must be a PreparedLoop"):
        ridelab.simulate_batch(["sun2013"], "bump", t_end=0.1)  # type: ignore[list-item]


# -- studies: a chunk with threads to spare goes through the batch ----------------------


def test_a_chunk_batched_gives_the_rows_of_its_runs_alone():
    """A study chunk with threads to spare (fewer workers than cores) is integrated by
    simulate_batch; its rows must be the rows of the runs one at a time (a row holds no
    wall time), refused runs included (a ram area up to 10 % below the design's makes most of
    these ARC runs unstable: refused, with the same message)."""
    import pandas as pd

    from ridelab.studies import load_study
    from ridelab.studies._execute import prepare_designs
    from ridelab.studies._expand import expand
    from ridelab.studies._worker import ChunkTask, run_chunk

    area = load_config("sun2013").actuator.A
    study = load_study(
        "examples/theta_monte_carlo.toml",
        overrides={"random.n": 5, "t_end": 1.0,
                   "plant_only": ["theta1", "vehicle.M", "actuator.A"],
                   "random.actuator.A": {"uniform": [0.9 * area, area]}},
    )  # fmt: skip
    runs = tuple(expand(study))
    designs = prepare_designs(study, runs)
    one = pd.DataFrame(run_chunk(ChunkTask(study, runs, designs, {}, threads=1)))
    batched = pd.DataFrame(run_chunk(ChunkTask(study, runs, designs, {}, threads=2)))
    status = one["status"].value_counts().to_dict()
    assert status.get("ok", 0) >= 1 and status.get("refused", 0) >= 1, status
    pd.testing.assert_frame_equal(one, batched)


def test_embedded_workers_leave_their_spare_cores_to_the_batch():
    from ridelab.studies._backends import EmbeddedBackend, default_workers

    cores = default_workers()
    assert EmbeddedBackend(cores).threads_per_task == 1
    assert EmbeddedBackend(1).threads_per_task == cores


def test_a_long_batch_is_taken_a_slice_at_a_time_in_order(monkeypatch):
    from ridelab.simulation import _batch

    monkeypatch.setattr(_batch, "BATCH_MAX_RUNS", 2)
    loop = ridelab.prepare("sun2013-quarter", "passive")
    opts = [{"seed": j} for j in range(5)]
    batch = ridelab.simulate_batch(loop, "random", road_options=opts, t_end=0.5, threads=2)
    assert [b.info["batch"]["runs"] for b in batch] == [2, 2, 2, 2, 1]
    for o, b in zip(opts, batch, strict=True):
        same_run(ridelab.simulate(loop, road="random", road_options=o, t_end=0.5), b)
