"""``simulate_batch``: many runs integrated together, each equal to its ``simulate``.

A batch is planned run by run, as :func:`~ridelab.simulation.simulate` plans one
(:func:`~ridelab.simulation._api.plan_run`: every check, the road, the grid); the fast runs
whose loops share a structure (the runner, the step, the grid and every matrix's shape) are
then integrated by one compiled call over all of them, in parallel over the runs
(:mod:`ridelab.simulation._kernel_batch`), and each is finished as ``simulate`` finishes a
run (:func:`~ridelab.simulation._api.finish_run`: the output products, the stability facts,
the divergence checks). A run the compiled call leaves before its end (its estimate
theta_hat drifted and the loop must be re-formed, or a wheel left the road on a flight
pattern not formed yet) goes on alone from where it stopped, by the code a run alone takes
there. What is not batched runs alone: a sampled law (it returns to Python every sample),
the scipy path, and any run that shares its structure with no other.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab._fork import cores
from ridelab.errors import InvariantError, RidelabError, SimulationError
from ridelab.roads import Road
from ridelab.simulation import _kernel as K
from ridelab.simulation import _kernel_batch as KB
from ridelab.simulation._api import RunPlan, finish_run, integrate, plan_run
from ridelab.simulation._engine import FastPlan, Raw, run_plan
from ridelab.simulation._fast_force_loop import (
    ForceLoopRun,
    begin_force_loop,
    drive_force_loop,
    force_loop_raw,
    law_record,
)
from ridelab.simulation._fast_linear import LinearRun, begin_linear, drive_linear, linear_raw
from ridelab.simulation._prepared import Fast, PreparedLoop, Solver
from ridelab.simulation._raw import RunRows
from ridelab.simulation._result import SimResult

__all__ = ["BATCH_MAX_RUNS", "cores", "simulate_batch"]

BATCH_MAX_RUNS = 256
"""Runs planned and integrated at a time: a longer batch is taken this many runs at a
time, in order (a run's road and records are made for its slice; the results hold their
own memory afterwards)."""

_ERRORS = ("raise", "return")


def simulate_batch(
    loops: PreparedLoop | Sequence[PreparedLoop],
    roads: str | Road | Sequence[str | Road] = "bump",
    *,
    road_options: Mapping[str, Any] | Sequence[Mapping[str, Any] | None] | None = None,
    seeds: int | Sequence[int | None] | None = None,
    x0: np.ndarray | Sequence[np.ndarray | None] | None = None,
    f0: np.ndarray | Sequence[np.ndarray | None] | None = None,
    t_end: float = 5.0,
    output_dt: float = 1e-3,
    dt: float | None = None,
    method: str | Solver = "fast",
    allow_unstable: bool = False,
    threads: int | None = None,
    errors: str = "raise",
) -> list[SimResult | RidelabError]:
    """Simulate many runs at once; each result equals the one :func:`simulate` gives.

    Run ``j`` is ``simulate(loops[j], road=roads[j], road_options=road_options[j],
    seed=seeds[j], x0=x0[j], f0=f0[j], t_end=..., ...)``: every argument that is a sequence
    gives one value per run (all such sequences have the same length, the number of runs),
    and any other is shared by every run. The fast runs whose closed loops share a
    structure (the same kind of law and the same matrix shapes: one controller kind on one
    kind of car, whatever its parameters, roads or seeds) are integrated by one compiled
    call, in parallel over the runs; the others run one at a time. Batched or not, a run is
    the same arithmetic as the run alone, so its result is equal to ``simulate``'s bit for
    bit but for ``info["wall_s"]``.

    Parameters
    ----------
    loops
        A :class:`~ridelab.simulation.PreparedLoop` (:func:`ridelab.prepare`: a controller
        on a plant), or one per run. Runs sharing a loop share its matrices.
    roads
        A road name or :class:`~ridelab.roads.Road`, or one per run.
    road_options
        Keywords of a named road (``{"seed": 3}``), or one mapping (or None) per run.
    seeds
        The seed of a sampled law's random streams, or one per run.
    x0, f0
        Initial car state (2n,) and actuator forces (m,), or one per run (a sequence, or a
        2-D array with a row per run); zeros by default.
    t_end, output_dt, dt, method, allow_unstable
        As in :func:`simulate`, shared by every run.
    threads
        Threads the batched runs are shared out to, each integrating its share in one
        compiled call without the GIL (default: the cores this process may use). Where
        processes share out the work already (a study's workers), pass 1.
    errors
        ``"raise"`` (default): the first run that ``simulate`` would refuse or that fails
        raises its error, its index in front. ``"return"``: that run's place in the list
        holds its :class:`~ridelab.errors.RidelabError` and the other runs go on.

    Returns
    -------
    list
        One :class:`SimResult` per run, in the order given (with ``errors="return"``, a
        :class:`~ridelab.errors.RidelabError` in place of a run that failed). Each result's
        ``info["batch"]`` says how many runs were integrated with it (1: alone) and on how
        many threads; ``info["wall_s"]`` is its share of their time.

    Examples
    --------
    ARC over the paper's random road, three seeds on one prepared loop:

    >>> import ridelab
    >>> loop = ridelab.prepare("sun2013", "arc")
    >>> runs = simulate_batch(loop, "random", road_options=[{"seed": s} for s in (1, 2, 3)],
    ...                       t_end=2.0)
    >>> [r.info["batch"]["runs"] for r in runs]
    [3, 3, 3]
    >>> alone = ridelab.simulate(loop, road="random", road_options={"seed": 2}, t_end=2.0)
    >>> bool((alone.x == runs[1].x).all() and (alone.f == runs[1].f).all())
    True
    """
    if errors not in _ERRORS:
        raise SimulationError(f"errors must be one of {', '.join(_ERRORS)}, got {errors!r}")
    n_threads = _threads(threads)
    given: dict[str, Any] = {"loops": loops, "roads": roads, "road_options": road_options,
                             "seeds": seeds, "x0": x0, "f0": f0}  # fmt: skip
    n = _n_runs(**given)
    per_run: dict[str, list[Any]] = {
        k: [v] * n if _ONE_VALUE[k](v) else list(v) for k, v in given.items()
    }
    for j, loop in enumerate(per_run["loops"]):
        if not isinstance(loop, PreparedLoop):
            raise SimulationError(
                f"loops[{j}] must be a PreparedLoop (ridelab.prepare(config, controller)), "
                f"got {type(loop).__name__}"
            )
    out: list[SimResult | RidelabError | None] = [None] * n
    # BATCH_MAX_RUNS runs at a time, planned, integrated and finished: a run's road and
    # plan are held only while its slice runs
    for lo in range(0, n, BATCH_MAX_RUNS):
        plans: dict[int, RunPlan] = {}
        for j in range(lo, min(n, lo + BATCH_MAX_RUNS)):
            try:
                plans[j] = plan_run(
                    per_run["loops"][j], road=per_run["roads"][j], t_end=t_end,
                    output_dt=output_dt, dt=dt, method=method,
                    road_options=per_run["road_options"][j], x0=per_run["x0"][j],
                    f0=per_run["f0"][j], seed=per_run["seeds"][j],
                    allow_unstable=allow_unstable,
                )  # fmt: skip
            except RidelabError as exc:
                out[j] = _failed(j, exc, errors)
        groups: dict[tuple, list[tuple[int, FastPlan]]] = {}
        for j, plan in plans.items():
            if not isinstance(plan.solver, Fast):
                out[j] = _alone(j, plan, errors)
                continue
            try:
                fast = plan.fast_plan()
            except RidelabError as exc:
                out[j] = _failed(j, exc, errors)
                continue
            groups.setdefault(_structure(fast), []).append((j, fast))
        for key, part in groups.items():
            if key[0] == "alone" or len(part) == 1:
                for j, fast in part:
                    out[j] = _alone(j, plans[j], errors, fast)
                continue
            used = min(n_threads, len(part))
            t0 = time.perf_counter()
            raws = _integrate_together([f for _, f in part], key[0], used)
            share = (time.perf_counter() - t0) / len(part)
            facts = {"batch": {"runs": len(part), "threads": used}}
            for (j, _), raw in zip(part, raws, strict=True):
                out[j] = _finished(j, plans[j], raw, share, facts, errors)
    missing = [j for j, r in enumerate(out) if r is None]
    if missing:
        raise InvariantError(f"runs {missing} of the batch were neither run nor refused")
    return [r for r in out if r is not None]


def _threads(threads: int | None) -> int:
    if threads is None:
        return cores()
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise SimulationError(f"threads must be an integer >= 1, got {threads!r}")
    return int(threads)


def _one_state(v: Any) -> bool:
    return v is None or (isinstance(v, np.ndarray) and v.ndim == 1)


_ONE_VALUE = {
    "loops": lambda v: isinstance(v, PreparedLoop),
    "roads": lambda v: isinstance(v, str | Road),
    "road_options": lambda v: v is None or isinstance(v, Mapping),
    "seeds": lambda v: v is None or isinstance(v, int | np.integer),
    "x0": _one_state,
    "f0": _one_state,
}
"""Per argument of :func:`simulate_batch`: whether a value is one value shared by every run
(anything else is a sequence of one per run)."""


def _n_runs(**args: Any) -> int:
    """The number of runs: the common length of the arguments given one value per run."""
    lengths = {}
    for name, value in args.items():
        if _ONE_VALUE[name](value):
            continue
        try:
            lengths[name] = len(value)
        except TypeError:
            raise SimulationError(
                f"{name} must be one value or a sequence of one per run, got {type(value).__name__}"
            ) from None
    if len(set(lengths.values())) > 1:
        said = ", ".join(f"{k} has {v}" for k, v in lengths.items())
        raise SimulationError(f"the per-run arguments must have one length: {said}")
    n = next(iter(lengths.values()), 1)
    if n < 1:
        raise SimulationError("a batch needs at least one run; the per-run arguments are empty")
    return n


def _failed(j: int, exc: RidelabError, errors: str) -> RidelabError:
    if errors == "raise":
        raise type(exc)(f"run {j}: {exc}") from exc
    return exc


def _alone(j: int, plan: RunPlan, errors: str, fast: FastPlan | None = None) -> Any:
    """Run ``plan`` alone, as :func:`simulate` does (``fast``: its fast plan, made)."""
    try:
        t0 = time.perf_counter()
        raw = integrate(plan) if fast is None else run_plan(fast)
        return finish_run(plan, raw, time.perf_counter() - t0, {"batch": {"runs": 1, "threads": 1}})
    except RidelabError as exc:
        return _failed(j, exc, errors)


def _finished(
    j: int, plan: RunPlan, raw: Raw, wall: float, facts: dict[str, Any], errors: str
) -> SimResult | RidelabError:
    try:
        return finish_run(plan, raw, wall, facts)
    except RidelabError as exc:
        return _failed(j, exc, errors)


# ----------------------------------------------------------------------------- stacking


def _structure(fast: FastPlan) -> tuple:
    """What runs must share to be integrated by one call: the runner, the grid and the
    shape of every array the kernel reads (``("alone",)``: not batched)."""
    if fast.kind == "sampled":
        return ("alone",)
    start = fast.start
    loop, step = start.loop, start.disc.step(start.h)
    common = (start.n_steps, start.sub, start.h, start.W.shape, start.Wd.shape,
              *(a.shape for a in step[1:]))  # fmt: skip
    if fast.kind == "linear" and not loop.n_p:
        return ("lti", *common)
    law = law_record(loop) if fast.kind == "force-loop" else K.no_law()
    return ("force-loop", fast.kind, *common, loop.n_states, loop.n_f, loop.n_p,
            law.m, law.n_read, law.n_road, law.f_off, law.v_off, law.relin_tol,
            law.KT.shape, law.KET.shape)  # fmt: skip


@dataclass(eq=False)
class _Stacks:
    """One call's per-run arrays (every run's records are rows of these)."""

    out: np.ndarray
    out_th: np.ndarray
    out_u: np.ndarray
    counters: np.ndarray
    S: np.ndarray
    TH: np.ndarray

    @classmethod
    def empty(cls, k: int, n_out: int, ns: int, m: int) -> _Stacks:
        return cls(
            np.empty((k, n_out, ns)), np.empty((k, n_out)), np.empty((k, n_out, m)),
            np.zeros((k, 3), dtype=np.int64), np.empty((k, ns)), np.empty((k, 1)),
        )  # fmt: skip

    def rows(self, j: int) -> RunRows:
        return RunRows(self.out[j], self.out_th[j], self.out_u[j], self.counters[j], self.S[j],
                       self.TH[j])  # fmt: skip


def _integrate_together(fasts: list[FastPlan], kind: str, threads: int) -> list[Raw]:
    """The :class:`Raw` of each of ``fasts`` (one structure), integrated by one call."""
    from ridelab.simulation._warm import wait_for_kernels

    wait_for_kernels(batch=True)  # a background compilation of the batch kernels, if any
    first = fasts[0].start
    k, n_out, ns = len(fasts), len(first.t_out), first.loop.n_states
    m_u = first.loop.n_f if fasts[0].kind == "force-loop" else 0
    stacks = _Stacks.empty(k, n_out, ns, m_u)
    runs: list[ForceLoopRun | LinearRun] = []
    for j, f in enumerate(fasts):
        begin = begin_force_loop if f.kind == "force-loop" else begin_linear
        runs.append(begin(f.start, stacks.rows(j)))
    # the loops the runs share, each once, and the loop of each run
    index: dict[int, int] = {}
    first_run: list[int] = []  # of each loop
    for j, f in enumerate(fasts):
        if id(f.start.loop) not in index:
            index[id(f.start.loop)] = len(first_run)
            first_run.append(j)
    loops = [fasts[j] for j in first_run]
    li = np.array([index[id(f.start.loop)] for f in fasts], dtype=np.int64)
    steps = [f.start.disc.step(f.start.h) for f in loops]
    W = np.stack([f.start.W for f in fasts])
    Wd = np.stack([f.start.Wd for f in fasts])
    h, n_steps, sub = first.h, first.n_steps, first.sub

    def stack(records: list[Any], field: str) -> np.ndarray:
        return np.ascontiguousarray(np.stack([getattr(r, field) for r in records]))

    PhiT, GT, Gn1T, Gn2T, GhT = (stack(steps, f) for f in ("PhiT", "GT", "Gn1T", "Gn2T", "GhT"))
    kout = np.full(k, n_steps, dtype=np.int64)
    miss = np.zeros((k, 1), dtype=np.int64)
    if kind == "lti":

        def call(js: np.ndarray) -> None:
            KB.run_lti_batch(js, stacks.S, n_steps, sub, li, h, PhiT, GT, Gn1T, Gn2T, GhT, W,
                             Wd, stacks.out)  # fmt: skip

    else:
        laws = [law_record(f.start.loop) if f.kind == "force-loop" else K.no_law()
                for f in loops]  # fmt: skip
        els = [runs[j].el for j in first_run]  # a loop's tables are shared by its runs
        law0, el0 = laws[0], els[0]
        KT, KET, prm = (stack(laws, f) for f in ("KT", "KET", "prm"))
        PE, TT, PhiA, GA, Gn1A, Gn2A, GhA, have = (
            stack(els, f) for f in ("PE", "TT", "PhiA", "GA", "Gn1A", "Gn2A", "GhA", "have")
        )

        def call(js: np.ndarray) -> None:
            KB.run_force_loop_batch(
                js, stacks.S, stacks.TH, n_steps, li, h, PhiT, GT, Gn1T, Gn2T, GhT, W, Wd,
                law0.m, law0.n_read, KT, KET, law0.n_road, prm, law0.f_off, law0.v_off,
                law0.relin_tol, PE, TT, el0.nb, el0.p_off, PhiA, GA, Gn1A, Gn2A, GhA, el0.n1,
                el0.n2, have, miss, sub, stacks.out, stacks.out_th, stacks.out_u,
                stacks.counters, kout,
            )  # fmt: skip

    # each thread a share of the runs, dealt round-robin (neighbours are alike in cost)
    shares = [np.arange(t, k, threads, dtype=np.int64) for t in range(min(threads, k))]
    if len(shares) == 1:
        call(shares[0])
    else:
        with ThreadPoolExecutor(len(shares)) as pool:
            list(pool.map(call, shares))
    for run, flag in zip(runs, miss[:, 0], strict=True):
        run.el.miss[0] = flag
    raws = []
    for run, reached in zip(runs, kout, strict=True):
        run.k = int(reached)
        if isinstance(run, ForceLoopRun):
            drive_force_loop(run, called=True)
            raws.append(force_loop_raw(run))
        else:
            drive_linear(run, called=True)
            raws.append(linear_raw(run))
    return raws
