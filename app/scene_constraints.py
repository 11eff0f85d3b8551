"""The constraints in the shared 3D scene (a part of :class:`app.scene.SharedScene`):

    /lines/<constraint>     f1 -> f2 in world coordinates, coloured by the last tick's error
                            (green, yellow, red at the tolerance); click: the constraint
    /forces/<constraint>    a force constraint's measured force, an arrow at f2

Points are sent again only when an end moved by the scene's step, colours
only when they change.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from taskspec.solver import TickRecord
from taskspec.solver.inspect import CompiledTask

from .convert import node_name

TOLERANCE = {"m": 0.01, "rad": 0.1}
"""errors shown fully red, per unit of the chart's coordinate: 1 cm, 0.1 rad"""
FORCE_TOLERANCE = 0.2
"""force errors shown fully red: 20 % of the desired force (of 1 N at least)"""
FORCE_SCALE = 0.004
"""arrow length per newton [m/N]"""
MAX_ARROW = 0.4
GREY = (128, 128, 128)
"""a line without an error to show (before the first tick of the task)"""


def error_color(s: float) -> tuple[int, int, int]:
    """0 -> green, 0.5 -> yellow, 1 -> red."""
    s = min(max(s, 0.0), 1.0)
    if s < 0.5:
        return (int(510 * s), 190, 40)
    return (255, int(190 * (2 - 2 * s)), 40)


def error_scale(c, rec: TickRecord) -> float:
    """The constraint's error in ``rec`` (the core's ``TickRecord.error``,
    per row) as a fraction of the 'fully red' tolerance: per unit of the
    chart's coordinate (:data:`TOLERANCE`), and relative to the desired force
    for force rows (:data:`FORCE_TOLERANCE`)."""
    e = np.abs(rec.error[c.rows])
    if not len(e):
        return 0.0
    if c.force_slice is not None:
        tol = FORCE_TOLERANCE * np.maximum(1.0, np.abs(rec.F_d[c.force_slice]))
    else:
        tol = np.array([TOLERANCE.get(c.chart.unit(x), TOLERANCE["m"]) for x in c.coords])
    return float(np.max(e / tol))


def force_vector(c, rec: TickRecord, R) -> np.ndarray:
    """[N] the measured force of a force constraint in the world: for the
    pose chart's position rows, along f1's axis of the constrained coordinate
    (``R`` the feature orientations); rows of other coordinates add nothing."""
    force = np.zeros(3)
    if c.force_slice is None or c.chart.name != "pose":
        return force
    for x, sel, Fj, sg in zip(c.coords, c.sel, rec.F[c.force_slice], c.sign):
        if x not in c.chart.angular:
            force += -sg * Fj * R[c.f1][:, int(sel)]
    return force




class ConstraintMarks:
    """The lines and force arrows of the task's constraints in ``scene`` (viser's scene API);
    ``clickable(handle, kind, name)`` makes a line pick its constraint, ``step`` [m] is how far an
    end moves before its points are sent again."""

    def __init__(self, scene, clickable: Callable[[object, str, str], None], step: float):
        self.scene, self.clickable, self.step = scene, clickable, step
        self.lines: dict[str, object] = {}
        self.arrows: dict[str, object] = {}
        self._sent: dict[tuple[str, str], tuple] = {}
        """('line' | 'arrow' | 'color', constraint) -> (handle, points or colour) last sent"""

    def nodes(self) -> list:
        return [*self.lines.values(), *self.arrows.values()]

    def build(self, task: CompiledTask) -> None:
        """A line per constraint, an arrow per force constraint (the old nodes removed by the caller)."""
        self.lines, self.arrows = {}, {}
        for c in task.constraints:
            line = self.scene.add_line_segments(
                f"/lines/all/{node_name(c.name)}", np.zeros((1, 2, 3)), GREY, thickness=0.003)
            self.lines[c.name] = line
            self.clickable(line, "constraint", c.name)
            if c.force_slice is not None:
                self.arrows[c.name] = self.scene.add_arrows(
                    f"/forces/all/{node_name(c.name)}", np.zeros((1, 2, 3)), (255, 120, 0),
                    shaft_radius=0.003, head_radius=0.008, head_length=0.015, visible=False)

    def update(self, task: CompiledTask, R, p, last: TickRecord | None, force: bool = True) -> None:
        """Lines f1 -> f2 coloured by the last tick's errors; force arrows at f2."""
        if len(p) != len(task.features):
            return
        rows_ok = last is not None and len(last.error) == task.n_rows
        forces_ok = last is not None and len(last.F) == task.n_force
        for c in task.constraints:
            line = self.lines.get(c.name)
            if line is None:
                continue
            self._push_points(("line", c.name), line, np.array([[p[c.f1], p[c.f2]]]), force)
            color = error_color(error_scale(c, last)) if rows_ok else GREY
            sent = self._sent.get(("color", c.name))
            if force or sent is None or sent[0] is not line or sent[1] != color:
                line.colors = np.array(color, dtype=np.uint8)
                self._sent[("color", c.name)] = (line, color)
            arrow = self.arrows.get(c.name)
            if arrow is not None and forces_ok:
                vec = force_vector(c, last, R) * FORCE_SCALE
                length = float(np.linalg.norm(vec))
                if length > MAX_ARROW:
                    vec *= MAX_ARROW / length
                arrow.visible = length > 1e-4
                if arrow.visible:
                    self._push_points(("arrow", c.name), arrow, np.array([[p[c.f2], p[c.f2] + vec]]), force)

    def _push_points(self, key, h, points: np.ndarray, force: bool) -> None:
        """A line's or an arrow's points, if an end moved by ``step`` since they were last sent."""
        last = self._sent.get(key)
        if not force and last is not None and last[0] is h and last[1].shape == points.shape \
                and float(np.max(np.abs(points - last[1]))) < self.step:
            return
        h.points = points
        self._sent[key] = (h, points)
