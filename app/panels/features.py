"""Features panel: add, rename, remove; the object a feature frame is fixed
to, and its pose relative to that object.

"Add feature on this link" does in one step what a feature on a robot link
needs: an object fixed to the link (created and named after it, or the one
already there) and a feature on that object. The link is the one clicked in
the 3D view, or chosen from the list."""

from __future__ import annotations

import re

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import robot_frames

from .. import edits
from ..binding import PoseFields, set_options
from .common import NONE, ItemPanel


def link_object_name(link: str) -> str:
    """'panda/panda_hand' -> 'panda_hand' (a valid object name)."""
    short = link.split("/", 1)[-1] or link
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", short) or "link"


def add_feature_on_link(d: dict, link: str) -> tuple[str, str]:
    """Add to the task dict ``d`` a feature on robot frame ``link``, with the
    object it needs: the first object fixed to the link at its origin, or a
    new one named after the link. Returns (object, feature)."""
    obj = next((o for o in d["objects"] if o.get("parent") == link and _identity(o.get("pose"))), None)
    if obj is None:
        name = edits.unique_name([o["name"] for o in d["objects"]], link_object_name(link))
        obj = {"name": name, "parent": link}
        d["objects"].append(obj)
    feature = edits.unique_name([f["name"] for f in d["features"]], f"{obj['name']}_f")
    d["features"].append({"name": feature, "object": obj["name"]})
    return obj["name"], feature


def _identity(pose) -> bool:
    if not pose:
        return True
    return (all(v == 0 for v in pose.get("xyz") or (0, 0, 0)) and not any(pose.get("rpy") or ())
            and pose.get("quat_xyzw") in (None, [0, 0, 0, 1], (0, 0, 0, 1)))


class FeaturesPanel(ItemPanel):
    kind = "feature"
    key = "features"

    def __init__(self, gui, state, binder, refresh_all, *, current_object, on_added=None):
        super().__init__(gui, state, binder, refresh_all)
        self.on_added = on_added
        """called with (object, feature) after "Add feature on this link" (the tab selects both)"""
        self.link = gui.add_dropdown("robot link", (NONE,),
                                     hint="a link of a robot: click it in the 3D view, or choose it here")
        self.add_on_link = gui.add_button(
            "Add feature on this link",
            hint="a feature frame at the link's origin, on an object fixed to the link (created for you)")
        self.add = gui.add_button("Add feature", hint="a new feature frame on the object selected in Objects")
        self.add_rename_remove(edits.rename_feature, edits.remove_feature)
        gui.add_divider()
        self.object = binder.bind(gui.add_dropdown("object", (NONE,)), "feature object",
                                  lambda s: self.item(s).object,
                                  lambda d, v: self.item_dict(d).__setitem__("object", v))
        self.pose = PoseFields(gui, binder, "feature pose", lambda s: self.item(s).pose,
                               lambda d: self.item_dict(d)["pose"])

        self.add_extra_fields({"name", "object", "pose"})

        def do_add(_):
            obj = current_object()
            name = edits.unique_name([f.name for f in state.spec.features], f"{obj}_f" if obj else "feature")
            if binder.edit(f"add feature {name}", lambda d: d["features"].append({"name": name, "object": obj})):
                self.choose(name)

        def do_add_on_link(_):
            self.add_feature_on_link(self.link.value)

        self.add.on_click(do_add)
        self.add_on_link.on_click(do_add_on_link)

    def add_feature_on_link(self, link: str) -> bool:
        if link in ("", NONE):
            self.state.say("choose a robot link first (click one in the 3D view)", error=True,
                           origin=self.binder.origin)
            return False
        made: list[tuple[str, str]] = []
        if not self.binder.edit(f"add feature on {link}", lambda d: made.append(add_feature_on_link(d, link))):
            return False
        obj, feature = made[-1]
        self.choose(feature)
        if self.on_added is not None:
            self.on_added(obj, feature)
        self.state.say(f"added feature {feature} on {link} (object {obj}, fixed to the link)",
                       origin=self.binder.origin)
        return True

    def show_link(self, link: str) -> None:
        """The link clicked in the 3D view becomes the one to add on."""
        options = tuple(self.link.options)
        if link in options:
            set_options(self.link, options, link)

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        set_options(self.object, [o.name for o in spec.objects] or [NONE])
        links = robot_frames(self.state.task)
        current = self.link.value if self.link.value in links else (links[0] if links else NONE)
        set_options(self.link, links or [NONE], current)
        self.add_on_link.disabled = not links
        for h in (self.object, self.rename, self.remove):
            h.disabled = self.selected == NONE
