"""The registries of every kind: charts, laws, modes, sensor kinds, process
models, monitor kinds, estimator algorithms, plants.

A kind's members live in their own layer (a chart in ``compile/charts``, a
sensor kind in ``sensing/``, ...) and register themselves here, at the
bottom of the tree, so that the task document's checks, its schema and the
GUI can ask "which sensor kinds are there, and what does each accept?"
without importing the layers that implement them (the layers import
downwards only: README, "Layout").

A registry is a dict (name -> member) with the kind's name for messages and
listeners called after every registration: the schema rebuilds the unions
of the task document (``sensors[]``, a transition's ``when``) from them.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")


def check_tagged_model(owner: str, spec: Any, base: type, tag: str, value: str) -> None:
    """A kind's task-file model is a subclass of ``base`` whose field ``tag`` is ``Literal[value]`` (what tells
    the task document's union its members apart); TypeError naming ``owner`` (the kind's class) says which
    part is wrong."""
    if not (isinstance(spec, type) and issubclass(spec, base)):
        raise TypeError(f"{owner}.spec must be a subclass of {base.__name__}")
    field = spec.model_fields.get(tag)
    if field is None or getattr(field.annotation, "__args__", None) != (value,):
        raise TypeError(f"{spec.__name__} needs {tag}: Literal[{value!r}]")


class Registry(dict):
    """name -> member of one kind. ``lookup(name)`` raises KeyError naming the known members."""

    def __init__(self, kind: str):
        super().__init__()
        self.kind = kind
        self._listeners: list[Callable[[], None]] = []

    def add(self, name: str, member: T) -> T:
        """Register ``member`` under ``name`` (again: replaces it) and tell the listeners."""
        if not isinstance(name, str) or not name:
            raise TypeError(f"a {self.kind} needs a name")
        self[name] = member
        if _batch_depth[0]:
            if not any(r is self for r in _pending):
                _pending.append(self)
        else:
            self._notify()
        return member

    def remove(self, name: str) -> None:
        """Unregister ``name`` (a test putting the registry back as it found it) and tell the listeners."""
        del self[name]
        self._notify()

    def known(self, name: str) -> str:
        """``name`` if a member has it, else ValueError naming the known ones (a field validator's check)."""
        if name not in self:
            raise ValueError(f"unknown {self.kind} '{name}'; known: {', '.join(sorted(self))}")
        return name

    def lookup(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise KeyError(f"unknown {self.kind} '{name}'; known: {', '.join(sorted(self))}") from None

    def on_change(self, listener: Callable[[], None]) -> None:
        """Call ``listener()`` after every registration (and once now, if members exist)."""
        self._listeners.append(listener)
        if self:
            listener()

    def _notify(self) -> None:
        for f in self._listeners:
            f()


_batch_depth = [0]
_pending: list[Registry] = []


@contextlib.contextmanager
def batch() -> Iterator[None]:
    """Register many members with one notification per registry at the end
    (the package's built-in kinds: the schema is rebuilt once, not per member)."""
    _batch_depth[0] += 1
    try:
        yield
    finally:
        _batch_depth[0] -= 1
        if not _batch_depth[0]:
            regs = list(_pending)
            _pending.clear()
            for r in regs:
                r._notify()


CHARTS = Registry("chart")
"""name -> Chart instance (compile/charts)"""
LAWS = Registry("constraint kind")
"""kind -> Law class (control/laws)"""
MODES = Registry("control mode")
"""name -> Mode class (control/modes)"""
SENSORS = Registry("sensor kind")
"""kind -> SensorModel class, whose ``spec`` is its task-file model (sensing/)"""
PROCESS_MODELS = Registry("process model")
"""name -> ProcessModel (estimation/process)"""
MONITORS = Registry("monitor")
"""type -> MonitorKind, whose ``spec`` is its task-file model (tick/phases/monitors)"""
ESTIMATORS = Registry("estimator algorithm")
"""name -> Estimator class (estimation/)"""
PLANTS = Registry("plant")
"""type -> Plant class (plants/)"""

__all__ = ["CHARTS", "ESTIMATORS", "LAWS", "MODES", "MONITORS", "PLANTS", "PROCESS_MODELS", "Registry", "SENSORS",
           "batch"]
