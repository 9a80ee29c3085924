"""Tests of the H-infinity virtual-force synthesis (issue 3, spec Sec. 2).

Every numerical check compares against a quantity computed another way (a Riccati bisection,
python-control, a frequency sweep, the LMIs rebuilt here from the vehicle model); each
tolerance says why it is what it is.
"""

from __future__ import annotations

import doctest
import importlib
import json
import subprocess
import sys
from types import SimpleNamespace

import control
import numpy as np
import pytest
import scipy.linalg as sla

import ridelab.synthesis._api as api_module
import ridelab.synthesis._request as request_module
from ridelab.config import load_config
from ridelab.errors import ConfigError, DesignError, RidelabError
from ridelab.synthesis import (
    FROM_CONFIG,
    JSON_CONTRACT_KEYS,
    Design,
    DesignCache,
    DesignOptions,
    design_hinf,
    frequency_sweep_peak,
    hinf_norm,
    load_or_design,
)
from ridelab.synthesis._request import make_request
from ridelab.vehicles import build_vehicle

# -- shared designs (solved once per module: the full car takes ~0.3 s) ---------------------------


@pytest.fixture(scope="module")
def full_default() -> Design:
    return design_hinf(load_config("sun2013"))


@pytest.fixture(scope="module")
def half_default() -> Design:
    return design_hinf(load_config("sun2013-half"))


def _closed_loop(config_name: str, d: Design, disturbance: str = "lumped"):
    car = build_vehicle(load_config(config_name))
    Acl = car.Ap + car.Bp @ d.H
    B = np.eye(car.n_states) if disturbance == "lumped" else car.Bw
    return Acl, B, car.C1


# -- an independent state-feedback H-infinity optimum (Riccati / Hamiltonian bisection) ----------


def _riccati_ok(A, Bw, B, C1, rho, gamma) -> np.ndarray | None:
    """Stabilising X >= 0 of A'X + XA + X(Bw Bw'/g^2 - B B'/rho^2)X + C1'C1 = 0, or None.

    Such an X exists iff gamma > gamma* of state feedback with z = [C1 x; rho u].
    """
    n = A.shape[0]
    Hm = np.block([[A, Bw @ Bw.T / gamma**2 - B @ B.T / rho**2], [-C1.T @ C1, -A.T]])
    ev = np.linalg.eigvals(Hm)
    if np.min(np.abs(ev.real)) <= 1e-9 * np.max(np.abs(ev)):
        return None  # eigenvalues on the imaginary axis: no stabilising solution
    _, Z, sdim = sla.schur(Hm, sort="lhp")
    if sdim != n:
        return None
    X1, X2 = Z[:n, :n], Z[n:, :n]
    if np.linalg.cond(X1) > 1e12:
        return None
    X = X2 @ np.linalg.inv(X1)
    X = (X + X.T) / 2
    if np.linalg.eigvalsh(X)[0] < -1e-9 * np.linalg.norm(X):
        return None
    return X


def _riccati_gamma_star(A, Bw, B, C1, rho) -> float:
    lo, hi = 1e-4, 10.0
    assert _riccati_ok(A, Bw, B, C1, rho, hi) is not None
    assert _riccati_ok(A, Bw, B, C1, rho, lo) is None
    while hi / lo > 1 + 1e-10:
        mid = np.sqrt(lo * hi)
        if _riccati_ok(A, Bw, B, C1, rho, mid) is None:
            lo = mid
        else:
            hi = mid
    return hi


@pytest.mark.parametrize("rho", [1e-2, 1e-3])
def test_quarter_car_penalty_gamma_matches_riccati(rho, record_check):
    config = load_config("sun2013-quarter")
    d = design_hinf(config, control_penalty=rho, y_max=None, force_limit=None)
    car = build_vehicle(config)
    A, B, C1 = car.Ap, car.Bp, car.C1
    Bw = np.eye(car.n_states)  # lumped disturbance
    g_star = _riccati_gamma_star(A, Bw, B, C1, rho)

    # The Riccati helper itself, checked against scipy's ARE solver (indefinite R form) at
    # 1.1 gamma*: both solve the same equation, to rounding (1e-6 relative, cond ~1e5).
    g = 1.1 * g_star
    X_ours = _riccati_ok(A, Bw, B, C1, rho, g)
    X_scipy = sla.solve_continuous_are(
        A, np.hstack([Bw, B]), C1.T @ C1, sla.block_diag(-(g**2) * np.eye(4), rho**2 * np.eye(1))
    )
    assert np.allclose(X_ours, X_scipy, rtol=1e-6, atol=1e-6 * np.abs(X_scipy).max())

    assert d.certified and d.status == "optimal"
    # 1e-3 relative (the tolerance); observed ~6e-6, the LMI margin's effect.
    record_check(abs(d.gamma / g_star - 1), 1e-3, bound="<=",
                 quantity=f"quarter car, control penalty {rho}: |gamma_LMI / gamma* - 1|",
                 reference="gamma* by bisection on the H-infinity Riccati equation "
                 "(helper checked against scipy solve_continuous_are)")  # fmt: skip
    assert d.gamma == pytest.approx(g_star, rel=1e-3)
    assert d.gamma >= g_star * (1 - 1e-6)  # an LMI bound cannot beat the optimum
    # The achieved norm lies between the optimum and the bound (1e-6: norm bracket width).
    assert g_star * (1 - 1e-6) <= d.closed_loop_hinf <= d.gamma * (1 + 1e-6)


# -- the full car, default preset ----------------------------------------------------------------


def _jacobi_max_eig(M: np.ndarray) -> float:
    """Largest eigenvalue after the congruence diag(|M_ii|^-1/2): same sign (Sylvester's law),
    independent of the package's own scaling, and well conditioned enough to read the sign."""
    d = 1.0 / np.sqrt(np.abs(np.diag(M)))
    return float(
        np.linalg.eigvalsh((M * d[:, None] * d[None, :] + (M * d[:, None] * d[None, :]).T) / 2)[-1]
    )


def test_full_car_default_is_certified(full_default):
    d = full_default
    config = load_config("sun2013")
    car = build_vehicle(config)
    assert d.status == "optimal" and d.certified and d.failures == ()
    assert d.H.shape == (4, 14) and d.P.shape == (14, 14)
    assert d.model == "full" and d.force_limit == 2000.0 and d.disturbance == "lumped"

    # Hurwitz, recomputed here.
    Acl = car.Ap + car.Bp @ d.H
    max_re = np.linalg.eigvals(Acl).real.max()
    assert max_re < 0
    assert max_re == pytest.approx(d.max_real_eig, rel=1e-9)
    # Independent norm below the LMI bound (1e-6: the norm is bracketed to 2e-10).
    assert d.closed_loop_hinf <= d.gamma * (1 + 1e-6)
    assert hinf_norm(Acl, np.eye(14), car.C1)[0] == pytest.approx(d.closed_loop_hinf, rel=1e-9)

    # P = X^-1 (1e-8: cond(X) ~1e4 times rounding).
    assert np.allclose(d.P @ d.X, np.eye(14), atol=1e-8)

    # The paper's LMIs, rebuilt here from the model in SI at the returned point.
    X, H = d.X, d.H
    Y = H @ X
    sigma, y_max, f_max = config.controller.sigma, config.vehicle.y_max, config.design.force_limit
    Phi = car.Ap @ X + X @ car.Ap.T + car.Bp @ Y + Y.T @ car.Bp.T
    M5 = np.block(
        [
            [Phi, np.eye(14), X @ car.C1.T],
            [np.eye(14), -(d.gamma**2) * np.eye(14), np.zeros((14, 3))],
            [car.C1 @ X, np.zeros((3, 14)), -np.eye(3)],
        ]
    )
    assert _jacobi_max_eig(M5) < 0
    for i in range(4):
        c = car.C2[i] @ X
        M6 = np.block(
            [
                [-np.ones((1, 1)), np.sqrt(sigma) * c[None]],
                [np.sqrt(sigma) * c[:, None], -(y_max**2) * X],
            ]
        )
        assert _jacobi_max_eig(M6) < 0
        Mf = np.block(
            [
                [-np.ones((1, 1)), np.sqrt(sigma) * Y[i][None]],
                [np.sqrt(sigma) * Y[i][:, None], -(f_max**2) * X],
            ]
        )
        assert _jacobi_max_eig(Mf) < 0
        # Their Schur complements: the guaranteed peaks under x'Px <= sigma.
        assert sigma * car.C2[i] @ X @ car.C2[i] < y_max**2
        assert sigma * H[i] @ X @ H[i] < f_max**2
    assert np.linalg.eigvalsh(X)[0] > 0
    assert all(v < 0 for v in d.lmi_residuals.values())
    assert len(d.lmi_residuals) == 1 + 4 + 4 + 1
    assert all(m > 0 for m in d.space_margins) and len(d.space_margins) == 4
    assert all(m > 0 for m in d.force_margins) and len(d.force_margins) == 4

    # Sane gain: finite, and |H|max <= 1e6 (SI). The well-posed problem gives 1e4-1e5 (spec
    # Sec. 2), the paper's unbounded one ~1e13: the bound separates them by decades.
    assert np.all(np.isfinite(H)) and d.h_max <= 1e6
    assert d.cond_X_scaled < 1e4  # the scaled problem is well conditioned (observed ~70)
    # The conservatism the issue asks to show: gamma is far above the achieved norm here.
    assert d.conservatism > 1.0


def test_half_and_quarter_default_designs_certified(half_default):
    assert half_default.certified and half_default.H.shape == (2, 8)
    Acl, B, C = _closed_loop("sun2013-half", half_default)
    assert np.linalg.eigvals(Acl).real.max() < 0
    assert hinf_norm(Acl, B, C)[0] <= half_default.gamma
    q = design_hinf(load_config("sun2013-quarter"))
    assert q.certified and q.H.shape == (1, 4) and q.model == "quarter"


def test_road_disturbance_certified_on_half_car():
    d = design_hinf(load_config("sun2013-half"), disturbance="road")
    assert d.certified and d.disturbance == "road"
    Acl, Bw, C = _closed_loop("sun2013-half", d, "road")
    assert hinf_norm(Acl, Bw, C)[0] == pytest.approx(d.closed_loop_hinf, rel=1e-9)


# -- the paper's ill-posed problem --------------------------------------------------------------


def test_unbounded_problem_is_never_certified():
    config = load_config("sun2013")
    with pytest.raises(DesignError, match="not certified") as info:
        design_hinf(config, force_limit=None)
    assert "ill-posed" in str(info.value)
    d = design_hinf(config, force_limit=None, allow_uncertified=True)
    assert d.certified is False
    assert d.force_limit is None and d.failures
    assert any("ill-posed" in f for f in d.failures)
    assert d.to_json_dict()["force_limit"] is None
    json.dumps(d.to_json_dict(), allow_nan=False)  # inf/nan become null, the JSON stays valid


def test_force_limit_from_config_none():
    config = load_config("sun2013", overrides={"design.force_limit": "none"})
    with pytest.raises(DesignError, match="ill-posed"):
        design_hinf(config)
    # an explicit value overrides the config's None
    assert design_hinf(config, force_limit=2000.0).certified


# -- scaling ------------------------------------------------------------------------------------


def test_two_scalings_give_the_same_design(full_default):
    d = design_hinf(load_config("sun2013"), scaling="balance")
    a, b = np.asarray(full_default.scaling.state), np.asarray(d.scaling.state)
    assert full_default.scaling.name == "model" and d.scaling.name == "balance"
    assert np.max(np.abs(np.log(a / b))) > np.log(1.5)  # genuinely different coordinates
    assert d.certified
    # gamma: Clarabel's relative gap tolerance is 1e-8 on gamma^2; 1e-6 leaves room for the
    # margins, which sit in different coordinates (observed 1e-8).
    assert d.gamma == pytest.approx(full_default.gamma, rel=1e-6)
    # H = Y X^-1 amplifies the solver's 1e-8 by cond(X) ~1e4 (observed 5e-5): 1e-3.
    assert np.linalg.norm(d.H - full_default.H) <= 1e-3 * np.linalg.norm(full_default.H)
    assert np.linalg.norm(d.P - full_default.P) <= 1e-3 * np.linalg.norm(full_default.P)


def test_scaling_is_recorded(full_default):
    s = full_default.scaling
    assert len(s.state) == 14 and s.force == 1000.0
    assert s.state[0] == pytest.approx(0.01)  # heave position in cm (y_max / 10)
    assert full_default.to_json_dict()["scaling"]["name"] == "model"


# -- the independent H-infinity norm ---------------------------------------------------------------


def test_hinf_norm_analytic_second_order(record_check):
    for zeta in (0.05, 0.3, 0.6):
        A = np.array([[0.0, 1.0], [-4.0, -4.0 * zeta]])  # omega_n = 2
        B = np.array([[0.0], [4.0]])
        C = np.array([[1.0, 0.0]])
        exact = 1.0 / (2 * zeta * np.sqrt(1 - zeta**2))
        norm, w = hinf_norm(A, B, C)
        record_check(abs(norm / exact - 1), 1e-9, bound="<=",
                     quantity=f"H-infinity norm of a 2nd-order lag, zeta {zeta}: relative error",
                     reference="closed form 1 / (2 zeta sqrt(1 - zeta^2))")  # fmt: skip
        assert norm == pytest.approx(exact, rel=1e-9)  # bracket width 2e-10
        assert w == pytest.approx(2 * np.sqrt(1 - 2 * zeta**2), rel=1e-3)
    assert hinf_norm(np.array([[0.5]]), np.ones((1, 1)), np.ones((1, 1)))[0] == np.inf


def _squared_up(A, B, C):
    """python-control 0.10.2's scipy path of norm(., 'inf') handles only square systems;
    zero rows/columns leave the norm unchanged."""
    q = max(B.shape[1], C.shape[0])
    Bq = np.zeros((A.shape[0], q))
    Bq[:, : B.shape[1]] = B
    Cq = np.zeros((q, A.shape[0]))
    Cq[: C.shape[0]] = C
    return control.ss(A, Bq, Cq, np.zeros((q, q)))


@pytest.mark.parametrize("which", ["full", "quarter-penalty"])
def test_hinf_norm_against_control_and_sweep(which, full_default, record_check):
    if which == "full":
        Acl, B, C = _closed_loop("sun2013", full_default)
    else:
        config = load_config("sun2013-quarter")
        d = design_hinf(config, control_penalty=1e-3, y_max=None, force_limit=None)
        car = build_vehicle(config)
        Acl = car.Ap + car.Bp @ d.H
        B = np.eye(4)
        C = np.vstack([car.C1, 1e-3 * d.H])  # z = [C1 x; rho F], F = H x
        assert hinf_norm(Acl, B, C)[0] == pytest.approx(d.closed_loop_hinf, rel=1e-9)
    norm, peak_w = hinf_norm(Acl, B, C)
    # python-control bisects to tol with an absolute 1e-8 test on Re(lambda): agree to 1e-6.
    ctl_norm = control.norm(_squared_up(Acl, B, C), "inf", tol=1e-10)
    record_check(abs(ctl_norm / norm - 1), 1e-6, bound="<=",
                 quantity=f"closed-loop H-infinity norm ({which}): relative difference",
                 reference="python-control norm(sys, 'inf')")  # fmt: skip
    assert control.norm(_squared_up(Acl, B, C), "inf", tol=1e-10) == pytest.approx(norm, rel=1e-6)
    # A dense sweep is a lower bound; refined around the peak it must come within 1e-6.
    sweep, _ = frequency_sweep_peak(Acl, B, C, n_points=4000)
    assert sweep <= norm * (1 + 1e-9)
    w = np.linspace(peak_w * 0.98, peak_w * 1.02, 4001)
    from ridelab.synthesis._certify import sigma_max

    assert sigma_max(Acl, B, C, w).max() == pytest.approx(norm, rel=1e-6)


# -- gamma relaxation -----------------------------------------------------------------------------


def test_gamma_relaxation_gives_smaller_gains(half_default):
    d = design_hinf(load_config("sun2013-half"), gamma_relax=0.1)
    assert d.certified
    assert d.gamma_min == pytest.approx(half_default.gamma, rel=1e-6)  # step 1 is the min
    assert d.gamma == pytest.approx(1.1 * d.gamma_min, rel=1e-12)
    assert d.closed_loop_hinf <= d.gamma * (1 + 1e-6)
    # What it is for: a smaller gain (observed about half) and a lower peak-force bound.
    assert d.h_max < 0.8 * half_default.h_max
    assert min(d.force_margins) > min(half_default.force_margins) + 100.0  # N


# -- bad input, infeasible and unstable-by-design requests ---------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "words"),
    [
        ({"sigma": -1.0}, ConfigError, "sigma must be a finite number > 0"),
        ({"sigma": 0}, ConfigError, "sigma"),
        ({"y_max": 0.0}, ConfigError, "y_max must be a finite number > 0"),
        ({"disturbance": "wind"}, ConfigError, "disturbance must be one of lumped, road"),
        ({"force_limit": 0.0}, ConfigError, "force_limit must be a finite number > 0"),
        ({"force_limit": "2000"}, ConfigError, "force_limit must be a number"),
        ({"control_penalty": -1e-3}, ConfigError, "control_penalty"),
        ({"gamma_relax": -0.1}, ConfigError, "gamma_relax must be a finite number >= 0"),
        ({"solver": "SCS"}, ConfigError, "SCS is not accepted"),
        ({"solver": "MOSEK"}, ConfigError, "solver must be one of CLARABEL"),
        ({"scaling": "log"}, ConfigError, "scaling must be one of"),
        (
            {"y_max": 1e-6},
            DesignError,
            r"infeasible: the suspension-space constraints \(6\) with y_max = 1e-06 m",
        ),
    ],
)
def test_bad_inputs_give_clear_errors(kwargs, error, words):
    with pytest.raises(error, match=words) as info:
        design_hinf(load_config("sun2013-quarter"), **kwargs)
    assert isinstance(info.value, RidelabError)


def test_numerically_infeasible_stroke_limit_names_the_constraints():
    # y_max = 0.2 mm passes the a-priori floor (~1.4e-5 m) but drives X towards the margin:
    # Clarabel breaks down; the diagnosis re-solves without (6) and names it.
    with pytest.raises(
        DesignError, match=r"suspension-space constraints \(6\) with y_max = 0.0002 m"
    ):
        design_hinf(load_config("sun2013-half"), y_max=2e-4)


def test_config_must_be_a_config():
    with pytest.raises(ConfigError, match="needs a ridelab Config"):
        design_hinf({"vehicle": {}})  # type: ignore[arg-type]


def test_unstabilisable_model_is_refused(monkeypatch):
    """Unstable by design: a mode with Re > 0 that no actuator reaches (PBH test)."""
    car = build_vehicle(load_config("sun2013-quarter"))

    def pad(M, rows, cols):
        out = np.zeros((M.shape[0] + rows, M.shape[1] + cols))
        out[: M.shape[0], : M.shape[1]] = M
        return out

    Ap = pad(car.Ap, 1, 1)
    Ap[-1, -1] = 0.5  # an unstable mode outside the actuators' reach
    fake = SimpleNamespace(
        Ap=Ap,
        Bp=pad(car.Bp, 1, 0),
        Bw=pad(car.Bw, 1, 0),
        C1=pad(car.C1, 0, 1),
        C2=pad(car.C2, 0, 1),
        state_labels=(*car.state_labels, "extra"),
    )
    monkeypatch.setattr(request_module, "build_vehicle", lambda config: fake)
    with pytest.raises(DesignError, match="not stabilisable"):
        design_hinf(load_config("sun2013-quarter"))


# -- the result type ------------------------------------------------------------------------------


def test_json_contract_and_summary(full_default):
    out = full_default.to_json_dict()
    assert set(JSON_CONTRACT_KEYS) <= set(out)
    assert tuple(out)[: len(JSON_CONTRACT_KEYS)] == JSON_CONTRACT_KEYS
    assert out["status"] == "optimal" and out["certified"] is True
    assert np.array(out["H"]).shape == (4, 14) and np.array(out["P"]).shape == (14, 14)
    assert out["force_limit"] == 2000.0 and out["solver"] == "CLARABEL"
    text = json.dumps(out, allow_nan=False)
    assert json.loads(text)["gamma"] == full_default.gamma
    s = full_default.summary()
    for word in (
        "CERTIFIED",
        "gamma",
        "closed-loop H-inf",
        "|H|max",
        "cond(X)",
        "optimal",
        "margin",
    ):
        assert word in s
    assert f"{full_default.gamma:.6g}" in s


def test_design_is_immutable(full_default):
    with pytest.raises(ValueError):
        full_default.H[0, 0] = 1.0
    with pytest.raises(AttributeError):
        full_default.gamma = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        full_default.lmi_residuals["hinf (5)"] = 0.0  # type: ignore[index]


def test_from_config_sentinel():
    assert repr(FROM_CONFIG) == "<from config>"
    config = load_config("sun2013-quarter", overrides={"controller.sigma": 2.0})
    r = make_request(config)
    assert r.sigma == 2.0 and r.y_max == 0.1 and r.force_limit == 2000.0
    assert r.options == DesignOptions(
        force_limit=2000.0, disturbance="lumped", sigma=2.0, y_max=0.1, control_penalty=None,
        gamma_relax=0.0, solver="CLARABEL", scaling="model",
    )  # fmt: skip
    assert make_request(config, y_max=None).y_max is None
    assert make_request(config, DesignOptions(y_max=None)).y_max is None


def test_design_is_its_request_solution_and_certificate(full_default):
    d = full_default
    # the flat attributes are the parts' own values, not copies
    assert d.H is d.solution.H and d.P is d.solution.P and d.X is d.solution.X
    assert d.gamma == d.solution.gamma and d.scaling is d.solution.scaling
    assert d.lmi_residuals is d.certificate.lmi_residuals
    assert d.certified is d.certificate.certified is True
    assert d.certify_time_s == d.certificate.time_s > 0
    assert d.key == d.request.key and d.model == d.request.model == "full"
    assert d.options is d.request.options
    for name in DesignOptions.names():  # every option reads through, resolved from the config
        if name != "scaling":  # design.scaling is the Scaling record the solve used
            assert getattr(d, name) == getattr(d.options, name), name
    assert d.scaling.name == d.options.scaling
    assert d.force_limit == 2000.0 and d.sigma == 1.0 and d.options.scaling == "model"
    assert d.h_max == float(np.max(np.abs(d.H))) == d.certificate.h_max


def test_one_options_object_or_its_keywords():
    config = load_config("sun2013-quarter")
    options = DesignOptions(force_limit=1500.0, gamma_relax=0.05)
    a = design_hinf(config, options)
    b = design_hinf(config, force_limit=1500.0, gamma_relax=0.05)
    c = design_hinf(config, DesignOptions(force_limit=1500.0), gamma_relax=0.05)  # applied to it
    assert a.key == b.key == c.key != design_hinf(config).key
    assert np.array_equal(a.H, b.H) and np.array_equal(a.H, c.H)
    assert a.options == DesignOptions(force_limit=1500.0, gamma_relax=0.05).resolve(config)
    with pytest.raises(ConfigError, match="unknown design option 'forse_limit'; the options are"):
        design_hinf(config, forse_limit=1500.0)
    with pytest.raises(ConfigError, match="unknown design option"):
        load_or_design(config, forse_limit=1500.0)
    with pytest.raises(ConfigError, match="options must be a DesignOptions"):
        design_hinf(config, 1500.0)  # type: ignore[arg-type]


# -- the key -------------------------------------------------------------------------------------


def test_key_depends_only_on_design_inputs():
    base = make_request(load_config("sun2013")).key
    same = [
        {"actuator.A": 0.007},
        {"controller.r": 1.0},
        {"controller.h": 10.0},
        {"vehicle.V": 30.0},  # the speed does not enter the model matrices
    ]
    for overrides in same:
        assert make_request(load_config("sun2013", overrides=overrides)).key == base, overrides
    different = [
        {"vehicle.M": 1100.0},
        {"vehicle.y_max": 0.08},
        {"controller.sigma": 2.0},
        {"design.force_limit": 1500.0},
        {"design.disturbance": "road"},
        {"design.control_penalty": 1e-4},
        {"design.gamma_relax": 0.1},
    ]
    keys = {make_request(load_config("sun2013", overrides=o)).key for o in different}
    assert base not in keys and len(keys) == len(different)
    assert make_request(load_config("sun2013"), scaling="balance").key != base
    assert make_request(load_config("sun2013"), scaling="auto").key == base  # auto is model
    assert len(base) == 32 and int(base, 16) >= 0


# -- the cache ------------------------------------------------------------------------------------


def _count_solves(monkeypatch) -> list[int]:
    calls = [0]
    real = api_module.solve_lmi

    def counting(*args, **kwargs):
        calls[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(api_module, "solve_lmi", counting)
    return calls


def test_cache_second_call_loads_without_solving(tmp_path, monkeypatch):
    calls = _count_solves(monkeypatch)
    config = load_config("sun2013-quarter")
    first = load_or_design(config, cache_dir=tmp_path)
    assert calls[0] == 1 and first.from_cache is False
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [f"{first.key}.json", f"{first.key}.npz"]  # and no temporary files left

    second = load_or_design(config, cache_dir=tmp_path)
    assert calls[0] == 1 and second.from_cache is True
    assert np.array_equal(second.H, first.H) and np.array_equal(second.P, first.P)
    assert second.gamma == first.gamma and second.certified and second.key == first.key
    assert second.lmi_residuals == dict(first.lmi_residuals)
    assert second.scaling == first.scaling and second.failures == first.failures
    assert second.to_json_dict() | {"from_cache": False} == first.to_json_dict()

    again = load_or_design(config, cache_dir=tmp_path, use_cache=False)
    assert calls[0] == 2 and again.from_cache is False


@pytest.mark.parametrize(
    "damage", ["json-garbage", "npz-garbage", "json-missing", "tampered-H", "wrong-key"]
)
def test_corrupt_cache_entry_is_resolved(tmp_path, monkeypatch, damage):
    config = load_config("sun2013-quarter")
    first = load_or_design(config, cache_dir=tmp_path)
    npz, js = DesignCache(tmp_path).paths(first.key)
    if damage == "json-garbage":
        js.write_text("{not json")
    elif damage == "npz-garbage":
        npz.write_bytes(b"PK\x03\x04 truncated")
    elif damage == "json-missing":
        js.unlink()
    elif damage == "tampered-H":
        with np.load(npz) as f:
            arrays = {k: f[k] for k in f.files}
        arrays["H"] = arrays["H"] * 10.0  # a different gain: its eigenvalues betray it
        np.savez(npz, **arrays)
    elif damage == "wrong-key":
        record = json.loads(js.read_text())
        record["key"] = "0" * 32
        js.write_text(json.dumps(record))
    calls = _count_solves(monkeypatch)
    d = load_or_design(config, cache_dir=tmp_path)
    assert calls[0] == 1 and d.from_cache is False
    assert np.allclose(d.H, first.H, rtol=1e-9)
    # the entry was rewritten and is good again
    assert load_or_design(config, cache_dir=tmp_path).from_cache is True
    assert not list(tmp_path.glob("*.tmp"))


def test_failed_write_leaves_nothing_behind(tmp_path, monkeypatch):
    """Atomicity: a write that fails half-way leaves neither a temporary nor a partial entry."""
    real_savez = np.savez

    def savez_then_fail(fh, **arrays):
        real_savez(fh, **arrays)  # the temporary file now holds data ...
        raise OSError("disk full")  # ... and the write fails before the rename

    monkeypatch.setattr(np, "savez", savez_then_fail)
    with pytest.warns(UserWarning, match="disk full"):
        d = load_or_design(load_config("sun2013-quarter"), cache_dir=tmp_path)
    assert d.certified and list(tmp_path.iterdir()) == []


def test_cache_directory_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("RIDELAB_CACHE_DIR", str(tmp_path / "env-cache"))
    assert DesignCache().directory == tmp_path / "env-cache"
    d = load_or_design(load_config("sun2013-quarter"))
    assert (tmp_path / "env-cache" / f"{d.key}.json").is_file()
    assert DesignCache().clear() == 2


def test_cached_uncertified_design_still_refused(tmp_path):
    config = load_config("sun2013-quarter")
    d = load_or_design(config, cache_dir=tmp_path, force_limit=None, allow_uncertified=True)
    assert d.certified is False
    with pytest.raises(DesignError, match="not certified"):
        load_or_design(config, cache_dir=tmp_path, force_limit=None)
    cached = load_or_design(config, cache_dir=tmp_path, force_limit=None, allow_uncertified=True)
    assert cached.from_cache and cached.certified is False and cached.failures == d.failures


def test_cached_design_reads_back_part_for_part(tmp_path):
    config = load_config("sun2013-quarter")
    first = load_or_design(config, cache_dir=tmp_path)
    DesignCache(tmp_path).paths(first.key)[1].touch()  # a new stamp: read the files again
    second = load_or_design(config, cache_dir=tmp_path)
    assert second.from_cache and second.request.key == first.request.key
    assert second.certificate == first.certificate  # every check, exactly
    for name in ("H", "P", "X", "gamma", "gamma_min", "status", "solve_time_s", "iterations"):
        assert np.array_equal(getattr(second.solution, name), getattr(first.solution, name))
    assert second.solution.scaling == first.solution.scaling


def test_cache_entries_of_format_1_are_designed_again_never_read(tmp_path, monkeypatch):
    """Version 2 stores the parts of a design; a version-1 entry (one flat "design" record)
    is never read: its key was another (the format version is part of the key), and one found
    under a current key is refused for its version."""
    config = load_config("sun2013-quarter")
    assert make_request(config).inputs()["format_version"] == request_module.FORMAT_VERSION == 2
    d = load_or_design(config, cache_dir=tmp_path)
    js = DesignCache(tmp_path).paths(d.key)[1]
    flat = {name: d.to_json_dict()[name] for name in ("gamma", "force_limit", "status")}
    js.write_text(json.dumps({"format_version": 1, "key": d.key, "design": flat}))
    calls = _count_solves(monkeypatch)
    with pytest.warns(UserWarning, match="wrong key or format version"):
        again = load_or_design(config, cache_dir=tmp_path)
    assert calls[0] == 1 and again.from_cache is False and np.array_equal(again.H, d.H)
    assert json.loads(js.read_text())["format_version"] == 2  # rewritten in the new format


def test_unwritable_cache_warns_but_returns_the_design(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.warns(UserWarning, match="could not write the design cache"):
        d = load_or_design(load_config("sun2013-quarter"), cache_dir=blocker / "sub")
    assert d.certified


# -- import cost -----------------------------------------------------------------------------------


def test_import_is_light_and_key_stable_across_processes():
    """Importing (and keying a request, as a cached load does) needs neither cvxpy nor scipy;
    the key is the same in a fresh process (no hash randomisation in it)."""
    code = (
        "import sys; from ridelab.config import load_config; "
        "from ridelab.synthesis._request import make_request; "
        "print(make_request(load_config('sun2013')).key, "
        "'cvxpy' in sys.modules, 'scipy' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    key, cvxpy_loaded, scipy_loaded = out.stdout.split()
    assert (cvxpy_loaded, scipy_loaded) == ("False", "False")
    assert key == make_request(load_config("sun2013")).key


@pytest.mark.parametrize("module", ["_api", "_cache", "_certify"])
def test_docstring_examples_run(module):
    mod = importlib.import_module(f"ridelab.synthesis.{module}")
    failures, attempted = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert attempted > 0 and failures == 0
