"""Weighted generalised plants from a car: named signals, weighting filters, a road model.

:func:`weighted_plant` builds the :class:`~ridelab.synthesis.GeneralisedPlant` of an
output-feedback H-infinity design from

* **performance outputs** ``z_k = W_k(s) sig_k``: each a named signal of the sensors layer
  (:func:`ridelab.sensors.sensor_set`: ``z_acc``, ``theta_acc``, ``phi_acc``, ``s1``,
  ``zc1_acc``, ``tyre1``, ``f1`` ...) or one of two derived ones, ``travel{c}`` = s_c / y_max
  and ``load{c}`` = k_t (y_c - w_c) / (static load of corner c), the dynamic tyre load as a
  fraction of the static one; each weighted by a :class:`Weight` (a constant, an ISO 2631-1
  weighting ``"Wk"`` / ``"We"``, a first- or second-order low- or high-pass, any proper
  transfer function, or a product of them);
* **measurements** ``y_j = sig_j + noise_j v_j``: named signals with the noise level per unit
  exogenous input (> 0 for a regular problem);
* **controls**: the actuator forces of the car's corners (all, or those named ``f{c}``);
* **the disturbance**: ``"road"`` -- each wheel's road height from the ISO 8608 shaping
  filter ``w_c' = -2 pi n_c V w_c + 2 pi n0 sqrt(G0 V) xi_c`` (the ``filtered`` road of
  :mod:`ridelab.roads`: displacement PSD G0 n0^2 / (n^2 + n_c^2)), so xi is the unit white
  velocity input the road class is scaled by; or ``"displacement"`` -- the road heights
  themselves, ``w = road_scale xi`` (as ``hinf-of`` does). Wheels are independent (an H-inf
  bound over independent inputs also bounds any correlation, e.g. the rear wheel following
  the front).

The plant's state is ``[car (2n); road (m, "road" only); each weight's states in order]``;
signals that read the applied force (accelerations, ``f*``) give D12 (in z) and D22 (in y),
which :func:`ridelab.synthesis.hinf_output_feedback` handles exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab._weightings import weighting_sections
from ridelab.errors import DesignError
from ridelab.sensors import sensor_set
from ridelab.synthesis._of_plant import GeneralisedPlant
from ridelab.vehicles import Vehicle

__all__ = ["ISO8608_N0", "Weight", "WeightedPlant", "weighted_plant"]

ISO8608_N0 = 0.1
"""Reference spatial frequency of ISO 8608 (m^-1), as :data:`ridelab.roads.N0`."""

_Section = tuple[tuple[float, ...], tuple[float, ...]]


def _poly(values: Any, what: str) -> tuple[float, ...]:
    try:
        arr = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise DesignError(f"{what} must be a list of numbers, got {values!r}") from None
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise DesignError(f"{what} must be a non-empty list of finite numbers, got {values!r}")
    nz = np.flatnonzero(arr)
    return tuple(float(v) for v in arr[nz[0] :]) if nz.size else (0.0,)


def _check_positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise DesignError(f"{name} must be a number > 0, got {value!r}")
    if not math.isfinite(value):
        raise DesignError(f"{name} must be finite, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Weight:
    """A proper SISO weighting filter, a cascade of sections ``b(s) / a(s)`` of order <= 2
    (s in rad/s), times ``gain``; realised section by section (well conditioned where one
    polynomial of the whole cascade would not be).

    Build one with :meth:`constant`, :meth:`iso`, :meth:`lowpass`, :meth:`highpass` or
    :meth:`tf`, and combine them with ``*`` (series, or a scalar gain). Anything
    :func:`weighted_plant` takes as a weight -- a number, ``"Wk"`` / ``"We"``, a pair
    ``(num, den)``, a SISO ``control.TransferFunction`` -- is turned into one by
    :meth:`of`.

    Examples
    --------
    >>> w = Weight.iso("We") * 2.0
    >>> round(float(abs(w.response(1.0))), 3)        # We at 1 Hz (0.880) times 2
    1.76
    >>> Weight.lowpass(2.0, order=2).order, Weight.constant(3.0).order
    (2, 0)
    """

    sections: tuple[_Section, ...] = ()
    gain: float = 1.0
    label: str = "1"

    @classmethod
    def constant(cls, k: float) -> Weight:
        """The constant ``k``."""
        if isinstance(k, bool) or not isinstance(k, int | float) or not math.isfinite(k):
            raise DesignError(f"a constant weight must be a finite number, got {k!r}")
        return cls((), float(k), f"{k:g}")

    @classmethod
    def iso(cls, name: str, gain: float = 1.0) -> Weight:
        """The ISO 2631-1 weighting ``"Wk"`` (vertical) or ``"We"`` (rotational), analogue,
        band limiting included (:data:`ridelab.metrics.WEIGHTINGS`, the table runs are
        scored by)."""
        try:
            secs = weighting_sections(name)
        except Exception:
            raise DesignError(f"unknown ISO 2631-1 weighting {name!r}; known: Wk, We") from None
        out = tuple((_poly(b, "num"), _poly(a, "den")) for b, a, _ in secs)
        return cls(out, float(gain), name)

    @classmethod
    def lowpass(cls, f_hz: float, order: int = 1, gain: float = 1.0) -> Weight:
        """``gain wc / (s + wc)`` (order 1) or the Butterworth ``gain wc^2 / (s^2 + sqrt(2) wc
        s + wc^2)`` (order 2), wc = 2 pi f_hz."""
        wc = 2.0 * math.pi * _check_positive("f_hz", f_hz)
        if order == 1:
            sec: _Section = ((wc,), (1.0, wc))
        elif order == 2:
            sec = ((wc * wc,), (1.0, math.sqrt(2.0) * wc, wc * wc))
        else:
            raise DesignError(f"order must be 1 or 2, got {order!r}")
        return cls((sec,), float(gain), f"lowpass({f_hz:g} Hz)")

    @classmethod
    def highpass(cls, f_hz: float, order: int = 1, gain: float = 1.0) -> Weight:
        """``gain s / (s + wc)`` (order 1) or the Butterworth ``gain s^2 / (s^2 + sqrt(2) wc s
        + wc^2)`` (order 2), wc = 2 pi f_hz."""
        wc = 2.0 * math.pi * _check_positive("f_hz", f_hz)
        if order == 1:
            sec: _Section = ((1.0, 0.0), (1.0, wc))
        elif order == 2:
            sec = ((1.0, 0.0, 0.0), (1.0, math.sqrt(2.0) * wc, wc * wc))
        else:
            raise DesignError(f"order must be 1 or 2, got {order!r}")
        return cls((sec,), float(gain), f"highpass({f_hz:g} Hz)")

    @classmethod
    def tf(cls, num: Any, den: Any) -> Weight:
        """Any proper transfer function ``num(s) / den(s)`` (descending powers of s)."""
        b, a = _poly(num, "num"), _poly(den, "den")
        if a == (0.0,):
            raise DesignError("the denominator of a weight is zero")
        if len(b) > len(a):
            raise DesignError(f"a weight must be proper: numerator {b} has a higher degree than "
                              f"denominator {a}")  # fmt: skip
        poles = np.roots(a) if len(a) > 1 else np.zeros(0)
        if poles.size and poles.real.max() >= 0:
            raise DesignError(f"a weight must be stable: {num} / {den} has a pole at "
                              f"{poles[np.argmax(poles.real)]:.4g} rad/s")  # fmt: skip
        secs, gain = _split(np.array(b), np.array(a))
        return cls(secs, gain, "tf")

    @classmethod
    def of(cls, spec: Any) -> Weight:
        """A :class:`Weight` from any accepted spec (class docstring)."""
        if isinstance(spec, Weight):
            return spec
        if isinstance(spec, bool):
            raise DesignError(f"a weight cannot be a bool, got {spec!r}")
        if isinstance(spec, int | float):
            return cls.constant(spec)
        if isinstance(spec, str):
            return cls.iso(spec)
        if isinstance(spec, tuple) and len(spec) == 2:
            return cls.tf(*spec)
        num, den = getattr(spec, "num", None), getattr(spec, "den", None)
        if num is not None and den is not None:
            try:
                return cls.tf(num[0][0], den[0][0])
            except (IndexError, TypeError):
                pass
        raise DesignError(
            f"a weight must be a number, 'Wk' / 'We', a (num, den) pair, a Weight or a SISO "
            f"control.TransferFunction, got {spec!r}"
        )

    def __mul__(self, other: Any) -> Weight:
        if isinstance(other, Weight):
            return Weight(self.sections + other.sections, self.gain * other.gain,
                          f"{self.label}*{other.label}")  # fmt: skip
        k = Weight.constant(other)
        return Weight(self.sections, self.gain * k.gain, f"{k.label}*{self.label}")

    __rmul__ = __mul__

    @property
    def order(self) -> int:
        """Number of states of the realisation."""
        return sum(len(a) - 1 for _, a in self.sections)

    def response(self, f_hz: Any) -> Any:
        """Complex response at ``f_hz`` (Hz)."""
        s = 1j * 2.0 * math.pi * np.asarray(f_hz, dtype=float)
        h = self.gain * np.ones_like(s)
        for b, a in self.sections:
            h = h * np.polyval(b, s) / np.polyval(a, s)
        return h

    def statespace(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` of the cascade (SISO), sections in series."""
        A = np.zeros((0, 0))
        B = np.zeros((0, 1))
        C = np.zeros((1, 0))
        D = np.array([[self.gain]])
        for b, a in self.sections:
            As, Bs, Cs, Ds = _section_ss(b, a)
            # series: the previous output feeds this section
            A = np.block([[A, np.zeros((A.shape[0], As.shape[0]))], [Bs @ C, As]])
            B = np.vstack([B, Bs @ D])
            C = np.hstack([Ds @ C, Cs])
            D = Ds @ D
        return A, B, C, D


def _section_ss(
    b: tuple[float, ...], a: tuple[float, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controllable canonical realisation of one proper section b / a (order <= 2)."""
    an = np.array(a) / a[0]
    bn = np.array(b) / a[0]
    k = len(an) - 1
    bn = np.concatenate([np.zeros(k + 1 - len(bn)), bn])
    d = bn[0]
    if k == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[d]])
    rem = bn[1:] - d * an[1:]  # strictly proper part's numerator, descending
    A = np.zeros((k, k))
    A[:-1, 1:] = np.eye(k - 1)
    A[-1] = -an[1:][::-1]
    B = np.zeros((k, 1))
    B[-1, 0] = 1.0
    C = rem[::-1].reshape(1, k)
    return A, B, C, np.array([[d]])


def _split(b: np.ndarray, a: np.ndarray) -> tuple[tuple[_Section, ...], float]:
    """Monic sections of order <= 2 and a gain whose product is b / a (proper): the poles in
    pairs (conjugates together), the zeros placed greedily, pairs first, where they fit."""

    def groups(roots: np.ndarray) -> list[list[complex]]:
        tol = 1e-9
        cplx = [r for r in roots if r.imag > tol * max(1.0, abs(r))]
        real = sorted(
            (complex(r.real, 0.0) for r in roots if abs(r.imag) <= tol * max(1.0, abs(r))),
            key=lambda r: r.real,
        )
        return [[r, np.conj(r)] for r in cplx] + [real[i : i + 2] for i in range(0, len(real), 2)]

    poles = groups(np.roots(a)) if len(a) > 1 else []
    zeros = groups(np.roots(b)) if len(b) > 1 else []
    # a complex zero pair needs a 2-pole section: place pairs first, then single zeros
    zeros.sort(key=len, reverse=True)
    room = [len(g) for g in poles]
    placed: list[list[complex]] = [[] for _ in poles]
    for zg in zeros:
        for i, free in enumerate(room):
            if free >= len(zg):
                placed[i] += zg
                room[i] -= len(zg)
                break
        else:  # cannot happen for a proper b / a (see the docstring's count)
            raise DesignError("could not split the weight into proper sections")
    secs = tuple(
        (
            tuple(float(v) for v in np.real(np.poly(z))) if z else (1.0,),
            tuple(float(v) for v in np.real(np.poly(pg))),
        )
        for z, pg in zip(placed, poles, strict=True)
    )
    return secs, float(b[0] / a[0])


@dataclass(frozen=True, eq=False)
class WeightedPlant:
    """A weighted generalised plant built by :func:`weighted_plant`, with its signal names.

    Attributes
    ----------
    plant : GeneralisedPlant
        The generalised plant (SI units of the named signals; w and z as documented).
    w_names, z_names, y_names, u_names : tuple of str
        The exogenous inputs (``road{c}`` or ``xi{c}``, then ``noise_{signal}``), performance
        outputs (``"{weight}*{signal}"``), measurements and controls, in order.
    n_car : int
        The car's state count (the plant's first states).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> wp = weighted_plant(build_vehicle(load_config("sun2013-quarter")),
    ...                     {"z_acc": "Wk", "f1": 1e-3}, measurements={"s1": 1e-3})
    >>> wp.w_names, wp.z_names, wp.n_car
    (('xi1', 'noise_s1'), ('Wk*z_acc', '0.001*f1'), 4)
    """

    plant: GeneralisedPlant
    w_names: tuple[str, ...]
    z_names: tuple[str, ...]
    y_names: tuple[str, ...]
    u_names: tuple[str, ...]
    n_car: int


def _signal_rows(car: Vehicle, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Cx, DF, Dw) of one named signal, derived ``travel{c}`` / ``load{c}`` included."""
    m = car.n_corners
    for prefix in ("travel", "load"):
        if name.startswith(prefix) and name[len(prefix) :].isdigit():
            c = int(name[len(prefix) :])
            if not 1 <= c <= m:
                raise DesignError(f"signal {name!r}: this car has corners 1..{m}")
            if prefix == "travel":
                s = sensor_set(car, [f"s{c}"])
                scale = 1.0 / float(car.params.y_max)
            else:
                s = sensor_set(car, [f"tyre{c}"])
                kt = float(np.asarray(car.params.k_t, dtype=float).ravel()[c - 1])
                scale = kt / float(car.lever_rule_wheel_loads()[c - 1])
            return s.Cx[0] * scale, s.DF[0] * scale, s.Dw[0] * scale
    try:
        s = sensor_set(car, [name])
    except Exception as exc:  # ConfigError from the sensors layer: one line, as a design error
        raise DesignError(f"signal {name!r}: {exc}") from None
    return s.Cx[0], s.DF[0], s.Dw[0]


def _items(spec: Any, what: str) -> list[tuple[str, Any]]:
    if isinstance(spec, Mapping):
        items = list(spec.items())
    elif isinstance(spec, Sequence) and not isinstance(spec, str):
        items = []
        for entry in spec:
            if not (isinstance(entry, tuple) and len(entry) == 2):
                raise DesignError(f"{what} must be a mapping or a list of (signal, value) pairs, "
                                  f"got the entry {entry!r}")  # fmt: skip
            items.append(entry)
    else:
        raise DesignError(f"{what} must be a mapping of signal -> value, got {spec!r}")
    if not items:
        raise DesignError(f"{what} is empty")
    for name, _ in items:
        if not isinstance(name, str):
            raise DesignError(f"{what}: a signal name must be a string, got {name!r}")
    return items


def weighted_plant(
    car: Vehicle,
    performance: Mapping[str, Any] | Sequence[tuple[str, Any]],
    *,
    measurements: Mapping[str, float] | Sequence[tuple[str, float]],
    disturbance: str = "road",
    controls: Sequence[str] | None = None,
    road_G0: float = 256e-6,
    speed: float | None = None,
    road_cutoff: float = 0.011,
    road_scale: float = 0.01,
) -> WeightedPlant:
    """The weighted generalised plant of the module docstring.

    Parameters
    ----------
    car : Vehicle
        The design model (``ridelab.vehicles.build_vehicle(config)``).
    performance : mapping or list of (signal, weight)
        Performance outputs in order; a weight is anything :meth:`Weight.of` takes.
    measurements : mapping or list of (signal, noise)
        Measured signals in order, each with its noise per unit exogenous input (signal's
        unit; >= 0, 0 makes the problem singular).
    disturbance : {"road", "displacement"}
        The road model (module docstring).
    controls : list of str, optional
        The corners' forces ``f{c}`` the controller commands (default: all).
    road_G0 : float
        ISO 8608 Gd(n0) of the design road (m^3; default the paper's class C, 256e-6).
    speed : float, optional
        Vehicle speed V (m/s; default the car's ``params.V``).
    road_cutoff : float
        Low cut-off spatial frequency n_c of the shaping filter (m^-1; default 0.011, the
        lower edge of the ISO 8608 band).
    road_scale : float
        ``"displacement"`` only: road height per unit input (m).

    Returns
    -------
    WeightedPlant

    Raises
    ------
    DesignError
        An unknown signal, a bad weight or noise, an unknown disturbance or control.

    Examples
    --------
    H-infinity on ISO-weighted heave acceleration of the quarter car, travel and tyre load
    bounded, force weighted, on deflection and body accelerometer:

    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> from ridelab.synthesis import hinf_output_feedback
    >>> car = build_vehicle(load_config("sun2013-quarter"))
    >>> wp = weighted_plant(car, {"z_acc": "Wk", "travel1": 1.0, "load1": 1.0, "f1": 1e-3},
    ...                     measurements={"s1": 1e-3, "zc1_acc": 0.05})
    >>> wp.plant.n_states, wp.y_names, wp.u_names      # 4 car + 1 road + 8 Wk states
    (13, ('s1', 'zc1_acc'), ('f1',))
    >>> hinf_output_feedback(wp.plant, 2, 1).certified
    True
    """
    if not isinstance(car, Vehicle):
        raise DesignError(f"car must be a ridelab Vehicle, got {type(car).__name__}")
    if disturbance not in ("road", "displacement"):
        raise DesignError(f"disturbance must be 'road' or 'displacement', got {disturbance!r}")
    m, nx = car.n_corners, car.n_states
    corners = [f"f{c + 1}" for c in range(m)]
    if controls is None:
        cols = list(range(m))
    else:
        if isinstance(controls, str) or not isinstance(controls, Sequence) or not controls:
            raise DesignError(f"controls must be a non-empty list of {corners}, got {controls!r}")
        bad = [c for c in controls if c not in corners]
        if bad or len(set(controls)) != len(controls):
            raise DesignError(f"controls must be distinct names among {corners}, got "
                              f"{list(controls)!r}")  # fmt: skip
        cols = [corners.index(c) for c in controls]
    u_names = tuple(corners[i] for i in cols)
    perf = [(name, Weight.of(w)) for name, w in _items(performance, "performance")]
    meas = _items(measurements, "measurements")
    for name, noise in meas:
        if (
            isinstance(noise, bool)
            or not isinstance(noise, int | float)
            or not (math.isfinite(noise) and noise >= 0)
        ):
            raise DesignError(f"measurement {name!r}: noise must be a number >= 0, got {noise!r}")

    # road model: w_road = Cr xr + Dr xi (xr the road states, xi the unit inputs)
    if disturbance == "road":
        V = float(car.params.V) if speed is None else _check_positive("speed", speed)
        G0 = _check_positive("road_G0", road_G0)
        a = 2.0 * math.pi * _check_positive("road_cutoff", road_cutoff) * V
        b = 2.0 * math.pi * ISO8608_N0 * math.sqrt(G0 * V)
        Ar, Br, Cr, Dr = -a * np.eye(m), b * np.eye(m), np.eye(m), np.zeros((m, m))
        w_road = [f"xi{c + 1}" for c in range(m)]
    else:
        r = _check_positive("road_scale", road_scale)
        Ar, Br, Cr, Dr = np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), r * np.eye(m)
        w_road = [f"road{c + 1}" for c in range(m)]
    nr = Ar.shape[0]

    Bp = np.asarray(car.Bp, dtype=float)[:, cols]
    Bw = np.asarray(car.Bw, dtype=float)
    # the car driven by the road: x_cr = [x; xr]
    A0 = np.block([[car.Ap, Bw @ Cr], [np.zeros((nr, nx)), Ar]])
    B0w = np.vstack([Bw @ Dr, Br])
    B0u = np.vstack([Bp, np.zeros((nr, len(cols)))])

    def rows(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cx, dF, dw = _signal_rows(car, name)
        return np.concatenate([cx, dw @ Cr]), dw @ Dr, dF[cols]

    # weights' states in order after the car and the road
    wss = [w.statespace() for _, w in perf]
    nws = [Aw.shape[0] for Aw, *_ in wss]
    n0 = nx + nr
    n = n0 + sum(nws)
    ny, nz, nxi = len(meas), len(perf), m
    nw = nxi + ny
    A = np.zeros((n, n))
    A[:n0, :n0] = A0
    B1 = np.zeros((n, nw))
    B1[:n0, :nxi] = B0w
    B2 = np.zeros((n, len(cols)))
    B2[:n0] = B0u
    C1 = np.zeros((nz, n))
    D11 = np.zeros((nz, nw))
    D12 = np.zeros((nz, len(cols)))
    k = n0
    for j, ((name, _), (Aw, Bwt, Cw, Dwt)) in enumerate(zip(perf, wss, strict=True)):
        cs, ds, fs = rows(name)  # sig = cs x_cr + ds xi + fs u
        q = Aw.shape[0]
        A[k : k + q, k : k + q] = Aw
        A[k : k + q, :n0] = Bwt @ cs[None, :]
        B1[k : k + q, :nxi] = Bwt @ ds[None, :]
        B2[k : k + q] = Bwt @ fs[None, :]
        C1[j, :n0] = Dwt[0, 0] * cs
        C1[j, k : k + q] = Cw[0]
        D11[j, :nxi] = Dwt[0, 0] * ds
        D12[j] = Dwt[0, 0] * fs
        k += q
    C2 = np.zeros((ny, n))
    D21 = np.zeros((ny, nw))
    D22 = np.zeros((ny, len(cols)))
    for j, (name, noise) in enumerate(meas):
        cs, ds, fs = rows(name)
        C2[j, :n0] = cs
        D21[j, :nxi] = ds
        D21[j, nxi + j] = float(noise)
        D22[j] = fs
    plant = GeneralisedPlant(A=A, B1=B1, B2=B2, C1=C1, C2=C2, D11=D11, D12=D12, D21=D21,
                             D22=D22)  # fmt: skip
    return WeightedPlant(
        plant=plant,
        w_names=(*w_road, *(f"noise_{name}" for name, _ in meas)),
        z_names=tuple(f"{w.label}*{name}" for name, w in perf),
        y_names=tuple(name for name, _ in meas),
        u_names=u_names,
        n_car=nx,
    )
