"""Sensing tab: sensors, uncertainties, estimators and the simulated truth
(De Schutter et al., IJRR 2007: the loop of sensing, estimation and
model-based feedback), every field of the core's sensing models editable,
one folder and one module each (:mod:`.sensors`, :mod:`.uncertainties`,
:mod:`.estimators`, :mod:`.truth`); the estimators' status line. The sensor
kinds, process models and estimator algorithms the panels offer are the
core's registries (``taskspec.solver.inspect.kinds``).

Each field is bound through the tab's :class:`Binder`, so an edit goes
through :meth:`AppState.edit` (undo, redo, validation, the refusal shown
under the field with the schema's message and the widget reverted). The
panels only do what the user asked and keep names consistent on a rename
(a sensor renamed in the estimators and in ``measured_by``); anything the
schema refuses (a sigma of 0, a rate that does not divide the control rate,
an estimator on an unknown sensor) is left to the schema, so the GUI says
exactly what ``taskspec validate`` would.
"""

from __future__ import annotations

from taskspec.solver import TaskSpec

from .estimators import EstimatorsPanel, SensingStatus
from .sensors import SensorsPanel
from .truth import TruthPanel
from .uncertainties import UncertaintiesPanel


class SensingPanels:
    """The Sensing tab: one folder per section."""

    def __init__(self, gui, state, binder, refresh_all, *, status: SensingStatus | None = None):
        self.status = status
        with gui.add_folder("sensors"):
            self.sensors = SensorsPanel(gui, state, binder, refresh_all)
        with gui.add_folder("uncertainties"):
            self.uncertainties = UncertaintiesPanel(gui, state, binder, refresh_all)
        with gui.add_folder("estimators"):
            self.estimators = EstimatorsPanel(gui, state, binder, refresh_all,
                                              status=status.describe if status is not None else None)
        with gui.add_folder("simulated truth (the real world)", expand_by_default=False):
            self.truth = TruthPanel(gui, state, binder, refresh_all)
        self.panels = (self.sensors, self.uncertainties, self.estimators, self.truth)

    def refresh(self, spec: TaskSpec) -> None:
        for p in self.panels:
            p.refresh(spec)
        if self.status is not None:
            self.status.update()

    def update(self) -> None:
        """The status parts (a few times a second)."""
        if self.status is not None:
            self.status.update()
        self.estimators.update_status()
