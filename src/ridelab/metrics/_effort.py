"""Actuator effort of one run: force, valve opening, load pressure, flow, power, energy.

Definitions (per actuator i; SI):

* load pressure ``P_L = f / A`` (Pa), compared with the supply pressure ``Ps``;
* valve flow ``Q = η / A`` (m³/s) with ``η = A kv x_v sqrt(Ps − sgn(x_v) P_L)`` the valve
  term of the plant actuator (:meth:`~ridelab.actuators.ElectroHydraulic.flow`; zero where
  the pressure drop is gone);
* mechanical power ``f · Δẏ`` (W), positive when the actuator does work on the car (its
  force acts up on the body and down on the wheel, ``Δẏ`` is the deflection rate);
* supply power ``Ps · |Q|`` (W): the hydraulic power drawn from a constant-pressure supply
  through a critically centred four-way valve, whichever way the flow goes;
* energies: time integrals (trapezoid) of the powers summed over the actuators (J).

Runs without valves (the passive car, the ideal force actuator) have no flow: their flow and
supply figures are 0 and ``hydraulic`` is False. Their force, mechanical power and the load
pressure a ram of area A would need (``f/A``) are reported as for the valve runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["effort_metrics", "valve_flow"]


def _rows(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=float).T)


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.trapezoid(y, t)) if t.size > 1 else 0.0


def valve_flow(result: Any) -> np.ndarray:
    """Valve flow ``Q`` (m³/s), shape ``(N, m)``, of the plant actuator; zeros without valves.

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult` (duck-typed).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "arc", "bump", t_end=1.0, road_options={"start": 0.2})
    >>> Q = valve_flow(res)
    >>> Q.shape, bool(abs(Q).max() > 0)
    ((1001, 4), True)
    """
    from ridelab.actuators import ElectroHydraulic

    f = np.asarray(result.f, dtype=float)
    params = result.config.actuator
    if not _has_valves(result):
        return np.zeros_like(f)
    act = ElectroHydraulic(params)
    # The recorded opening is already within the spool limit; clip anyway, as the plant does.
    u = np.clip(np.asarray(result.u, dtype=float), -act.xv_limit, act.xv_limit)
    eta, _ = act.flow(u, f)
    return eta / params.A


def _has_valves(result: Any) -> bool:
    info = result.info.get("controller", {}) if isinstance(result.info, dict) else {}
    actuation = info.get("actuation") if isinstance(info, dict) else None
    if actuation is not None:
        return actuation == "valve"
    return bool(np.any(np.asarray(result.u) != 0.0))


def effort_metrics(result: Any) -> dict[str, Any]:
    """Actuator-effort metrics of one run (the ``"effort"`` key of ``metrics.json``).

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult` (duck-typed: ``t``, ``f``, ``u``,
        ``deflection_rate``, ``config.actuator``, ``info``).

    Returns
    -------
    dict
        Per actuator (lists in corner order): ``force_peak``, ``force_rms`` (N);
        ``valve_peak``, ``valve_rms`` (m); ``pressure_peak`` max|P_L| (Pa) and
        ``pressure_ratio_peak`` max|P_L|/Ps; ``flow_peak``, ``flow_rms`` (m³/s). Totals over
        the actuators: ``mech_power_mean`` (W, **net**: delivered minus absorbed, negative
        for a loop that mostly damps), ``mech_power_peak`` (W, max of |Σ f Δẏ|),
        ``mech_energy`` (J, net), ``mech_energy_positive`` and ``mech_power_positive_mean``
        (J, W: work done on the car, each actuator's positive part: what a non-regenerative
        actuator must deliver), ``mech_energy_absorbed`` and ``mech_power_absorbed_mean``
        (J, W, positive numbers: work taken out of the car, what a damper dissipates or a
        regenerative actuator could recover), ``supply_power_mean``, ``supply_power_peak``
        (W: the hydraulic power drawn from the supply, valve-driven loops only; 0 without
        valves), ``supply_energy`` (J). Also ``supply_pressure`` Ps (Pa),
        ``ram_area`` A (m²) and ``hydraulic`` (whether valves were modelled).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "arc", "bump", t_end=1.0, road_options={"start": 0.2})
    >>> e = effort_metrics(res)
    >>> e["hydraulic"], len(e["force_peak"]), e["supply_pressure"]     # Pa
    (True, 4, 5000000.0)
    >>> bool(e["supply_energy"] > 0 and max(e["pressure_ratio_peak"]) < 1)
    True
    """
    t = np.asarray(result.t, dtype=float)
    params = result.config.actuator
    A, Ps = float(params.A), float(params.Ps)
    hydraulic = _has_valves(result)
    # Everything as (m, N) contiguous rows: numpy reduces a narrow (N, m) array along axis 0
    # about 10x slower, and this runs on every simulation's metrics.
    f = _rows(result.f)
    u = _rows(result.u)
    Q = _rows(valve_flow(result))
    p_mech = f * _rows(result.deflection_rate)  # W
    p_mech_total = np.sum(p_mech, axis=0)
    p_supply = Ps * np.sum(np.abs(Q), axis=0)
    P_L = np.abs(f) / A
    T = float(t[-1] - t[0]) if t.size > 1 else 0.0

    def rms(a: np.ndarray) -> list[float]:
        return np.sqrt(np.mean(a * a, axis=1)).tolist()

    def peak(a: np.ndarray) -> list[float]:
        return np.max(np.abs(a), axis=1).tolist()

    e_mech = _trapz(p_mech_total, t)
    e_supply = _trapz(p_supply, t)
    # each actuator's delivered and absorbed parts apart: one cannot power another
    e_pos = _trapz(np.sum(np.maximum(p_mech, 0.0), axis=0), t)
    e_abs = _trapz(np.sum(np.maximum(-p_mech, 0.0), axis=0), t)
    return {
        "hydraulic": hydraulic,
        "supply_pressure": Ps,
        "ram_area": A,
        "force_peak": peak(f),
        "force_rms": rms(f),
        "valve_peak": peak(u),
        "valve_rms": rms(u),
        "pressure_peak": np.max(P_L, axis=1).tolist(),
        "pressure_ratio_peak": (np.max(P_L, axis=1) / Ps).tolist(),
        "flow_peak": peak(Q),
        "flow_rms": rms(Q),
        "mech_power_mean": e_mech / T if T > 0 else 0.0,
        "mech_power_peak": float(np.max(np.abs(p_mech_total))),
        "mech_energy": e_mech,
        "mech_energy_positive": e_pos,
        "mech_energy_absorbed": e_abs,
        "mech_power_positive_mean": e_pos / T if T > 0 else 0.0,
        "mech_power_absorbed_mean": e_abs / T if T > 0 else 0.0,
        "supply_power_mean": e_supply / T if T > 0 else 0.0,
        "supply_power_peak": float(np.max(p_supply)),
        "supply_energy": e_supply,
    }
