"""taskspec's browser GUI (viser): author tasks with gizmos and panels, watch
the live simulation, save and open task files. A client of ``solver``'s
public API only; ``solver`` never imports this package."""

from .replay.run import ReplayError
from .server import TaskspecApp, main, run_gui, run_replay

__all__ = ["ReplayError", "TaskspecApp", "main", "run_gui", "run_replay"]
