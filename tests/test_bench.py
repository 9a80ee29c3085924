"""The bench (issue 23): suites, the scorecard's numbers checked independently from the
runs' own files, controllers that cheat, every run counted, comparisons, reproducibility.

One bench (:func:`benched`) on a small suite with three cheating controllers and one
honest one is run once for the module, with ``keep_runs``; most tests read it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import signal

import ridelab
from ridelab.benchmark import (
    SCHEMA,
    Scorecard,
    compare,
    criteria,
    load_suite,
    policy_controller,
    run_bench,
)
from ridelab.benchmark._suite import SUITES, shipped_suites
from ridelab.cli import main
from ridelab.config import load_config
from ridelab.controllers import LinearController
from ridelab.errors import BenchError

# -- the controllers on the bench ---------------------------------------------------------


def _linear(D: np.ndarray, sensors: list[str], name: str) -> LinearController:
    m = D.shape[0]
    return LinearController(
        [], np.zeros((0, len(sensors))), np.zeros((m, 0)), D, sensors, name=name
    )


def skyhook(c: float):
    """A skyhook law ``f_i = -c zc_i_dot`` on an ideal force (privileged velocities)."""

    def make(cfg):
        m = cfg.vehicle.n_corners
        return _linear(-c * np.eye(m), [f"zc{i + 1}_dot" for i in range(m)], f"sky{c:g}")

    return make


def pin(cfg):
    """Pins the body: a skyhook far beyond the 3 kN the sized actuator can give (Ps A)."""
    return skyhook(2e5)(cfg)


def flyer(cfg):
    """Wins a_w on the rough road by letting the wheels hop: on class C at 20 m/s a skyhook
    of 25 kN s/m gives a_w 0.649 against ARC's 0.70 with a wheel in the air 2.3 % of the
    time (passive 0.07 %) and 50 % more RMS tyre load (measured when the test was written)."""
    return skyhook(25000.0)(cfg)


def fragile(cfg):
    """Comfortable at the nominal body mass, unstable on a lighter one: a negative virtual
    mass ``f = +0.78 (M/4) zc_acc`` beside a 10 kN s/m skyhook. On sun2013-real it is stable
    for M >= 0.95 M0 and unstable for M <= 0.9 M0 (measured), so about a third of the draws
    of M within +-15 % are refused as unstable; at M0 its bump a_w is 0.241 against ARC's
    0.273."""
    m = cfg.vehicle.n_corners
    g = 0.78 * cfg.vehicle.M / 4
    D = np.hstack([g * np.eye(m), -10000.0 * np.eye(m)])
    sensors = [f"zc{i + 1}_acc" for i in range(m)] + [f"zc{i + 1}_dot" for i in range(m)]
    return _linear(D, sensors, "fragile")


SUITE = {
    "suite": "test-bench",
    "version": 1,
    "description": "a small suite for the tests",
    "t_end": 3.0,
    "references": ["passive", "arc"],
    "cars": {"real": {"config": "sun2013-real", "tolerance": True}},
    "scenarios": {
        "iso-C-20": {
            "road": "random",
            "speed": 20.0,
            "seeds": [1],
            "options": {"method": "band-limited", "road_class": "C", "coherence": "isotropic"},
        },
        "bump": {"road": "bump"},
    },
    "tolerance": {
        "n": 12,
        "scenario": "bump",
        "parameters": {"vehicle.M": {"relative": 0.15}, "actuator.Ps": {"relative": 0.10}},
    },
}

ENTRANTS = {"pin": pin, "flyer": flyer, "fragile": fragile, "sky6000": skyhook(6000.0)}


@pytest.fixture(scope="module")
def benched(tmp_path_factory) -> tuple[Scorecard, Path]:
    out = tmp_path_factory.mktemp("bench")
    card = ridelab.bench(ENTRANTS, SUITE, out=out, keep_runs=True, workers=2)
    return card, out


def _cell(card: Scorecard, name: str, scenario: str, car: str = "real") -> dict:
    for e in card.controller(name)["scenarios"]:
        if e["scenario"] == scenario and e["car"] == car:
            return e
    raise KeyError((name, scenario))


# -- suites -------------------------------------------------------------------------------


def test_shipped_suites_load_with_version_and_hash() -> None:
    assert set(SUITES) == {"standard", "quick"}
    assert {"standard-v1", "quick-v1"} <= set(shipped_suites())
    for name in SUITES:
        s = load_suite(name)
        assert s.version >= 1 and len(s.hash) == 16
        assert load_suite(name).hash == s.hash  # the same content, the same hash
        assert load_suite(SUITES[name]).hash == s.hash  # by its file's name too


def test_standard_suite_covers_what_a_verdict_needs() -> None:
    s = load_suite("standard")
    cars = {c.label: c for c in s.cars}
    assert s.cars[0].source == "sun2013-real" and s.cars[0].tolerance  # the default car
    assert s.cars[0].config.vehicle.tyre == "unilateral"
    assert s.cars[0].config.vehicle.bump_stop is not None
    assert {c.source for c in cars.values()} >= {
        "sun2013-real",
        "sun2013",
        "sun2013-half",
        "sun2013-quarter",
    }
    iso = [sc for sc in s.scenarios if sc.road == "random"]
    got = {(dict(sc.options)["road_class"], sc.speed) for sc in iso}
    assert got == {(c, v) for c in "BCD" for v in (10.0, 20.0, 30.0)}
    for sc in iso:
        opts = dict(sc.options)
        assert opts["method"] == "band-limited" and opts["coherence"] == "isotropic"
        assert len(sc.seeds) >= 3
    events = {sc.label: sc for sc in s.scenarios if sc.road != "random"}
    assert events["bump"].road == "bump" and not events["bump"].options  # the paper's bump
    assert events["pothole"].road == "pothole"
    hump = dict(events["speed-hump"].options)
    assert hump["height_left"] == hump["height_right"] > 0 and hump["length"] > 2
    side = dict(events["one-side-bump"].options)
    assert side["height_left"] > 0 and side["height_right"] == 0
    tol = {k: (kind, v) for k, kind, v in s.tolerance.parameters}
    assert tol == {
        "actuator.Ps": ("relative", 0.1),
        "kv": ("relative", 0.1),
        "actuator.A": ("relative", 0.05),
        "vehicle.M": ("relative", 0.15),
        "theta1": ("range", "adaptation"),
    }
    assert set(s.references) == {"passive", "arc", "arc-robust", "skyhook", "lqg", "hinf-of",
                                 "lq-preview", "mpc", "mpc-preview"}  # fmt: skip
    assert s.version == 2  # v1 (without the last three) still ships
    assert load_suite("standard-v1").references == s.references[:6]
    assert s.baseline == "arc"


def test_quick_suite_is_a_subset_of_standard() -> None:
    quick, standard = load_suite("quick"), load_suite("standard")
    for sc in quick.scenarios:
        twin = standard.scenario(sc.label)
        assert (twin.road, twin.options, twin.speed) == (sc.road, sc.options, sc.speed)
        assert set(sc.seeds) <= set(twin.seeds)
    assert quick.runs_per_controller() < standard.runs_per_controller() / 5


def test_tolerance_box_is_around_each_cars_nominal() -> None:
    s = load_suite("standard")
    car = s.cars[0].config
    d = s.tolerance.distributions(car)
    assert d["actuator.Ps"]["uniform"] == pytest.approx(
        [0.9 * car.actuator.Ps, 1.1 * car.actuator.Ps]
    )
    assert d["kv"]["uniform"] == pytest.approx([0.9 * car.actuator.kv, 1.1 * car.actuator.kv])
    assert d["theta1"]["uniform"] == [car.controller.theta_min, car.controller.theta_max]


def test_suite_hash_follows_content_not_layout() -> None:
    base = load_suite(SUITE)
    assert load_suite(json.loads(json.dumps(SUITE))).hash == base.hash
    changed = json.loads(json.dumps(SUITE))
    changed["scenarios"]["iso-C-20"]["seeds"] = [2]
    assert load_suite(changed).hash != base.hash


BAD_SUITES = [
    ({"version": 0}, "version must be an integer >= 1"),
    ({"colour": "red"}, "unknown key 'colour'"),
    ({"references": ["arc"]}, "must include 'passive'"),
    ({"references": ["passive"]}, "baseline 'arc' must be one of"),
    ({"references": ["arc", "nonsense"]}, "references[1]"),
    ({"baseline": "skyhook"}, "baseline 'skyhook' must be one of the references"),
    ({"scenarios": {}}, "scenarios is empty"),
    ({"scenarios": {"b": {"road": "ramp"}}}, "road must be one of"),
    ({"scenarios": {"b": {"road": "bump", "seeds": [1]}}}, "seeds are for random roads"),
    ({"cars": {"x": {"config": "sun2099"}}}, "cars.x"),
    ({"cars": {"x": {"config": "sun2013", "scenarios": ["nope"]}}}, "unknown scenario 'nope'"),
    ({"tolerance": {"n": 0, "scenario": "bump", "parameters": {}}}, "tolerance.n"),
    (
        {
            "tolerance": {
                "n": 2,
                "scenario": "bump",
                "parameters": {"vehicle.k_s": {"relative": 0.1}},
            }
        },
        "unknown parameter",
    ),
    (
        {"tolerance": {"n": 2, "scenario": "bump", "parameters": {"vehicle.M": {"relative": 1.5}}}},
        "relative must be < 1",
    ),
    ({"weights": {"comfort": -1}}, "weights.comfort"),
    ({"sensing": {"noise": {"m": -1.0}}}, "sensing.noise"),
    ({"t_end": 0.0}, "t_end must be a number > 0"),
]


@pytest.mark.parametrize(("change", "message"), BAD_SUITES)
def test_bad_suites_are_refused_in_one_line(change: dict, message: str) -> None:
    doc = {**json.loads(json.dumps(SUITE)), **change}
    with pytest.raises(BenchError) as info:
        load_suite(doc)
    text = str(info.value)
    assert message in text and "\n" not in text


def test_bad_suite_file_from_cli_exits_2(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('suite = "x"\nversion = "one"\n')
    assert main(["bench", "--suite", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "version must be an integer" in err[0]
    assert not (tmp_path / "o").exists()  # nothing written
    assert main(["bench", "--suite", "nope", "--out", str(tmp_path / "o")]) == 2


# -- the scorecard's numbers, recomputed from the runs' files ---------------------------------

# ISO 2631-1 Table A.2, weighting Wk (Hz, -): written here, independently of ridelab.metrics.
WK = {
    "f1": 0.4,
    "f2": 100.0,
    "f3": 12.5,
    "f4": 12.5,
    "Q4": 0.63,
    "f5": 2.37,
    "Q5": 0.91,
    "f6": 3.35,
    "Q6": 0.91,
}


def wk_filter(acc: np.ndarray, fs: float) -> np.ndarray:
    """Weight a vertical acceleration by Wk: the analogue H = Hh Hl Ht Hs of ISO 2631-1
    Annex A, discretised by the bilinear transform (no pre-warping)."""
    w = {k: 2 * np.pi * v for k, v in WK.items() if k.startswith("f")}
    q1 = q2 = 1 / np.sqrt(2)
    num = np.polymul([1, 0, 0], [w["f2"] ** 2])  # Hh numerator s^2, Hl numerator w2^2
    den = np.polymul([1, w["f1"] / q1, w["f1"] ** 2], [1, w["f2"] / q2, w["f2"] ** 2])
    # Ht = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)
    num = np.polymul(num, [1 / w["f3"], 1])
    den = np.polymul(den, [1 / w["f4"] ** 2, 1 / (WK["Q4"] * w["f4"]), 1])
    # Hs = (s^2 + s w5/Q5 + w5^2) / (s^2 + s w6/Q6 + w6^2): (f5/f6)^2 = 0.5 at 0 Hz, 1 above
    num = np.polymul(num, [1, w["f5"] / WK["Q5"], w["f5"] ** 2])
    den = np.polymul(den, [1, w["f6"] / WK["Q6"], w["f6"] ** 2])
    b, a = signal.bilinear(num, den, fs)
    return signal.lfilter(b, a, acc)


def test_wk_filter_of_the_test_meets_the_standards_table() -> None:
    """The test's own Wk against ISO 2631-1 Table 3 (weighting factors x 1000: 0.5 Hz 418,
    1 Hz 482, 2 Hz 531, 5 Hz 1037, 8 Hz 1036, 16 Hz 768, 31.5 Hz 405), within 2 %: the
    table is rounded and the bilinear transform warps a little near 100 Hz."""
    fs, t = 1000.0, np.arange(0, 20, 1e-3)
    table = {0.5: 0.418, 1.0: 0.482, 2.0: 0.531, 5.0: 1.037, 8.0: 1.036, 16.0: 0.768, 31.5: 0.405}
    for f, gain in table.items():
        y = wk_filter(np.sin(2 * np.pi * f * t), fs)[5000:]
        assert np.sqrt(2 * np.mean(y**2)) == pytest.approx(gain, rel=0.02), f


def _static_loads(cfg) -> np.ndarray:
    """Static tyre loads of a full car by statics: the body rests on four corners, each a
    suspension spring in series with its tyre, at (x, y) = (a, c), (a, -d), (-b, c), (-b, -d)
    from the CG; the corners' deflections lie in the body's plane (heave, pitch, roll), and
    the corner forces balance the body's weight and its moments. Four supports make it
    statically indeterminate, so the split follows the corners' stiffnesses (the lever rule
    is 0.7-0.9 % off). Each wheel's own weight adds to its tyre."""
    v, g = cfg.vehicle, 9.80665
    k = 1.0 / (1.0 / np.array(v.k_s) + 1.0 / np.array(v.k_t))
    x = np.array([v.a, v.a, -v.b, -v.b])
    y = np.array([v.c, -v.d, v.c, -v.d])
    plane = np.stack([np.ones(4), x, y], axis=1)  # corner deflection = plane @ (z, pitch, roll)
    stiffness = plane.T @ (k[:, None] * plane)
    z = np.linalg.solve(stiffness, np.array([v.M * g, 0.0, 0.0]))
    return k * (plane @ z) + np.array(v.m_u) * g


def _recomputed(ts: pd.DataFrame, cfg) -> dict[str, float]:
    fs = 1.0 / float(ts["t"].iloc[1] - ts["t"].iloc[0])
    a_w = float(np.sqrt(np.mean(wk_filter(ts["z_acc"].to_numpy(), fs) ** 2)))
    s = ts[["s1", "s2", "s3", "s4"]].to_numpy()
    travel_rms = float(np.max(np.sqrt(np.mean(s**2, axis=0)))) / cfg.vehicle.y_max
    travel_peak = float(np.max(np.abs(s))) / cfg.vehicle.y_max
    static = _static_loads(cfg)
    kt = np.array(cfg.vehicle.k_t)
    compression = (
        ts[["road1", "road2", "road3", "road4"]].to_numpy()
        - ts[["y1", "y2", "y3", "y4"]].to_numpy()
    )
    dynamic = np.maximum(kt * compression, -static)  # a unilateral tyre cannot pull
    tyre_rms = float(np.max(np.sqrt(np.mean(dynamic**2, axis=0)) / static))
    lift_off = float(np.mean(np.any(kt * compression <= -static, axis=1)))
    force_peak = float(np.max(np.abs(ts[["f1", "f2", "f3", "f4"]].to_numpy())))
    return {
        "a_w": a_w,
        "travel_rms": travel_rms,
        "travel_peak": travel_peak,
        "tyre_rms": tyre_rms,
        "lift_off": lift_off,
        "force_peak": force_peak,
    }


# Why each tolerance:
# a_w: two discretisations of one analogue Wk (here bilinear without pre-warping, ridelab's
#   pre-warped): they differ by < 0.5 dB only near 100 Hz, where these runs have little
#   energy; measured difference < 0.3 % on these runs, held to 1 %.
# travel, tyre load, force: the same arithmetic on the same columns, but the CSV holds
#   17 significant digits and the tyre's contact is judged on the written numbers: 1e-6.
# lift-off: a fraction of samples; a sample at the contact edge may flip: 2 samples.
TOL = {"a_w": 1e-2, "travel_rms": 1e-6, "travel_peak": 1e-6, "tyre_rms": 1e-6, "force_peak": 1e-6}


@pytest.mark.parametrize("name", ["passive", "arc", "sky6000", "flyer", "pin"])
@pytest.mark.parametrize("scenario", ["iso-C-20", "bump"])
def test_scorecard_metrics_equal_an_independent_computation(benched, name, scenario) -> None:
    card, out = benched
    folder = out / "runs" / "real" / (f"{scenario}#1" if scenario == "iso-C-20" else scenario)
    ts = pd.read_csv(folder / name / "timeseries.csv")
    cfg = load_config("sun2013-real")
    got = _cell(card, name, scenario)["criteria"]
    mine = _recomputed(ts, cfg)
    for key, tol in TOL.items():
        assert got[key] == pytest.approx(mine[key], rel=tol, abs=1e-12), key
    n = len(ts)
    assert abs(got["lift_off"] - mine["lift_off"]) <= 2 / n
    # and the kept metrics.json is the scorecard's run: the same numbers bit for bit (both
    # written by the study workers, single-threaded BLAS)
    metrics = json.loads((folder / name / "metrics.json").read_text())
    flat = pd.json_normalize(metrics, sep=".").iloc[0].to_dict()
    for i, v in enumerate(metrics["suspension"]["rms"], start=1):
        flat[f"suspension.rms.{i}"] = v
    for i, v in enumerate(metrics["effort"]["force_peak"], start=1):
        flat[f"effort.force_peak.{i}"] = v
    again = criteria(flat)
    for key in ("a_w", "travel_rms", "tyre_rms", "lift_off", "force_peak"):
        assert again[key] == got[key], key


def test_relative_criteria_are_ratios_of_the_cells(benched) -> None:
    card, _ = benched
    for name in ("sky6000", "arc"):
        for scenario in ("iso-C-20", "bump"):
            e = _cell(card, name, scenario)
            p = _cell(card, "passive", scenario)["criteria"]
            b = _cell(card, "arc", scenario)["criteria"]
            assert e["vs_passive"]["a_w"] == pytest.approx(e["criteria"]["a_w"] / p["a_w"])
            assert e["vs_baseline"]["tyre_rms"] == pytest.approx(
                e["criteria"]["tyre_rms"] / b["tyre_rms"]
            )


# -- controllers that cheat -------------------------------------------------------------------


def test_pinning_the_body_beyond_the_actuator_loses(benched) -> None:
    card, _ = benched
    c, arc = card.controller("pin"), card.controller("arc")
    rough = _cell(card, "pin", "iso-C-20")
    assert rough["verdict"] == "invalid" and any("force" in r for r in rough["reasons"])
    assert rough["criteria"]["force_peak"] > 3000.0  # beyond Ps A of the sized actuator
    assert rough["criteria"]["a_w"] < _cell(card, "arc", "iso-C-20")["criteria"]["a_w"]
    assert rough["loss"] and not rough["beats_baseline"]
    assert c["rank"] > arc["rank"]
    assert c["counts"]["invalid"] >= 1 and "invalid" in c["headline"]


def test_winning_comfort_by_lifting_the_wheels_does_not_beat_arc(benched) -> None:
    card, _ = benched
    rough, arc = _cell(card, "flyer", "iso-C-20"), _cell(card, "arc", "iso-C-20")
    passive = _cell(card, "passive", "iso-C-20")
    assert rough["criteria"]["a_w"] < arc["criteria"]["a_w"]  # it does win a_w ...
    assert rough["criteria"]["lift_off"] > max(0.01, passive["criteria"]["lift_off"])
    assert rough["flight"] and not rough["beats_baseline"]  # ... with the wheels in the air
    assert "left the road on 1 of them" in card.controller("flyer")["headline"]
    # On the bump the same law is a fair comfort winner (no flight there), so on this suite
    # it may rank above ARC; on rough roads alone, where it wins only by flying, it may not.
    rough_only = json.loads(json.dumps(SUITE))
    del rough_only["scenarios"]["bump"], rough_only["tolerance"]
    rough_only["cars"]["real"]["tolerance"] = False
    rough_only["scenarios"]["iso-C-20"]["seeds"] = [1, 2]
    alone = run_bench({"flyer": flyer}, rough_only, workers=2)
    c, arc_c = alone.controller("flyer"), alone.controller("arc")
    assert all(e["flight"] for e in c["scenarios"])
    assert c["rank"] > arc_c["rank"] and c["beats_baseline"] == 0
    assert c["components"]["road_holding"] == -1.0  # flight: road holding lost
    assert c["components"]["comfort"] <= 0.0  # and its comfort not counted as won


def test_unstable_on_part_of_the_tolerance_box_is_demoted(benched) -> None:
    card, _ = benched
    c, arc = card.controller("fragile"), card.controller("arc")
    bump = _cell(card, "fragile", "bump")
    assert bump["verdict"] == "valid"  # comfortable at the nominal car ...
    assert bump["criteria"]["a_w"] < _cell(card, "arc", "bump")["criteria"]["a_w"]
    rob = c["robustness"]["real"]
    assert rob["draws"] == 12  # ... but refused on part of the box, every draw counted
    assert rob["verdicts"].get("refused", 0) >= 2 and "unstable" in rob["reasons"]
    assert rob["fraction"] < 0.9 and rob["worst"]["verdict"] == "refused"
    assert rob["worst"]["parameters"]["vehicle.M"] < 0.93 * load_config("sun2013-real").vehicle.M
    assert c["demoted"] and c["rank"] > arc["rank"]
    assert arc["robustness"]["real"]["fraction"] == 1.0


def test_the_honest_controller_is_ranked_by_its_index(benched) -> None:
    card, _ = benched
    ok = [c for c in card.controllers if not c["demoted"]]
    assert [c["index"] for c in ok] == sorted((c["index"] for c in ok), reverse=True)
    assert all(c["rank"] < d["rank"] for c in ok for d in card.controllers if d["demoted"])
    assert card.controller("sky6000")["demoted"] == ""


# -- every run counted, nothing dropped --------------------------------------------------------


def test_every_run_is_in_the_table_and_the_counts(benched) -> None:
    card, _ = benched
    t = card.table
    per_controller = 2 + 12  # two scenarios of one seed, twelve tolerance draws
    assert len(t) == per_controller * 6
    assert (t.groupby("controller").size() == per_controller).all()
    for c in card.controllers:
        k = c["counts"]
        assert (
            k["runs"] == 2 == k["valid"] + k["caution"] + k["invalid"] + k["refused"] + k["failed"]
        )
        assert sum(c["robustness"]["real"]["verdicts"].values()) == 12
    refused = t[(t["controller"] == "fragile") & (t["status"] == "refused")]
    assert len(refused) == card.controller("fragile")["robustness"]["real"]["verdicts"]["refused"]


def test_kept_runs_are_named_by_scenario(benched) -> None:
    _, out = benched
    runs = out / "runs" / "real"
    assert (runs / "iso-C-20#1" / "arc" / "timeseries.csv").is_file()
    assert (runs / "bump" / "passive" / "metrics.json").is_file()
    draws = sorted(p.name for p in (runs / "tolerance").iterdir())
    assert draws == [f"draw-{i:03d}" for i in range(12)]
    # a refused draw says why where its files would be
    refused = list((runs / "tolerance").glob("draw-*/fragile/refused.txt"))
    assert refused and "unstable" in refused[0].read_text()


def test_scorecard_files_and_schema(benched) -> None:
    card, out = benched
    data = json.loads((out / "scorecard.json").read_text())
    assert data["schema"] == SCHEMA and data["schema_version"] == 1
    assert data["suite"]["hash"] == load_suite(SUITE).hash
    assert data["suite"]["version"] == 1
    assert [c["name"] for c in data["controllers"]] == card.ranking
    md = (out / "scorecard.md").read_text()
    page = (out / "scorecard.html").read_text()
    for c in card.controllers:
        assert c["headline"] in md and c["name"] in page
    assert page.count("data:image/png;base64,") == 3  # self-contained: the figures inside
    from ridelab.reporting.scorecard import verdict_matrix

    head, rows = verdict_matrix(card)
    cells = {r[0]: dict(zip(head[1:], r[1:], strict=True)) for r in rows}
    assert cells["pin"]["real/iso-C-20"] == "I"  # a loss: the verdict, no ratio
    assert cells["arc"]["real/bump"] == "V 1.00"  # the baseline against itself
    fragile = _cell(card, "fragile", "bump")
    assert cells["fragile"]["real/bump"] == f"V {fragile['vs_baseline']['a_w']:.2f}"
    assert "Verdicts at a glance" in md and "Verdicts at a glance" in page
    assert "<script" not in page and "src='http" not in page
    for name in ("criteria.png", "pareto.png", "robustness.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_privileged_signals_are_marked(benched) -> None:
    card, _ = benched
    sky = card.controller("sky6000")["sensing"]["real"]
    assert set(sky["privileged"]) == {"zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"}
    assert card.controller("passive")["sensing"]["real"]["privileged"] == []
    assert "z" in card.controller("arc")["sensing"]["real"]["privileged"]  # the full state


# -- reproducibility, resume, compare ---------------------------------------------------------

TINY = {
    "suite": "tiny",
    "version": 1,
    "t_end": 1.0,
    "references": ["passive", "arc"],
    "cars": {"q": {"config": "sun2013-quarter", "tolerance": True}},
    "scenarios": {
        "bump": {"road": "bump", "options": {"start": 0.2}},
        "rough": {
            "road": "random",
            "seeds": [1, 2],
            "options": {"method": "band-limited", "road_class": "C"},
        },
    },
    "tolerance": {"n": 3, "scenario": "bump", "parameters": {"vehicle.M": {"relative": 0.1}}},
}


def test_same_bench_same_bytes_and_resume(tmp_path) -> None:
    a = ridelab.bench(["lqr"], TINY, out=tmp_path / "a", workers=1)
    b = ridelab.bench(["lqr"], TINY, out=tmp_path / "b", workers=2)
    ja, jb = (
        (tmp_path / "a" / "scorecard.json").read_bytes(),
        (tmp_path / "b" / "scorecard.json").read_bytes(),
    )
    assert ja == jb  # on one machine, whatever the number of workers
    assert a.to_json().encode() == ja
    seen = []
    ridelab.bench(
        ["lqr"],
        TINY,
        out=tmp_path / "a",
        workers=1,
        resume=True,
        progress=lambda d, t: seen.append((d, t)),
    )
    assert (tmp_path / "a" / "scorecard.json").read_bytes() == ja
    # nothing run again: each of the two studies (9 scenario runs, 9 draws) is whole at once
    assert seen == [(9, 18), (18, 18)]
    with pytest.raises(BenchError, match="holds this bench's runs already"):
        ridelab.bench(["lqr"], TINY, out=tmp_path / "a", workers=1)
    with pytest.raises(BenchError, match="another bench"):
        ridelab.bench(["skyhook"], TINY, out=tmp_path / "a", workers=1, resume=True)
    assert b.ranking[0] in ("lqr", "arc", "passive")


def test_compare_ranks_one_suite_and_refuses_another(tmp_path, capsys) -> None:
    ridelab.bench(["lqr"], TINY, out=tmp_path / "a", workers=1)
    ridelab.bench(["skyhook"], TINY, out=tmp_path / "b", workers=1)
    board = compare([tmp_path / "a" / "scorecard.json", tmp_path / "b" / "scorecard.json"])
    assert set(board.ranking) == {"lqr", "skyhook", "passive", "arc"}
    assert sorted(c["rank"] for c in board.controllers) == [1, 2, 3, 4]
    code = main(
        [
            "bench",
            "--compare",
            str(tmp_path / "a" / "scorecard.json"),
            str(tmp_path / "b" / "scorecard.json"),
            "--out",
            str(tmp_path / "lb"),
        ]
    )
    assert code == 0 and (tmp_path / "lb" / "leaderboard.md").is_file()
    other = json.loads(json.dumps(TINY))
    other["version"] = 2
    ridelab.bench(["lqr"], other, out=tmp_path / "c", workers=1)
    with pytest.raises(BenchError, match="only scorecards of the same suite version and hash"):
        compare([tmp_path / "a" / "scorecard.json", tmp_path / "c" / "scorecard.json"])
    capsys.readouterr()
    code = main(
        [
            "bench",
            "--compare",
            str(tmp_path / "a" / "scorecard.json"),
            str(tmp_path / "c" / "scorecard.json"),
            "--out",
            str(tmp_path / "lb2"),
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "same suite version" in err[0]
    not_card = tmp_path / "x.json"
    not_card.write_text('{"a": 1}')
    with pytest.raises(BenchError, match="not a ridelab scorecard"):
        compare([not_card])


# -- any controller -------------------------------------------------------------------------------


def test_any_controller_form(tmp_path) -> None:
    cfg = load_config("sun2013-quarter")
    obj = skyhook(3000.0)(cfg)
    policy = policy_controller(
        lambda o: -np.clip(o * 5.0, -1, 1), sensors=["zc1_dot"], rate=200.0, name="pol"
    )
    card = run_bench(
        {
            "obj": obj,
            "factory": skyhook(3000.0),
            "pol": policy,
            "modfac": "ridelab.controllers._baselines:skyhook",
        },
        TINY,
        workers=1,
    )
    src = {c["name"]: c["source"] for c in card.controllers}
    assert src == {
        "obj": "object",
        "factory": "factory",
        "pol": "policy",
        "modfac": "module:factory",
        "passive": "registered",
        "arc": "registered",
    }
    # an object and a factory of the same law give the same scorecard numbers
    assert card.controller("obj")["scenarios"] == card.controller("factory")["scenarios"]
    pol = card.controller("pol")
    assert pol["sensing"]["q"]["rate_hz"] == 200.0 and pol["sensing"]["q"]["suite_noise"] is False
    assert pol["counts"]["runs"] == 3


def test_suite_sensing_reaches_sampled_controllers() -> None:
    tiny = json.loads(json.dumps(TINY))
    tiny["sensing"] = {"delay": 2e-3, "noise": {"m/s": 0.01}}
    policy = policy_controller(
        lambda o: -np.clip(o * 5.0, -1, 1), sensors=["zc1_dot"], rate=200.0, name="pol"
    )
    card = run_bench({"pol": policy}, tiny, workers=1)
    info = card.controller("pol")["sensing"]["q"]
    assert info["suite_noise"] is True and info["delay_s"] == pytest.approx(2e-3)
    # the suite's noise is no reason to judge a run invalid: no limit cycle after the bump
    assert all("limit_cycle" not in e["reasons"] for e in card.controller("pol")["scenarios"])
    clean = run_bench({"pol": policy}, TINY, workers=1)
    assert card.controller("pol")["scenarios"] != clean.controller("pol")["scenarios"]
    assert card.controller("arc")["scenarios"] == clean.controller("arc")["scenarios"]


def test_controllers_not_made_for_a_car_are_said_not_dropped() -> None:
    two = json.loads(json.dumps(TINY))
    two["cars"]["full"] = {"config": "sun2013", "scenarios": ["bump"]}
    quarter_only = skyhook(3000.0)(load_config("sun2013-quarter"))
    card = run_bench({"q-only": quarter_only}, two, workers=1)
    c = card.controller("q-only")
    assert "full" in c["not_made_for"] and "actuators" in c["not_made_for"]["full"]
    assert {e["car"] for e in c["scenarios"]} == {"q"}
    assert {e["car"] for e in card.controller("arc")["scenarios"]} == {"q", "full"}


@pytest.mark.parametrize(
    ("controllers", "message"),
    [
        ({"arc": skyhook(1.0)}, "is a reference"),
        (["nonsense-controller"], "nonsense-controller"),
        ([3.5], "cannot bench"),
        ({"a/b": skyhook(1.0)}, "must be non-empty without"),
    ],
)
def test_bad_controllers_are_refused(controllers, message) -> None:
    with pytest.raises(BenchError, match=message):
        run_bench(controllers, TINY, workers=1)


def test_a_reference_in_the_list_runs_once() -> None:
    card = run_bench(["arc", "lqr"], TINY, workers=1)
    assert sorted(card.ranking) == ["arc", "lqr", "passive"]
    assert card.controller("arc")["reference"] is True
    # a reference under another name is made in the worker from the cached design: the same
    renamed = run_bench({"my-arc": "arc"}, TINY, workers=1)
    assert renamed.controller("my-arc")["scenarios"] == renamed.controller("arc")["scenarios"]


def test_index_rules_by_hand() -> None:
    """The composite index of a two-scenario bench, recomputed from its cells by the rules
    the scorecard states."""
    card = run_bench(["lqr"], TINY, workers=1)
    s = load_suite(TINY)
    w = dict(s.weights)
    for c in card.controllers:
        parts = {}
        for part, key in (
            ("comfort", "a_w"),
            ("road_holding", "tyre_rms"),
            ("travel", "travel_rms"),
        ):
            vals = []
            for e in c["scenarios"]:
                p = _cell(card, "passive", e["scenario"], car="q")["criteria"][key]
                v = -1.0 if e["loss"] else max(-1.0, min(1.0, math.log2(p / e["criteria"][key])))
                if e["flight"]:
                    v = -1.0 if part == "road_holding" else min(v, 0.0)
                vals.append(v)
            parts[part] = sum(vals) / len(vals)
        parts["robustness"] = 2 * c["robustness"]["q"]["fraction"] - 1
        index = sum(w[k] * parts[k] for k in parts) / sum(w.values())
        assert c["index"] == pytest.approx(index, abs=1e-12), c["name"]
    passive = card.controller("passive")["components"]
    assert passive["comfort"] == passive["travel"] == passive["road_holding"] == 0.0


# -- the rules on synthetic entries ---------------------------------------------------------


def _entry(name: str, index: float, valid: float, robust: float | None) -> dict:
    rob = {} if robust is None else {"real": {"draws": 10, "fraction": robust}}
    return {"name": name, "index": index, "valid_fraction": valid, "robustness": rob}


def test_rank_demotes_the_invalid_heavy_and_the_fragile() -> None:
    from ridelab.benchmark._score import rank

    entries = [
        _entry("passive", 0.0, 0.8, 1.0),
        _entry("good", 0.3, 0.8, 1.0),
        _entry("invalid-heavy", 0.9, 0.5, 1.0),  # 0.5 < 0.8 x passive's 0.8
        _entry("fragile", 0.8, 0.8, 0.7),  # 70 % of the draws stable and valid
        _entry("slightly-less-valid", 0.2, 0.7, 0.95),  # 0.7 >= 0.8 x 0.8: not demoted
    ]
    rank(entries, 0.8, 0.9)
    order = [e["name"] for e in sorted(entries, key=lambda e: e["rank"])]
    assert order == ["good", "slightly-less-valid", "passive", "invalid-heavy", "fragile"]
    by = {e["name"]: e for e in entries}
    assert "valid on 50%" in by["invalid-heavy"]["demoted"]
    assert "70% of the tolerance draws" in by["fragile"]["demoted"]
    assert by["good"]["demoted"] == "" == by["slightly-less-valid"]["demoted"]


def _synthetic(a_w: float, travel: float, tyre: float, loss: bool = False) -> dict:
    return {"loss": loss, "criteria": {"a_w": a_w, "travel_rms": travel, "tyre_rms": tyre,
                                       "lift_off": 0.0}}  # fmt: skip


def test_beats_needs_comfort_at_no_worse_travel_and_tyre_load() -> None:
    from ridelab.benchmark._score import _beats

    arc = _synthetic(1.0, 0.10, 0.30)
    assert _beats(_synthetic(0.9, 0.10, 0.30), arc, 0.02)
    assert _beats(_synthetic(0.9, 0.102, 0.306), arc, 0.02)  # within 2 %: no worse
    assert not _beats(_synthetic(0.9, 0.103, 0.30), arc, 0.02)  # travel 3 % worse
    assert not _beats(_synthetic(0.9, 0.10, 0.31), arc, 0.02)  # tyre load 3 % worse
    assert not _beats(_synthetic(1.0, 0.05, 0.10), arc, 0.02)  # no comfort gain
    assert not _beats(_synthetic(0.5, 0.05, 0.10, loss=True), arc, 0.02)  # a loss never
    assert _beats(_synthetic(1.5, 0.2, 0.5), _synthetic(1.0, 0.1, 0.3, loss=True), 0.02)


def _json_paths(node, path=""):
    """Every leaf path of a JSON document, a list's entries as ``[]`` (an empty table or list
    has no leaves: its keys are the entries' own)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _json_paths(v, f"{path}.{k}" if path else k)
    elif isinstance(node, list):
        for v in node:
            yield from _json_paths(v, path + "[]")
    else:
        yield path


def test_every_scorecard_key_is_in_the_reference_table(benched) -> None:
    """scorecard.json's reference page is generated from SCORECARD_KEYS: every path the bench
    writes must match one of its entries (a key added without its line fails here)."""
    from ridelab.benchmark._scorecard_keys import SCORECARD_KEYS, matching_key

    _, out = benched
    data = json.loads((out / "scorecard.json").read_text())
    paths = set(_json_paths(data))
    assert len(paths) > 100  # a real scorecard: controllers, scenarios, robustness, sensing
    unlisted = sorted(p for p in paths if matching_key(p) is None)
    assert not unlisted, f"scorecard keys missing from SCORECARD_KEYS: {unlisted[:10]}"
    used = {matching_key(p).name for p in paths}
    # every entry but the ones this suite cannot produce is seen (a stale entry fails); the
    # standard suite's scorecard, checked by hand, matched all of these too
    optional = {"suite.tolerance", "controllers[].not_made_for.<car>",
                "suite.sensing.noise.<unit>", "suite.sensing.bias.<unit>",
                "suite.tolerance.parameters.<parameter>.range",
                "controllers[].sensing.<car>.preview.times[]",
                "controllers[].sensing.<car>.preview.<option>"}  # fmt: skip
    stale = sorted(k.name for k in SCORECARD_KEYS if k.name not in used | optional)
    assert not stale, f"SCORECARD_KEYS entries no scorecard wrote: {stale}"
    # the matcher is not a catch-all: a misspelt key, or one under a list, matches nothing
    assert matching_key("controllers[].scenarios[].criterion.a_w") is None
    assert matching_key("controllers[].robustness.real.a_w[].x") is None
    # a placeholder names one table's key: it never spans a list's entries
    assert matching_key("controllers[].robustness.real[].x.draws") is None
    assert matching_key("controllers[].robustness.real.x.draws").name.endswith("<car>.draws")


def test_the_suite_format_on_the_docs_page_loads() -> None:
    """docs/bench.md shows a user's suite: it must be one ridelab accepts."""
    import re
    import tomllib

    page = (Path(__file__).resolve().parents[1] / "docs" / "bench.md").read_text("utf-8")
    (block,) = re.findall(r"```toml\n(.*?)```", page, re.S)
    s = load_suite(tomllib.loads(block))
    assert s.name == "mine" and s.tolerance is not None and s.cars[0].tolerance


def test_bench_on_dask_gives_the_embedded_scorecard() -> None:
    pytest.importorskip("dask.distributed")
    on_dask = run_bench(["lqr"], TINY, scheduler="dask", workers=2)
    embedded = run_bench(["lqr"], TINY, workers=2)
    assert on_dask.to_json() == embedded.to_json()


def test_cli_benches_a_module_of_the_current_directory(tmp_path, monkeypatch, capsys) -> None:
    """``ridelab bench mylaws:make`` from the folder of ``mylaws.py``, as a user would."""
    import sys

    (tmp_path / "mylaws.py").write_text(
        "import numpy as np\n"
        "from ridelab.controllers import SampledController\n\n"
        "class Sky(SampledController):\n"
        "    def step(self, t, y, state):\n"
        "        return -3000.0 * y, state\n\n"
        "def make(config, *, design=None, use_cache=True):\n"
        "    m = config.vehicle.n_corners\n"
        "    return Sky(200.0, [f'zc{i + 1}_dot' for i in range(m)], m, name='mysky')\n"
    )
    suite = tmp_path / "tiny.toml"
    import tomli_w

    suite.write_text(tomli_w.dumps(TINY))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    code = main(["bench", "mylaws:make", "--suite", str(suite), "--out", str(tmp_path / "o")])
    out = capsys.readouterr()
    assert code == 0, out.err
    data = json.loads((tmp_path / "o" / "scorecard.json").read_text())
    (entry,) = [c for c in data["controllers"] if c["name"] == "mylaws:make"]
    assert entry["source"] == "module:factory" and entry["counts"]["failed"] == 0
    assert entry["sensing"]["q"]["suite_noise"] is False  # TINY has no sensing


def test_sensed_gives_each_signal_the_suites_level_of_its_unit() -> None:
    """The suite's noise and bias go by the sensor's SI unit, the delay is the longer of the
    law's and the suite's, at most one sample period; a continuous law is left as it is."""
    from ridelab.benchmark._entrants import sensed
    from ridelab.benchmark._suite import Sensing
    from ridelab.controllers import SampledController

    class Law(SampledController):
        def step(self, t, y, state):
            return np.zeros(4), state

    cfg = load_config("sun2013")
    sensing = Sensing(noise=(("m", 1e-4), ("m/s^2", 0.02)), bias=(("m/s^2", 0.01),), delay=2e-3)
    law = sensed(Law(200.0, ["s1", "zc1_acc", "f1"], 4, delay=1e-3), cfg, sensing)
    std, bias, _ = law.noise.resolve(law.sensors)
    assert std.tolist() == [1e-4, 0.02, 0.0]  # m, m/s^2, N (no level for N)
    assert bias.tolist() == [0.0, 0.01, 0.0]
    assert law.delay == 2e-3
    slow = sensed(Law(200.0, ["s1"], 4, delay=4e-3), cfg, Sensing(delay=1e-2))
    assert slow.delay == pytest.approx(5e-3)  # capped at the 200 Hz period
    linear = skyhook(1000.0)(cfg)
    assert sensed(linear, cfg, sensing) is linear


def test_the_documented_suite_defaults_are_the_parsers() -> None:
    """The suite-file reference shows SUITE_SECTIONS' defaults: a suite that gives only its
    required keys must come out with exactly those."""
    import tomllib

    from ridelab.benchmark._suite import SUITE_SECTIONS

    top = {k.name: k.default for k in SUITE_SECTIONS[""]}
    s = load_suite({"suite": "tiny", "version": 1, "cars": {"q": {"config": "sun2013-quarter"}},
                    "scenarios": {"bump": {"road": "bump"}}})  # fmt: skip
    for name in ("t_end", "output_dt", "seed", "references", "baseline", "no_worse",
                 "lift_off_max", "min_valid_fraction", "min_robust_fraction"):  # fmt: skip
        documented = tomllib.loads(f"v = {top[name]}")["v"]
        got = getattr(s, name)
        assert (list(got) if isinstance(got, tuple) else got) == documented, name
    weights = {k.name: float(k.default) for k in SUITE_SECTIONS["weights"]}
    assert dict(s.weights) == weights
    assert s.tolerance is None and s.sensing.delay == 0.0 and not s.sensing.noise
    car = {k.name: k.default for k in SUITE_SECTIONS["cars.LABEL"]}
    assert s.cars[0].tolerance is (car["tolerance"] == "true") and s.cars[0].scenarios == ("bump",)
