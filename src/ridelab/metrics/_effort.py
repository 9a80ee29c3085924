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

from ridelab.metrics._stats import PEAK, as_rows, corner_stats, effort_stats, rms_of, row_stats

__all__ = ["effort_metrics", "valve_flow"]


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
    n = t.size
    # sufficient statistics, one compiled pass per array (metrics._stats): the force's and
    # the opening's are the contract's too
    f_stats, u_stats = corner_stats(result, "f"), corner_stats(result, "u")
    Q = as_rows(valve_flow(result))
    q_stats = row_stats(Q)
    energy, power_peak = effort_stats(as_rows(result.f), as_rows(result.deflection_rate), Q, t, Ps)
    e_mech, e_pos, e_abs, e_supply = (float(e) for e in energy)  # 0 for one sample
    T = float(t[-1] - t[0]) if n > 1 else 0.0
    # max |f| / A is max(|f| / A): division by a positive constant keeps the order
    pressure_peak = f_stats[:, PEAK] / A
    return {
        "hydraulic": hydraulic,
        "supply_pressure": Ps,
        "ram_area": A,
        "force_peak": f_stats[:, PEAK].tolist(),
        "force_rms": rms_of(f_stats, n).tolist(),
        "valve_peak": u_stats[:, PEAK].tolist(),
        "valve_rms": rms_of(u_stats, n).tolist(),
        "pressure_peak": pressure_peak.tolist(),
        "pressure_ratio_peak": (pressure_peak / Ps).tolist(),
        "flow_peak": q_stats[:, PEAK].tolist(),
        "flow_rms": rms_of(q_stats, n).tolist(),
        "mech_power_mean": e_mech / T if T > 0 else 0.0,
        "mech_power_peak": float(power_peak[0]),
        "mech_energy": e_mech,
        "mech_energy_positive": e_pos,
        "mech_energy_absorbed": e_abs,
        "mech_power_positive_mean": e_pos / T if T > 0 else 0.0,
        "mech_power_absorbed_mean": e_abs / T if T > 0 else 0.0,
        "supply_power_mean": e_supply / T if T > 0 else 0.0,
        "supply_power_peak": float(power_peak[1]),
        "supply_energy": e_supply,
    }
