"""Robots in one model: every robot of a task loaded (from its URDF, reduced
by its locked joints, on a fixed, free-flyer or planar base, mounted on the
world or on a frame of a robot listed before it), its joints and frames
renamed ``<robot>/<name>``, and all of them appended with ``pin.appendModel``
into ONE Pinocchio model, so cooperating robots and mobile manipulators share
one configuration vector q and one QP.

Model cache
-----------

:func:`build_system` keeps the last :data:`CACHE_SIZE` (16) models, keyed on
what builds them (:func:`_cache_key`): each robot's name (the frame prefix),
source, base, mount, base_pose, locked_joints, and for locked joints only
their initial_q values and the reference (buildReducedModel bakes them in).
Free joints' initial_q and the reference of an unlocked robot only shape q0,
which is recomputed from the cached unreduced model on every call.
"""

from __future__ import annotations

import json
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ...spec.errors import Issue, RobotNotFound, TaskError, did_you_mean
from ...spec.task import RobotSpec
from ..poses import pose_to_se3
from .assembly import collision_geometry, mount_of, prefix_names
from .catalog import CatalogEntry, check_robot_meshes, resolve_source

@dataclass
class RobotSystem:
    """All robots of a task in one Pinocchio model."""

    model: pin.Model
    q0: np.ndarray
    robot_names: list[str]
    urdfs: dict[str, tuple[Path, list[str]]]
    _cached: _CachedSystem | None = field(default=None, repr=False, compare=False)

    def collision_model(self) -> pin.GeometryModel:
        """The robots' collision geometry (their URDFs' ``<collision>`` elements, meshes through the
        package folders), aligned with ``model``: each object's ``parentJoint`` and ``placement`` refer to
        this model's joints, names are ``<robot>/<name>``. Built on first use and cached with the model.
        RobotNotFound names a mesh that does not load."""
        cached = self._cached
        if cached.geometry is None:
            cached.geometry = collision_geometry(cached.specs, cached.robots, cached.urdfs)
        return cached.geometry


@dataclass
class _Robot:
    """What one robot of a cached system needs to recompute its q0."""

    full: pin.Model
    """loaded URDF, unprefixed, not reduced (SRDF references loaded iff used)"""
    reduced: pin.Model | None
    """after locking joints (None: nothing locked)"""
    srdf: Path | None
    entry: CatalogEntry | None
    lock: tuple[list[int], np.ndarray] | None = None
    """(the locked joints, the configuration they are locked at), to reduce the collision geometry alike"""


def _reference(spec: RobotSpec, entry: CatalogEntry | None) -> str | None:
    return spec.reference if spec.reference is not None else (entry.reference if entry else None)


def _uses_srdf(spec: RobotSpec, srdf: Path | None, entry: CatalogEntry | None) -> bool:
    """Whether the SRDF's reference configurations are loaded into the model
    (they travel into the appended model, so this is part of what builds it)."""
    return bool(_reference(spec, entry)) and srdf is not None and srdf.is_file()


PLANAR_BASE_VELOCITY = (1.0, 1.0, 1.5)
"""[m/s, m/s, rad/s] velocity limits of a planar base's x, y and yaw"""


def _load_one(spec: RobotSpec, path: str) -> tuple[_Robot, tuple[Path, list[str]]]:
    """Load, check and reduce one robot (the expensive part, cached)."""
    try:
        urdf, srdf, package_dirs, entry = resolve_source(spec.source)
    except RobotNotFound as e:
        raise RobotNotFound([Issue(f"{path}.source", i.message) for i in e.issues]) from None
    check_robot_meshes(urdf, package_dirs, f"{path}.source")
    try:
        if spec.base == "free-flyer":
            model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
        elif spec.base == "planar":  # a mobile base: x, y and yaw in base_pose's x-y plane
            model = pin.buildModelFromUrdf(str(urdf), pin.JointModelPlanar())
            # URDFs give a root joint no limits: a mobile base's own, at a walking pace
            v = np.asarray(PLANAR_BASE_VELOCITY)
            if hasattr(model, "upperVelocityLimit"):  # Pinocchio 4: a lower and an upper bound
                upper, lower = model.upperVelocityLimit.copy(), model.lowerVelocityLimit.copy()
                upper[:3], lower[:3] = v, -v
                model.upperVelocityLimit, model.lowerVelocityLimit = upper, lower
            else:  # Pinocchio 3: one symmetric bound
                vmax = model.velocityLimit.copy()
                vmax[:3] = v
                model.velocityLimit = vmax
        else:
            model = pin.buildModelFromUrdf(str(urdf))
    except Exception as e:  # pinocchio raises plain RuntimeError/ValueError
        why = str(e).replace(str(urdf), spec.source).replace(str(urdf.parent), "")[:300]
        raise TaskError([Issue(f"{path}.source", f"cannot load URDF '{spec.source}': {why}")]) from None
    if _uses_srdf(spec, srdf, entry):
        pin.loadReferenceConfigurations(model, str(srdf), False)
    robot = _Robot(model, None, srdf, entry)
    q = _robot_q(spec, path, robot)  # checks reference and initial_q before locking, as always
    lock_ids = []
    for i, jname in enumerate(spec.locked_joints):
        if not model.existJointName(jname) or model.getJointId(jname) == 0:  # 0: 'universe', not a joint
            raise TaskError([Issue(f"{path}.locked_joints[{i}]", f"no joint '{jname}' in {spec.name}"
                                                                 f"{did_you_mean(jname, list(model.names)[1:])}")])
        if jname in spec.locked_joints[:i]:
            raise TaskError([Issue(f"{path}.locked_joints[{i}]", f"'{jname}' is listed twice (also "
                                                                  f"locked_joints[{spec.locked_joints.index(jname)}])")])
        lock_ids.append(model.getJointId(jname))
    if lock_ids:
        robot.reduced = pin.buildReducedModel(model, lock_ids, q)
        robot.lock = (lock_ids, q)
    return robot, (urdf, package_dirs)


def _robot_q(spec: RobotSpec, path: str, robot: _Robot) -> np.ndarray:
    """Initial configuration of one robot: neutral or the SRDF reference, the
    base pose for a free-flyer, then initial_q; reduced to the kept joints.
    Cheap, so it runs on every build_system call (initial_q is not cached)."""
    model, srdf = robot.full, robot.srdf
    q = pin.neutral(model)
    reference = _reference(spec, robot.entry)
    if reference and srdf is not None and srdf.is_file():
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
        if not model.existJointName(jname) or model.getJointId(jname) == 0:  # 0: 'universe', not a joint
            raise TaskError([Issue(f"{path}.initial_q.{jname}", f"no joint '{jname}' in {spec.name}"
                                                                f"{did_you_mean(jname, list(model.names)[1:])}")])
        j = model.joints[model.getJointId(jname)]
        if j.nq == 1:
            _check_limit(model, j.idx_q, jname, value, f"{path}.initial_q.{jname}")
            q[j.idx_q] = value
        elif j.nq == 2 and j.nv == 1:  # continuous joint: (cos, sin)
            q[j.idx_q : j.idx_q + 2] = (np.cos(value), np.sin(value))
        else:
            raise TaskError([Issue(f"{path}.initial_q.{jname}", "only 1-DOF joints take a number")])
    if robot.reduced is not None:
        q = _reduce_q(q, model, robot.reduced)
    return q


LIMIT_TOLERANCE = 1e-9
"""[rad, m] how far past a URDF position limit an initial_q may lie (rounding in a file)"""


def _check_limit(model: pin.Model, idx_q: int, jname: str, value: float, path: str) -> None:
    """Refuse an initial position outside the joint's URDF limits (the first tick would break them)."""
    lo, hi = float(model.lowerPositionLimit[idx_q]), float(model.upperPositionLimit[idx_q])
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
        return  # no limits (a continuous or unbounded joint)
    if value < lo - LIMIT_TOLERANCE or value > hi + LIMIT_TOLERANCE:
        past = lo - value if value < lo else value - hi
        raise TaskError([Issue(path, f"joint '{jname}' starts at {value:g}, outside its limits [{lo:g}, {hi:g}] "
                                     f"({past:.3g} past the {'lower' if value < lo else 'upper'} one)")])


def _reduce_q(q_full: np.ndarray, full: pin.Model, reduced: pin.Model) -> np.ndarray:
    """The configuration of the kept joints (buildReducedModel keeps names)."""
    out = pin.neutral(reduced)
    for jid in range(1, reduced.njoints):
        fj = full.joints[full.getJointId(reduced.names[jid])]
        rj = reduced.joints[jid]
        out[rj.idx_q : rj.idx_q + rj.nq] = q_full[fj.idx_q : fj.idx_q + fj.nq]
    return out


@dataclass
class _CachedSystem:
    model: pin.Model
    urdfs: dict[str, tuple[Path, list[str]]]
    robots: list[_Robot]
    specs: list[RobotSpec]
    geometry: pin.GeometryModel | None = None


CACHE_SIZE = 16
"""systems kept by build_system (least recently used dropped first)"""

_CACHE: OrderedDict[str, _CachedSystem] = OrderedDict()
_CACHE_LOCK = threading.Lock()
_STATS = {"builds": 0, "hits": 0}


def _cache_key(robots: list[RobotSpec]) -> str:
    """What builds the model, and nothing else: every spec field but
    initial_q and reference, plus the initial_q values and the reference of
    *locked* joints (buildReducedModel bakes them in) and whether the SRDF's
    reference configurations are loaded (they travel into the model).
    Free joints' initial_q and the reference of unlocked robots only shape q0,
    which is recomputed on every call."""
    parts = []
    for spec in robots:
        d = spec.model_dump(mode="json", exclude={"initial_q", "reference"})
        locked = set(spec.locked_joints)
        d["locked_initial_q"] = {j: v for j, v in sorted(spec.initial_q.items()) if j in locked}
        d["locked_reference"] = spec.reference if locked else None
        try:
            _, srdf, _, entry = resolve_source(spec.source)
            d["srdf_loaded"] = _uses_srdf(spec, srdf, entry)
        except TaskError:
            d["srdf_loaded"] = None  # the build below reports it
        parts.append(d)
    return json.dumps(parts, sort_keys=True)


def _build(robots: list[RobotSpec]) -> _CachedSystem:
    model = pin.Model()
    loaded: list[_Robot] = []
    urdfs: dict[str, tuple[Path, list[str]]] = {}
    for i, spec in enumerate(robots):
        robot, src = _load_one(spec, f"robots[{i}]")
        # a copy: prefix_names renames in place, and _robot_q needs the unprefixed names
        m = pin.Model(robot.reduced if robot.reduced is not None else robot.full)
        prefix_names(m, spec.name)
        urdfs[spec.name] = src
        parent, placement = mount_of(model, spec, i)
        try:
            model = pin.appendModel(model, m, parent, placement)
        except (ValueError, RuntimeError) as e:
            raise TaskError([Issue(f"robots[{i}].source", f"cannot append '{spec.name}': {e}")]) from None
        loaded.append(robot)
    return _CachedSystem(model, urdfs, loaded, list(robots))


def build_system(robots: list[RobotSpec]) -> RobotSystem:
    """One Pinocchio model for all robots. The model is cached (LRU, at most
    :data:`CACHE_SIZE` systems) on what builds it (:func:`_cache_key`): the
    GUI recompiles on every edit, loading a URDF costs up to ~1 s, and moving
    an initial-position slider must not reload anything. q0 is recomputed
    (and returned as a fresh array) on every call."""
    key = _cache_key(robots)
    with _CACHE_LOCK:
        cached = _CACHE.get(key)
        if cached is not None:
            _CACHE.move_to_end(key)
            _STATS["hits"] += 1
    if cached is None:
        cached = _build(robots)
        with _CACHE_LOCK:
            _STATS["builds"] += 1
            _CACHE[key] = cached
            while len(_CACHE) > CACHE_SIZE:
                _CACHE.popitem(last=False)
    qs = [_robot_q(spec, f"robots[{i}]", r) for i, (spec, r) in enumerate(zip(robots, cached.robots))]
    q0 = np.concatenate(qs) if qs else np.zeros(0)
    return RobotSystem(cached.model, q0, [r.name for r in robots], cached.urdfs, cached)


def cache_info() -> dict[str, int]:
    """size, maxsize, builds (cache misses) and hits of build_system's cache."""
    with _CACHE_LOCK:
        return {"size": len(_CACHE), "maxsize": CACHE_SIZE, **_STATS}


def clear_cache() -> None:
    """Forget every cached system and zero the counters (tests; a URDF changed on disk)."""
    with _CACHE_LOCK:
        _CACHE.clear()
        _STATS.update(builds=0, hits=0)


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


__all__ = ["CACHE_SIZE", "PLANAR_BASE_VELOCITY", "RobotSystem", "build_system", "cache_info", "clear_cache",
           "joint_limits"]
