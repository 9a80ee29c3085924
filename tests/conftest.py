"""Shared fixtures: an isolated design cache, and designs solved once per session."""

from __future__ import annotations

import os

import pytest

from ridelab.config import load_config


@pytest.fixture(scope="session", autouse=True)
def _isolated_design_cache(tmp_path_factory):
    """Never read or write the user's ~/.cache: all designs go to a session temp dir."""
    path = tmp_path_factory.mktemp("design-cache")
    old = os.environ.get("RIDELAB_CACHE_DIR")
    os.environ["RIDELAB_CACHE_DIR"] = str(path)
    yield path
    if old is None:
        os.environ.pop("RIDELAB_CACHE_DIR", None)
    else:
        os.environ["RIDELAB_CACHE_DIR"] = old


@pytest.fixture(scope="session")
def sun2013():
    return load_config("sun2013")


@pytest.fixture(scope="session")
def design(sun2013):
    """The certified default full-car design (solved once, then from the session cache)."""
    from ridelab.synthesis import load_or_design

    return load_or_design(sun2013)
