"""The ``sun2013`` preset stays reproducible as the plant grows options.

Three checks, each as strict as the machines allow:

* **The engine, against a stored reference, to a tolerance** (any machine).
  ``data/sun2013_reference.npz`` holds, for six controllers on the paper's bump and on a 2 s
  random road, the state, its derivative, the applied and virtual forces, the valve command
  and theta_hat every 10 ms, and the run's RMS and peak metrics, and the H-infinity design
  (``design/H``, ``design/P``, ``design/gamma``) those runs used. The runs here use that
  stored design, so they test the engine alone: every column must match to 1e-8 of its
  peak. Why 1e-8: another CPU rounds differently (LLVM code for the host, FMA contraction,
  BLAS kernels), which moves the last digits of every step; the loop's sensitivity to such
  a perturbation was measured by starting the car 1e-12 of the bump's peak away from rest:
  every column of every run moved by at most 2.5e-12 of its peak. 1e-8 leaves 4000 times
  that, and is far below what any change of the model does (1e-6 of a mass moves the heave
  by about 1e-6 of its peak), so a changed default still fails here.
* **The design, against the stored one, to the solver's reach.** The LMI solve is an
  interior-point method whose last digits depend on the machine and on the Clarabel / cvxpy
  release: a fresh environment on 2026-12-19 (clarabel 0.11.1, cvxpy 1.9.3, numpy 2.4.6)
  solved a gain H 9.4e-8 of max|H| away from the one the first reference was recorded with
  (recovered from its ``ideal`` runs, where f = H x, by least squares: the bump and the
  random road give the same H to 1e-14), which moved the runs by up to 2.7e-7 of a column's
  peak. So the design is held to ``H_RTOL`` = 1e-6 of max|H| (ten times the measured move)
  and gamma to 1e-6 relative, and the runs on the freshly solved design to
  ``SOLVED_RTOL_OF_PEAK`` = 1e-5 of each column's peak (37 times the measured 2.7e-7;
  LQG's Riccati solve moved its runs by 1.8e-10, within the engine's 1e-8).
* **Bit for bit, within one process** (one machine): two runs of the same call are
  identical, and so are a run and the same run after other runs (no state leaks between
  runs). Digests are never compared across machines: sha256 of float arrays is not portable.

Regenerate the reference only for a deliberate, documented change of the replication
default: ``python tests/test_sun2013_golden.py --regenerate`` (it solves the design, stores
it, and prints how much each array moved).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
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
H_RTOL = 1e-6
"""Allowed difference of a freshly solved gain from the stored one, relative to max|H|."""
GAMMA_RTOL = 1e-6
"""Allowed relative difference of a freshly solved gamma from the stored one."""
SOLVED_RTOL_OF_PEAK = 1e-5
"""Allowed difference of a run on the freshly solved design, relative to each column's peak."""
DESIGNED = ("ideal", "backstepping", "arc")
"""The controllers built on the H-infinity design (the others need none)."""


@dataclass(frozen=True)
class StoredDesign:
    """The reference's design: the gain and Lyapunov matrix a run is built on."""

    H: np.ndarray
    P: np.ndarray


def _run(key: str, design: StoredDesign | None = None) -> ridelab.SimResult:
    road, controller = key.split("/")
    kw: dict = {"t_end": 2.0} if road == "random" else {}
    if design is not None and controller in DESIGNED:
        kw["design"] = design
    return ridelab.simulate("sun2013", controller, road, **kw)


def _stored_design(reference: dict[str, np.ndarray]) -> StoredDesign:
    return StoredDesign(H=reference["design/H"], P=reference["design/P"])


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


def _check_against(reference, key, got, rtol_of_peak, metric_rtol):
    for name in COLUMNS:
        ref = reference[f"{key}/{name}"]
        assert got[f"{key}/{name}"].shape == ref.shape, name
        worst, col = _worst(ref, got[f"{key}/{name}"])
        assert worst <= rtol_of_peak, f"{key}: {name}[{col}] moved by {worst:.3g} of its peak"
    for group in ("rms", "peak"):
        assert list(got[f"{key}/{group}_names"]) == list(reference[f"{key}/{group}_names"])
        np.testing.assert_allclose(
            got[f"{key}/{group}"], reference[f"{key}/{group}"], rtol=metric_rtol, atol=0
        )


@pytest.mark.parametrize("key", KEYS)
def test_sun2013_runs_match_the_stored_reference(key, reference):
    got = _arrays(key, _run(key, _stored_design(reference)))
    _check_against(reference, key, got, RTOL_OF_PEAK, METRIC_RTOL)


def test_the_solved_design_matches_the_stored_one(reference, design):
    H, ref_H = np.asarray(design.H), reference["design/H"]
    moved = float(np.max(np.abs(H - ref_H)) / np.max(np.abs(ref_H)))
    assert moved <= H_RTOL, f"the solved gain moved by {moved:.3g} of max|H|"
    assert float(design.gamma) == pytest.approx(float(reference["design/gamma"]), rel=GAMMA_RTOL)


@pytest.mark.parametrize("key", [k for k in KEYS if k.split("/")[1] in DESIGNED])
def test_runs_on_the_solved_design_match_within_the_solvers_reach(key, reference):
    # what a user runs: the design solved (or cached) here, not the stored one
    got = _arrays(key, _run(key))
    _check_against(reference, key, got, SOLVED_RTOL_OF_PEAK, SOLVED_RTOL_OF_PEAK)


def test_the_stored_design_is_the_one_the_runs_need(reference):
    # the engine check is not vacuous about the design: a gain 1e-6 of max|H| off fails it
    stored = _stored_design(reference)
    bent = StoredDesign(H=stored.H * (1 + 1e-6), P=stored.P)
    worst, _ = _worst(
        reference["bump/ideal/x"], _arrays("bump/ideal", _run("bump/ideal", bent))["bump/ideal/x"]
    )
    assert worst > 10 * RTOL_OF_PEAK


@pytest.mark.parametrize("key", ["bump/arc", "random/lqg"])
def test_sun2013_runs_are_bit_for_bit_within_one_process(key):
    first = _run(key)
    _run("bump/backstepping")  # another run in between must leave nothing behind
    again = _run(key)
    for name in COLUMNS:
        assert np.array_equal(getattr(first, name), getattr(again, name)), name


def test_the_tolerance_catches_a_small_change_of_the_model(reference):
    # the check is not vacuous: 1e-6 of the body mass (1.2 g) fails it
    res = ridelab.simulate(
        "sun2013", "arc", "bump", plant={"vehicle.M": 1200.0 * (1 + 1e-6)},
        design=_stored_design(reference),
    )  # fmt: skip
    worst, _ = _worst(reference["bump/arc/x"], _arrays("bump/arc", res)["bump/arc/x"])
    assert worst > 10 * RTOL_OF_PEAK


def _regenerate() -> None:
    from ridelab.config import load_config
    from ridelab.synthesis import load_or_design

    solved = load_or_design(load_config("sun2013"), use_cache=False)
    stored = StoredDesign(H=np.asarray(solved.H, dtype=float), P=np.asarray(solved.P, dtype=float))
    arrays: dict[str, np.ndarray] = {
        "design/H": stored.H, "design/P": stored.P, "design/gamma": np.array(float(solved.gamma))
    }  # fmt: skip
    for key in KEYS:
        arrays.update(_arrays(key, _run(key, stored)))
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
