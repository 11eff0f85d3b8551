"""Sensing tab, the simulated truth: where an object really is (unknown to
the controller; contacts and sensors see it): a constant offset (x y z,
roll pitch yaw in the object's modelled frame), a motion (constant velocity
with an optional seeded jitter, or a sine), and its real shape.
"""

from __future__ import annotations

from taskspec.solver import TaskSpec
from taskspec.solver.model import Pose

from ..binding import PoseFields
from .common import ItemPanel

MOTIONS = ("none", "constant_velocity", "sine")
REAL_SHAPES = ("as modelled", "differs")


def _vec(v) -> list[float]:
    return [float(x) for x in v]


class TruthPanel(ItemPanel):
    """Where an object really is: a constant offset (x y z, roll pitch yaw
    in the object's modelled frame), a motion (constant velocity with an
    optional seeded jitter, or a sine), and its real shape. Unknown to the
    controller; contacts and sensors see it."""

    kind = "object"
    key = "objects"

    def __init__(self, gui, state, binder, refresh_all):
        super().__init__(gui, state, binder, refresh_all)
        odict = self.item_dict
        self.has = binder.bind(gui.add_checkbox("the real object differs from the model", False,
                                                hint="off: the real object is the modelled one (no truth)"),
                               "truth", lambda s: self.item(s).truth is not None,
                               lambda d, v: odict(d).__setitem__("truth", (odict(d).get("truth") or {}) if v else None))
        self.offset_folder = gui.add_folder("offset Delta (object's modelled frame)")
        with self.offset_folder:
            self.offset = PoseFields(gui, binder, "truth offset", lambda s: (self.truth(s).offset or Pose()),
                                     self._offset_dict)
        self.motion_folder = gui.add_folder("motion")
        with self.motion_folder:
            self._motion_fields()
        self.shape_folder = gui.add_folder("real shape")
        with self.shape_folder:
            self._shape_fields()

    # -- access

    def truth(self, spec: TaskSpec):
        """The selected object's truth (LookupError: it has none)."""
        t = self.item(spec).truth
        if t is None:
            raise LookupError("no truth")
        return t

    def truth_dict(self, d: dict) -> dict:
        o = self.item_dict(d)
        if o.get("truth") is None:
            o["truth"] = {}
        return o["truth"]

    def _offset_dict(self, d: dict) -> dict:
        t = self.truth_dict(d)
        if t.get("offset") is None:
            t["offset"] = {"xyz": [0.0, 0.0, 0.0]}
        return t["offset"]

    # -- the sections' widgets

    def _motion_fields(self) -> None:
        """The motion's type, and the fields of a constant velocity (with its jitter) and of a sine."""
        gui, b, truth, tdict = self.gui, self.binder, self.truth, self.truth_dict

        def mget(kind, field, wrap=lambda v: v):
            def get(spec):
                m = truth(spec).motion
                return None if m is None or m.type != kind else wrap(getattr(m, field))
            return get

        def mput(field, cast=lambda v: v):
            return lambda d, v: tdict(d)["motion"].__setitem__(field, cast(v))

        def vector(label, what, kind, field):
            return b.bind(gui.add_vector3(label, (0.0, 0.0, 0.0), step=1e-4), what, mget(kind, field, tuple),
                          mput(field, _vec))

        self.motion = b.bind(gui.add_dropdown("motion", MOTIONS, hint="chi(t) = offset + motion(t)"),
                             "truth motion", lambda s: truth(s).motion.type if truth(s).motion else "none",
                             lambda d, v: self._set_motion(tdict(d), v))
        cv = "constant_velocity"
        self.cv = {
            "xyz": vector("velocity xyz [m/s]", "truth motion xyz", cv, "xyz"),
            "rpy": vector("rates rpy [rad/s]", "truth motion rpy", cv, "rpy"),
            "jitter_xyz": vector("jitter xyz [m/s^1.5]", "truth motion jitter_xyz", cv, "jitter_xyz"),
            "jitter_rpy": vector("jitter rpy [rad/s^1.5]", "truth motion jitter_rpy", cv, "jitter_rpy"),
            "seed": b.bind(gui.add_number("jitter seed", 0, step=1), "truth motion seed", mget(cv, "seed"),
                           mput("seed", int)),
        }
        self.sine = {
            "xyz": vector("amplitude xyz [m]", "truth sine xyz", "sine", "xyz"),
            "rpy": vector("amplitude rpy [rad]", "truth sine rpy", "sine", "rpy"),
            "period": b.bind(gui.add_number("period [s]", 1.0, step=1e-3), "truth sine period",
                             mget("sine", "period"), mput("period", float)),
            "phase": b.bind(gui.add_number("phase [rad]", 0.0, step=1e-3), "truth sine phase",
                            mget("sine", "phase"), mput("phase", float)),
        }

    def _shape_fields(self) -> None:
        """As modelled or not, and the dimensions of every shape type."""
        gui, b, truth, tdict = self.gui, self.binder, self.truth, self.truth_dict

        def sget(types, field, wrap=lambda v: v):
            types = (types,) if isinstance(types, str) else types

            def get(spec):
                sh = truth(spec).shape
                return None if sh is None or sh.type not in types else wrap(getattr(sh, field))
            return get

        def sput(field, cast):
            return lambda d, v: tdict(d)["shape"].__setitem__(field, cast(v))

        self.real_shape = b.bind(gui.add_dropdown("real shape", REAL_SHAPES,
                                                  hint="differs: same type as the modelled shape, other dimensions"),
                                 "truth shape", lambda s: REAL_SHAPES[truth(s).shape is not None],
                                 lambda d, v: self._set_shape(self.item_dict(d), tdict(d), v))
        self.size3 = b.bind(gui.add_vector3("real box size [m]", (0.05, 0.05, 0.05), step=1e-4),
                            "truth box size", sget("box", "size", tuple), sput("size", _vec))
        self.size2 = b.bind(gui.add_vector2("real plane size [m]", (0.4, 0.4), step=1e-4),
                            "truth plane size", sget("plane", "size", tuple), sput("size", _vec))
        self.radius = b.bind(gui.add_number("real radius [m]", 0.02, step=1e-4), "truth shape radius",
                             sget(("cylinder", "sphere"), "radius"), sput("radius", float))
        self.length = b.bind(gui.add_number("real length [m]", 0.1, step=1e-4), "truth cylinder length",
                             sget("cylinder", "length"), sput("length", float))
        self.mesh_file = b.bind(gui.add_text("real mesh file", "", hint="path under assets/"), "truth mesh file",
                                sget("mesh", "file"), sput("file", str))
        self.mesh_scale = b.bind(gui.add_number("real mesh scale", 1.0, step=1e-3), "truth mesh scale",
                                 sget("mesh", "scale"), sput("scale", float))

    @staticmethod
    def _set_motion(t: dict, kind: str) -> None:
        current = t.get("motion")
        if kind == "none":
            t["motion"] = None
        elif not current or current.get("type") != kind:
            t["motion"] = {"type": kind} if kind == "constant_velocity" else {"type": kind, "period": 1.0}

    @staticmethod
    def _set_shape(o: dict, t: dict, choice: str) -> None:
        """'differs' starts from a copy of the modelled shape (refused, with the schema's reason, if there is none)."""
        if choice == REAL_SHAPES[0]:
            t["shape"] = None
        elif t.get("shape") is None:
            if o.get("shape") is None:
                raise ValueError(f"truth.shape: object '{o['name']}' has no modelled shape to differ from")
            t["shape"] = dict(o["shape"])

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        try:
            o = self.item(spec)
        except LookupError:
            o = None
        t = o.truth if o is not None else None
        for f in (self.offset_folder, self.motion_folder, self.shape_folder):
            f.visible = t is not None
        mtype = t.motion.type if (t is not None and t.motion is not None) else None
        for h in self.cv.values():
            h.visible = mtype == "constant_velocity"
        for h in self.sine.values():
            h.visible = mtype == "sine"
        kind = t.shape.type if (t is not None and t.shape is not None) else None
        self.size3.visible = kind == "box"
        self.size2.visible = kind == "plane"
        self.radius.visible = kind in ("cylinder", "sphere")
        self.length.visible = kind == "cylinder"
        self.mesh_file.visible = self.mesh_scale.visible = kind == "mesh"
        self.has.disabled = o is None
