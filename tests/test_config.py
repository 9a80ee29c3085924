"""Configuration layer: presets, round trips, overrides, and clear errors."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources

import pytest

from ridelab.config import (
    PRESETS,
    Config,
    apply_overrides,
    config_from_dict,
    config_to_dict,
    load_config,
    parse_override,
)
from ridelab.errors import ConfigError


def _preset_toml(name: str) -> dict:
    text = resources.files("ridelab.config").joinpath(f"presets/{name}.toml").read_text()
    return tomllib.loads(text)


@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_value_round_trips(name):
    raw = _preset_toml(name)
    cfg = load_config(name)
    again = config_from_dict(config_to_dict(cfg))
    assert again == cfg
    for section in Config.SECTIONS:
        for key, value in raw[section].items():
            got = getattr(getattr(cfg, section), key)
            if isinstance(value, list):
                assert list(got) == [float(v) for v in value], (section, key)
            elif value == "none":
                assert got is None, (section, key)
            else:
                assert got == value, (section, key)


def test_sun2013_matches_spec_table():
    # spec Sec. 4, typed out here rather than read from the preset
    c = load_config("sun2013")
    v, a, k = c.vehicle, c.actuator, c.controller
    assert (v.M, v.Ix, v.Iy) == (1200.0, 550.0, 1848.0)
    assert v.m_u == (25.0, 25.0, 45.0, 45.0)
    assert v.k_s == (15000.0, 15000.0, 17000.0, 17000.0)
    assert v.b_s == (1500.0,) * 4 and v.k_t == (250000.0,) * 4
    assert (v.a, v.b, v.c, v.d, v.y_max, v.V) == (1.2, 1.4, 0.7, 0.8, 0.1, 20.0)
    assert (a.mu, a.Ctp, a.A, a.Ps, a.alpha, a.d_amp) == (2.32e8, 4e-13, 0.006, 5e6, 2.3e12, 1.0)
    assert math.isclose(a.kv, 2.32e8 / 2.3e12)
    assert (k.r, k.sigma, k.eps1, k.h) == (10.0, 1.0, 100.0, 1000.0)
    assert (k.theta_min, k.theta_max) == (0.67e12, 2.68e12)
    assert k.theta0 == pytest.approx((0.67e12 + 2.68e12) / 2)  # decision: middle of bounds
    assert c.design.force_limit == 2000.0 and c.design.disturbance == "lumped"


def test_overrides_from_api_and_strings():
    cfg = load_config("sun2013", overrides={"vehicle.M": 1100.0, "design.force_limit": "none"})
    assert cfg.vehicle.M == 1100.0 and cfg.design.force_limit is None
    cfg2 = apply_overrides(cfg, dict([parse_override("vehicle.k_t=[1e5, 1e5, 2e5, 2e5]")]))
    assert cfg2.vehicle.k_t == (1e5, 1e5, 2e5, 2e5)
    assert cfg2.vehicle.M == 1100.0  # earlier override kept
    # a scalar broadcasts to every corner
    assert apply_overrides(cfg, {"vehicle.b_s": 1000}).vehicle.b_s == (1000.0,) * 4


def test_configs_are_frozen():
    cfg = load_config("sun2013")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.vehicle.M = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("overrides", "fragment"),
    [
        ({"vehicle.mass": 1}, "unknown key vehicle.mass"),
        ({"wheel.M": 1}, "unknown override key"),
        ({"vehicle.M": "heavy"}, "vehicle.M must be a number"),
        ({"vehicle.M": -5}, "vehicle.M must be > 0 (kg), got -5"),
        ({"vehicle.M": 0}, "must be > 0"),
        ({"vehicle.k_s": [1, 2, -3, 4]}, "vehicle.k_s[2] must be > 0"),
        ({"vehicle.M": "nan"}, "vehicle.M must be finite"),
        ({"vehicle.Iy": "inf"}, "vehicle.Iy must be finite"),
        ({"vehicle.m_u": [25, 25, 45]}, "must have 4 entries"),
        ({"vehicle.M": True}, "must be a number"),
        ({"vehicle.model": "bus"}, "vehicle.model must be one of"),
        ({"controller.theta0": 1e13}, "controller.theta0 must lie in"),
        ({"controller.theta_min": 3e12}, "theta_min must be < controller.theta_max"),
    ],
)
def test_bad_overrides_are_clear_errors(overrides, fragment):
    with pytest.raises(ConfigError) as info:
        load_config("sun2013", overrides=overrides)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_files_and_presets(tmp_path):
    with pytest.raises(ConfigError, match="unknown preset 'sun2031'"):
        load_config("sun2031")
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle\nM = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[chassis]\nM = 3\n")
    with pytest.raises(ConfigError, match="unknown configuration section 'chassis'"):
        load_config(unknown)


def test_partial_file_takes_defaults(tmp_path):
    path = tmp_path / "heavy.toml"
    path.write_text("[vehicle]\nM = 1500.0\n")
    cfg = load_config(path)
    assert cfg.vehicle.M == 1500.0 and cfg.vehicle.Iy == 1848.0 and cfg.name == "heavy"


def test_parse_override_needs_equals():
    with pytest.raises(ConfigError, match=r"SECTION\.KEY=VALUE"):
        parse_override("vehicle.M")
