"""Every key of metrics.json is documented once in METRIC_KEYS, and every entry is written.

A handful of short runs that together write every key (issue 22): a full car with ARC on a
valve with a spool travel limit, a unilateral tyre with bump and rebound stops, a quarter
car, the passive car, and an unstable loop kept with ``allow_unstable`` (so ``sim.reasons``
and ``sim.design`` are there). Their ``metrics.json`` is flattened the way study tables
name their columns (``ridelab.studies._table.flatten_metrics``).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import sys
from pathlib import Path

import pytest

from ridelab.config import Config, load_config
from ridelab.errors import RidelabError
from ridelab.metrics import DEFAULT_COMPARISON, METRIC_KEYS, MetricKey, metric_key
from ridelab.metrics._keys import SECTIONS, _matching
from ridelab.simulation import simulate
from ridelab.studies._table import flatten_metrics

BUMP = {"start": 0.2}
HIGH_BUMP = {"start": 0.2, "height_left": 0.15, "height_right": 0.15}  # the wheels fly
SMALL_RAM = {"actuator.A": 0.006 * 0.92}  # unstable with the nominal design (test_validity)
STOPS = {"vehicle.tyre": "unilateral", "vehicle.bump_stop": 0.05, "vehicle.rebound_stop": 0.05}


def _written(result) -> dict:
    """The metrics as metrics.json holds them (what the JSON round trip keeps)."""
    return json.loads(json.dumps(result.metrics, allow_nan=True))


@pytest.fixture(scope="module")
def runs(sun2013, design) -> dict[str, dict]:
    spool = load_config("sun2013", {"actuator.xv_max": 5e-3})
    return {
        "arc_spool_limit": _written(simulate(spool, "arc", "bump", t_end=1.0, design=design,
                                             road_options=BUMP)),
        "unilateral_stops": _written(simulate(load_config("sun2013", STOPS), "passive", "bump",
                                              t_end=1.0, road_options=HIGH_BUMP)),
        # 3 s: the road is still over the last 2 s, so the limit-cycle search is made
        "quarter": _written(simulate("sun2013-quarter", "arc", "bump", t_end=3.0,
                                     road_options=BUMP)),
        "passive": _written(simulate(sun2013, "passive", "bump", t_end=1.0, road_options=BUMP)),
        "unstable": _written(simulate(sun2013, "arc", "bump", t_end=1.0, design=design,
                                      plant=SMALL_RAM, allow_unstable=True)),
    }  # fmt: skip


def _undocumented(metrics: dict) -> list[str]:
    """Flat keys of ``metrics`` that do not match exactly one METRIC_KEYS entry."""
    return [
        f"{key} ({len(found)} entries)"
        for key in flatten_metrics(metrics)
        if len(found := _matching(key)) != 1
    ]


def test_the_runs_write_what_they_are_here_for(runs):
    """A guard on the fixture: each run shows the case it stands for."""
    assert runs["arc_spool_limit"]["sim"]["limits"]["spool"]["limit"] == 5e-3
    assert runs["unilateral_stops"]["sim"]["limits"]["lift_off"]["tyre"] == "unilateral"
    assert runs["unilateral_stops"]["suspension"]["stop_contact_fraction"] > 0
    assert len(runs["quarter"]["suspension"]["peak"]) == 1
    assert runs["quarter"]["comfort"]["rotation"] == {}
    assert runs["quarter"]["sim"]["limit_cycle"]["assessed"] is True
    assert runs["passive"]["effort"]["hydraulic"] is False
    assert runs["unstable"]["sim"]["stable"] is False and runs["unstable"]["sim"]["reasons"]
    assert "design" in runs["unstable"]["sim"]


def test_every_written_key_has_exactly_one_entry(runs):
    missing = {name: _undocumented(m) for name, m in runs.items()}
    assert all(not v for v in missing.values()), (
        f"metrics.json keys without exactly one entry in ridelab/metrics/_keys.py: {missing}"
    )
    assert sum(len(flatten_metrics(m)) for m in runs.values()) > 5 * 150


def test_every_entry_is_written_by_some_run(runs):
    used = {k for m in runs.values() for key in flatten_metrics(m) for k in _matching(key)}
    stale = [k.path for k in METRIC_KEYS if k not in used]
    assert stale == [], f"METRIC_KEYS entries no run writes (stale?): {stale}"


def test_a_new_undocumented_metric_fails():
    """What the two tests above do when someone adds a key without its entry."""
    run = simulate("sun2013-quarter", "passive", "bump", t_end=0.5, road_options=BUMP)
    metrics = copy.deepcopy(_written(run))
    assert _undocumented(metrics) == []
    metrics["effort"]["mech_power_rms"] = 1.0
    metrics["comfort"]["seats"]["cg"]["a_wx"] = 0.1
    metrics["sim"]["limits"]["pitch"] = {"exceeded": False}
    assert sorted(_undocumented(metrics)) == [
        "comfort.seats.cg.a_wx (0 entries)",
        "effort.mech_power_rms (0 entries)",
        "sim.limits.pitch.exceeded (0 entries)",
    ]
    with pytest.raises(RidelabError, match=r"^'effort\.mech_power_rms' is not a metrics\.json"):
        metric_key("effort.mech_power_rms")


def test_metric_key_resolves_concrete_paths():
    assert metric_key("comfort.seats.cg.a_w").path == "comfort.seats.<seat>.a_w"
    assert metric_key("comfort.seats.driver.vdv").unit == "m/s^1.75"  # any seat name
    assert metric_key("comfort.rotation.roll.a_w").path == "comfort.rotation.<axis>.a_w"
    assert metric_key("effort.force_peak.4").path == "effort.force_peak[corner]"
    assert metric_key("effort.force_peak").path == "effort.force_peak[corner]"  # the list
    assert metric_key("effort.force_peak[corner]").path == "effort.force_peak[corner]"
    assert metric_key("sim.reasons.2.advice").path == "sim.reasons[].advice"
    assert metric_key("sim.stability.final.states.3").path == "sim.stability.<when>.states[]"
    for bad in ("comfort.rotation.yaw.a_w", "effort.force_peak.0", "sim.reasons.code", "rms",
                "rms.z.1", ""):  # fmt: skip
        with pytest.raises(RidelabError) as err:
            metric_key(bad)
        assert "\n" not in str(err.value), bad
    with pytest.raises(RidelabError, match="dotted path"):
        metric_key(3)  # type: ignore[arg-type]


def test_entries_are_well_formed():
    paths = [k.path for k in METRIC_KEYS]
    assert len(paths) == len(set(paths))
    assert all(isinstance(k, MetricKey) for k in METRIC_KEYS)
    assert list(dict.fromkeys(k.section for k in METRIC_KEYS)) == list(SECTIONS)
    for k in METRIC_KEYS:
        assert k.unit and k.meaning.strip() and k.how.strip(), k.path
        assert k.meaning[0].isupper() and k.meaning.endswith("."), k.path
        assert k.meaning.count("`") % 2 == 0 and k.how.count("`") % 2 == 0, k.path
        # no entry's own spelling resolves to another entry (the table is unambiguous)
        assert [m.path for m in _matching(k.path)] == [k.path]
    with pytest.raises(dataclasses.FrozenInstanceError):
        METRIC_KEYS[0].unit = "ft"  # type: ignore[misc]


# Units known independently of the table: ISO 2631-1 (a_w in m/s^2 or rad/s^2, VDV the
# fourth root of a_w^4 s: m/s^1.75), work J, power W, fractions and ratios dimensionless.
KNOWN_UNITS = {
    "comfort.seats.cg.a_w": "m/s^2",
    "comfort.seats.FL.mtvv": "m/s^2",
    "comfort.seats.cg.vdv": "m/s^1.75",
    "comfort.rotation.pitch.a_w": "rad/s^2",
    "comfort.rotation.roll.vdv": "rad/s^1.75",
    "comfort.a_v": "m/s^2",
    "comfort.fs": "Hz",
    "effort.mech_energy": "J",
    "effort.mech_energy_positive": "J",
    "effort.mech_energy_absorbed": "J",
    "effort.supply_energy": "J",
    "effort.mech_power_mean": "W",
    "effort.mech_power_absorbed_mean": "W",
    "effort.supply_power_peak": "W",
    "effort.flow_peak.1": "m^3/s",
    "effort.pressure_peak.1": "Pa",
    "effort.force_rms.1": "N",
    "road_holding.static_load.1": "N",
    "road_holding.lift_off_time.1": "s",
    "road_holding.lift_off_fraction": "-",
    "road_holding.rms_ratio.1": "-",
    "suspension.stop_contact_fraction": "-",
    "suspension.max_ratio": "-",
    "sim.limits.travel.time_fraction": "-",
    "sim.limits.stop_contact.time_fraction": "-",
    "sim.limit_cycle.concentration": "-",
    "sim.stability.start.max_real": "1/s",
    "sim.limit_cycle.frequency_hz": "Hz",
    "rms.z": "m",
    "peak.theta": "rad",
    "rms.phi_acc": "rad/s^2",
}

# Units the config schema declares for the parameter a key reports (its own metadata).
CONFIG_UNITS = {
    "effort.supply_pressure": "actuator.Ps",
    "effort.ram_area": "actuator.A",
    "sim.limits.spool.limit": "actuator.xv_max",
    "suspension.limit": "vehicle.y_max",
    "sim.limits.travel.limit": "vehicle.y_max",
    "theta_hat.initial": "controller.theta0",
    "sim.stability.start.theta_hat": "controller.theta0",
    "sim.limit_cycle.rms": "validity.limit_cycle_floor",
    "sim.limits.lift_off.time_fraction": "validity.flight_max",
    "suspension.stop_contact_fraction": "validity.stop_contact_max",
    "sim.limits.valve_saturation.time_fraction": "validity.valve_saturation_max",
}


def _config_unit(dotted: str) -> str:
    section, name = dotted.split(".")
    fields = {f.name: f for f in dataclasses.fields(getattr(Config(), section))}
    return fields[name].metadata["unit"]


@pytest.mark.parametrize("path", sorted(KNOWN_UNITS))
def test_units_agree_with_independent_knowledge(path):
    assert metric_key(path).unit == KNOWN_UNITS[path]


@pytest.mark.parametrize("path", sorted(CONFIG_UNITS))
def test_units_agree_with_the_config_schema(path):
    assert metric_key(path).unit == _config_unit(CONFIG_UNITS[path])


@pytest.mark.parametrize("path", sorted(DEFAULT_COMPARISON))
def test_units_agree_with_the_default_comparison(path):
    # the comparison table writes its own units; "*" and whole lists resolve too
    assert metric_key(path).unit == DEFAULT_COMPARISON[path]


def test_reason_codes_are_the_verdicts():
    from ridelab.metrics import REASON_NAMES

    meaning = metric_key("sim.reasons[].code").meaning
    named = set(meaning.split(": ", 1)[1].rstrip(".").replace(" or ", ", ").split(", "))
    assert named == set(REASON_NAMES)


def test_reference_page_lists_every_entry():
    pytest.importorskip("sphinx", reason='the docs extra is not installed (pip install ".[docs]")')
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_ext"))
    try:
        import ridelab_metrics
    finally:
        sys.path.pop(0)
    text = "\n".join(ridelab_metrics.page_lines())
    for k in METRIC_KEYS:
        assert f"   * - ``{k.path}``" in text, k.path
    for section in SECTIONS:
        assert f".. _metrics-{section.replace('_', '-')}:" in text, section
