"""The ``sun2013`` preset stays reproducible as the plant grows options.

Two checks, each as strict as the machines allow:

* **Against a stored reference, to a tolerance** (any machine). ``data/sun2013_reference.npz``
  holds, for six controllers on the paper's bump and on a 2 s random road, the state, its
  derivative, the applied and virtual forces, the valve command and theta_hat every 10 ms,
  and the run's RMS and peak metrics. A run must match every column to 1e-8 of that column's
  peak. Why 1e-8: another CPU rounds differently (LLVM code for the host, FMA contraction,
  BLAS kernels), which moves the last digits of every step; the loop's sensitivity to such a
  perturbation was measured by starting the car 1e-12 of the bump's peak away from rest:
  every column of every run moved by at most 2.5e-12 of its peak. 1e-8 leaves 4000 times
  that, and is far below what any change of the model does (1e-6 of a mass moves the heave
  by about 1e-6 of its peak), so a changed default still fails here.
* **Bit for bit, within one process** (one machine): two runs of the same call are
  identical, and so are a run and the same run after other runs (no state leaks between
  runs). Digests are never compared across machines: sha256 of float arrays is not portable.

Regenerate the reference only for a deliberate, documented change of the replication
default: ``python tests/test_sun2013_golden.py --regenerate`` (it prints the largest change).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import ridelab

REFERENCE = Path(__file__).parent / "data" / "sun2013_reference.npz"
KEYS = [
    f"{road}/{controller}"
    for road in ("bump", "random")
    for controller in ("passive", "ideal", "backstepping", "arc", "skyhook", "lqg")
]
COLUMNS = ("x", "x_dot", "f", "fa", "u", "theta_hat")
STRIDE = 10
"""Rows kept of the 1 ms output grid: every 10 ms (and the last row)."""
RTOL_OF_PEAK = 1e-8
"""Allowed difference, relative to each column's peak (the module docstring says why)."""
METRIC_RTOL = 1e-8
"""Allowed relative difference of an RMS or peak metric (the same reason)."""


def _run(key: str) -> ridelab.SimResult:
    road, controller = key.split("/")
    kw = {"t_end": 2.0} if road == "random" else {}
    return ridelab.simulate("sun2013", controller, road, **kw)


def _rows(n: int) -> np.ndarray:
    return np.unique(np.r_[np.arange(0, n, STRIDE), n - 1])


def _arrays(key: str, result: ridelab.SimResult) -> dict[str, np.ndarray]:
    rows = _rows(len(result.t))
    out = {f"{key}/{name}": np.asarray(getattr(result, name))[rows] for name in COLUMNS}
    for group in ("rms", "peak"):
        names = sorted(result.metrics[group])
        out[f"{key}/{group}"] = np.array([result.metrics[group][k] for k in names])
        out[f"{key}/{group}_names"] = np.array(names)
    return out


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE, allow_pickle=False) as data:
        return {k: np.array(data[k]) for k in data.files}


def _worst(ref: np.ndarray, got: np.ndarray) -> tuple[float, int]:
    """Largest |got - ref| relative to each column's peak, and its column."""
    ref2, got2 = ref.reshape(len(ref), -1), got.reshape(len(got), -1)
    peak = np.max(np.abs(ref2), axis=0)
    diff = np.max(np.abs(got2 - ref2), axis=0)
    scaled = np.where(peak > 0, diff / np.where(peak > 0, peak, 1.0), diff)
    k = int(np.argmax(scaled))
    return float(scaled[k]), k


@pytest.mark.parametrize("key", KEYS)
def test_sun2013_runs_match_the_stored_reference(key, reference):
    got = _arrays(key, _run(key))
    for name in COLUMNS:
        ref = reference[f"{key}/{name}"]
        assert got[f"{key}/{name}"].shape == ref.shape, name
        worst, col = _worst(ref, got[f"{key}/{name}"])
        assert worst <= RTOL_OF_PEAK, f"{key}: {name}[{col}] moved by {worst:.3g} of its peak"
    for group in ("rms", "peak"):
        assert list(got[f"{key}/{group}_names"]) == list(reference[f"{key}/{group}_names"])
        np.testing.assert_allclose(
            got[f"{key}/{group}"], reference[f"{key}/{group}"], rtol=METRIC_RTOL, atol=0
        )


@pytest.mark.parametrize("key", ["bump/arc", "random/lqg"])
def test_sun2013_runs_are_bit_for_bit_within_one_process(key):
    first = _run(key)
    _run("bump/backstepping")  # another run in between must leave nothing behind
    again = _run(key)
    for name in COLUMNS:
        assert np.array_equal(getattr(first, name), getattr(again, name)), name


def test_the_tolerance_catches_a_small_change_of_the_model(reference):
    # the check is not vacuous: 1e-6 of the body mass (1.2 g) fails it
    res = ridelab.simulate("sun2013", "arc", "bump", plant={"vehicle.M": 1200.0 * (1 + 1e-6)})
    worst, _ = _worst(reference["bump/arc/x"], _arrays("bump/arc", res)["bump/arc/x"])
    assert worst > 10 * RTOL_OF_PEAK


def _regenerate() -> None:
    arrays: dict[str, np.ndarray] = {}
    for key in KEYS:
        arrays.update(_arrays(key, _run(key)))
    if REFERENCE.exists():
        with np.load(REFERENCE, allow_pickle=False) as old:
            for key in KEYS:
                for name in COLUMNS:
                    k = f"{key}/{name}"
                    if k in old.files and old[k].shape == arrays[k].shape:
                        print(f"{k}: changed by {_worst(old[k], arrays[k])[0]:.3g} of its peak")
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size} bytes)")


if __name__ == "__main__":
    if sys.argv[1:] != ["--regenerate"]:
        sys.exit("usage: python tests/test_sun2013_golden.py --regenerate")
    _regenerate()
