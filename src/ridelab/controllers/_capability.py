"""The typed laws a controller offers the engine, and how the engine tells.

Every controller offers exactly one (:func:`law_of`): a :class:`LinearLaw`
(``linear_law()``), a :class:`SampledLaw` (``step()`` with ``rate`` and ``sensors``), a
:class:`ForceLoopLaw` (``force_loop()``, over a linear or sampled virtual law) or, with none
of those, a :class:`CommandLaw` (a bare ``command()``, scipy only). The engine, the
analyses and the bench match on these types; nothing dispatches on a controller's class or
on a kind string (:func:`controller_kind` is the type's label, for display).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, cast

from ridelab.controllers._base import Controller, SampledCapable, _is_sampled, _owner
from ridelab.controllers._laws import ForceLoop
from ridelab.controllers._linear_law import LinearController
from ridelab.errors import SimulationError

__all__ = [
    "CommandLaw",
    "ForceLoopLaw",
    "Law",
    "LinearLaw",
    "SampledLaw",
    "controller_kind",
    "fast_refusal",
    "keep_on",
    "kept_on",
    "law_of",
]


@dataclass(frozen=True, eq=False)
class LinearLaw:
    """A continuous linear output feedback (``linear_law()``), integrated exactly with the
    car: ``law`` is the :class:`~ridelab.controllers.LinearController` of its matrices and
    sensors; ``applies_force`` is False for the passive car (no actuator at all).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> law = law_of(make_controller("skyhook", load_config("sun2013")))
    >>> type(law).__name__, law.applies_force, law.law.sensors[:1]
    ('LinearLaw', True, ('zc1_dot',))
    """

    controller: Controller
    law: LinearController
    applies_force: bool
    label: ClassVar[str] = "linear"
    hydraulic: ClassVar[bool] = False


@dataclass(frozen=True, eq=False)
class SampledLaw:
    """A sampled law under zero-order hold (``step()`` with ``rate`` and ``sensors``):
    ``law`` is what the engine reads of it (:class:`SampledCapable`).

    Examples
    --------
    >>> import numpy as np
    >>> from ridelab.controllers import SampledController
    >>> class Zero(SampledController):
    ...     def step(self, t, y, state):
    ...         return np.zeros(self.n_corners), state
    >>> law = law_of(Zero(rate=500.0, sensors=["z_acc"], n_corners=4))
    >>> type(law).__name__, law.law.rate, law.hydraulic
    ('SampledLaw', 500.0, False)
    """

    controller: Controller
    law: SampledCapable
    label: ClassVar[str] = "sampled"
    applies_force: ClassVar[bool] = True
    hydraulic: ClassVar[bool] = False


@dataclass(frozen=True, eq=False)
class ForceLoopLaw:
    """A hydraulic force loop (``force_loop()``: ARC, backstepping) tracking the force of
    its ``virtual`` law, itself a :class:`LinearLaw` (the paper's ``Fa = H x`` is the static
    one, :class:`~ridelab.controllers.Ideal`) or a :class:`SampledLaw`.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> arc = law_of(make_controller("arc", load_config("sun2013")))
    >>> type(arc.virtual).__name__, arc.virtual.law.sensors, arc.loop.gains.theta0
    ('LinearLaw', ('x',), 1675000000000.0)
    """

    controller: Controller
    loop: ForceLoop
    virtual: LinearLaw | SampledLaw
    label: ClassVar[str] = "force_loop"
    applies_force: ClassVar[bool] = True
    hydraulic: ClassVar[bool] = True


@dataclass(frozen=True, eq=False)
class CommandLaw:
    """Only a continuous full-information ``command(t, x, f, state)`` in plain numpy: run
    on ``method="scipy"``, refused by the compiled engine. ``hydraulic``: the command is a
    spool opening of the plant's valves (``actuation == "valve"``) rather than a force;
    ``applies_force`` is False for ``actuation == "none"``.

    Examples
    --------
    >>> import numpy as np
    >>> from ridelab.controllers import Controller
    >>> class Hold(Controller):
    ...     name, n_corners = "hold", 1
    ...     def command(self, t, x, f, state):
    ...         return np.array([-1000.0 * x[2]]), state
    >>> law = law_of(Hold())
    >>> type(law).__name__, law.hydraulic, law.applies_force
    ('CommandLaw', False, True)
    """

    controller: Controller
    hydraulic: bool
    applies_force: bool
    label: ClassVar[str] = "continuous"


Law = LinearLaw | SampledLaw | ForceLoopLaw | CommandLaw
"""What a controller offers the engine: exactly one of these typed laws (:func:`law_of`).
Each says ``applies_force`` (False: no actuator, the passive car) and ``hydraulic`` (the
plant's electrohydraulic actuator is in the loop: a force loop, or a valve command)."""


def kept_on(ctrl: Any, name: str, default: Any = None) -> Any:
    """What :func:`keep_on` kept on ``ctrl`` under ``name``, else ``default``: a controller
    is immutable, so what is derived from it alone (its law, its refusal, its prepared
    loops) is kept in its own ``__dict__``. A copy of the controller copies that
    ``__dict__``; what it finds there is its original's and is not returned."""
    memo = getattr(ctrl, "__dict__", None)
    held = memo.get(name) if memo is not None else None
    return held[1] if held is not None and held[0] is ctrl else default


def keep_on(ctrl: Any, name: str, value: Any) -> Any:
    """Keep ``value`` on ``ctrl`` under ``name`` (see :func:`kept_on`); returns it. A
    controller without a ``__dict__`` keeps nothing."""
    memo = getattr(ctrl, "__dict__", None)
    if memo is not None:
        memo[name] = (ctrl, value)
    return value


_MEMO = "_ridelab_law"
"""The name :func:`law_of` keeps a controller's law under (:func:`kept_on`)."""


def law_of(ctrl: Any) -> Law:
    """The one typed law ``ctrl`` offers, the first of ``force_loop()``, ``linear_law()``,
    ``step()`` with ``rate``, else a bare ``command()``; the engine matches on its type.

    Raises
    ------
    SimulationError
        For a controller that drives valves (``actuation == "valve"``) through a capability
        other than ``force_loop()`` (the engine has no model of such a law), or a force
        loop whose virtual law is not a linear or sampled force law.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> cfg = load_config("sun2013")
    >>> [type(law_of(make_controller(n, cfg))).__name__ for n in ("passive", "arc")]
    ['LinearLaw', 'ForceLoopLaw']
    """
    law = kept_on(ctrl, _MEMO)
    return law if law is not None else keep_on(ctrl, _MEMO, _law_of(ctrl))


def _law_of(ctrl: Any) -> Law:
    actuation = getattr(ctrl, "actuation", "force")
    if callable(getattr(ctrl, "force_loop", None)):
        loop = ctrl.force_loop()
        virtual = law_of(loop.virtual)
        if not isinstance(virtual, LinearLaw | SampledLaw) or not _applies_force(virtual):
            raise SimulationError(
                f"the virtual force of {getattr(ctrl, 'name', ctrl)!r} must be a force law "
                f"with linear_law() or step(); {getattr(loop.virtual, 'name', '?')!r} is "
                f"{virtual.label!r} with actuation {loop.virtual.actuation!r}"
            )
        return ForceLoopLaw(ctrl, loop, virtual)
    if actuation == "valve":
        if callable(getattr(ctrl, "linear_law", None)) or _is_sampled(ctrl):
            raise SimulationError(
                f"controller {getattr(ctrl, 'name', ctrl)!r} drives valves but offers no "
                "force_loop(): the engine has no model of its law"
            )
    if callable(getattr(ctrl, "linear_law", None)):
        return LinearLaw(ctrl, ctrl.linear_law(), actuation != "none")
    if _is_sampled(ctrl):
        return SampledLaw(ctrl, ctrl)
    return CommandLaw(ctrl, actuation == "valve", actuation != "none")


def _applies_force(law: LinearLaw | SampledLaw) -> bool:
    return getattr(law.controller, "actuation", "force") == "force"


def controller_kind(ctrl: Any) -> str:
    """``"force_loop" | "linear" | "sampled" | "continuous"``: the label of the typed law
    ``ctrl`` offers (:func:`law_of`), for display (reports, ``describe()``). The engine
    matches on the law's type, never on this string.

    Parameters
    ----------
    ctrl
        Any controller object.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> cfg = load_config("sun2013")
    >>> [controller_kind(make_controller(n, cfg)) for n in ("passive", "arc")]
    ['linear', 'force_loop']
    """
    return law_of(ctrl).label


def fast_refusal(ctrl: Any) -> str | None:
    """Why the compiled engine cannot run ``ctrl`` as it defines itself, or None if it can.

    The fast path runs a typed law (:func:`law_of`); it refuses a bare ``command()``
    (:class:`CommandLaw`), and an object whose class overrides a method of ``law_methods``
    below the class that defined the capability (it would silently run the inherited law
    instead of the overriding one).

    Parameters
    ----------
    ctrl
        Any controller object.

    Examples
    --------
    >>> import numpy as np
    >>> from ridelab.config import load_config
    >>> from ridelab.controllers import make_controller
    >>> fast_refusal(make_controller("passive", load_config("sun2013"))) is None
    True
    >>> class Bare(Controller):
    ...     name, n_corners = "bare", 1
    ...     def command(self, t, x, f, state):
    ...         return np.zeros(1), state
    >>> fast_refusal(Bare())
    "controller 'bare' (Bare) offers none of linear_law() ... use method='scipy' or ..."
    """
    hit = kept_on(ctrl, _REFUSAL_MEMO, _UNASKED)
    if hit is not _UNASKED:
        return cast("str | None", hit)
    try:
        why = _refusal(law_of(ctrl))
    except SimulationError as exc:
        why = str(exc)
    return cast("str | None", keep_on(ctrl, _REFUSAL_MEMO, why))


_REFUSAL_MEMO = "_ridelab_refusal"
"""The name :func:`fast_refusal` keeps its answer under (:func:`kept_on`): a controller and
its class are what the answer reads, so every run of one controller object asks once
(issue 27)."""

_UNASKED = object()  # kept_on's default where None (no refusal) is an answer


def _refusal(law: Law) -> str | None:
    ctrl = law.controller
    cls = type(ctrl)
    if isinstance(law, CommandLaw):
        return (
            f"controller {getattr(ctrl, 'name', cls.__name__)!r} ({cls.__name__}) offers none "
            "of linear_law() (a LinearController), step() with rate and sensors (a "
            "SampledController) or force_loop(): the fast engine cannot run a bare "
            "command(); use method='scipy' or express the law as one of those"
        )
    if isinstance(law, SampledLaw):
        # a Python step() is called as it is; only a compiled_step() stands in for step()
        if getattr(cls, "compiled_step", None) is None:
            return None
        cap = "compiled_step"
    else:
        cap = "force_loop" if isinstance(law, ForceLoopLaw) else "linear_law"
    cap_owner = _owner(cls, cap)
    if cap_owner is not None:  # else an attribute set on the instance: nothing to compare
        for method in getattr(ctrl, "law_methods", ()):
            owner = _owner(cls, method)
            if owner is not None and owner is not cap_owner and issubclass(owner, cap_owner):
                return (
                    f"{cls.__name__} overrides {method}() but inherits {cap}() from "
                    f"{cap_owner.__name__}: the fast engine runs {cap}(), which would not "
                    f"be your law. Override {cap}() to match, write the law as a "
                    "SampledController (any nonlinear law), or use method='scipy'"
                )
    if isinstance(law, ForceLoopLaw):
        why = _refusal(law.virtual)
        if why is not None:
            return f"the virtual force of {getattr(ctrl, 'name', cls.__name__)!r}: {why}"
    return None
