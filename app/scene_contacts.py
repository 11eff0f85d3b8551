"""The plant's contacts in the shared 3D scene (a part of :class:`app.scene.SharedScene`), for a
plant that reports them (the ``mujoco`` plant's ``contact_points()``: where MuJoCo has the robot
touching something, and the force on the robot there):

    /forces/contacts/p<i>       a small sphere at each contact point (world coordinates)
    /forces/contacts/arrows     the contact forces: a segment from each point along its force,
                                :data:`CONTACT_SCALE` metres per newton

They hang under ``/forces``, so the View panel's "force arrows" toggle hides them with the
constraints' force arrows. Hidden when there are no contacts (or the plant has none to report:
the kinematic plant). Positions are sent again only when they moved by the scene's step.
"""

from __future__ import annotations

import numpy as np

CONTACT_SCALE = 0.01
"""[m/N] a contact force's segment length per newton (1 cm per N)"""
MAX_SEGMENT = 0.4
"""[m] the longest force segment drawn"""
MAX_CONTACTS = 64
"""contacts drawn at most (MuJoCo's are few: a probe on a surface has one or two)"""
RADIUS = 0.004
POINT_COLOR = (230, 30, 150)
FORCE_COLOR = (230, 30, 150)


def plant_contacts(sim) -> list:
    """The contacts the simulation's plant reports now (empty for a plant without contacts)."""
    read = getattr(sim.plant, "contact_points", None)
    return list(read())[:MAX_CONTACTS] if callable(read) else []


def force_segments(contacts) -> np.ndarray:
    """(N, 2, 3): from each contact point along its force, CONTACT_SCALE m per N (at most MAX_SEGMENT)."""
    out = np.zeros((len(contacts), 2, 3))
    for i, c in enumerate(contacts):
        p, vec = np.asarray(c.position, float), np.asarray(c.force, float) * CONTACT_SCALE
        length = float(np.linalg.norm(vec))
        if length > MAX_SEGMENT:
            vec = vec * (MAX_SEGMENT / length)
        out[i] = p, p + vec
    return out


class ContactMarks:
    """The spheres and force segments of the plant's contacts in ``scene`` (viser's scene API);
    ``step`` [m] is how far a point moves before it is sent again."""

    def __init__(self, scene, step: float):
        self.scene, self.step = scene, step
        self.points: list = []
        """the sphere handles (made as contacts appear, hidden when unused)"""
        self.arrows = None
        """the force segments' handle (made with the first contact)"""
        self.shown = 0
        """contacts drawn at the last update"""
        self._sent: dict[object, tuple] = {}

    def nodes(self) -> list:
        return [*self.points, *([self.arrows] if self.arrows is not None else [])]

    def update(self, sim, force: bool = False) -> None:
        """Draw the contacts of ``sim``'s plant now (under the state lock)."""
        contacts = plant_contacts(sim)
        while len(self.points) < len(contacts):
            self.points.append(self.scene.add_icosphere(
                f"/forces/contacts/p{len(self.points)}", radius=RADIUS, color=POINT_COLOR, subdivisions=1,
                cast_shadow=False, receive_shadow=False, visible=False))
        for i, h in enumerate(self.points):
            on = i < len(contacts)
            if on:
                self._push(i, h, np.asarray(contacts[i].position, float), force)
            if h.visible != on:
                h.visible = on
        if contacts and self.arrows is None:
            self.arrows = self.scene.add_line_segments("/forces/contacts/arrows", np.zeros((1, 2, 3)), FORCE_COLOR,
                                                       thickness=0.002)
        if self.arrows is not None:
            if contacts:
                self._push("arrows", self.arrows, force_segments(contacts), force)
            if self.arrows.visible != bool(contacts):
                self.arrows.visible = bool(contacts)
        self.shown = len(contacts)

    def _push(self, key, h, points: np.ndarray, force: bool) -> None:
        last = self._sent.get(key)
        if not force and last is not None and last[0] is h and last[1].shape == points.shape \
                and float(np.max(np.abs(points - last[1]))) < self.step:
            return
        if points.ndim == 1:
            h.position = tuple(float(x) for x in points)
        else:
            h.points = points
        self._sent[key] = (h, points)
