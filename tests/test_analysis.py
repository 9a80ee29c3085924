"""Frequency responses against time simulations: impulse-response FFT, steady sinusoids
through the nonlinear valve loop, and Parseval on random roads."""

from __future__ import annotations

import numpy as np
import pytest

import ridelab
from ridelab.analysis import (
    RoadPattern,
    frequency_response,
    linear_loop,
    random_road_rms,
    road_patterns,
    wheel_response,
)
from ridelab.config import load_config
from ridelab.errors import RidelabError
from ridelab.metrics import dynamic_tyre_load
from ridelab.roads import Road
from ridelab.vehicles import build_vehicle

CFG = load_config("sun2013")
CAR = build_vehicle(CFG)


class Flat(Road):
    """Level road: the car moves only from its initial state."""

    name = "flat"

    def displacement(self, t):
        return np.zeros((np.size(t), self.n_wheels))


class Sine(Road):
    """``a_i sin(2 pi f (t - tau_i))`` under wheel i, with its exact velocity."""

    name = "sine"

    def __init__(self, f0, amp, pattern):
        super().__init__(len(pattern.amplitude))
        self.f0, self.amp = f0, amp
        self.a = np.asarray(pattern.amplitude)
        self.tau = np.asarray(pattern.delay)

    def displacement(self, t):
        ph = 2 * np.pi * self.f0 * (np.asarray(t, dtype=float).reshape(-1, 1) - self.tau)
        return self.amp * self.a * np.sin(ph)

    def velocity(self, t):
        ph = 2 * np.pi * self.f0 * (np.asarray(t, dtype=float).reshape(-1, 1) - self.tau)
        return self.amp * self.a * 2 * np.pi * self.f0 * np.cos(ph)


def _phasor(t, y, f0):
    """Complex amplitude Y of y ~ Im(Y e^{j w t}) by least squares on sin and cos."""
    X = np.column_stack([np.sin(2 * np.pi * f0 * t), np.cos(2 * np.pi * f0 * t)])
    c = np.linalg.lstsq(X, y, rcond=None)[0]
    return c[0] + 1j * c[1]


# -- impulse response ----------------------------------------------------------------


@pytest.mark.parametrize("wheel", [0, 2])
def test_passive_response_matches_fft_of_simulated_impulse_response(wheel, record_check):
    """A unit road impulse at wheel i (1 m s) puts the car in x(0+) = Bw e_i; the Fourier
    transform of the outputs that follow is G(jw) minus its direct part D."""
    T, dt = 20.0, 1e-3  # the slowest mode has decayed by e^-25 at 20 s; bins 0.05 Hz apart
    r = ridelab.simulate(CFG, "passive", Flat(4), t_end=T, x0=CAR.Bw[:, wheel].copy())
    k_t = CAR.params.k_t[wheel]
    # The outputs through the SimResult views (x_dot, T, tyre deflection): not the C rows.
    sim = {
        "heave_acc": r.body_acc[:, 0],
        "pitch_acc": r.body_acc[:, 1],
        "roll_acc": r.body_acc[:, 2],
        "heave": r.body[:, 0],
        f"deflection{wheel + 1}": r.deflection[:, wheel],
        f"tyre_load{wheel + 1}": -k_t * r.tyre_deflection[:, wheel],
    }
    y = np.column_stack(list(sim.values()))
    f_test = np.array([0.5, 1.0, 1.5, 2.0, 5.0, 10.0, 12.0, 15.0, 20.0])
    k = np.round(f_test * T).astype(int)
    w = 2 * np.pi * f_test[:, None]
    # Trapezoid rule on the FFT grid (half weight on the jump at t = 0) plus its
    # Euler-Maclaurin end term dt^2/12 g'(0), g = y e^{-jwt}: the accelerations start with a
    # large jerk, which the plain trapezoid misses by up to 2 % at 0.5 Hz.
    Y = np.fft.rfft(y, axis=0)[k] * dt - 0.5 * dt * y[0]
    y_dot0 = (-3 * y[0] + 4 * y[1] - y[2]) / (2 * dt)
    Y = Y + dt**2 / 12 * (y_dot0 - 1j * w * y[0])
    loop = linear_loop(CFG, "passive")
    idx = [loop.outputs.index(n) for n in sim]
    G = wheel_response(loop, f_test)[:, idx, wheel] - loop.D[idx, wheel]
    # Measured <= 0.02 %: what is left is the O(dt^4) quadrature and O(dt^2) difference error.
    record_check(np.max(np.abs(Y - G) / np.abs(G)), 1e-3, bound="<=",
                 quantity=f"passive G(jw) from wheel {wheel + 1}, 6 outputs x 9 frequencies: "
                 "max |Y - G| / |G|",
                 reference="Fourier transform of the simulated impulse response")  # fmt: skip
    np.testing.assert_allclose(Y, G, rtol=1e-3)


# -- closed loops against the nonlinear simulation --------------------------------------


@pytest.mark.parametrize(
    ("controller", "f0", "pattern", "method"),
    [
        ("ideal", 1.2, "heave", "fast"),
        ("backstepping", 5.0, "pitch", "fast"),
        ("arc", 11.0, "in-phase", "fast"),
        ("arc", 2.0, "roll", "scipy"),
    ],
)
def test_closed_loop_response_matches_steady_sinusoid(controller, f0, pattern, method):
    """Steady response of the *nonlinear* simulation (valve square root, projection,
    disturbance d) to a 5 mm sinusoidal road pattern against the linearised loop. The scipy
    case integrates the numpy model (controller.command, actuator.force_rate), which shares
    no code with closed_loop."""
    amp = 0.005
    fr = frequency_response(CFG, controller, freqs=[f0], inputs=[pattern])
    T = 5.0 if method == "scipy" else 8.0
    r = ridelab.simulate(CFG, controller, Sine(f0, amp, fr.patterns[pattern]), t_end=T,
                         method=method)  # fmt: skip
    sel = r.t >= T - 2.0  # transients gone: slowest closed-loop pole -5.5 1/s, e^-16 at 3 s
    k_t = CAR.params.k_t[2]
    sim = {
        "heave_acc": r.body_acc[sel, 0],
        "pitch_acc": r.body_acc[sel, 1],
        "roll_acc": r.body_acc[sel, 2],
        "deflection1": r.deflection[sel, 0],
        "tyre_load3": -k_t * r.tyre_deflection[sel, 2],
        "force2": r.f[sel, 1],
    }
    for name, y in sim.items():
        Y = _phasor(r.t[sel], y, f0)
        G = fr.get(name, pattern)[0] * amp
        # The design valve equals the plant valve, so the command inverts the square root
        # exactly; what the linear loop leaves out is d (1 N/s), theta_hat drift (~1e-12
        # relative) and LSODA's rtol 1e-9. Measured < 1e-7 relative.
        assert abs(Y - G) <= 1e-4 * abs(G), name


def test_valve_loop_close_to_ideal_and_stable():
    f = np.geomspace(0.1, 50, 50)
    ideal = frequency_response(CFG, "ideal", freqs=f, inputs=["heave"], outputs=["heave_acc"])
    arc = frequency_response(CFG, "arc", freqs=f, inputs=["heave"], outputs=["heave_acc"])
    assert ideal.stable and arc.stable
    assert arc.theta_hat == CFG.controller.theta0 and ideal.theta_hat is None
    # The force loop tracks Fa = H x well below the hydraulic bandwidth (~40 Hz).
    ratio = arc.magnitude("heave_acc", "heave") / ideal.magnitude("heave_acc", "heave")
    assert np.all(np.abs(ratio - 1) < 0.03)  # measured 1.2 % at most


# -- random road: Parseval -----------------------------------------------------------


@pytest.mark.parametrize(
    ("method", "tol"),
    [
        # Harmonic road: deterministic amplitudes, so only phase cross terms scatter the
        # estimate; measured <= 0.35 % over three seeds.
        ("harmonic", 0.02),
        # White-velocity (the paper's): statistical scatter of a 195 s RMS estimate, measured
        # <= 1.2 % over three seeds.
        ("white-velocity", 0.02),
    ],
)
def test_tyre_load_rms_parseval(method, tol, record_check):
    T = 200.0
    r = ridelab.simulate(CFG, "passive", "random", t_end=T,
                         road_options={"method": method, "seed": 1})  # fmt: skip
    dF = dynamic_tyre_load(r)[r.t >= 5.0]  # the car starts at rest: drop the first 5 s
    rms_time = np.sqrt(np.mean(dF**2, axis=0))
    pred = random_road_rms(
        CFG,
        "passive",
        outputs=[f"tyre_load{i}" for i in range(1, 5)],
        method=method,
        dt=r.info["dt"],
    )
    pred_rms = np.array(list(pred.values()))
    record_check(np.max(np.abs(rms_time - pred_rms) / pred_rms), tol, bound="<=",
                 quantity=f"passive dynamic tyre load RMS on a {method} random road, 4 wheels: "
                 "max relative difference",
                 reference="RMS of a 195 s simulation (time average)")  # fmt: skip
    np.testing.assert_allclose(rms_time, list(pred.values()), rtol=tol)


def test_random_road_rms_coherence_and_errors():
    iso = random_road_rms(CFG, "passive", outputs=["roll_acc", "heave_acc"],
                          method="harmonic", coherence="isotropic")  # fmt: skip
    ind = random_road_rms(CFG, "passive", outputs=["roll_acc", "heave_acc"], method="harmonic")
    # Correlated tracks excite less roll and more heave than independent ones.
    assert iso["roll_acc"] < ind["roll_acc"] and iso["heave_acc"] > ind["heave_acc"]
    # The RMS scales with sqrt(G0).
    d = random_road_rms(CFG, "passive", outputs=["heave_acc"], method="harmonic", road_class="D")
    assert d["heave_acc"] == pytest.approx(ind["heave_acc"] * 2.0, rel=1e-12)
    with pytest.raises(RidelabError, match="unknown random-road method"):
        random_road_rms(CFG, "passive", method="pink")


# -- patterns, API ---------------------------------------------------------------------


def test_patterns_and_symmetry():
    pats = road_patterns(CAR)
    assert list(pats) == ["wheel1", "wheel2", "wheel3", "wheel4", "heave", "pitch", "roll",
                          "warp", "in-phase", "anti-phase"]  # fmt: skip
    tau = (CFG.vehicle.a + CFG.vehicle.b) / CFG.vehicle.V
    assert pats["in-phase"].delay == (0.0, 0.0, tau, tau)
    fr = frequency_response(CFG, "passive", freqs=[0.7, 3.0, 9.0])
    # Patterns are linear combinations of the wheel responses.
    sum4 = sum(fr.get("tyre_load1", f"wheel{i}") for i in range(1, 5))
    np.testing.assert_allclose(fr.get("tyre_load1", "heave"), sum4, rtol=1e-12)
    delayed = (
        fr.get("pitch_acc", "wheel1")
        + fr.get("pitch_acc", "wheel2")
        + np.exp(-2j * np.pi * fr.freqs * tau)
        * (fr.get("pitch_acc", "wheel3") + fr.get("pitch_acc", "wheel4"))
    )
    np.testing.assert_allclose(fr.get("pitch_acc", "in-phase"), delayed, rtol=1e-12)
    # Rig heave of a car lifts it rigidly at low frequency: heave -> 1, no deflection.
    low = frequency_response(CFG, "passive", freqs=[1e-3], inputs=["heave"])
    assert abs(low.get("heave", "heave")[0]) == pytest.approx(1.0, abs=1e-5)
    assert abs(low.get("deflection1", "heave")[0]) < 1e-5


def test_custom_pattern_and_frame():
    pat = RoadPattern((1.0, 0.0, 0.0, 0.0), (0.0,) * 4, "custom")
    fr = frequency_response(CFG, "passive", freqs=[1.0, 2.0], inputs=["wheel1", ("mine", pat)],
                            outputs=["heave_acc", "tyre_load1"])  # fmt: skip
    np.testing.assert_array_equal(fr.get("heave_acc", "mine"), fr.get("heave_acc", "wheel1"))
    df = fr.to_frame()
    assert len(df) == 2 * 2 * 2
    row = df[(df.input == "mine") & (df.output == "tyre_load1") & (df.freq_hz == 2.0)]
    assert row.magnitude.item() == pytest.approx(fr.magnitude("tyre_load1", "mine")[1])
    assert row.unit.item() == "N/m"
    with pytest.raises(RidelabError, match="unknown road pattern 'yaw'"):
        frequency_response(CFG, "passive", inputs=["yaw"])
    with pytest.raises(RidelabError, match="unknown output"):
        frequency_response(CFG, "passive", outputs=["nope"])
    with pytest.raises(RidelabError, match="freqs"):
        frequency_response(CFG, "passive", freqs=[0.0, 1.0])


def test_half_car_patterns():
    fr = frequency_response("sun2013-half", "passive", freqs=[1.0])
    assert fr.inputs == ("wheel1", "wheel2", "heave", "pitch", "in-phase")
    assert "roll_acc" not in fr.outputs and "pitch_acc" in fr.outputs


def test_write_frequency_report(tmp_path):
    from ridelab.reporting.frequency_plot import write_frequency_report

    paths = write_frequency_report(CFG, tmp_path / "freq", controllers=("passive", "arc"),
                                   freqs=np.geomspace(0.1, 50, 40))  # fmt: skip
    assert [p.name for p in paths] == ["frequency_response.png", "frequency_response.csv"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = paths[1].read_text().splitlines()
    assert lines[0].startswith("freq_hz,passive:heave_acc/heave [1/s^2]")
    assert len(lines) == 41
    assert not list((tmp_path / "freq").glob(".*.tmp"))  # no temporary left behind
