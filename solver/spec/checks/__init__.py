"""The checks of a task document beyond its schema (JSON paths in every issue):
:func:`check_references` runs them all (names and references, phases and
monitors, sensing)."""

from .phases import check_phases
from .references import check_references
from .sensing import check_sensing

__all__ = ["check_phases", "check_references", "check_sensing"]
