"""Conversions at the GUI boundary: poses and quaternions, numbers typed as text.

Quaternions: task files and Pinocchio use xyzw, viser uses wxyz; this module
is the only place that swaps them. Angles are shown in degrees in the panels
and stored in radians in the task.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pinocchio as pin

from taskspec.solver.inspect import pose_to_se3
from taskspec.solver.model import Pose

DIGITS = 9
"""Gizmo poses are rounded to 1e-9 (m, rad): far below any physical meaning,
and it keeps float noise like 0.30000000000000004 out of saved files."""


def node_name(name: str) -> str:
    """A task name as a viser scene name: task names may contain '/' (robot frames), a separator there."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "__", name)


def se3_wxyz(M: pin.SE3) -> tuple[float, float, float, float]:
    q = pin.Quaternion(M.rotation).normalized()
    return (float(q.w), float(q.x), float(q.y), float(q.z))


def pose_wxyz_xyz(pose: Pose) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A task pose as viser's (wxyz, position)."""
    M = pose_to_se3(pose)
    return se3_wxyz(M), tuple(float(v) for v in M.translation)


def se3_from_wxyz(wxyz, xyz) -> pin.SE3:
    w, x, y, z = (float(v) for v in wxyz)
    R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return pin.SE3(R, np.asarray(xyz, dtype=float))


def _clean(v: float) -> float:
    r = round(float(v), DIGITS)
    return 0.0 if r == 0.0 else r  # no -0.0 in files


def gizmo_pose(wxyz, xyz, like: Pose | None = None) -> dict:
    """A gizmo's (wxyz, position) as a task pose (JSON dict), written in the
    rotation form of ``like``: quaternion if it had one, else roll-pitch-yaw,
    and no rotation at all when it is the identity and ``like`` had none."""
    M = se3_from_wxyz(wxyz, xyz)
    out: dict = {"xyz": [_clean(v) for v in M.translation]}
    if like is not None and np.max(np.abs(pose_to_se3(like).rotation - M.rotation)) < 1e-9:
        # a pure translation keeps the rotation exactly as the file had it
        if like.rpy is not None:
            out["rpy"] = list(like.rpy)
        if like.quat_xyzw is not None:
            out["quat_xyzw"] = list(like.quat_xyzw)
        return out
    if like is not None and like.quat_xyzw is not None:
        q = pin.Quaternion(M.rotation).normalized()
        out["quat_xyzw"] = [float(q.x), float(q.y), float(q.z), float(q.w)]
        return out
    rpy = [_clean(v) for v in pin.rpy.matrixToRpy(M.rotation)]
    if any(rpy) or (like is not None and like.rpy is not None):
        out["rpy"] = rpy
    return out


def rpy_degrees(pose: Pose) -> tuple[float, float, float]:
    """The pose's rotation as roll-pitch-yaw in degrees (for a panel)."""
    if pose.rpy is not None:
        rpy = pose.rpy
    elif pose.quat_xyzw is not None:
        rpy = pin.rpy.matrixToRpy(pose_to_se3(pose).rotation)
    else:
        rpy = (0.0, 0.0, 0.0)
    return tuple(math.degrees(float(a)) for a in rpy)


def parse_scalars(text: str) -> float | list[float]:
    """'0.5' -> 0.5; '0.007, 0.035' or '[0.007, 0.035]' -> a list; '1, 0; 0, 2' or '[[1, 0], [0, 2]]' -> a
    matrix (a list of rows).

    Raises ValueError with a readable reason."""
    s = text.strip()
    if not s:
        raise ValueError("empty: give a number, or one number per coordinate separated by commas")
    if ";" in s:  # a matrix, row by row: 'a, b; c, d' (a compliant contact's stiffness)
        rows = [parse_scalars(r) for r in s.split(";")]
        return [r if isinstance(r, list) else [r] for r in rows]
    if s.startswith("[["):
        try:
            m = json.loads(s)
        except json.JSONDecodeError:
            raise ValueError(f"'{text}' is not a matrix of numbers") from None
        if not all(isinstance(r, list) and r and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                     for x in r) for r in m):
            raise ValueError(f"'{text}' is not a matrix of numbers")
        return [[float(x) for x in r] for r in m]
    if not s.startswith("["):
        s = f"[{s}]"
    try:
        v = json.loads(s)
    except json.JSONDecodeError:
        raise ValueError(f"'{text}' is not a number or a comma-separated list of numbers") from None
    if not isinstance(v, list) or not v or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise ValueError(f"'{text}' is not a number or a comma-separated list of numbers")
    v = [float(x) for x in v]
    return v[0] if len(v) == 1 and not text.strip().startswith("[") else v


def format_scalars(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (list, tuple)) and v and isinstance(v[0], (list, tuple)):  # a matrix: rows split by ';'
        return "; ".join(", ".join(_num(x) for x in r) for r in v)
    if isinstance(v, (list, tuple)):
        return ", ".join(_num(x) for x in v) if len(v) != 1 else f"[{_num(v[0])}]"
    return _num(v)


def _num(x: float) -> str:
    return repr(float(x)) if not float(x).is_integer() else str(float(x))


def parse_optional_number(text: str) -> float | None:
    """'' -> None (the model's default), else a float."""
    s = text.strip()
    if not s:
        return None
    try:
        return float(s)
    except ValueError:
        raise ValueError(f"'{text}' is not a number (leave empty for the default)") from None


def parse_opening(text: str) -> dict | None:
    """'x y radius' [m] (commas allowed) -> a contact opening; '' -> none."""
    if not text.strip():
        return None
    v = parse_float_list(text.replace(",", " ").strip().replace(" ", ","))
    if len(v) != 3:
        raise ValueError(f"'{text}': give x y radius of the opening in f1 [m] (3 numbers), or leave it empty")
    return {"center": v[:2], "radius": v[2]}


def format_opening(o) -> str:
    """The inverse of :func:`parse_opening` ('' for none)."""
    return "" if o is None else " ".join(_num(x) for x in (*o.center, o.radius))


def parse_json(text: str, kind: type, what: str):
    try:
        v = json.loads(text) if text.strip() else kind()
    except json.JSONDecodeError as e:
        raise ValueError(f"{what}: not valid JSON ({e.msg})") from None
    if not isinstance(v, kind):
        raise ValueError(f"{what}: expected a JSON {kind.__name__}")
    return v


def parse_float_list(text: str) -> list[float]:
    """'0, 1.5, 3' -> [0.0, 1.5, 3.0] (always a list)."""
    v = parse_scalars(text)
    return v if isinstance(v, list) else [v]


def format_json(v) -> str:
    return json.dumps(v)


def display_scales(c) -> np.ndarray:
    """Per coordinate of compiled constraint ``c``: the factor to the unit the GUI shows, from the chart's
    unit (rad -> deg, m -> mm, anything else as it is). By unit, not by the chart's ``angular`` (the
    coordinates wrapped at +-pi): a rotation vector's components are radians that are not wrapped."""
    table = {"rad": 180.0 / np.pi, "m": 1000.0}
    return np.array([table.get(c.chart.unit(x), 1.0) for x in c.coords])
