"""The controller contract: what a controller offers, and how the engine tells.

A controller is an immutable object with a name, an ``actuation`` and ``n_corners``. What
the engine can do with it depends on the *capabilities* it offers, never on its class:

``linear_law()``
    a continuous linear (dynamic or static) output feedback on named sensors
    (:class:`~ridelab.controllers.LinearController`): integrated exactly with the car;
``step(t, y, state)`` with ``rate`` and ``sensors``
    a sampled law under zero-order hold (:class:`~ridelab.controllers.SampledController`);
``force_loop()``
    a hydraulic force loop (ARC, backstepping) that tracks the force of a *virtual*
    controller of one of the two kinds above (:class:`~ridelab.controllers.ForceLoop`);
``command(t, x, f, state)``
    a continuous full-information law in plain numpy. The compiled engine cannot run an
    arbitrary Python function inside its exact step, so such a controller runs on
    ``method="scipy"`` only; ``method="fast"`` refuses it and says what is missing.

The engine reads these through the typed law the controller offers
(:func:`ridelab.controllers.law_of`, in ``_capability``), and matches on its type.

A subclass that overrides a method a capability compiles (``command`` of an ``Ideal``, say)
without overriding the capability itself would run a different law on the fast path than
its own; :func:`~ridelab.controllers.fast_refusal` catches that too.

The protocols the engine reads a capability through live with what they return, so that
this module, which every controller imports, names none of its subclasses:
``SampledCapable`` and ``ValveDriven`` here, ``LinearLawCapable`` in ``_linear_law``,
``ForceLoopCapable`` in ``_laws``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ridelab.errors import SimulationError

if TYPE_CHECKING:
    from ridelab.actuators import ElectroHydraulic
    from ridelab.sensors import SensorNoise

__all__ = ["CAPABILITIES", "Controller", "SampledCapable", "ValveDriven", "offered"]

ACTUATIONS = ("none", "force", "valve")

CAPABILITIES = ("force_loop", "linear_law", "step")
"""Methods the engine dispatches on (see the module docstring)."""


class Controller(ABC):
    """Base of every suspension controller (see the module docstring for the contract).

    Attributes
    ----------
    name : registry or display name.
    actuation : ``"none"`` (no actuator), ``"force"`` (the output is a force, N, applied by an
        ideal actuator or tracked by a force loop) or ``"valve"`` (the output is a spool
        opening, m, of the electrohydraulic actuator).
    law_methods : names of the methods whose behaviour the class's fast capability compiles;
        overriding one of them below the capability makes the fast path refuse the object.

    Examples
    --------
    A full-information law in plain numpy (runs on ``method="scipy"``):

    >>> import numpy as np
    >>> class Hold(Controller):
    ...     name = "hold"
    ...     n_corners = 1
    ...     def command(self, t, x, f, state):
    ...         return np.array([-1000.0 * x[2]]), state     # N, from body velocity (m/s)
    >>> u, _ = Hold().command(0.0, np.array([0.0, 0.0, 0.1, 0.0]), np.zeros(1), np.zeros(0))
    >>> u.tolist(), offered(Hold())          # no fast capability: a CommandLaw
    ([-100.0], None)
    """

    name: str
    actuation: ClassVar[str] = "force"
    law_methods: ClassVar[tuple[str, ...]] = ()

    @property
    @abstractmethod
    def n_corners(self) -> int:
        """Number of actuators m."""

    def init_state(self) -> np.ndarray:
        """Initial state of a continuous controller (shape ``(k,)``; ``k = 0`` if static)."""
        return np.zeros(0)

    def command(
        self, t: float, x: np.ndarray, f: np.ndarray, state: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Continuous full-information law: ``(command (m,), state rate (k,))``.

        ``x`` is the car state (2n,), ``f`` the actuator forces (m,) (zeros without
        hydraulics), ``state`` the controller state. Used by ``method="scipy"``; the fast
        engine needs one of :data:`CAPABILITIES`.
        """
        raise SimulationError(
            f"controller {self.name!r} defines no law: implement command(t, x, f, state), "
            "or derive from LinearController or SampledController"
        )

    def virtual_force(self, x: np.ndarray) -> np.ndarray:
        """The H-infinity virtual force ``Fa = H x`` (N) where the law has one, else zeros."""
        return np.zeros((*np.shape(x)[:-1], self.n_corners))

    def theta_hat(self, state: np.ndarray) -> np.ndarray:
        """The theta1 estimate carried in ``state`` (N/m^5), 0 if none."""
        return np.zeros(np.shape(state)[:-1])

    def describe(self) -> dict[str, Any]:
        from_kind = {"force_loop": "force_loop", "linear_law": "linear", "step": "sampled"}
        return {"name": self.name, "actuation": self.actuation,
                "kind": from_kind.get(offered(self) or "", "continuous")}  # fmt: skip


@runtime_checkable
class SampledCapable(Protocol):
    """A controller with a sampled law under zero-order hold (``kind == "sampled"``): what
    the engine reads of a :class:`~ridelab.controllers.SampledController`.

    Examples
    --------
    >>> import numpy as np
    >>> from ridelab.controllers import SampledController
    >>> class Zero(SampledController):
    ...     def step(self, t, y, state):
    ...         return np.zeros(self.n_corners), state
    >>> isinstance(Zero(rate=500.0, sensors=["z_acc"], n_corners=4), SampledCapable)
    True
    """

    compiled_step: ClassVar[Any]
    """A numba ``@njit`` in-place law, or None (then :meth:`step` is called)."""

    @property
    def name(self) -> str:
        """Display name."""
        ...

    @property
    def rate(self) -> float:
        """Sample rate (Hz)."""
        ...

    @property
    def period(self) -> float:
        """Sample period ``1 / rate`` (s)."""
        ...

    @property
    def delay(self) -> float:
        """Computation delay (s)."""
        ...

    @property
    def sensors(self) -> tuple[str, ...]:
        """Measured signal names."""
        ...

    @property
    def noise(self) -> SensorNoise:
        """The sensor model."""
        ...

    @property
    def state_names(self) -> tuple[str, ...]:
        """Output columns for the first entries of the state."""
        ...

    def reset(self, rng: np.random.Generator | None) -> np.ndarray:
        """Initial discrete state (k,)."""
        ...

    def step(self, t: float, y: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample: measured ``y`` at ``t`` -> (force u (m,), next state)."""
        ...


@runtime_checkable
class ValveDriven(Protocol):
    """A controller with ``actuation == "valve"``: it carries the design actuator whose
    valve law it inverts.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> cfg = load_config("sun2013")
    >>> isinstance(make_controller("arc", cfg), ValveDriven)
    True
    >>> isinstance(make_controller("passive", cfg), ValveDriven)
    False
    """

    @property
    def actuator(self) -> ElectroHydraulic:
        """The design actuator."""
        ...


def _owner(cls: type, attr: str) -> type | None:
    for klass in cls.__mro__:
        if attr in vars(klass):
            return klass
    return None


def _is_sampled(ctrl: Any) -> bool:
    return callable(getattr(ctrl, "step", None)) and hasattr(ctrl, "rate")


def offered(ctrl: Any) -> str | None:
    """The capability method ``ctrl`` offers first (``"force_loop"``, ``"linear_law"`` or
    ``"step"``, in :data:`CAPABILITIES`), None for a bare ``command()``: the detection
    :func:`ridelab.controllers.law_of` types, here for the modules below it."""
    if callable(getattr(ctrl, "force_loop", None)):
        return "force_loop"
    if callable(getattr(ctrl, "linear_law", None)):
        return "linear_law"
    return "step" if _is_sampled(ctrl) else None
