"""Objects panel: add, rename, remove; parent (world or any frame of any
robot), pose, shape and its dimensions, colour."""

from __future__ import annotations

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import robot_frames

from .. import edits
from ..binding import PoseFields, set_options
from .common import NONE, ItemPanel

SHAPES = ("none", "box", "plane", "cylinder", "sphere", "mesh")
_DEFAULT_SHAPE = {
    "box": {"type": "box", "size": [0.05, 0.05, 0.05]},
    "plane": {"type": "plane", "size": [0.4, 0.4]},
    "cylinder": {"type": "cylinder", "radius": 0.02, "length": 0.1},
    "sphere": {"type": "sphere", "radius": 0.02},
    "mesh": {"type": "mesh", "file": "assets/", "scale": 1.0},
}


class ObjectsPanel(ItemPanel):
    kind = "object"
    key = "objects"

    def __init__(self, gui, state, binder, refresh_all):
        super().__init__(gui, state, binder, refresh_all)
        self.add = gui.add_button("Add object", hint="a new object at the world origin")
        self.add_rename_remove(edits.rename_object, edits.remove_object)
        gui.add_divider()
        b = binder
        self.parent = b.bind(gui.add_dropdown("parent", ("world",), hint="world, or any frame of any robot"),
                             "object parent", lambda s: self.item(s).parent,
                             lambda d, v: self.item_dict(d).__setitem__("parent", v))
        self.pose = PoseFields(gui, b, "object pose", lambda s: self.item(s).pose, lambda d: self.item_dict(d)["pose"])
        self.shape = b.bind(gui.add_dropdown("shape", SHAPES), "object shape",
                            lambda s: self.item(s).shape.type if self.item(s).shape else "none",
                            lambda d, v: self._set_shape(self.item_dict(d), v))
        shape_get = self._shape_field

        def shape_put(field, cast):
            return lambda d, v: self.item_dict(d)["shape"].__setitem__(field, cast(v))

        vec = lambda v: [float(x) for x in v]  # noqa: E731
        self.size3 = b.bind(gui.add_vector3("box size [m]", (0.05, 0.05, 0.05), step=1e-4), "box size",
                            shape_get("box", "size"), shape_put("size", vec))
        self.size2 = b.bind(gui.add_vector2("plane size [m]", (0.4, 0.4), step=1e-4), "plane size",
                            shape_get("plane", "size"), shape_put("size", vec))
        self.radius = b.bind(gui.add_number("radius [m]", 0.02, step=1e-4), "shape radius",
                             shape_get(("cylinder", "sphere"), "radius"), shape_put("radius", float))
        self.length = b.bind(gui.add_number("length [m]", 0.1, step=1e-4), "cylinder length",
                             shape_get("cylinder", "length"), shape_put("length", float))
        self.mesh_file = b.bind(gui.add_text("mesh file", "", hint="path under assets/"), "mesh file",
                                shape_get("mesh", "file"), shape_put("file", str))
        self.mesh_scale = b.bind(gui.add_number("mesh scale", 1.0, step=1e-3), "mesh scale",
                                 shape_get("mesh", "scale"), shape_put("scale", float))
        self.color = b.bind(gui.add_rgb("colour", (153, 153, 166)), "object colour",
                            lambda s: tuple(round(c * 255) for c in self.item(s).color),
                            lambda d, v: self.item_dict(d).__setitem__("color", [c / 255 for c in v]))

        self.add_extra_fields({"name", "parent", "pose", "shape", "color"})

        def do_add(_):
            name = edits.unique_name([o.name for o in state.spec.objects], "object")
            if binder.edit(f"add object {name}", lambda d: d["objects"].append({"name": name})):
                self.choose(name)

        self.add.on_click(do_add)

    def _shape_field(self, types, field):
        types = (types,) if isinstance(types, str) else types

        def get(spec):
            shape = self.item(spec).shape
            if shape is None or shape.type not in types:
                return None
            v = getattr(shape, field)
            return tuple(v) if isinstance(v, (list, tuple)) else v

        return get

    @staticmethod
    def _set_shape(o: dict, kind: str) -> None:
        current = o.get("shape")
        if kind == "none":
            o["shape"] = None
        elif not current or current["type"] != kind:
            o["shape"] = dict(_DEFAULT_SHAPE[kind])

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        set_options(self.parent, ["world"] + robot_frames(self.state.task))
        try:
            shape = self.item(spec).shape
        except LookupError:
            shape = None
        kind = shape.type if shape else None
        self.size3.visible = kind == "box"
        self.size2.visible = kind == "plane"
        self.radius.visible = kind in ("cylinder", "sphere")
        self.length.visible = kind == "cylinder"
        self.mesh_file.visible = self.mesh_scale.visible = kind == "mesh"
        for h in (self.parent, self.shape, self.color, self.rename, self.remove):
            h.disabled = self.selected == NONE
