"""Compiled kernels that integrate many runs in one call, in parallel over the runs.

Each run of a batch is integrated by the one-run kernel it would be given alone
(:func:`~ridelab.simulation._kernel.run_lti`,
:func:`~ridelab.simulation._kernel.run_force_loop`), on the same records rebuilt from
stacked arrays, so a batched run is the same arithmetic as the run alone, bit for bit. The
records a run reads come from two kinds of stack:

- per *loop* (``q``, the leading axis): the discretisation (``Step``), the law (``Law``)
  and the plant elements' tables (``Elements``), which the runs of one closed loop share;
  ``li[j]`` is the loop of run ``j``;
- per *run* (``j``): the state, theta_hat, the road at the step nodes, the records kept
  (``Outputs``), the flight-pattern flag ``miss`` and the step reached (``kout``).

The runs of one call share their step count and output stride, and every stacked array
its shape (the batcher, :mod:`ridelab.simulation._batch`, groups runs so). A call
integrates the runs listed in ``js``, one after the other, without the GIL: the batcher
runs one call per thread, each on its share of the runs, and each run writes only its own
rows. (Threads of Python's rather than numba's ``parallel=True``: the same speed here,
a tenth of the compile time, and no threading layer that two callers cannot enter at
once.)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ridelab.simulation._kernel import (
    Elements,
    Law,
    Outputs,
    Road,
    Step,
    run_force_loop,
    run_lti,
)

__all__ = ["run_force_loop_batch", "run_lti_batch", "warm_up_batch"]


@njit(cache=True, nogil=True)
def run_lti_batch(
    js: np.ndarray, S0: np.ndarray, n_steps: int, sub: int, li: np.ndarray, h: float,
    PhiT: np.ndarray, GT: np.ndarray, Gn1T: np.ndarray, Gn2T: np.ndarray, GhT: np.ndarray,
    W: np.ndarray,
    Wd: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """:func:`run_lti` of every run ``j`` of ``js``: from ``S0[j]`` on loop ``li[j]``'s
    step, over road ``W[j]``, ``Wd[j]``, into ``out[j]``."""
    for i in range(js.shape[0]):
        j = js[i]
        q = li[j]
        step = Step(h, PhiT[q], GT[q], Gn1T[q], Gn2T[q], GhT[q])
        run_lti(S0[j], n_steps, sub, step, Road(W[j], Wd[j]), out[j])


@njit(cache=True, nogil=True)
def run_force_loop_batch(
    js: np.ndarray, S: np.ndarray, TH: np.ndarray, n_steps: int, li: np.ndarray, h: float,
    PhiT: np.ndarray, GT: np.ndarray, Gn1T: np.ndarray, Gn2T: np.ndarray, GhT: np.ndarray,
    W: np.ndarray,
    Wd: np.ndarray, m: int, n_read: int, KT: np.ndarray, KET: np.ndarray, n_road: int,
    prm: np.ndarray, f_off: int, v_off: int, relin_tol: float, PE: np.ndarray,
    TT: np.ndarray, nb: int, p_off: int, PhiA: np.ndarray, GA: np.ndarray,
    Gn1A: np.ndarray, Gn2A: np.ndarray, GhA: np.ndarray, n1: int, n2: int,
    have: np.ndarray, miss: np.ndarray, sub: int, out: np.ndarray, out_th: np.ndarray,
    out_u: np.ndarray, counters: np.ndarray, kout: np.ndarray,
) -> None:  # fmt: skip
    """:func:`run_force_loop` of every run ``j`` of ``js`` from step 0 (a continuous law: no held
    input), advancing ``S[j]`` and ``TH[j]`` in place; ``kout[j]`` is the step it
    returned (``n_steps``, or where it stopped to be re-linearised or to have a flight
    pattern formed, ``miss[j]`` then set as the one-run kernel sets ``el.miss``)."""
    hv = np.zeros(0)
    for i in range(js.shape[0]):
        j = js[i]
        q = li[j]
        step = Step(h, PhiT[q], GT[q], Gn1T[q], Gn2T[q], GhT[q])
        law = Law(m, n_read, KT[q], KET[q], n_road, prm[q], f_off, v_off, relin_tol)
        el = Elements(PE[q], TT[q], nb, p_off, PhiA[q], GA[q], Gn1A[q], Gn2A[q], GhA[q], n1,
                      n2, have[q], miss[j])  # fmt: skip
        outs = Outputs(sub, out[j], out_th[j], out_u[j], counters[j])
        kout[j] = run_force_loop(S[j], TH[j], 0, n_steps, n_steps, 0.0, step,
                                 Road(W[j], Wd[j]), law, el, outs, hv)  # fmt: skip


def warm_up_batch() -> float:
    """Compile (or load from numba's cache) both batch kernels once, on a two-run batch of a
    tiny loop; returns the seconds it took."""
    import time

    from ridelab.simulation._kernel import N_PRM, P_TH_MAX, P_TH_MIN, P_TH_REF, no_elements

    t0 = time.perf_counter()
    ns, m, n, k = 3, 1, 3, 2
    li = np.zeros(k, dtype=np.int64)
    js = np.arange(k, dtype=np.int64)
    PhiT = np.zeros((1, ns, ns))
    PhiT[0] = np.eye(ns)
    GT, GnT, GhT = np.zeros((1, m, 4, ns)), np.zeros((1, m, ns)), np.zeros((1, 0, ns))
    W = np.zeros((k, n, m))
    out = np.zeros((k, n, ns))
    run_lti_batch(js, np.zeros((k, ns)), 2, 1, li, 1e-3, PhiT, GT, GnT, GnT, GhT, W, W, out)
    prm = np.zeros((1, N_PRM))
    prm[0, [P_TH_REF, P_TH_MIN, P_TH_MAX]] = 1.0
    e = no_elements(ns, m)

    def one(a: np.ndarray) -> np.ndarray:
        return a[None]

    z = np.zeros((1, 0, 0))
    run_force_loop_batch(
        js, np.zeros((k, ns)), np.ones((k, 1)), 2, li, 1e-3, PhiT, GT, GnT, GnT, GhT, W, W, 0, 0,
        z, z, 0, prm, 0, 0, np.inf, one(e.PE), one(e.TT), e.nb, e.p_off, one(e.PhiA),
        one(e.GA), one(e.Gn1A), one(e.Gn2A), one(e.GhA), e.n1, e.n2, one(e.have),
        np.zeros((k, 1), dtype=np.int64), 1, out, np.zeros((k, n)), np.zeros((k, n, 0)),
        np.zeros((k, 3), dtype=np.int64), np.zeros(k, dtype=np.int64),
    )  # fmt: skip
    return time.perf_counter() - t0
