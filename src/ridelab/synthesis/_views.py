"""Flat read-only views of composed records: ``design.gamma`` is ``design.solution.gamma``.

A record made of parts (a :class:`~ridelab.synthesis.Design` of its request, solution and
certificate; a request of its matrices and options) declares each attribute it shows from a
part as a class attribute ``name = View[type]("part")``: one line that says where the value
lives and what it is, with nothing stored twice.
"""

from __future__ import annotations

from typing import Any, Generic, TypeVar, overload

__all__ = ["View"]

T = TypeVar("T")


class View(Generic[T]):
    """The attribute ``name`` (default: the attribute's own name) of the part ``part`` of the
    owner, which may be dotted (``"request.options"``). Read-only: the owner is frozen."""

    def __init__(self, part: str, name: str | None = None) -> None:
        self.path = tuple(part.split("."))
        self.name = name or ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = self.name or name

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> View[T]: ...

    @overload
    def __get__(self, obj: object, owner: type | None = None) -> T: ...

    def __get__(self, obj: object | None, owner: type | None = None) -> Any:
        if obj is None:
            return self
        for step in self.path:
            obj = getattr(obj, step)
        return getattr(obj, self.name)

    def __repr__(self) -> str:
        return f"View({'.'.join(self.path)}.{self.name})"
