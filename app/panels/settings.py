"""Settings panel: control (dt, duration, QP solver, damping, limits),
posture (redundancy resolution, paper V), the simulated force sensor, and a
JSON editor for each section of the task model no panel edits field by
field (none today: phases and transitions have the Phases tab, sensors,
uncertainties and estimators the Sensing tab; a section the model gains
gets one until it has a panel).

Each field is bound under its JSON path (``control.dt``...), so a test can
check that every field of these sections has a widget. ``control.mode`` is
in the simulation panel, next to Play; the plant chooser (a registered
plant's name, written to the task's ``plant``; a new plant starts the run
again, one that cannot run the task is refused and the run goes on where it
was) is the first folder here, and its settings are in the ``plant`` JSON
editor."""

from __future__ import annotations

import json

import qpsolvers

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import kinds
from taskspec.solver.model import ControlSpec

from ..runstate import DEFAULT_PLANT, plant_name
from ..binding import Binder
from ..convert import format_json, parse_json, parse_optional_number

CONTROL_NUMBERS = (
    # field, label, step, hint
    ("dt", "dt [s]", 1e-4, "control period"),
    ("duration", "duration [s]", 1e-3, "the run pauses here (taskspec run stops)"),
    ("damping", "damping", 1e-7, "Tikhonov term per level, W_q weighted"),
    ("lm_damping", "LM damping", 1e-3, "Levenberg-Marquardt term: unreachable targets do not drive large velocities"),
    ("limit_gain", "limit gain", 1e-3, "fraction of the distance to a position limit allowed per tick"),
    ("velocity_scale", "velocity scale", 1e-3, "fraction of the URDF velocity limits"),
    ("acceleration_limit", "acceleration limit", 1e-2, "[rad/s^2, m/s^2] acceleration and torque modes"),
    ("torque_scale", "torque scale", 1e-3, "fraction of the URDF effort limits (torque mode)"),
)

CONTROL_INTEGERS = (
    ("max_ticks", "max ticks", "the longest run (duration / dt) the file may ask for"),
    ("max_priority_levels", "max priority levels", "the most priority levels the file may use"),
    ("max_transitions", "max transitions", "the most phase transitions the file may list"),
)


def _set(*path):
    def put(d, v):
        node = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = v

    return put


def _get(*path):
    def get(spec):
        node = spec
        for key in path:
            node = getattr(node, key)
        return node

    return get


def plant_names() -> tuple[str, ...]:
    """The registered plants, the default (kinematic) first."""
    return tuple(sorted(kinds("plant"), key=lambda p: (p != DEFAULT_PLANT, p))) or (DEFAULT_PLANT,)


def _put_plant(d: dict, name: str) -> None:
    """The task's ``plant`` for a choice: the default is no ``plant`` at all; the plant it has
    already keeps its settings."""
    current = d.get("plant") or {"type": DEFAULT_PLANT}
    if current.get("type") != name:
        d["plant"] = None if name == DEFAULT_PLANT else {"type": name}


class SettingsPanel:
    def __init__(self, gui, binder: Binder):
        b = binder
        with gui.add_folder("plant"):
            self.plant = b.bind(gui.add_dropdown("plant", plant_names(), initial_value=DEFAULT_PLANT,
                                                 hint="what carries out the commands: the task's model (kinematic) "
                                                      "or rigid-body physics (mujoco); a new plant starts the run "
                                                      "again at t = 0"),
                                "plant", plant_name, _put_plant)
        self.control = {}
        with gui.add_folder("control"):
            for field, label, step, hint in CONTROL_NUMBERS:
                if field not in ControlSpec.model_fields:
                    continue
                self.control[field] = b.bind(
                    gui.add_number(label, float(ControlSpec.model_fields[field].default), step=step, hint=hint),
                    f"control.{field}", _get("control", field),
                    lambda d, v, field=field: _set("control", field)(d, float(v)))
            for field, label, hint in CONTROL_INTEGERS:
                if field not in ControlSpec.model_fields:
                    continue
                self.control[field] = b.bind(
                    gui.add_number(label, int(ControlSpec.model_fields[field].default), step=1, hint=hint),
                    f"control.{field}", _get("control", field),
                    lambda d, v, field=field: _set("control", field)(d, int(v)))
            solvers = tuple(dict.fromkeys(["piqp", *qpsolvers.available_solvers]))
            self.control["solver"] = b.bind(gui.add_dropdown("QP solver", solvers), "control.solver",
                                            _get("control", "solver"), _set("control", "solver"))
            self.control["shortcut"] = b.bind(
                gui.add_checkbox("closed-form shortcut", True, hint="skip the QP when no bound is active"),
                "control.shortcut", _get("control", "shortcut"),
                lambda d, v: _set("control", "shortcut")(d, bool(v)))
        self.dt, self.duration = self.control["dt"], self.control["duration"]

        self.posture = {}
        with gui.add_folder("posture (redundancy)"):
            p = self.posture
            p["weight"] = b.bind(gui.add_number("weight", 1.0, step=1e-3), "posture.weight",
                                 _get("posture", "weight"), lambda d, v: _set("posture", "weight")(d, float(v)))
            p["gain"] = b.bind(gui.add_number("gain [1/s]", 1.0, step=1e-3), "posture.gain",
                               _get("posture", "gain"), lambda d, v: _set("posture", "gain")(d, float(v)))
            p["gain_d"] = b.bind(gui.add_text("gain K_D [1/s]", "", hint="empty: 2 sqrt(gain)"), "posture.gain_d",
                                 lambda s: "" if s.posture.gain_d is None else repr(s.posture.gain_d),
                                 lambda d, v: _set("posture", "gain_d")(d, parse_optional_number(v)),
                                 same=_same_opt)
            p["priority"] = b.bind(gui.add_text("priority", "", hint="empty: a level below every constraint"),
                                   "posture.priority",
                                   lambda s: "" if s.posture.priority is None else str(s.posture.priority),
                                   lambda d, v: _set("posture", "priority")(d, _opt_int(v)), same=_same_opt)
            p["rest"] = b.bind(gui.add_text("rest", "{}", multiline=True, hint='JSON {"<robot>/<joint>": q}'),
                               "posture.rest", lambda s: format_json(s.posture.rest),
                               lambda d, v: _set("posture", "rest")(d, parse_json(v, dict, "rest")), same=_same_dict)
            p["joint_weights"] = b.bind(
                gui.add_text("joint weights", "{}", multiline=True, hint='JSON {"<robot>/<joint>": W_q entry}'),
                "posture.joint_weights", lambda s: format_json(s.posture.joint_weights),
                lambda d, v: _set("posture", "joint_weights")(d, parse_json(v, dict, "joint weights")),
                same=_same_dict)

        self.sensor = {}
        with gui.add_folder("force sensor (simulated)"):
            path = ("simulation", "force_sensor")
            for field, label, step, cast in (("noise_std", "noise std [N]", 1e-3, float),
                                             ("filter_time_constant", "filter time constant [s]", 1e-4, float),
                                             ("seed", "seed", 1, int)):
                self.sensor[field] = b.bind(
                    gui.add_number(label, cast(0), step=step), f"simulation.force_sensor.{field}",
                    _get(*path, field), lambda d, v, field=field, cast=cast: _set(*path, field)(d, cast(v)))

        self.unpanelled = {}
        """JSON editors of the task's sections without a panel of their own (what the model gains)"""
        extra = [k for k in TaskSpec.model_fields if k not in PANELLED]
        if extra:
            with gui.add_folder(f"{', '.join(extra)} (JSON)", expand_by_default=False):
                for key in extra:
                    desc = TaskSpec.model_fields[key].description or f"the task's '{key}' as JSON"
                    self.unpanelled[key] = b.bind(
                        gui.add_text(key, "[]", multiline=True, hint=desc), key,
                        lambda s, key=key: _json_value(getattr(s, key)),
                        lambda d, v, key=key: d.__setitem__(key, _parse_any_json(v, key)), same=_same_any_json)


PANELLED = {"format", "name", "description", "robots", "objects", "features", "constraints", "posture", "control",
            "simulation", "phases", "transitions", "sensors", "uncertainties", "estimators"}
"""TaskSpec fields the panels edit field by field (phases and transitions: the Phases tab; sensors,
uncertainties, estimators: the Sensing tab)"""


def _dump(v):
    if hasattr(v, "model_dump"):
        return v.model_dump(mode="json", exclude_defaults=True, by_alias=True)
    if isinstance(v, dict):
        return {k: _dump(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_dump(x) for x in v]
    return v


def _json_value(v) -> str:
    return json.dumps(_dump(v), indent=1)


def _parse_any_json(text: str, what: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{what}: not valid JSON ({e.msg})") from None


def _same_any_json(a: str, b: str) -> bool:
    try:
        return json.loads(a) == json.loads(b)
    except ValueError:
        return False


def _opt_int(text: str):
    v = parse_optional_number(text)
    if v is None:
        return None
    if not float(v).is_integer():
        raise ValueError(f"priority must be a whole number, got {text!r}")
    return int(v)


def _same_opt(a: str, b: str) -> bool:
    try:
        return parse_optional_number(a) == parse_optional_number(b)
    except ValueError:
        return False


def _same_dict(a: str, b: str) -> bool:
    try:
        return parse_json(a, dict, "") == parse_json(b, dict, "")
    except ValueError:
        return False
