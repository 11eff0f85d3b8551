"""View panel (this tab only): which annotations the 3D view draws, and the
camera framing."""

from __future__ import annotations

from collections.abc import Callable

from ..binding import is_syncing

TOGGLES = (
    # key, label, hint
    ("gizmos", "gizmos", "the drag handles; off: the scene only"),
    ("all_gizmos", "gizmos on every object and feature", "off: on the selected one only"),
    ("labels", "labels", "object and feature names"),
    ("frames", "feature frames", "the axes of every feature frame (x red, y green, z blue)"),
    ("lines", "constraint lines", "a line f1 -> f2 per constraint, coloured by its error"),
    ("forces", "force arrows", "the measured force of each force constraint; with the mujoco plant, its "
                               "contact points and forces too (1 cm per N)"),
    ("ghosts", "real objects (ghosts)", "the simulated truth: each object with a truth at its real pose, "
                                        "translucent green, next to the modelled / estimated one"),
    ("ellipsoids", "3-sigma ellipsoids", "the uncertainty of each estimated position (blue)"),
    ("rays", "distance rays", "each distance sensor's beam to its hit point (red), or to max range (grey)"),
    ("collision", "closest points", "each collision constraint's nearest pair inside d_influence: the segment "
                                    "between its closest points, red at d_safe, green at d_influence"),
    ("collision_geometry", "robots' collision geometry", "the shapes collision constraints and the mujoco plant "
                                                         "use (the URDFs' collision elements), translucent orange"),
)


class ViewPanel:
    def __init__(self, gui, tab_scene, *, frame_camera: Callable[[], None]):
        self.tab_scene = tab_scene
        self.toggles = {}
        for key, label, hint in TOGGLES:
            value = tab_scene.all_gizmos if key == "all_gizmos" else tab_scene.visible[key]
            h = gui.add_checkbox(label, value, hint=hint)
            h.on_update(lambda _e, key=key, h=h: None if is_syncing() else self.set(key, h.value))
            self.toggles[key] = h
        self.frame = gui.add_button("Frame the robots", hint="point this tab's camera at the whole scene")
        self.frame.on_click(lambda _: frame_camera())

    def set(self, key: str, value: bool) -> None:
        if key == "all_gizmos":
            self.tab_scene.set_all_gizmos(value)
        else:
            self.tab_scene.set_visible(key, value)
