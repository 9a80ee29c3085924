"""A fresh install's first run: the kernels compile in a child process while the parent
works (``simulation._warm``), and the parent then loads them from numba's cache."""

from __future__ import annotations

import os
import subprocess
import sys

import ridelab
from ridelab.simulation import _warm


def test_nothing_is_started_when_the_kernels_are_cached():
    ridelab.simulate("sun2013-quarter", "passive", "bump", t_end=0.01)  # cached by now
    assert _warm.kernels_cached()
    assert _warm.warm_kernels_in_background() is False
    assert _warm.wait_for_kernels() == 0.0


def test_a_fresh_cache_is_filled_by_a_child_and_loaded_by_the_parent(tmp_path):
    """An empty numba cache (NUMBA_CACHE_DIR, inherited by the child): one child compiles,
    the parent works meanwhile, then its first run waits and loads every kernel from the
    cache (numba's own statistics: cache hits, no misses) instead of compiling it."""
    code = """
from ridelab.simulation import _kernel as K, _warm
from ridelab.simulation import load_kernels
assert not _warm.kernels_cached()
assert _warm.warm_kernels_in_background()
assert not _warm.warm_kernels_in_background()      # one child at a time
sum(i * i for i in range(10**6))                   # the parent's own work meanwhile
load_kernels()                 # waits for the child's one-run kernels, then loads them
# the child goes on to the batch kernels (seconds of compiling) without holding up the run
assert len(_warm._CHILD) == 1
for k in (K.run_lti, K.run_force_loop, K.output_products, K.output_products_applied):
    assert sum(k.stats.cache_hits.values()) == 1 and not k.stats.cache_misses, k
import ridelab
print(ridelab.simulate("sun2013-quarter", "arc", "bump", t_end=0.1).x.shape)
from ridelab.simulation import _kernel_batch as KB
loop = ridelab.prepare("sun2013-quarter", "arc")
ridelab.simulate_batch(loop, "bump", t_end=0.1, x0=[None, None])  # waits for the rest
assert _warm.kernels_cached() and not _warm._CHILD
for k in (KB.run_force_loop_batch,):
    assert sum(k.stats.cache_hits.values()) == 1 and not k.stats.cache_misses, k
"""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "(101, 4)"
