"""Frequency responses of the linear (or linearised) closed loop from road input to body
motion, suspension deflection, tyre load and actuator force.

The closed loop is the one the fast engine integrates
(:func:`ridelab.simulation._linear.closed_loop`): ``s' = L s + Bw w`` on ``s = [x]``
(passive: ``L = Ap``; ideal actuator: ``L = Ap + Bp H``) or ``s = [x; f]`` (valve loops,
with ``[x; f; x_v]`` when the spool lag is on), the valve law linearised at zero load
pressure and the estimate held at ``theta_hat``. What the linearisation leaves out: the
square-root pressure dependence of the valve flow where the design valve differs from the
plant's (with equal valves the command inverts it exactly), the drift of ``theta_hat``,
the disturbance ``d`` and saturation.

For an output ``y = C s + D w``, the response to road displacement at wheel i is
``G(jω) = C (jωI − L)⁻¹ Bw + D`` (one complex linear solve per frequency, batched).
A road *pattern* is a vector of wheel inputs ``w_i(ω) = a_i e^{−jω τ_i}`` with amplitudes
``a_i`` (m per m of input) and delays ``τ_i`` (s); its response is ``Σ_i G_i(jω) w_i(ω)``.

Patterns (full car, wheel order FL, FR, RL, RR; ``τ = (a + b)/V`` the wheelbase delay):

=============  ======================  ==============  =========================================
name           amplitudes               delays          meaning
=============  ======================  ==============  =========================================
``wheel<i>``   e_i                      0               one wheel alone (one post of a rig)
``heave``      [1, 1, 1, 1]             0               four-post rig: all wheels in phase
``pitch``      [1, 1, −1, −1]           0               rig: front up while rear down
``roll``       [1, −1, 1, −1]           0               rig: left up while right down
``warp``       [1, −1, −1, 1]           0               rig: diagonal (twist)
``in-phase``   [1, 1, 1, 1]             [0, 0, τ, τ]    driving at V: left and right tracks equal
``anti-phase`` [1, −1, 1, −1]           [0, 0, τ, τ]    driving at V: left and right tracks opposite
=============  ======================  ==============  =========================================

Half car (F, R): ``wheel1``, ``wheel2``, ``heave`` [1, 1], ``pitch`` [1, −1], ``in-phase``
[1, 1] with delays [0, τ]. Quarter car: ``wheel1`` and ``heave`` (the same). A
:class:`RoadPattern` with any amplitudes and delays may be passed too.

Outputs (per metre of road input amplitude): ``heave_acc`` (1/s², i.e. (m/s²)/m),
``pitch_acc``/``roll_acc`` (rad/(s² m)), ``heave`` (m/m), ``pitch``/``roll`` (rad/m),
``deflection<i>`` (suspension deflection ``T q``, m/m), ``tyre_load<i>`` (dynamic tyre load
``k_t (yo − y)``, N/m; see :mod:`ridelab.metrics._road_holding`) and ``force<i>`` (actuator
force, N/m).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ridelab.errors import InvariantError, RidelabError

if TYPE_CHECKING:
    import pandas as pd

    from ridelab.simulation._prepared import PreparedLoop

__all__ = [
    "DEFAULT_FREQS",
    "FrequencyResponse",
    "LinearLoop",
    "RoadPattern",
    "frequency_response",
    "linear_loop",
    "road_patterns",
    "wheel_response",
]

DEFAULT_FREQS = np.geomspace(0.1, 50.0, 400)
"""Default frequency grid (Hz): 400 log-spaced points from 0.1 to 50 Hz."""

_BODY_NAMES = {"z": "heave", "theta": "pitch", "phi": "roll"}
_BODY_UNITS = {
    "heave": ("m/m", "1/s^2"),
    "pitch": ("rad/m", "rad/(s^2 m)"),
    "roll": ("rad/m", "rad/(s^2 m)"),
}


@dataclass(frozen=True)
class RoadPattern:
    """Road input pattern: wheel i gets ``amplitude[i] e^{−jω delay[i]}`` per unit input.

    Attributes
    ----------
    amplitude : tuple of float, one per wheel (m per m of input).
    delay : tuple of float, one per wheel (s).
    description : what the pattern represents.

    Examples
    --------
    >>> import numpy as np
    >>> rear_late = RoadPattern((1.0, 1.0), (0.0, 0.13), "one track, rear 0.13 s later")
    >>> rear_late.vector(np.array([1.0 / 0.26])).real.round(6).tolist()   # half a period late
    [[1.0, -1.0]]
    """

    amplitude: tuple[float, ...]
    delay: tuple[float, ...]
    description: str = ""

    def vector(self, freqs: np.ndarray) -> np.ndarray:
        """Wheel inputs ``w(ω)``, shape ``(len(freqs), m)`` (complex, m per m)."""
        w = 2.0 * np.pi * np.asarray(freqs, dtype=float)[:, None]
        return np.asarray(self.amplitude, dtype=float) * np.exp(
            -1j * w * np.asarray(self.delay, dtype=float)
        )


def road_patterns(vehicle: Any) -> dict[str, RoadPattern]:
    """The named road patterns for ``vehicle`` (see the module docstring), in order.

    Parameters
    ----------
    vehicle
        The car (corner count, wheelbase delay (a + b)/V in s).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> pats = road_patterns(build_vehicle(load_config("sun2013")))
    >>> list(pats)[4:]                   # after wheel1 ... wheel4
    ['heave', 'pitch', 'roll', 'warp', 'in-phase', 'anti-phase']
    >>> [round(d, 2) for d in pats["in-phase"].delay]        # s: the rear wheels follow
    [0.0, 0.0, 0.13, 0.13]
    """
    m = vehicle.n_corners
    tau = tuple(float(v) for v in vehicle.corner_delay)
    zero = (0.0,) * m
    out: dict[str, RoadPattern] = {}
    for i in range(m):
        amp = tuple(1.0 if j == i else 0.0 for j in range(m))
        out[f"wheel{i + 1}"] = RoadPattern(amp, zero, f"wheel {i + 1} alone")
    out["heave"] = RoadPattern((1.0,) * m, zero, "all wheels in phase (rig)")
    if m == 4:
        out["pitch"] = RoadPattern((1.0, 1.0, -1.0, -1.0), zero, "front vs rear (rig)")
        out["roll"] = RoadPattern((1.0, -1.0, 1.0, -1.0), zero, "left vs right (rig)")
        out["warp"] = RoadPattern((1.0, -1.0, -1.0, 1.0), zero, "diagonal (rig)")
        out["in-phase"] = RoadPattern((1.0,) * 4, tau, "driving: equal left/right tracks")
        out["anti-phase"] = RoadPattern(
            (1.0, -1.0, 1.0, -1.0), tau, "driving: opposite left/right tracks"
        )
    elif m == 2:
        out["pitch"] = RoadPattern((1.0, -1.0), zero, "front vs rear (rig)")
        out["in-phase"] = RoadPattern((1.0, 1.0), tau, "driving over one track")
    return out


@dataclass(frozen=True, eq=False)
class LinearLoop:
    """The linear closed loop and its output map (what :func:`wheel_response` evaluates).

    ``s' = L s + Bw w``; outputs ``y = C s + D w``. Shapes: ``L`` (ns, ns), ``Bw`` (ns, m),
    ``C`` (ny, ns), ``D`` (ny, m).

    Examples
    --------
    >>> loop = linear_loop("sun2013-quarter", "passive")
    >>> loop.outputs, loop.L.shape
    (('heave_acc', 'heave', 'deflection1', 'tyre_load1', 'force1'), (4, 4))
    >>> (loop.poles.imag / (2 * np.pi)).round(2).tolist()       # Hz: wheel hop, body
    [15.44, -15.44, 1.05, -1.05]
    """

    L: np.ndarray
    Bw: np.ndarray
    C: np.ndarray
    D: np.ndarray
    outputs: tuple[str, ...]
    units: dict[str, str]
    vehicle: Any
    controller: str
    theta_hat: float | None

    @property
    def poles(self) -> np.ndarray:
        """Closed-loop eigenvalues (1/s), sorted by real part."""
        ev = np.linalg.eigvals(self.L)
        return ev[np.argsort(ev.real)]


def prepared_loop(
    config: Any, controller: Any, plant: Any, design: Any, use_cache: bool
) -> PreparedLoop:
    """``config`` if it is a :class:`~ridelab.simulation.PreparedLoop` (then ``controller``
    must be left at its default and ``plant`` and ``design`` at None), else the loop
    resolved from the arguments as ``simulate`` resolves them."""
    from ridelab.simulation._prepared import PreparedLoop, check_no_loop_parts, prepared_of
    from ridelab.simulation._setup import setup_loop

    if isinstance(config, PreparedLoop):
        given = controller if controller != "passive" else None
        check_no_loop_parts(config, controller=given, plant=plant, design=design)
        return config
    return prepared_of(
        setup_loop(config, controller, plant=plant, design=design, use_cache=use_cache)
    )


def linear_loop(
    config: Any,
    controller: Any = "passive",
    *,
    plant: Any = None,
    design: Any = None,
    theta_hat: float | None = None,
    use_cache: bool = True,
) -> LinearLoop:
    """The linear closed loop of ``controller`` with all outputs of the module docstring.

    Parameters
    ----------
    config
        Design model (:class:`~ridelab.config.Config`, preset name or TOML path), or a
        :class:`~ridelab.simulation.PreparedLoop` (:func:`ridelab.prepare`), which holds
        the controller, plant and design (pass none of them with it).
    controller
        ``"passive" | "ideal" | "backstepping" | "arc"`` or a controller object.
    plant
        The plant if it differs from the design model: a Config or dotted overrides.
    design
        An H-infinity design to use instead of loading / computing one.
    theta_hat
        Estimate of theta1 (N/m^5) at which the valve loops are linearised; default the
        controller's initial estimate (where backstepping stays and ARC starts).
    use_cache
        Whether the design may come from the on-disk cache.

    Examples
    --------
    >>> loop = linear_loop("sun2013", "arc")       # linearised at theta_hat = theta0
    >>> loop.controller, loop.theta_hat, loop.L.shape     # 14 car states + 4 forces
    ('arc', 1675000000000.0, (18, 18))
    >>> bool((loop.poles.real < 0).all())
    True
    """
    from ridelab.controllers import ForceLoopLaw, SampledLaw
    from ridelab.simulation._linear import closed_loop

    prepared = prepared_loop(config, controller, plant, design, use_cache)
    ctrl, car, actuator = prepared.controller, prepared.vehicle, prepared.hydraulics
    why = prepared.fast_refusal
    if why is not None:
        raise RidelabError(f"no linear closed loop to analyse: {why}")
    offer = prepared.law
    if isinstance(offer.virtual if isinstance(offer, ForceLoopLaw) else offer, SampledLaw):
        raise RidelabError(
            f"controller {ctrl.name!r} is sampled (zero-order hold): its loop is not a "
            "continuous linear system; simulate it instead"
        )
    if isinstance(offer, ForceLoopLaw):
        th0 = offer.loop.gains.theta0
        th = float(th0 if theta_hat is None else theta_hat)
        if not (np.isfinite(th) and th > 0):
            raise RidelabError(f"theta_hat must be a finite value > 0 N/m^5, got {theta_hat!r}")
        loop = prepared.closed if th == prepared.theta0 else closed_loop(car, actuator, ctrl, th)
    else:
        th = None
        loop = prepared.closed
    L, Bw = loop.L, loop.Bw
    ns, m, nd, nb = loop.n_states, car.n_corners, car.n_dof, car.n_body
    k_t = np.asarray(car.params.k_t, dtype=float)
    rows: list[np.ndarray] = []
    drows: list[np.ndarray] = []
    names: list[str] = []
    units: dict[str, str] = {}

    def add(name: str, unit: str, c: np.ndarray, d: np.ndarray | None = None) -> None:
        names.append(name)
        units[name] = unit
        rows.append(c)
        drows.append(np.zeros(m) if d is None else d)

    for k, lab in enumerate(car.body_labels):
        nm = _BODY_NAMES[lab]
        # The acceleration row of s' = L s + Bw w (the closed loop's, actuator included).
        add(f"{nm}_acc", _BODY_UNITS[nm][1], L[nd + k].copy(), Bw[nd + k].copy())
    for k, lab in enumerate(car.body_labels):
        nm = _BODY_NAMES[lab]
        c = np.zeros(ns)
        c[k] = 1.0
        add(nm, _BODY_UNITS[nm][0], c)
    for i in range(m):
        c = np.zeros(ns)
        c[:nd] = car.T[i]
        add(f"deflection{i + 1}", "m/m", c)
    for i in range(m):
        c = np.zeros(ns)
        c[nb + i] = -k_t[i]
        d = np.zeros(m)
        d[i] = k_t[i]
        add(f"tyre_load{i + 1}", "N/m", c, d)
    if loop.F is None:
        raise InvariantError("loop.F is not None")
    Fs, Fw, _ = loop.F  # the force applied to the car: F = Fs s + Fw w
    for i in range(m):
        add(f"force{i + 1}", "N/m", Fs[i].copy(), Fw[i].copy())
    return LinearLoop(
        L=L,
        Bw=Bw,
        C=np.array(rows),
        D=np.array(drows),
        outputs=tuple(names),
        units=units,
        vehicle=car,
        controller=ctrl.name,
        theta_hat=th,
    )


def wheel_response(loop: LinearLoop, freqs: np.ndarray) -> np.ndarray:
    """``G(jω) = C (jωI − L)⁻¹ Bw + D`` for every output and wheel.

    Parameters
    ----------
    loop
        From :func:`linear_loop`.
    freqs
        Frequencies (Hz), shape ``(nf,)``, > 0.

    Returns
    -------
    numpy.ndarray
        Complex, shape ``(nf, n_outputs, m)``.

    Examples
    --------
    >>> loop = linear_loop("sun2013-quarter", "passive")
    >>> G = wheel_response(loop, np.array([1.0, 10.0]))
    >>> G.shape, np.abs(G[:, loop.outputs.index("heave"), 0]).round(2).tolist()   # m/m
    ((2, 5, 1), [1.91, 0.11])
    """
    f = np.asarray(freqs, dtype=float).reshape(-1)
    ns = loop.L.shape[0]
    M = (2j * np.pi * f)[:, None, None] * np.eye(ns) - loop.L  # (nf, ns, ns)
    X = np.linalg.solve(M, np.broadcast_to(loop.Bw.astype(complex), (f.size, *loop.Bw.shape)))
    return np.einsum("os,fsm->fom", loop.C, X) + loop.D[None]


def _check_freqs(freqs: Any) -> np.ndarray:
    if freqs is None:
        return DEFAULT_FREQS.copy()
    f = np.asarray(freqs, dtype=float).reshape(-1)
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise RidelabError("freqs must be a non-empty array of finite frequencies > 0 Hz")
    return f


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """Transmissibilities of one closed loop from road patterns to outputs.

    Attributes
    ----------
    freqs : (nf,) frequencies (Hz).
    inputs : road-pattern names, ``patterns[name]`` their definitions.
    outputs : output names; ``units[name]`` the unit per metre of road input.
    data : (nf, n_outputs, n_inputs) complex responses.
    wheel : (nf, n_outputs, m) complex responses to each wheel alone, without delay.
    controller : controller name; ``config`` the design config's name.
    theta_hat : the estimate the valve loop was linearised at (N/m^5), None otherwise.
    poles : closed-loop eigenvalues (1/s).

    Examples
    --------
    >>> fr = frequency_response("sun2013-quarter", "passive", freqs=[1.0, 10.0])
    >>> fr.inputs, fr.data.shape, fr.stable
    (('wheel1', 'heave'), (2, 5, 2), True)
    >>> fr.magnitude("heave", "heave").round(2).tolist(), fr.units["heave"]
    ([1.91, 0.11], 'm/m')
    """

    freqs: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    units: dict[str, str]
    data: np.ndarray
    wheel: np.ndarray
    patterns: dict[str, RoadPattern]
    controller: str
    config: str
    theta_hat: float | None
    poles: np.ndarray = field(repr=False)

    @property
    def stable(self) -> bool:
        """Whether every closed-loop pole has a negative real part."""
        return bool(np.all(self.poles.real < 0))

    def _index(self, output: str, input: str) -> tuple[int, int]:
        try:
            return self.outputs.index(output), self.inputs.index(input)
        except ValueError:
            raise RidelabError(
                f"no response {output!r} <- {input!r}; outputs: {', '.join(self.outputs)}; "
                f"inputs: {', '.join(self.inputs)}"
            ) from None

    def get(self, output: str, input: str) -> np.ndarray:
        """Complex response of ``output`` to road pattern ``input``, shape ``(nf,)``."""
        i, j = self._index(output, input)
        return self.data[:, i, j]

    def magnitude(self, output: str, input: str) -> np.ndarray:
        """``|get(output, input)|`` in ``units[output]``, shape ``(nf,)``."""
        return np.abs(self.get(output, input))

    def to_frame(self) -> pd.DataFrame:
        """All responses as a long pandas DataFrame.

        Columns: ``controller``, ``input``, ``output``, ``unit``, ``freq_hz``, ``magnitude``
        (in ``unit``), ``magnitude_db`` (20 log10 of it), ``phase_deg``.
        """
        import pandas as pd

        nf, no, ni = self.data.shape
        d = self.data.transpose(2, 1, 0).reshape(-1)  # input-major, then output, then freq
        mag = np.abs(d)
        with np.errstate(divide="ignore"):
            db = 20.0 * np.log10(mag)
        return pd.DataFrame(
            {
                "controller": self.controller,
                "input": np.repeat(self.inputs, no * nf),
                "output": np.tile(np.repeat(self.outputs, nf), ni),
                "unit": np.tile(np.repeat([self.units[o] for o in self.outputs], nf), ni),
                "freq_hz": np.tile(self.freqs, no * ni),
                "magnitude": mag,
                "magnitude_db": db,
                "phase_deg": np.degrees(np.angle(d)),
            }
        )


def _resolve_inputs(
    inputs: Sequence[str | tuple[str, RoadPattern]] | Mapping[str, RoadPattern] | None,
    vehicle: Any,
) -> dict[str, RoadPattern]:
    named = road_patterns(vehicle)
    if inputs is None:
        return named
    items = inputs.items() if isinstance(inputs, Mapping) else inputs
    out: dict[str, RoadPattern] = {}
    for item in items:
        if isinstance(item, str):
            if item not in named:
                raise RidelabError(
                    f"unknown road pattern {item!r} for a {vehicle.n_corners}-corner car; "
                    f"known: {', '.join(named)}"
                )
            out[item] = named[item]
            continue
        name, pat = item
        if not isinstance(pat, RoadPattern):
            raise RidelabError(f"input {name!r} must be a RoadPattern, got {type(pat).__name__}")
        if len(pat.amplitude) != vehicle.n_corners or len(pat.delay) != vehicle.n_corners:
            raise RidelabError(
                f"road pattern {name!r} needs {vehicle.n_corners} amplitudes and delays, got "
                f"{len(pat.amplitude)} and {len(pat.delay)}"
            )
        out[str(name)] = pat
    if not out:
        raise RidelabError("inputs must name at least one road pattern")
    return out


def frequency_response(
    config: Any,
    controller: Any = "passive",
    *,
    freqs: np.ndarray | Sequence[float] | None = None,
    inputs: Sequence[str | tuple[str, RoadPattern]] | Mapping[str, RoadPattern] | None = None,
    outputs: Sequence[str] | None = None,
    plant: Any = None,
    design: Any = None,
    theta_hat: float | None = None,
    use_cache: bool = True,
) -> FrequencyResponse:
    """Transmissibility of the closed loop from road patterns to body, suspension, tyres.

    Parameters
    ----------
    config
        Design model (:class:`~ridelab.config.Config`, preset name or TOML path), or a
        :class:`~ridelab.simulation.PreparedLoop` (as for :func:`linear_loop`).
    controller
        ``"passive"``, ``"ideal"`` (``L = Ap + Bp H``), ``"backstepping"`` or ``"arc"`` (the
        valve loop linearised at zero load pressure, see the module docstring), or a
        controller object.
    freqs
        Frequencies (Hz), default :data:`DEFAULT_FREQS` (0.1–50 Hz).
    inputs
        Road-pattern names of :func:`road_patterns` and/or ``(name, RoadPattern)`` pairs;
        default all named patterns of the vehicle.
    outputs
        Output names (module docstring); default all.
    plant, design, theta_hat, use_cache
        As for :func:`linear_loop`.

    Returns
    -------
    FrequencyResponse

    Examples
    --------
    >>> fr = frequency_response("sun2013", "passive", freqs=[1.0, 10.0])
    >>> fr.magnitude("heave", "heave").round(2).tolist()
    [1.9, 0.13]
    """
    prepared = prepared_loop(config, controller, plant, design, use_cache)
    loop = linear_loop(prepared, theta_hat=theta_hat)
    f = _check_freqs(freqs)
    pats = _resolve_inputs(inputs, loop.vehicle)
    if outputs is None:
        out_idx = list(range(len(loop.outputs)))
    else:
        unknown = [o for o in outputs if o not in loop.outputs]
        if unknown:
            raise RidelabError(
                f"unknown output(s) {', '.join(map(repr, unknown))}; known: "
                f"{', '.join(loop.outputs)}"
            )
        out_idx = [loop.outputs.index(o) for o in outputs]
    G = wheel_response(loop, f)[:, out_idx, :]  # (nf, no, m)
    W = np.stack([p.vector(f) for p in pats.values()], axis=-1)  # (nf, m, ni)
    data = np.einsum("fom,fmi->foi", G, W)
    names = tuple(loop.outputs[k] for k in out_idx)
    return FrequencyResponse(
        freqs=f,
        inputs=tuple(pats),
        outputs=names,
        units={o: loop.units[o] for o in names},
        data=data,
        wheel=G,
        patterns=pats,
        controller=loop.controller,
        config=prepared.design_config.name,
        theta_hat=loop.theta_hat,
        poles=loop.poles,
    )
