"""The one boundary where ridelab calls a controller's own code.

A controller's factory, ``reset``, ``step`` and ``command`` may be a user's (a plugin, a
``module:factory`` string, a subclass). Whatever that code does wrong — raise any
exception (``SystemExit`` included), return ``None``, a bare array instead of
``(u, state)``, strings, complex numbers, NaN, the wrong shape — comes back here as one
:class:`~ridelab.errors.ControllerError` naming the controller, the call and what was
wrong, with the original exception chained. Every path (the fast engine's Python step, the
scipy reference, ``check_controller``, the registry's factory call) goes through
:func:`call_user` and :func:`user_force`, so a new path gets the same checks by calling
them, not by copying them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from ridelab.errors import ControllerError, RidelabError

__all__ = ["call_user", "is_builtin", "real_array", "short_repr", "user_force", "user_pair"]

_T = TypeVar("_T")

_MAX_MESSAGE = 300
"""Characters of a user exception's message kept in the one-line error (the whole
exception stays chained as ``__cause__``)."""


def _describe(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if len(text) > _MAX_MESSAGE:
        text = text[: _MAX_MESSAGE - 3] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def call_user(
    controller: str,
    call: str,
    fn: Callable[..., _T],
    *args: Any,
    kind: str = "controller",
    error: type[RidelabError] = ControllerError,
) -> _T:
    """``fn(*args)``, with any failure of the user's code as one ControllerError.

    Parameters
    ----------
    controller
        The controller's name, as the user knows it (``"plug:factory"``, ``ctrl.name``).
    kind, error
        What the user's object is (``"road"`` for a user's Road) and the error raised.
    call
        What was called, as the user would write it (``"step(t=0.002 s, y, state)"``).
    fn
        The user's callable.

    A :class:`~ridelab.errors.RidelabError` raised inside (the user's code called ridelab
    wrongly) passes unchanged; ``KeyboardInterrupt`` and ``GeneratorExit`` pass too (they
    are the user's or the interpreter's wish to stop, not a bug). Everything else,
    ``SystemExit`` included (a plugin must not end the process with a success code),
    becomes a ControllerError chained to it.

    Examples
    --------
    >>> call_user("demo", "step(t=0 s, y, state)", lambda: 1 / 0)
    Traceback (most recent call last):
    ...
    ridelab.errors.ControllerError: controller 'demo': step(t=0 s, y, state) raised ZeroDivision...
    """
    try:
        return fn(*args)
    except RidelabError:
        raise
    except (Exception, SystemExit) as exc:
        raise error(f"{kind} {controller!r}: {call} raised {_describe(exc)}") from exc


def user_force(controller: str, call: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a finite real float array of ``shape`` (N), or a ControllerError.

    Refused: None, strings and other non-numbers, complex numbers (numpy would drop the
    imaginary part with only a warning), a shape other than ``shape`` (no broadcasting: a
    (4, 1) array for four actuators is a bug, not four forces), NaN and infinities.

    Examples
    --------
    >>> user_force("demo", "step", [1.0, 2.0], (2,))
    array([1., 2.])
    >>> user_force("demo", "step", [1.0 + 1.0j, 2.0], (2,))
    Traceback (most recent call last):
    ...
    ridelab.errors.ControllerError: controller 'demo': step returned complex forces [1.+1.j ...
    """
    need = f"the force must be a finite real array of shape {shape} (N)"

    def refuse(what: str) -> ControllerError:
        return ControllerError(f"controller {controller!r}: {call} returned {what}; {need}")

    if value is None:
        raise refuse("None")
    if isinstance(value, str | bytes):
        raise refuse(f"a string {value!r}")
    try:
        arr = np.asarray(value)
    except Exception:  # a ragged sequence or an object numpy cannot read
        raise refuse(f"{type(value).__name__} {short_repr(value)}") from None
    if np.iscomplexobj(arr):
        raise refuse(f"complex forces {short_repr(arr)}")
    if arr.dtype.kind not in "biuf":
        kind = {"U": "strings", "S": "bytes", "O": "objects"}.get(arr.dtype.kind, str(arr.dtype))
        raise refuse(f"{kind} {short_repr(arr)}")
    if arr.shape != shape:
        raise refuse(f"an array of shape {arr.shape}")
    out = arr.astype(float)
    if not np.all(np.isfinite(out)):
        raise refuse(f"non-finite forces {short_repr(out)}")
    return out


def user_pair(controller: str, call: str, value: Any) -> tuple[Any, Any]:
    """``value`` unpacked as the ``(u, state)`` pair ``step`` and ``command`` return.

    Examples
    --------
    >>> user_pair("demo", "step", (1.0, None))
    (1.0, None)
    >>> user_pair("demo", "step", None)
    Traceback (most recent call last):
    ...
    ridelab.errors.ControllerError: controller 'demo': step returned None; it must return a pair ...
    """
    if isinstance(value, tuple | list) and len(value) == 2:
        return value[0], value[1]
    what = "None" if value is None else f"{type(value).__name__} {short_repr(value)}"
    raise ControllerError(
        f"controller {controller!r}: {call} returned {what}; it must return a pair "
        "(u, state): the force u (N) and the law's next state"
    )


def real_array(value: Any) -> np.ndarray | None:
    """``value`` as a float array if it is real numbers (bools, integers, floats), else None
    (None, strings, objects, complex numbers, ragged sequences). Finiteness and shape are
    the caller's to check.

    Examples
    --------
    >>> real_array([1, 2.5]), real_array([1j]), real_array("a")
    (array([1. , 2.5]), None, None)
    """
    if value is None or isinstance(value, str | bytes):
        return None
    try:
        arr = np.asarray(value)
    except Exception:  # a ragged sequence or an object numpy cannot read
        return None
    if np.iscomplexobj(arr) or arr.dtype.kind not in "biuf":
        return None
    return arr.astype(float)


def short_repr(value: Any) -> str:
    """``value`` in at most 80 characters, on one line (arrays summarised)."""
    try:
        text = " ".join(np.array2string(np.asarray(value), threshold=8).split())
    except Exception:
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def is_builtin(obj: Any) -> bool:
    """Whether ``obj`` is ridelab's own code — a function or class defined in ridelab, or
    an instance (a controller) of a class defined there — so that its failures are shown
    as ridelab's bugs, not dressed as a user's error. A user's subclass of a ridelab
    controller is the user's code.

    Examples
    --------
    >>> from ridelab.controllers import Passive
    >>> is_builtin(Passive), is_builtin(print)      # ridelab's own; not ridelab's
    (True, False)
    """
    import inspect

    if inspect.ismethod(obj):
        target: Any = type(obj.__self__)
    elif inspect.isfunction(obj) or isinstance(obj, type):
        target = obj
    else:
        target = type(obj)
    module = getattr(target, "__module__", None) or ""
    return module == "ridelab" or module.startswith("ridelab.")
