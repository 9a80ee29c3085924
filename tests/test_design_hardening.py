"""Issue 15, hardening: a design is never trusted from a file, nor used for another car.

* A design cache entry (``synthesis.DesignCache``, and ``hinf-of``'s) whose numbers were
  edited and its checksum recomputed is re-certified from H (or the controller matrices)
  and the plant: the loaded design carries the recomputed closed-loop norm and LMI
  residuals, and a gamma that is no longer a verified bound (norm <= gamma and, for the
  state feedback, the bounded-real LMI at gamma with the stored X) is refused.
* ``setup_loop`` (every simulate / analysis call) refuses a design solved for another model
  than ``config`` with one line, and keeps the robustness form (nominal config + nominal
  design + perturbed ``plant=``) working; the design's identity is in the run's facts.

Quarter car wherever the full car is not needed (the file runs in a few seconds).
"""

from __future__ import annotations

import json
import shutil
import types
import warnings
from pathlib import Path

import numpy as np
import pytest

from ridelab.config import load_config
from ridelab.errors import DesignError, RidelabError

QUARTER = "sun2013-quarter"


@pytest.fixture(scope="module")
def quarter_design():
    from ridelab.synthesis import load_or_design

    return load_or_design(load_config(QUARTER))


def _copy_entry(design, directory: Path) -> tuple[Path, Path]:
    """This test's own copy of ``design``'s cache entry (from the session's cache)."""
    from ridelab.synthesis import DesignCache

    for src in DesignCache().paths(design.key):
        shutil.copy(src, directory / src.name)
    return DesignCache(directory).paths(design.key)


def _rewrite(js: Path, npz: Path, record: dict) -> None:
    """Write ``record`` with its checksum recomputed: the checksum check passes."""
    from ridelab.synthesis._cache import entry_checksum

    with np.load(npz) as f:
        arrays = {k: np.array(f[k]) for k in f.files}
    record["checksum"] = entry_checksum(arrays, record)
    js.write_text(json.dumps(record))


def _tamper(record: dict, edit: str) -> None:
    sol, cert = record["solution"], record["certificate"]
    if edit == "halved":  # gamma and the norm halved: the norm still <= the new gamma
        sol["gamma"] /= 2
        sol["gamma_min"] /= 2
        cert["closed_loop_hinf"] /= 2
    elif edit == "norm-lowered":  # only the reported norm
        cert["closed_loop_hinf"] *= 0.9
    elif edit == "gamma-nudged":  # gamma 0.1 % lower: still far above the norm, LMI fails
        sol["gamma"] *= 0.999
        sol["gamma_min"] *= 0.999
    else:
        raise AssertionError(edit)


# -- 1. the state-feedback design cache ----------------------------------------------------
@pytest.mark.parametrize("edit", ["halved", "norm-lowered", "gamma-nudged"])
def test_tampered_cache_entry_with_forged_checksum_is_refused(tmp_path, quarter_design, edit):
    from ridelab.synthesis import DesignCache, load_or_design

    npz, js = _copy_entry(quarter_design, tmp_path)
    record = json.loads(js.read_text())
    _tamper(record, edit)
    _rewrite(js, npz, record)
    with pytest.warns(UserWarning, match="design cache entry .* refused"):
        assert DesignCache(tmp_path).load(quarter_design.request) is None
    with pytest.warns(UserWarning, match="design cache entry .* refused"):
        again = load_or_design(load_config(QUARTER), cache_dir=tmp_path)
    assert again.from_cache is False  # solved again: the true numbers, not the file's
    assert again.gamma == pytest.approx(quarter_design.gamma, rel=1e-6)
    assert again.closed_loop_hinf == pytest.approx(quarter_design.closed_loop_hinf, rel=1e-9)


def test_full_car_halved_gamma_is_refused_not_reported(tmp_path, design):
    """The issue's case: gamma 5.178 -> 2.589 with the norm (0.145) halved as well, so the
    norm check alone (0.073 <= 2.589) passes; the LMI at the stored gamma does not."""
    from ridelab.synthesis import load_or_design

    npz, js = _copy_entry(design, tmp_path)
    record = json.loads(js.read_text())
    _tamper(record, "halved")
    _rewrite(js, npz, record)
    with pytest.warns(UserWarning, match="refused.*LMI"):
        again = load_or_design(load_config("sun2013"), cache_dir=tmp_path)
    assert again.gamma == pytest.approx(design.gamma, rel=1e-6)  # 5.178, not 2.589


def test_loaded_certificate_numbers_are_recomputed_not_read(tmp_path, quarter_design):
    """Residuals and margins edited (keeping their signs) come back as recomputed."""
    from ridelab.synthesis import DesignCache

    npz, js = _copy_entry(quarter_design, tmp_path)
    record = json.loads(js.read_text())
    cert = record["certificate"]
    cert["lmi_residuals"] = {k: -1.0 for k in cert["lmi_residuals"]}
    cert["space_margins"] = [0.5 for _ in cert["space_margins"]]
    cert["force_margins"] = [999.0 for _ in cert["force_margins"]]
    _rewrite(js, npz, record)
    loaded = DesignCache(tmp_path).load(quarter_design.request)
    assert loaded is not None and loaded.certified
    for name, value in quarter_design.lmi_residuals.items():
        assert loaded.lmi_residuals[name] == pytest.approx(value, rel=1e-6), name
    np.testing.assert_allclose(loaded.space_margins, quarter_design.space_margins, rtol=1e-9)
    np.testing.assert_allclose(loaded.force_margins, quarter_design.force_margins, rtol=1e-9)


def test_untampered_entry_loads_and_is_recertified_on_load(tmp_path, quarter_design, monkeypatch):
    """No false refusal: a good entry loads silently, with the norm recomputed on load."""
    from ridelab.synthesis import DesignCache, _certify

    _copy_entry(quarter_design, tmp_path)
    calls = []
    real = _certify.hinf_norm
    monkeypatch.setattr(_certify, "hinf_norm", lambda *a, **k: calls.append(1) or real(*a, **k))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loaded = DesignCache(tmp_path).load(quarter_design.request)
    assert loaded is not None and loaded.from_cache and loaded.certified
    assert calls == [1]  # the Hamiltonian norm was computed on load, not read
    assert loaded.closed_loop_hinf == pytest.approx(quarter_design.closed_loop_hinf, rel=1e-9)
    assert loaded.gamma == quarter_design.gamma
    np.testing.assert_array_equal(loaded.H, quarter_design.H)


# -- 1. the hinf-of output-feedback cache --------------------------------------------------
@pytest.fixture
def fresh_hinf_of(monkeypatch, tmp_path):
    from ridelab.controllers import _hinf_of

    monkeypatch.setenv("RIDELAB_CACHE_DIR", str(tmp_path))
    _hinf_of._design_arrays.cache_clear()
    yield tmp_path
    _hinf_of._design_arrays.cache_clear()


def _hinf_of_entry(directory: Path) -> tuple[Path, dict]:
    (path,) = (directory / "hinf_of").glob("*.npz")
    with np.load(path) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    del arrays["checksum"]
    return path, arrays


def test_hinf_of_tampered_norm_is_not_reported(fresh_hinf_of):
    from ridelab.controllers import _hinf_of, make_controller
    from ridelab.vehicles import build_vehicle

    cfg = load_config(QUARTER)
    first = _hinf_of.hinf_of_design(cfg)
    true_norm = float(first["closed_loop_hinf"])
    path, arrays = _hinf_of_entry(fresh_hinf_of)
    arrays["closed_loop_hinf"] = np.array(true_norm / 2)  # re-checksummed: passes that check
    np.savez(path, checksum=np.array(_hinf_of._checksum(arrays)), **arrays)
    plant = _hinf_of.car_generalised_plant(build_vehicle(cfg), cfg.hinf_of)
    loaded = _hinf_of._load(path, plant)
    assert loaded is None or float(loaded["closed_loop_hinf"]) == pytest.approx(true_norm)
    _hinf_of._design_arrays.cache_clear()
    ctrl = make_controller("hinf-of", cfg)
    assert ctrl.info["closed_loop_hinf"] == pytest.approx(true_norm, rel=1e-9)


def test_hinf_of_untampered_entry_loads_with_recomputed_norm(fresh_hinf_of, monkeypatch):
    """No false refusal, and the norm it reports is the one computed on load."""
    import ridelab.synthesis as synthesis
    from ridelab.controllers import _hinf_of

    cfg = load_config(QUARTER)
    first = _hinf_of.hinf_of_design(cfg)
    _hinf_of._design_arrays.cache_clear()
    real = synthesis.hinf_norm_proper
    computed = []

    def norm(*args, **kwargs):  # the true norm, 1e-9 off: which number is reported shows
        value, peak = real(*args, **kwargs)
        computed.append(value * (1 + 1e-9))
        return computed[-1], peak

    def must_not_solve(*args, **kwargs):
        raise AssertionError("an untampered hinf-of entry was solved again")

    monkeypatch.setattr(synthesis, "hinf_norm_proper", norm)
    monkeypatch.setattr(synthesis, "hinf_output_feedback", must_not_solve)
    again = _hinf_of.hinf_of_design(cfg)
    assert len(computed) == 1
    for name in ("Ak", "Bk", "Ck", "Dk", "gamma"):
        np.testing.assert_array_equal(again[name], first[name])
    assert float(again["closed_loop_hinf"]) == computed[0] != float(first["closed_loop_hinf"])


# -- 2. a design solved for one car, used for another --------------------------------------
@pytest.fixture(scope="module")
def heavy_quarter():
    return load_config(QUARTER, {"vehicle.M": 400.0})


def test_design_of_another_car_is_refused_with_one_line(quarter_design, heavy_quarter):
    import ridelab

    with pytest.raises(DesignError) as err:
        ridelab.simulate(heavy_quarter, "arc", "bump", t_end=0.2, design=quarter_design)
    msg = str(err.value)
    assert "\n" not in msg
    assert "another model" in msg
    assert "vehicle.M" in msg and "400" in msg and "300" in msg
    assert "config=" in msg and "plant=" in msg


def test_design_of_another_kind_of_car_is_refused_naming_it(quarter_design):
    """A quarter car's design for the full car: refused by the model, not by H's shape."""
    from ridelab.simulation._setup import setup_loop

    with pytest.raises(DesignError, match=r"vehicle\.model = quarter .*, full in config"):
        setup_loop(load_config("sun2013"), "arc", design=quarter_design)


def test_design_of_another_car_is_refused_by_the_analysis_too(quarter_design, heavy_quarter):
    from ridelab.analysis import frequency_response

    with pytest.raises(RidelabError, match=r"another model.*vehicle\.M"):
        frequency_response(heavy_quarter, "ideal", freqs=[1.0], design=quarter_design)


def test_robustness_form_runs_and_records_the_checked_design(quarter_design):
    """Nominal config + nominal design + perturbed plant= is the intended form."""
    import ridelab
    from ridelab.simulation._setup import setup_loop

    nominal = load_config(QUARTER)
    parts = setup_loop(nominal, "arc", plant={"vehicle.M": 400.0}, design=quarter_design)
    assert parts.design_facts == {"key": quarter_design.key, "checked": True}
    assert parts.plant_config.vehicle.M == 400.0
    res = ridelab.simulate(nominal, "arc", "bump", t_end=0.2, plant={"vehicle.M": 400.0},
                           design=quarter_design)  # fmt: skip
    assert res.metrics["sim"]["valid"]
    # recorded in the run's metrics (metrics.json), not only in its facts
    assert res.metrics["sim"]["design"] == {"key": quarter_design.key, "checked": True}
    assert "design" not in ridelab.simulate(nominal, "arc", "bump", t_end=0.2).metrics["sim"]


def test_make_controller_refuses_a_design_of_another_car(quarter_design, heavy_quarter):
    """The registry's factories check a given Design too (studies and users call them
    directly, without setup_loop)."""
    from ridelab.controllers import make_controller

    for name in ("ideal", "arc"):
        with pytest.raises(DesignError, match="another model") as info:
            make_controller(name, heavy_quarter, design=quarter_design)
        assert "\n" not in str(info.value)
    assert make_controller("arc", load_config(QUARTER), design=quarter_design).name == "arc"


def test_design_with_its_own_options_is_not_refused(quarter_design):
    """The comparison uses the supplied design's options: another force limit is fine."""
    from ridelab.simulation._setup import setup_loop
    from ridelab.synthesis import load_or_design

    nominal = load_config(QUARTER)
    other = load_or_design(nominal, force_limit=0.8 * quarter_design.force_limit)
    parts = setup_loop(nominal, "ideal", design=other)
    assert parts.design_facts == {"key": other.key, "checked": True}
    # a speed change does not enter the model: the same design model, not refused
    parts = setup_loop(load_config(QUARTER, {"vehicle.V": 10.0}), "ideal", design=other)
    assert parts.design_facts == {"key": other.key, "checked": True}


def test_duck_typed_design_is_used_unchecked(quarter_design):
    import ridelab
    from ridelab.simulation._setup import setup_loop

    duck = types.SimpleNamespace(H=quarter_design.H, P=quarter_design.P)
    parts = setup_loop(load_config(QUARTER), "arc", design=duck)
    assert parts.design_facts == {"key": None, "checked": False}
    assert ridelab.simulate(QUARTER, "ideal", "bump", t_end=0.1, design=duck).metrics["sim"][
        "valid"
    ]


def test_projected_half_car_design_is_accepted_and_another_half_car_refused():
    from ridelab.simulation._setup import setup_loop
    from ridelab.synthesis import load_or_design

    half = load_config("sun2013-half")
    projected = load_or_design(half)
    assert projected.request.projected_from is not None
    parts = setup_loop(half, "ideal", design=projected)
    assert parts.design_facts == {"key": projected.key, "checked": True}
    with pytest.raises(DesignError, match=r"another model.*vehicle\.b_s"):
        setup_loop(load_config("sun2013-half", {"vehicle.b_s": [1800.0, 1800.0]}), "ideal",
                   design=projected)  # fmt: skip
