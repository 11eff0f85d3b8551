"""What a tick reports: its solver status and its warning flags.

Both are small integers inside the hot loop (enum arithmetic costs a
microsecond a time) and enums at the boundary: every :class:`TickRecord`
and the API carry :class:`Status` and :class:`Flag`. The values are the
ones the logs store (``solver/status``, ``solver/flags``)."""

from __future__ import annotations

from enum import IntEnum, IntFlag


class Status(IntEnum):
    """How the controller solved a tick (the log's ``solver/status``): optimal, relaxed, fallback or error."""

    OPTIMAL = 0
    """every level solved to optimality"""
    RELAXED = 1
    """a level's hard inequalities were infeasible: solved for least violation"""
    FALLBACK = 2
    """a QP solver failed: the level above's solution (or least squares clipped to the bounds) was kept"""
    ERROR = 3
    """an exception or a non-finite value: the command is a safe stop"""

    @property
    def label(self) -> str:
        return self.name.lower()


class Flag(IntFlag):
    """What a tick noticed besides its status (the log's ``solver/flags``, a bit set): a joint limit
    active, a chart near a singularity, an infeasible level, a QP solver called, a solver retried."""

    NONE = 0
    LIMIT = 1
    """a joint velocity bound (from a position or velocity limit) is active"""
    SINGULAR = 2
    """a constraint's row is at a singular point of its chart (e.g. |cos beta| < 1e-3)"""
    INFEASIBLE = 4
    """a level could not be solved as posed (status relaxed or fallback)"""
    QP = 8
    """a QP solver was called this tick (no closed-form shortcut)"""
    RETRY = 16
    """the QP solver failed on a level and a second solver was tried (see QPBackend)"""
    READING = 32
    """a sensor reading was missing when due, older than the one held, or unusable (a NaN): the last one was held"""

    @property
    def labels(self) -> list[str]:
        return [label for f, label in FLAG_LABELS.items() if self & f]


FLAG_LABELS = {Flag.LIMIT: "joint limit active", Flag.SINGULAR: "near singularity",
               Flag.INFEASIBLE: "infeasible level", Flag.QP: "qp", Flag.RETRY: "solver retried",
               Flag.READING: "sensor reading missing"}

__all__ = ["FLAG_LABELS", "Flag", "Status"]
