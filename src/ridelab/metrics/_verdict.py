"""The validity verdict of one run: ``valid``, ``caution`` or ``invalid``, with its reasons.

One definition, read by ``metrics.json`` (``sim.verdict``, ``sim.reasons``), the CLI's
warnings, the report's tables, the studies and the environments. Each reason carries the
figure measured, the threshold it was judged against (from the config's ``[validity]``
section, :class:`~ridelab.config.ValidityParams`), a one-line message and what to change.

``valid``
    Within the model's assumptions and the car's limits.
``caution``
    An assumption strained, the result still meaningful: a linear tyre that pulls a wheel
    down, or a wheel in the air, a suspension on its stops, a valve saturated, each for at
    most its stated fraction of the run.
``invalid``
    Not a result a car could give, or not one of the law asked for: an unstable loop (kept
    with ``allow_unstable``), a sustained oscillation on a quiet road (a limit cycle),
    travel beyond the suspension space ``y_max`` (through a stop that is not modelled, or
    past the modelled ones), a force beyond ``Ps A``, or any of the strains above for
    longer than its fraction.

Pure functions of a :class:`~ridelab.simulation.SimResult` (duck-typed).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ridelab.metrics._comfort import default_seats, point_acceleration
from ridelab.metrics._limits import run_limits, valve_masks
from ridelab.metrics._stats import as_rows, crossing_stats

__all__ = ["LEVELS", "REASON_NAMES", "limit_cycle", "run_verdict", "verdict_label", "worst_level"]

LEVELS = ("valid", "caution", "invalid")
"""Verdict levels, from best to worst."""

_PERIODIC = 0.35  # share of the power in the strongest bins: periodic (limit_cycle's docs)
_TOP_BINS = 10
_SUSTAINED = 0.8  # RMS of the window's second half over its first: not decaying
_QUIET = 1e-9  # m: road displacement change counted as none
_MIN_SAMPLES = 64


def worst_level(levels: Any) -> str:
    """The worst of ``levels`` (``"valid"`` for none).

    Examples
    --------
    >>> worst_level(["valid", "caution"]), worst_level([])
    ('caution', 'valid')
    """
    return max(levels, key=LEVELS.index, default="valid")


REASON_NAMES = {
    "unstable": "unstable loop",
    "limit_cycle": "limit cycle",
    "travel": "travel beyond y_max",
    "force": "force beyond Ps A",
    "tyre_pull": "linear tyre pulling",
    "flight": "wheels in the air",
    "stop_contact": "on the stops",
    "valve_saturation": "valve saturated",
    "law_fallback": "controller fell back",
}
"""Each reason code in a few words (tables, sentences)."""

_LABELS = {
    "unstable": "unstable",
    "limit_cycle": "limit cycle",
    "travel": "travel {:.3g} x y_max",
    "force": "force {:.3g} x Ps A",
    "tyre_pull": "tyre pulls {}",
    "flight": "wheel in the air {}",
    "stop_contact": "on the stops {}",
    "valve_saturation": "valve saturated {}",
    "law_fallback": "controller fell back {}",
}


def verdict_label(level: str, reasons: Any) -> str:
    """One cell for a table: the level, then each reason in a few words with its figure.

    Examples
    --------
    >>> verdict_label("valid", [])
    'valid'
    >>> verdict_label("caution", [{"code": "tyre_pull", "figure": 0.029}])
    'caution: tyre pulls 2.9 % of the run'
    """
    parts = []
    for r in reasons:
        label = _LABELS.get(r["code"], r["code"])
        if "{:" in label:
            label = label.format(r["figure"])
        elif "{}" in label:
            label = label.format(f"{_pct(r['figure'])} of the run")
        parts.append(label)
    return level if not parts else f"{level}: " + "; ".join(parts)


def _reason(
    code: str,
    level: str,
    figure: float,
    threshold: float,
    unit: str,
    message: str,
    advice: str,
) -> dict[str, Any]:
    return {"code": code, "level": level, "figure": float(figure),
            "threshold": float(threshold), "unit": unit, "message": message,
            "advice": advice}  # fmt: skip


def _pct(v: float) -> str:
    return f"{100 * v:.3g} %"


def _strain(
    code: str, fraction: float, limit: float, what: str, advice: str
) -> dict[str, Any] | None:
    """A strained assumption held for ``fraction`` of the run: caution up to ``limit``,
    invalid beyond; None when it never happened."""
    if fraction <= 0.0:
        return None
    level = "invalid" if fraction > limit else "caution"
    word = "above" if level == "invalid" else "at most"
    message = f"{what} {_pct(fraction)} of the run ({level}: {word} {_pct(limit)})"
    return _reason(code, level, fraction, limit, "-", message, advice)


def limit_cycle(result: Any, window: float, floor: float) -> dict[str, Any]:
    """Whether the run ends in a sustained oscillation on a quiet road.

    Assessed only when the road is still (no wheel's input moves by more than 1 nm) over the
    last ``window`` seconds, so a forced response is not mistaken for one. There the
    vertical body acceleration at the CG and above each corner is detrended, and the point
    with the largest RMS is a limit cycle when

    * its RMS is at least ``floor`` (an oscillation no one could feel is not a finding);
    * the RMS of the window's second half is at least 0.8 of its first half's (it does not
      decay: a loop whose slowest mode has a damping ratio above 0.05 at 1 Hz decays
      below 0.8 in 1 s);
    * it is periodic: the 10 strongest bins of its Hann-windowed periodogram hold at least
      15 % of its power. A stationary broadband response (sensor noise through the
      controller) puts about 10 (1 + ln(n/10)) / n of its power there, 5 % for the
      n ≈ 1000 bins of 2 s at 1 kHz; a self-sustained one most of it (a relay's chatter
      20-60 %, a saturated negative damper 100 %, measured).

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult` (duck-typed).
    window
        Final window searched (s).
    floor
        Smallest RMS acceleration counted (m/s²).

    Returns
    -------
    dict
        ``assessed``, ``why`` (when not assessed), ``detected``, ``rms`` (m/s²),
        ``decay_ratio``, ``concentration`` and ``frequency_hz`` (of the strongest bin).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "passive", "bump", t_end=3.0,
    ...                        road_options={"start": 0.2})
    >>> lc = limit_cycle(res, window=2.0, floor=0.01)
    >>> lc["assessed"], lc["detected"]
    (True, False)
    """
    t = np.asarray(result.t, dtype=float)
    out: dict[str, Any] = {"assessed": False, "why": "", "detected": False, "rms": None,
                           "decay_ratio": None, "concentration": None,
                           "frequency_hz": None}  # fmt: skip
    if t.size < 2 or t[-1] - t[0] < window:
        out["why"] = f"the run is shorter than the window ({window:g} s)"
        return out
    tail = t >= t[-1] - window
    road = np.asarray(result.road, dtype=float)[tail]
    if road.size and float(np.max(np.abs(road - road[-1]))) > _QUIET:
        out["why"] = f"the road still moves in the last {window:g} s"
        return out
    acc = point_acceleration(result, default_seats(result.vehicle))[tail]
    n = acc.shape[0]
    if n < _MIN_SAMPLES:
        out["why"] = f"fewer than {_MIN_SAMPLES} samples in the window"
        return out
    x = acc - acc.mean(axis=0)
    rms_all = np.sqrt(np.mean(x * x, axis=0))
    x = x[:, int(np.argmax(rms_all))]
    rms = float(np.max(rms_all))
    half = n // 2
    first = float(np.sqrt(np.mean(x[:half] ** 2)))
    second = float(np.sqrt(np.mean(x[half:] ** 2)))
    decay = second / first if first > 0 else 0.0
    power = np.abs(np.fft.rfft(x * np.hanning(n))) ** 2
    total = float(power.sum())
    strongest = np.sort(power)[::-1][:_TOP_BINS]
    share = float(strongest.sum() / total) if total > 0 else 0.0
    dt = float(t[-1] - t[0]) / (t.size - 1)
    freq = float(np.fft.rfftfreq(n, dt)[int(np.argmax(power))])
    out.update(assessed=True, rms=rms, decay_ratio=decay, concentration=share,
               frequency_hz=freq)  # fmt: skip
    out["detected"] = bool(rms >= floor and decay >= _SUSTAINED and share >= _PERIODIC)
    return out


def run_verdict(result: Any, limits: dict[str, Any] | None = None) -> dict[str, Any]:
    """The validity verdict of one run (``sim.verdict`` and ``sim.reasons`` of metrics.json).

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult` (duck-typed: arrays, ``vehicle``,
        ``config`` with its ``validity`` thresholds, ``info["stable"]``).
    limits
        The physical limits of ``result`` (``metrics["sim"]["limits"]``), when already
        computed.

    Returns
    -------
    dict
        ``level`` (``"valid"``, ``"caution"`` or ``"invalid"``), ``reasons`` (a list of
        ``{code, level, figure, threshold, unit, message, advice}``, worst first) and
        ``limit_cycle`` (:func:`limit_cycle`'s facts).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0,
    ...                        road_options={"start": 0.2})
    >>> v = run_verdict(res)
    >>> v["level"], v["reasons"]
    ('valid', [])
    >>> high = {"start": 0.2, "height_left": 0.15, "height_right": 0.15}   # a 15 cm bump
    >>> v = run_verdict(ridelab.simulate("sun2013", "passive", "bump", t_end=1.0,
    ...                                  road_options=high))
    >>> v["level"], [r["code"] for r in v["reasons"]]
    ('invalid', ['travel', 'tyre_pull'])
    >>> print(v["reasons"][1]["advice"])
    use a unilateral tyre (vehicle.tyre = "unilateral"), which lets the wheel leave the road
    """
    th = result.config.validity
    limits = run_limits(result) if limits is None else limits
    p = result.vehicle.params
    reasons: list[dict[str, Any]] = []
    info = result.info if isinstance(result.info, dict) else {}

    if info.get("stable") is False:
        start = (info.get("stability") or {}).get("start") or {}
        re_max = float(start.get("max_real", np.nan))
        freq = start.get("frequency_hz")
        at = f" at {freq:.3g} Hz" if isinstance(freq, int | float) else ""
        reasons.append(_reason(
            "unstable", "invalid", re_max, 0.0, "1/s",
            f"the linearised closed loop is unstable (max Re eig {re_max:+.3g} 1/s{at})",
            "retune the controller or the plant: an unstable loop's run is kept only with "
            "allow_unstable, and says nothing about the law",
        ))  # fmt: skip
    lc = limit_cycle(result, th.limit_cycle_window, th.limit_cycle_floor)
    if lc["detected"]:
        freq = lc["frequency_hz"]
        reasons.append(_reason(
            "limit_cycle", "invalid", lc["rms"], th.limit_cycle_floor, "m/s^2",
            f"a sustained oscillation on a quiet road: {lc['rms']:.3g} m/s^2 RMS body "
            f"acceleration at {freq:.3g} Hz in the last {th.limit_cycle_window:g} s "
            "(a limit cycle)",
            "the loop oscillates by itself: look for a relay, dead band or saturation in "
            "the controller or the force loop, or a gain too high for the sampling",
        ))  # fmt: skip
    travel = limits["travel"]
    if travel["exceeded"]:
        ratio = travel["worst_ratio"]
        if p.bump_stop is None and p.rebound_stop is None:
            message = (f"suspension travel reaches {ratio:.3g} x y_max: through a stop that "
                       "is not modelled")  # fmt: skip
            advice = ("model the stops (vehicle.bump_stop, vehicle.rebound_stop), or this "
                      "road is beyond the car's travel")  # fmt: skip
        else:
            message = f"suspension travel reaches {ratio:.3g} x y_max, past the stops"
            advice = "this road is beyond the car's travel: a smoother road or a lower speed"
        reasons.append(_reason("travel", "invalid", ratio, 1.0, "-", message, advice))
    force = limits["force"]
    if force["exceeded"]:
        ratio = force["worst_ratio"]
        reasons.append(_reason(
            "force", "invalid", ratio, 1.0, "-",
            f"actuator force reaches {ratio:.3g} x Ps A, more than the supply pressure "
            "can give",
            "a larger ram area A or supply pressure Ps, or a force limit in the controller",
        ))  # fmt: skip
    lift = limits["lift_off"]
    if lift.get("tyre", "linear") == "linear":
        strained = _strain(
            "tyre_pull",
            lift["time_fraction"],
            th.tyre_pull_max,
            "the linear tyre pulls a wheel down",
            'use a unilateral tyre (vehicle.tyre = "unilateral"), which lets the wheel '
            "leave the road",
        )
    else:
        strained = _strain(
            "flight",
            lift["time_fraction"],
            th.flight_max,
            "a wheel is in the air",
            "the controllers were designed on a car in contact, and the road-holding and "
            "sizing figures come from flight: a smoother road or a lower speed",
        )
    stop = _strain(
        "stop_contact",
        limits["stop_contact"]["time_fraction"],
        th.stop_contact_max,
        "a suspension is on its stops",
        "this road is beyond the car's travel: a smoother road, a lower speed or more "
        "suspension travel",
    )
    valve_frac = _valve_fraction(result)
    valve = _strain(
        "valve_saturation",
        valve_frac,
        th.valve_saturation_max,
        "a valve is saturated (its spool at the travel limit or no pressure drop left)",
        "the force asked for is not what the actuator gave: a larger valve, ram or supply "
        "pressure, or a gentler controller",
    )
    fallback = _strain(
        "law_fallback",
        law_fallback_fraction(result),
        th.law_fallback_max,
        "the controller's own fallback gave the force (its solve failed or a bound could "
        "not be met)",
        "the law did not run as defined there: a longer horizon, a looser bound, more "
        "solver iterations, or a road within what the car can meet",
    )
    reasons += [r for r in (strained, stop, valve, fallback) if r is not None]
    reasons.sort(key=lambda r: -LEVELS.index(r["level"]))
    return {"level": worst_level(r["level"] for r in reasons), "reasons": reasons,
            "limit_cycle": lc}  # fmt: skip


def law_fallback_fraction(result: Any) -> float:
    """Fraction of the output samples at which the force applied came from the controller's
    fallback (its declared output column ``law_fallback`` > 0, e.g. an MPC whose solve
    failed); 0 for a law that declares none."""
    extra = getattr(result, "extra", None)
    col = extra.get("law_fallback") if isinstance(extra, dict) else None
    if col is None or not np.size(col):
        return 0.0
    return float(np.mean(np.asarray(col) > 0))


def _valve_fraction(result: Any) -> float:
    """Fraction of the output samples with a valve saturated: the spool at its limit or no
    pressure drop left (the union of :func:`~ridelab.metrics._limits.valve_masks`)."""
    no_drop, at = valve_masks(result)
    if not no_drop.size:
        return 0.0
    count, _ = crossing_stats(as_rows(no_drop | at, bool))
    return count / no_drop.shape[0]
