"""Robots: find their URDFs, load them, and append them into one model.

PyPI's ``example-robot-data`` ships URDF, SRDF and meshes only (no Python
module) under ``<site-packages>/cmeel.prefix/share/example-robot-data/robots``;
:func:`erd_robots_dir` finds that folder, once.

Every robot's joints and frames are renamed ``<robot>/<name>`` and appended
with ``pin.appendModel`` into ONE Pinocchio model, so cooperating robots and
mobile manipulators share one configuration vector q and one QP.
"""

from __future__ import annotations

import functools
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import Issue, RobotNotFound, TaskError
from .poses import pose_to_se3
from .spec import RobotSpec

PROJECT_ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class CatalogEntry:
    urdf: str
    srdf: str | None = None
    reference: str | None = None
    end_effector: str | None = None
    base: str = "fixed"
    description: str = ""


CATALOG: dict[str, CatalogEntry] = {
    "panda": CatalogEntry("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf",
                          "default", "panda_hand_tcp", description="Franka Emika Panda, 7 DOF + gripper"),
    "ur3": CatalogEntry("ur_description/urdf/ur3_robot.urdf", None, None, "tool0", description="Universal Robots UR3"),
    "ur5": CatalogEntry("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf", None, "tool0",
                        description="Universal Robots UR5, 6 DOF"),
    "ur10": CatalogEntry("ur_description/urdf/ur10_robot.urdf", None, None, "tool0", description="Universal Robots UR10"),
    "xarm7": CatalogEntry("xarm_description/urdf/xarm7.urdf", "xarm_description/srdf/xarm7.srdf", None, "link_eef",
                          description="UFactory xArm 7"),
    "kinova": CatalogEntry("kinova_description/robots/kinova.urdf", "kinova_description/srdf/kinova.srdf", None,
                           "j2s6s200_end_effector", description="Kinova Jaco 2, 6 DOF (continuous joints)"),
    "z1": CatalogEntry("z1_description/urdf/z1.urdf", "z1_description/srdf/z1.srdf", None, "gripperMover",
                       description="Unitree Z1"),
    "talos_arm": CatalogEntry("talos_data/robots/talos_left_arm.urdf", None, None, "gripper_left_joint",
                              description="PAL Talos left arm, 7 DOF"),
    "talos": CatalogEntry("talos_data/robots/talos_reduced.urdf", "talos_data/srdf/talos.srdf", "half_sitting",
                          "gripper_left_joint", base="free-flyer", description="PAL Talos humanoid (reduced)"),
    "tiago": CatalogEntry("tiago_description/robots/tiago_no_hand.urdf", None, None, "arm_tool_link",
                          description="PAL TIAGo"),
    "baxter": CatalogEntry("baxter_description/urdf/baxter.urdf", None, None, "left_gripper", description="Rethink Baxter"),
    "so101": CatalogEntry("so_arm_description/urdf/so101.urdf", None, None, "gripper_frame_link", description="SO-101 arm"),
}
"""Robots of example-robot-data by short name. There is no KUKA model in it."""


@functools.cache
def erd_robots_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data."""
    candidates = []
    for entry in sys.path:
        candidates.append(Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots")
    candidates.append(Path(sys.prefix) / "share" / "example-robot-data" / "robots")
    env = os.environ.get("EXAMPLE_ROBOT_DATA_MODEL_DIR")
    if env:
        candidates.insert(0, Path(env))
    for c in candidates:
        if c.is_dir():
            return c
    raise RobotNotFound("example-robot-data is not installed (no cmeel.prefix/share/example-robot-data/robots)")


def resolve_source(source: str) -> tuple[Path, Path | None, list[str], CatalogEntry | None]:
    """(urdf, srdf or None, package_dirs, catalog entry) for a robot source."""
    if source.startswith("example-robot-data:"):
        key = source.split(":", 1)[1]
        entry = CATALOG.get(key)
        if entry is None:
            raise RobotNotFound(f"unknown example-robot-data robot '{key}'; known: {', '.join(sorted(CATALOG))}")
        root = erd_robots_dir()
        srdf = root / entry.srdf if entry.srdf else None
        # URDFs say package://example-robot-data/robots/...: the package dir is share/.
        return root / entry.urdf, srdf, [str(root.parent.parent), str(root)], entry
    path = (PROJECT_ROOT / source).resolve()
    if not path.is_file():
        raise RobotNotFound(f"URDF '{source}' not found (looked at {path})")
    return path, None, [str(path.parent), str(PROJECT_ROOT / "assets")], None


@dataclass
class RobotSystem:
    """All robots of a task in one Pinocchio model."""

    model: pin.Model
    q0: np.ndarray
    robot_names: list[str]
    urdfs: dict[str, tuple[Path, list[str]]]


def _prefix(model: pin.Model, prefix: str) -> None:
    """Rename joints and frames '<prefix>/<name>'. Some URDFs (z1) give a joint
    and a link the same name; a later duplicate becomes '<name>~2' so that every
    frame name is unique (appendModel and task files look frames up by name)."""
    for i in range(1, model.njoints):
        model.names[i] = f"{prefix}/{model.names[i]}"
    names = [f.name for f in model.frames]
    body = pin.FrameType.BODY
    order = sorted(range(len(names)), key=lambda i: model.frames[i].type != body)  # links keep their name
    seen: dict[str, int] = {}
    for i in order:
        f = model.frames[i]
        if f.name == "universe":
            continue
        name = f"{prefix}/{f.name}"
        seen[name] = seen.get(name, 0) + 1
        f.name = name if seen[name] == 1 else f"{name}~{seen[name]}"
        model.frames[i] = f


def _load_one(spec: RobotSpec, path: str) -> tuple[pin.Model, np.ndarray, tuple[Path, list[str]], list[int]]:
    try:
        urdf, srdf, package_dirs, entry = resolve_source(spec.source)
    except RobotNotFound as e:
        raise RobotNotFound([Issue(f"{path}.source", i.message) for i in e.issues]) from None
    try:
        if spec.base == "free-flyer":
            model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
        else:
            model = pin.buildModelFromUrdf(str(urdf))
    except Exception as e:  # pinocchio raises plain RuntimeError/ValueError
        raise TaskError([Issue(f"{path}.source", f"cannot load URDF {urdf}: {e}")]) from None
    q = pin.neutral(model)
    reference = spec.reference if spec.reference is not None else (entry.reference if entry else None)
    if reference and srdf is not None and srdf.is_file():
        pin.loadReferenceConfigurations(model, str(srdf), False)
        if model.referenceConfigurations.__contains__(reference):
            q = model.referenceConfigurations[reference].copy()
        elif spec.reference is not None:
            raise TaskError([Issue(f"{path}.reference", f"no reference configuration '{reference}' in {srdf.name}")])
    elif spec.reference is not None:
        raise TaskError([Issue(f"{path}.reference", "this robot has no SRDF with reference configurations")])
    if spec.base == "free-flyer":
        # base_pose places the robot's origin frame, as for a fixed base; the
        # reference configuration's root pose (e.g. half_sitting's pelvis
        # height) is relative to it.
        root = pin.XYZQUATToSE3(q[:7])
        q[:7] = pin.SE3ToXYZQUAT(pose_to_se3(spec.base_pose) * root)
    for jname, value in spec.initial_q.items():
        if not model.existJointName(jname):
            raise TaskError([Issue(f"{path}.initial_q.{jname}", f"no joint '{jname}' in {spec.name}")])
        j = model.joints[model.getJointId(jname)]
        if j.nq == 1:
            q[j.idx_q] = value
        elif j.nq == 2 and j.nv == 1:  # continuous joint: (cos, sin)
            q[j.idx_q : j.idx_q + 2] = (np.cos(value), np.sin(value))
        else:
            raise TaskError([Issue(f"{path}.initial_q.{jname}", "only 1-DOF joints take a number")])
    lock_ids = []
    for i, jname in enumerate(spec.locked_joints):
        if not model.existJointName(jname):
            raise TaskError([Issue(f"{path}.locked_joints[{i}]", f"no joint '{jname}' in {spec.name}")])
        lock_ids.append(model.getJointId(jname))
    if lock_ids:
        reduced = pin.buildReducedModel(model, lock_ids, q)
        q = _reduce_q(q, model, reduced)
        model = reduced
    return model, q, (urdf, package_dirs), lock_ids


def _reduce_q(q_full: np.ndarray, full: pin.Model, reduced: pin.Model) -> np.ndarray:
    """The configuration of the kept joints (buildReducedModel keeps names)."""
    out = pin.neutral(reduced)
    for jid in range(1, reduced.njoints):
        fj = full.joints[full.getJointId(reduced.names[jid])]
        rj = reduced.joints[jid]
        out[rj.idx_q : rj.idx_q + rj.nq] = q_full[fj.idx_q : fj.idx_q + fj.nq]
    return out


_CACHE: dict[str, RobotSystem] = {}


def build_system(robots: list[RobotSpec]) -> RobotSystem:
    """One Pinocchio model for all robots (cached by their specs: the GUI
    recompiles on every edit, and loading a URDF costs ~100 ms)."""
    key = "|".join(r.model_dump_json() for r in robots)
    cached = _CACHE.get(key)
    if cached is not None:
        return RobotSystem(cached.model, cached.q0.copy(), list(cached.robot_names), cached.urdfs)
    model = pin.Model()
    qs: list[np.ndarray] = []
    urdfs: dict[str, tuple[Path, list[str]]] = {}
    for i, spec in enumerate(robots):
        m, q, src, _ = _load_one(spec, f"robots[{i}]")
        _prefix(m, spec.name)
        urdfs[spec.name] = src
        if spec.mount == "world":
            parent = 0
        else:
            if not model.existFrame(spec.mount):
                raise TaskError([Issue(f"robots[{i}].mount", f"no frame '{spec.mount}'")])
            parent = model.getFrameId(spec.mount)
        placement = pin.SE3.Identity() if spec.base == "free-flyer" else pose_to_se3(spec.base_pose)
        try:
            model = pin.appendModel(model, m, parent, placement)
        except (ValueError, RuntimeError) as e:
            raise TaskError([Issue(f"robots[{i}].source", f"cannot append '{spec.name}': {e}")]) from None
        qs.append(q)
    q0 = np.concatenate(qs) if qs else np.zeros(0)
    system = RobotSystem(model, q0, [r.name for r in robots], urdfs)
    _CACHE[key] = system
    return build_system(robots)


def joint_limits(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per velocity coordinate: (q lower, q upper, index into q, velocity limit).

    Only 1-DOF joints (nq == nv == 1) have position limits; other coordinates
    (free-flyer, continuous joints) get +-inf."""
    nv = model.nv
    lo = np.full(nv, -np.inf)
    hi = np.full(nv, np.inf)
    iq = np.full(nv, -1, dtype=int)
    vmax = np.asarray(model.velocityLimit, dtype=float).copy()
    for j in model.joints[1:]:
        if j.nq == 1 and j.nv == 1:
            lo[j.idx_v] = model.lowerPositionLimit[j.idx_q]
            hi[j.idx_v] = model.upperPositionLimit[j.idx_q]
            iq[j.idx_v] = j.idx_q
    # URDFs without limits report huge or zero numbers: treat as unbounded.
    vmax[~np.isfinite(vmax) | (vmax <= 0) | (vmax > 1e6)] = np.inf
    bad = ~(np.isfinite(lo) & np.isfinite(hi)) | (lo >= hi) | (np.abs(lo) > 1e6) | (np.abs(hi) > 1e6)
    lo[bad] = -np.inf
    hi[bad] = np.inf
    return lo, hi, iq, vmax
