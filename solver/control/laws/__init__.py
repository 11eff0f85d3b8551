"""Laws: how a constraint's measured quantity becomes rows of the QP (see
:mod:`.base`); the built-in ones register themselves on import."""

from . import collision, compliant, force, geometric  # noqa: F401  (they register themselves)
from .base import LAWS, EachTargets, Law, RowTargets, SineTargets, get_law, register_law

__all__ = ["LAWS", "EachTargets", "Law", "RowTargets", "SineTargets", "get_law", "register_law"]
