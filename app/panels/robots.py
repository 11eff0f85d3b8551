"""Robots panel: add from example-robot-data's catalogue, remove, rename;
source, base, mount, base pose, reference configuration; one slider per
joint for the initial position and a checkbox to lock it."""

from __future__ import annotations

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import CATALOG, robot_frames, robot_joints

from .. import edits
from ..binding import PoseFields, set_options
from .common import NONE, ItemPanel


class RobotsPanel(ItemPanel):
    kind = "robot"
    key = "robots"

    def __init__(self, gui, state, binder, refresh_all):
        super().__init__(gui, state, binder, refresh_all)
        names = sorted(CATALOG)
        self.catalog = gui.add_dropdown("catalogue", names, initial_value="panda" if "panda" in names else names[0],
                                        hint="; ".join(f"{k}: {CATALOG[k].description}" for k in names))
        self.add = gui.add_button("Add robot")
        self.add_rename_remove(edits.rename_robot, edits.remove_robot)
        gui.add_divider()
        b = binder
        self.source = b.bind(gui.add_text("source", "", hint="'example-robot-data:<robot>' or a URDF under assets/"),
                             "robot source", lambda s: self.item(s).source,
                             lambda d, v: self.item_dict(d).__setitem__("source", v.strip()))
        self.base = b.bind(gui.add_dropdown("base", ("fixed", "free-flyer")), "robot base",
                           lambda s: self.item(s).base, lambda d, v: self.item_dict(d).__setitem__("base", v))
        self.mount = b.bind(gui.add_dropdown("mount", ("world",), hint="world, or a frame of a robot listed before"),
                            "robot mount", lambda s: self.item(s).mount,
                            lambda d, v: self.item_dict(d).__setitem__("mount", v))
        self.reference = b.bind(gui.add_text("reference", "", hint="SRDF reference configuration; empty: default"),
                                "robot reference", lambda s: self.item(s).reference or "",
                                lambda d, v: self.item_dict(d).__setitem__("reference", v.strip() or None))
        with gui.add_folder("base pose"):
            self.base_pose = PoseFields(gui, b, "robot base pose", lambda s: self.item(s).base_pose,
                                        lambda d: self.item_dict(d)["base_pose"])
        self.add_extra_fields({"name", "source", "base", "mount", "base_pose", "reference", "initial_q",
                                          "locked_joints"})
        self.joints_folder = gui.add_folder("initial joint positions [rad, m] / locked joints")
        self.joint_sliders: dict[str, object] = {}
        self.joint_locks: dict[str, object] = {}
        self._joints_key = None

        def do_add(_):
            key = self.catalog.value
            name = edits.unique_name([r.name for r in state.spec.robots], key)
            if binder.edit(f"add robot {name}", lambda d: d["robots"].append(
                    {"name": name, "source": f"example-robot-data:{key}"})):
                self.choose(name)

        self.add.on_click(do_add)

    # ------------------------------------------------------------------ joints

    def _rebuild_joints(self, spec: TaskSpec) -> None:
        """One slider + lock checkbox per joint of the selected robot (rebuilt
        only when the robot or its model changes)."""
        try:
            robot = self.item(spec)
            key = (robot.name, robot.source, robot.base, robot.reference)
        except LookupError:
            robot, key = None, None
        if key == self._joints_key:
            return
        self._joints_key = key
        old = list(self.joint_sliders.values()) + list(self.joint_locks.values())
        self.binder.unbind(old)
        for h in old:
            h.remove()
        self.joint_sliders, self.joint_locks = {}, {}
        if robot is None:
            return
        with self.joints_folder:
            for j in robot_joints(robot):
                slider = self.gui.add_slider(j.name, min=j.lower, max=j.upper, step=1e-3, initial_value=j.default)
                lock = self.gui.add_checkbox(f"lock {j.name}", False)
                self.binder.bind(slider, f"initial position of {j.name}",
                                 lambda s, j=j: self.item(s).initial_q.get(j.name, j.default),
                                 lambda d, v, j=j: self.item_dict(d)["initial_q"].__setitem__(j.name, float(v)))
                self.binder.bind(lock, f"lock {j.name}", lambda s, j=j: j.name in self.item(s).locked_joints,
                                 lambda d, v, j=j: _set_lock(self.item_dict(d), j.name, v))
                self.joint_sliders[j.name] = slider
                self.joint_locks[j.name] = lock

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        names = [r.name for r in spec.robots]
        before = names[: names.index(self.selected)] if self.selected in names else []
        set_options(self.mount, ["world"] + robot_frames(self.state.task, before))
        self._rebuild_joints(spec)
        for h in (self.source, self.base, self.mount, self.reference, self.rename, self.remove):
            h.disabled = self.selected == NONE


def _set_lock(r: dict, joint: str, locked: bool) -> None:
    locked_joints = [j for j in r["locked_joints"] if j != joint]
    if locked:
        locked_joints.append(joint)
    r["locked_joints"] = locked_joints
