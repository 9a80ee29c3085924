"""The kernels' first compilation, moved off the critical path.

A fresh install has no numba cache: the first run of a process compiles the fast engine's
kernels (about 20 s on the 2-core machine) before anything runs. A command that has other
work first (``reproduce`` solving its designs, ``bench`` making its controllers) calls
:func:`warm_kernels_in_background`, which compiles them into numba's on-disk cache in a
child process while the parent works, when that cache does not hold them yet; the first
run (:func:`ridelab.simulation.load_kernels`) waits for the child to say the
one-run kernels are cached and then loads them (under a second), while the child goes on
to the batch kernels (:func:`ridelab.simulate_batch`'s), which the first batch and a
study's workers wait for. Nothing depends on it but time: if the child cannot
start or fails, the parent compiles as before, and numba writes its cache files atomically,
so two processes compiling at once cannot corrupt it.
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import time

__all__ = [
    "compiling_in_background",
    "kernels_cached",
    "wait_for_kernels",
    "warm_kernels_in_background",
]

_CHILD: list[subprocess.Popen] = []
_READY = "one-run kernels cached"
_SAID_READY: list[subprocess.Popen] = []  # children that said so (their line was read)

_WARM_UP = (
    "from ridelab.simulation._kernel import warm_up; warm_up(); "
    f"print({_READY!r}, flush=True); "
    "import os; os.nice(19); "
    "from ridelab.simulation._kernel_batch import warm_up_batch; warm_up_batch()"
)
"""The child's work: the one-run kernels, a line saying they are cached, then, at the
lowest priority (on the cores the parent leaves idle), the batch kernels
(``simulate_batch``'s), which a first run does not need to wait for."""


def kernels_cached() -> bool:
    """Whether numba's on-disk cache holds a current entry for every kernel that
    :func:`~ridelab.simulation._kernel.warm_up` and
    :func:`~ridelab.simulation._kernel_batch.warm_up_batch` compile (True where that
    cannot be told: the question is only ever one of speed)."""
    from ridelab.simulation import _kernel as K
    from ridelab.simulation import _kernel_batch as KB

    kernels = (K.run_lti, K.run_force_loop, K.output_products, K.output_products_applied,
               K.drive_sampled_gain, KB.run_lti_batch, KB.run_force_loop_batch)  # fmt: skip
    try:  # numba's cache index: empty when missing or stale (the source changed)
        return all(bool(getattr(k, "_cache")._cache_file._load_index()) for k in kernels)  # noqa: B009
    except Exception:  # another numba's internals: assume cached, compile on first use
        return True


def warm_kernels_in_background() -> bool:
    """Start compiling the kernels into numba's cache in a child process, unless they are
    cached or a child is already at it; returns whether one was started.

    The child has one BLAS thread and the parent's ``sys.path`` (so it imports this
    ridelab); it is terminated if the parent exits first.

    Examples
    --------
    Where the kernels are cached already (any run in this process, or an earlier one),
    nothing is started and nothing waits:

    >>> import ridelab
    >>> _ = ridelab.simulate("sun2013-quarter", "passive", "bump", t_end=0.01)
    >>> warm_kernels_in_background(), wait_for_kernels()
    (False, 0.0)
    """
    if _CHILD or kernels_cached():
        return False
    import ridelab

    root = os.path.dirname(os.path.dirname(os.path.abspath(ridelab.__file__)))
    path = os.pathsep.join([root, *(p for p in sys.path if p)])
    env = {**os.environ, "PYTHONPATH": path, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    try:
        child = subprocess.Popen(
            [sys.executable, "-c", _WARM_UP],
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
    except OSError:  # no child: the first run compiles, as without this
        return False
    _CHILD.append(child)
    atexit.register(_stop, child)
    return True


def compiling_in_background() -> bool:
    """Whether a child started by :func:`warm_kernels_in_background` is still compiling the
    kernels: the layers above then compile their own (the metrics') here, on the core the
    wait would leave idle.

    Examples
    --------
    >>> compiling_in_background() in (True, False)
    True
    """
    return any(child.poll() is None for child in _CHILD)


def wait_for_kernels(*, batch: bool = False) -> float:
    """Wait for a background compilation started by :func:`warm_kernels_in_background`, if
    any; the seconds waited (0 without one). Call it before the first run (which needs the
    one-run kernels: the child says when they are cached, and goes on to the batch
    kernels), and with ``batch=True`` before the first :func:`ridelab.simulate_batch` or
    before starting worker processes (which may batch), so that they load the cache
    instead of compiling the kernels again.

    Examples
    --------
    >>> started = warm_kernels_in_background()    # e.g. before solving a design
    >>> waited = wait_for_kernels()               # before the first run
    >>> waited = wait_for_kernels(batch=True)     # before a batch or the workers
    >>> waited >= 0.0 and not _CHILD
    True
    """
    if not _CHILD:
        return 0.0
    t0 = time.perf_counter()
    for child in list(_CHILD):
        if batch:
            child.wait()
            _CHILD.remove(child)
        elif child not in _SAID_READY:
            line = child.stdout.readline() if child.stdout is not None else ""
            _SAID_READY.append(child)
            if line.strip() != _READY:  # it ended (or failed) before: nothing more to wait
                child.wait()
                _CHILD.remove(child)
        if child.poll() is not None and child in _CHILD:
            _CHILD.remove(child)
    return time.perf_counter() - t0


def _stop(child: subprocess.Popen) -> None:
    if child.poll() is None:
        child.terminate()
