"""Shared fixtures: an isolated design cache, and designs solved once per session."""

from __future__ import annotations

import functools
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


@pytest.fixture
def run_faults(monkeypatch):
    """``run_faults(fail=[...], crash_once=[...], marker_dir=...)``: runs of the studies the
    test sweeps fail, or kill their worker process once (``tests/faults.py``)."""
    from faults import inject_run_faults

    return functools.partial(inject_run_faults, monkeypatch)


@pytest.fixture(scope="session")
def sun2013():
    return load_config("sun2013")


@pytest.fixture(scope="session")
def design(sun2013):
    """The certified default full-car design (solved once, then from the session cache)."""
    from ridelab.synthesis import load_or_design

    return load_or_design(sun2013)


# -- the docs' validation page (docs/validation): numbers the tests verify ---------------
# A test that takes ``record_check`` records the figure it asserts on, the reference it is
# checked against and the tolerance; nothing is recorded unless RIDELAB_VALIDATION_JSON
# names the file to write at the end of the session. RIDELAB_VALIDATION_ONLY=1 runs only
# the tests that record (what the docs build does).
_CHECKS: list[dict] = []
_OUTCOMES: dict[str, str] = {}


@pytest.fixture
def record_check(request):
    """``record_check(measured, tolerance, quantity=, reference=)`` for docs/validation.

    ``measured`` is the value the test's assert compares with ``tolerance`` (same units);
    ``reference`` says what it is checked against (computed another way), ``quantity``
    what the number is. Recording changes nothing about what the test asserts.
    """

    def record(measured, tolerance, *, quantity: str, reference: str, bound: str = "<"):
        _CHECKS.append(
            {
                "test": request.node.nodeid,
                "doc": (request.function.__doc__ or "").strip(),
                "quantity": quantity,
                "reference": reference,
                "measured": float(measured),
                "tolerance": float(tolerance),
                "bound": bound,
            }
        )

    return record


def pytest_collection_modifyitems(config, items):
    if os.environ.get("RIDELAB_VALIDATION_ONLY") != "1":
        # The docs build goes last, so the checks this session recorded are all in when it
        # renders them (recorded_checks), instead of it running those tests a second time.
        items.sort(key=lambda item: item.nodeid.startswith("tests/test_docs_build.py"))
        return
    keep = [item for item in items if "record_check" in getattr(item, "fixturenames", ())]
    config.hook.pytest_deselected(items=[item for item in items if item not in keep])
    items[:] = keep


def pytest_runtest_logreport(report):
    if report.when == "call" or report.outcome != "passed":
        _OUTCOMES[report.nodeid] = report.outcome


MIN_VALIDATION_TESTS = 10
"""Fewest recording test cases a validation page may show (its test asserts it): a session
that ran fewer (a few files) is partial, and the docs build runs them all itself."""


def _checks_document() -> dict:
    return {"checks": [{**c, "outcome": _OUTCOMES.get(c["test"], "unknown")} for c in _CHECKS]}


def recorded_checks(session) -> dict | None:
    """The validation checks this session recorded, if every test of the suite that records
    one has run and passed in it (the whole suite was collected and none was deselected);
    else None, and the docs build runs them itself. Either way the page shows the figures
    of tests that ran against this code."""
    recording = [
        i.nodeid for i in session.items if "record_check" in getattr(i, "fixturenames", ())
    ]
    ran = {c["test"] for c in _CHECKS}
    if (
        len(recording) < MIN_VALIDATION_TESTS
        or session.config.option.keyword
        or session.config.option.markexpr
    ):
        return None
    if any(_OUTCOMES.get(n) != "passed" or n not in ran for n in recording):
        return None
    return _checks_document()


def pytest_sessionfinish(session, exitstatus):
    path = os.environ.get("RIDELAB_VALIDATION_JSON")
    if not path:
        return
    import json

    with open(path, "w", encoding="utf-8") as f:
        json.dump(_checks_document(), f, indent=1)
