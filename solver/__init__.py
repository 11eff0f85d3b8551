"""taskspec's headless core: the task document, its compilation, the
controller (charts, laws, modes, the prioritised QP hierarchy), sensing and
estimation, the tick, the simulation and the runner. Imports no GUI code.

The public API is :mod:`taskspec.solver.api`, re-exported here; the task
model's value objects are :mod:`taskspec.solver.model`, what viewers and
tools ask :mod:`taskspec.solver.inspect`. Everything else is internal."""

from .api import *  # noqa: F401,F403
from .api import __all__  # noqa: F401
