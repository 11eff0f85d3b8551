"""Robots: find their URDFs, load them, and append them into one model.

PyPI's ``example-robot-data`` ships URDF, SRDF and meshes only (no Python
module) under ``<site-packages>/cmeel.prefix/share/example-robot-data/robots``;
:func:`erd_robots_dir` finds that folder, once.

Every robot's joints and frames are renamed ``<robot>/<name>`` and appended
with ``pin.appendModel`` into ONE Pinocchio model, so cooperating robots and
mobile manipulators share one configuration vector q and one QP.

The catalogue (``example-robot-data:<name>``)
----------------------------------------------

It is *discovered* from the installed package on first use (:func:`catalog`;
``CATALOG`` is a read-only mapping that fills itself then), so every robot the
package ships can be loaded, not only a hand-picked list. The folder holds
``<family>_description/`` (or ``talos_data/``) folders with the URDFs in
``urdf/`` or ``robots/`` and the SRDFs in ``srdf/``.

Names, in this order of precedence:

1. :data:`ALIASES`: the short names this project has always used (panda, ur5,
   talos, ...). They keep exactly their old meaning (same URDF, SRDF,
   reference configuration, end effector, base), whatever discovery finds:
   task files depend on them.
2. Every URDF is named by its file stem, lowercased, with characters other
   than ``[a-z0-9_]`` turned into ``_`` (``anymal-kinova.urdf`` ->
   ``anymal_kinova``, ``TwoDofs.urdf`` -> ``twodofs``). If several URDFs share
   a stem, or the stem is an alias of another file, each of them is named
   ``<family>_<stem>`` instead, ``<family>`` being the top folder without its
   ``_description``/``_data`` suffix (``anymal_b_simple_anymal``,
   ``ur_ur3``, ``tiago_tiago``). Names therefore depend only on the file tree.
3. :data:`EXTRA_ALIASES`: friendly names for some discovered robots
   (``allegro_hand`` -> ``allegro_right_hand``, ``g1``, ``anymal``, ``hyq``,
   ...), used only when no URDF already claims the name.

A name is also found after the same lowercasing (``TwoDofs`` finds ``twodofs``).

What discovery guesses for a URDF (aliases are not guessed):

* SRDF: in ``<family>/srdf/``, ``<stem>.srdf``; else the longest SRDF stem the
  URDF stem starts with (``ur5_robot`` -> ``ur5``, ``talos_reduced`` ->
  ``talos``); else the shortest SRDF stem that starts with the URDF stem
  (``baxter`` -> ``baxter_manipulation``); else none.
* reference: the first SRDF ``<group_state>`` among :data:`REFERENCE_PREFERENCE`
  (half_sitting, default, standing, home, neutral), else none (the neutral
  configuration; a task may still name any group state).
* base ``free-flyer`` when the robot cannot stand still on a fixed base: an SRDF
  group state gives 7 numbers to a joint the URDF does not have (Pinocchio's
  ``root_joint`` convention for a floating base) and at least half of its other
  joints are the URDF's (the SRDF is this robot's), the URDF has a
  ``floating`` joint, at least two links are feet/legs (``foot``, ``sole``,
  ``ankle``, ``knee``, ``shank``, ``calf`` as a name token: humanoids and
  quadrupeds), it flies (``quadrotor``/``flying``/``drone``/``copter`` in its
  name, or rotor/propeller links), or it has no joint at all; else ``fixed``.
* end effector: the first tier of :data:`TOOL_TIERS` (tcp; tool; end effector /
  eef / ee; gripper; hand / palm; wrist; tip) with a frame whose name has that
  token and that at least one joint moves (fingers, sensors, cameras are
  skipped except in the ``tip`` tier); inside a tier the left side first, then
  links before joint frames, then the most distal frame (most joints moving
  it), then the shortest name. No match: the most distal link (a foot of a
  quadruped).

URDFs that do not parse (e.g. ``ur3.urdf``, whose ``<robot>`` has no name) are
left out of ``CATALOG`` (the GUI offers only robots that load) but kept in
:func:`catalog_problems`; loading one raises :class:`RobotNotFound` naming the
robot and the reason. Unknown names raise :class:`RobotNotFound` with the
closest names (difflib).
"""

from __future__ import annotations

import difflib
import functools
import os
import re
import sys
import threading
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ...spec.errors import Issue, RobotNotFound, TaskError
from ...spec.assets import PACKAGE_ROOT, locate_file, mesh_roots, package_dirs, task_folder, urdf_mesh_issues
from ...spec.task import RobotSpec, TaskSpec

PROJECT_ROOT = PACKAGE_ROOT
"""the folder holding assets/ and saved_tasks/ (the checkout, or the installed package)"""


@dataclass(frozen=True)
class CatalogEntry:
    urdf: str
    """path relative to :func:`erd_robots_dir`"""
    srdf: str | None = None
    reference: str | None = None
    """SRDF group state a robot starts in unless its spec names one"""
    end_effector: str | None = None
    """default tool frame (unprefixed frame name)"""
    base: str = "fixed"
    """the robot's natural base: 'fixed' or 'free-flyer'"""
    description: str = ""


ALIASES: dict[str, CatalogEntry] = {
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
"""The project's historical short names (a compatibility contract: shipped
tasks say ``example-robot-data:panda``). There is no KUKA model in ERD."""

EXTRA_ALIASES: dict[str, str] = {
    "allegro_hand": "allegro_right_hand",
    "g1": "g1_29dof_rev_1_0",
    "g1_hand": "g1_29dof_with_hand_rev_1_0",
    "anymal": "anymal_b_simple_anymal",
    "anymal_b": "anymal_b_simple_anymal",
    "anymal_c": "anymal_c_simple_anymal",
    "hyq": "hyq_no_sensors",
    "hector": "quadrotor_base",
    "borinot": "borinot_flying_arm_2",
    "hextilt": "hextilt_flying_arm_5",
    "asr_twodof": "twodofs",
    "alexander": "alexander_v1_lowerbodyonly",
    "solo8": "solo",
}
"""friendly name -> discovered name (as example-robot-data's own loaders call
them); skipped when the target is not installed or a URDF has the name"""

REFERENCE_PREFERENCE = ("half_sitting", "default", "standing", "home", "neutral")
"""SRDF group states a discovered robot starts in, best first"""

TOOL_TIERS: tuple[tuple[str, ...], ...] = (
    ("tcp",), ("tool",), ("effector", "eef", "ee"), ("gripper",), ("hand", "palm"), ("wrist",), ("tip",))
"""name tokens of a default end-effector frame, best tier first"""

_NOT_TOOL = frozenset({"finger", "knuckle", "thumb", "index", "middle", "ring", "little", "pinky", "camera",
                       "accelerometer", "range", "led", "imu", "sensor", "motor", "rotor", "optical"})
_LEG_TOKENS = frozenset({"foot", "feet", "sole", "ankle", "knee", "shank", "calf"})
_FLY_TOKENS = frozenset({"quadrotor", "flying", "drone", "copter", "hexacopter", "multirotor"})
_ROTOR_TOKENS = frozenset({"rotor", "propeller"})


def _tokens(name: str) -> list[str]:
    """'LeftGripperYawLink' -> [left, gripper, yaw, link]; 'tool0' -> [tool, 0]."""
    return [t.lower() for t in re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+", name)]


def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9_]", "_", name.lower())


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


# --------------------------------------------------------------------------- discovery


def _group_states(srdf: Path) -> dict[str, dict[str, list[str]]]:
    """SRDF group state -> joint -> value words (ElementTree: Pinocchio's
    reader cannot list joints it does not know, e.g. a root_joint)."""
    try:
        root = ET.parse(srdf).getroot()
    except (ET.ParseError, OSError):
        return {}
    out: dict[str, dict[str, list[str]]] = {}
    for gs in root.iter("group_state"):
        name = gs.get("name")
        if name and name not in out:
            out[name] = {j.get("name", ""): (j.get("value") or "").split() for j in gs.iter("joint")}
    return out


def _find_srdf(urdf: Path, root: Path) -> Path | None:
    """The SRDF of a URDF, among ``<family>/srdf/*.srdf`` (module docstring)."""
    folder = root / Path(urdf.relative_to(root)).parts[0] / "srdf"
    if not folder.is_dir():
        return None
    srdfs = sorted(folder.glob("*.srdf"))
    stem = urdf.stem
    exact = [s for s in srdfs if s.stem == stem]
    if exact:
        return exact[0]
    prefix = [s for s in srdfs if stem.startswith(s.stem)]
    if prefix:
        return max(prefix, key=lambda s: len(s.stem))
    longer = [s for s in srdfs if s.stem.startswith(stem)]
    if longer:
        return min(longer, key=lambda s: len(s.stem))
    return None


def _depth(model: pin.Model, frame: pin.Frame) -> int:
    """How many joints move the frame."""
    return len(model.supports[frame.parentJoint]) - 1


def _side(tokens: list[str]) -> int:
    if "left" in tokens or "l" in tokens:
        return 0
    if "right" in tokens or "r" in tokens:
        return 2
    return 1


def _guess_end_effector(model: pin.Model) -> str | None:
    """Default tool frame (heuristic in the module docstring)."""
    frames = [(i, f, _tokens(f.name)) for i, f in enumerate(model.frames) if f.name != "universe"]

    def rank(item):
        i, f, toks = item
        return (_side(toks), f.type != pin.FrameType.BODY, -_depth(model, f), len(f.name), i)

    for tier in TOOL_TIERS:
        hits = [x for x in frames if any(t in x[2] for t in tier) and _depth(model, x[1]) > 0
                and (tier == ("tip",) or not _NOT_TOOL.intersection(x[2]))]
        if hits:
            return min(hits, key=rank)[1].name
    bodies = [x for x in frames if x[1].type == pin.FrameType.BODY]
    bodies = [x for x in bodies if not _NOT_TOOL.intersection(x[2])] or bodies
    if not bodies:
        return None
    # the most distal link: most joints, then most frames (a foot after its shank) above it
    return min(bodies, key=lambda x: (-_depth(model, x[1]), -_frame_depth(model, x[0]), x[0]))[1].name


def _frame_depth(model: pin.Model, i: int) -> int:
    n = 0
    while i > 0 and n < len(model.frames):
        i = model.frames[i].parentFrame
        n += 1
    return n


def _guess_base(model: pin.Model, urdf_xml: ET.Element, states: dict[str, dict[str, list[str]]],
                name_tokens: set[str]) -> str:
    """'free-flyer' or 'fixed' (heuristic in the module docstring)."""
    urdf_names = {e.get("name") for e in urdf_xml.iter() if e.tag in ("joint", "link")}
    for joints in states.values():
        roots = [j for j, v in joints.items() if len(v) == 7 and j not in urdf_names]
        others = [j for j in joints if j not in roots]
        # a virtual root joint (x y z qx qy qz qw), in an SRDF written for this
        # URDF (talos_left_arm shares the whole humanoid's SRDF: not its root)
        if roots and sum(j in urdf_names for j in others) >= 0.5 * len(others):
            return "free-flyer"
    if any(j.get("type") == "floating" for j in urdf_xml.iter("joint")):
        return "free-flyer"
    bodies = [_tokens(f.name) for f in model.frames if f.type == pin.FrameType.BODY]
    if sum(1 for t in bodies if _LEG_TOKENS.intersection(t)) >= 2:
        return "free-flyer"
    if name_tokens & _FLY_TOKENS or sum(1 for t in bodies if _ROTOR_TOKENS.intersection(t)) >= 2:
        return "free-flyer"
    if model.nv == 0:
        return "free-flyer"  # a bare rigid body moves only as a whole
    return "fixed"


def _inspect(urdf: Path, root: Path) -> CatalogEntry:
    """Catalogue entry of one URDF; raises ValueError/RuntimeError if it does not load."""
    rel = urdf.relative_to(root).as_posix()
    xml = ET.parse(urdf).getroot()
    if xml.tag != "robot" or not xml.get("name"):
        raise ValueError("not a valid URDF: its <robot> element has no name")
    model = pin.buildModelFromUrdf(str(urdf))
    srdf = _find_srdf(urdf, root)
    states = _group_states(srdf) if srdf else {}
    reference = next((r for r in REFERENCE_PREFERENCE if r in states), None)
    family = re.sub(r"_(description|data)$", "", rel.split("/", 1)[0])
    base = _guess_base(model, xml, states, set(_tokens(urdf.stem)) | set(_tokens(family)))
    desc = f"{family}: {urdf.name}, {model.nv} DOF" + (", floating base" if base == "free-flyer" else "")
    return CatalogEntry(rel, srdf.relative_to(root).as_posix() if srdf else None, reference,
                        _guess_end_effector(model), base, desc)


@dataclass(frozen=True)
class _Discovery:
    entries: dict[str, CatalogEntry]
    problems: dict[str, str]
    """name -> why its URDF does not load"""


def _names(rels: list[str]) -> dict[str, str]:
    """URDF relative path -> catalogue name (naming scheme of the module docstring)."""
    taken = {name: e.urdf for name, e in ALIASES.items()}
    out: dict[str, str] = {}
    level0 = {rel: _slug(Path(rel).stem) for rel in rels}
    counts: dict[str, int] = {}
    for n in level0.values():
        counts[n] = counts.get(n, 0) + 1
    pending = []
    for rel, n in level0.items():
        if counts[n] == 1 and taken.get(n, rel) == rel:
            out[rel] = n
        else:
            pending.append(rel)
    used = set(taken) | set(out.values())
    for rel in pending:
        family = re.sub(r"_(description|data)$", "", rel.split("/", 1)[0])
        n = _slug(f"{family}_{Path(rel).stem}")
        if n in used:
            n = _slug(rel.rsplit(".", 1)[0])
        out[rel] = n
        used.add(n)
    return out


@functools.cache
def _discover() -> _Discovery:
    """Every URDF of the installed example-robot-data, inspected once (~0.2 s:
    Pinocchio parses each URDF to check it loads and to read its frames)."""
    entries = dict(ALIASES)
    problems: dict[str, str] = {}
    try:
        root = erd_robots_dir()
    except RobotNotFound:
        return _Discovery(entries, problems)  # resolve_source reports the missing package
    rels = sorted(p.relative_to(root).as_posix() for p in root.rglob("*.urdf") if p.is_file())
    for rel, name in _names(rels).items():
        if name in entries:  # an alias of this very file
            continue
        try:
            entries[name] = _inspect(root / rel, root)
        except Exception as e:  # noqa: BLE001 - any parser failure: report it, do not stop discovery
            problems[name] = f"{rel}: {e}".strip()
    for alias, target in EXTRA_ALIASES.items():
        if alias not in entries and alias not in problems and target in entries:
            entries[alias] = entries[target]
    return _Discovery(dict(sorted(entries.items())), problems)


def catalog() -> dict[str, CatalogEntry]:
    """Every robot of the installed example-robot-data that loads, by name,
    aliases included (discovered on first call, then cached; do not mutate)."""
    return _discover().entries


def catalog_problems() -> dict[str, str]:
    """Discovered robots whose URDF does not load: name -> reason."""
    return dict(_discover().problems)


class _LazyCatalog(Mapping[str, CatalogEntry]):
    """``CATALOG``: a read-only view of :func:`catalog`, so that importing this
    module does not scan the package (the scan happens on first access)."""

    def __getitem__(self, key: str) -> CatalogEntry:
        return catalog()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(catalog())

    def __len__(self) -> int:
        return len(catalog())

    def __contains__(self, key: object) -> bool:
        return key in catalog()

    def __repr__(self) -> str:
        return f"CATALOG({len(self)} robots)"


CATALOG: Mapping[str, CatalogEntry] = _LazyCatalog()
"""Robots of example-robot-data by name (see the module docstring)."""


def _lookup(key: str) -> CatalogEntry:
    entries = catalog()
    for k in (key, _slug(key)):
        if k in entries:
            return entries[k]
    problems = _discover().problems
    for k in (key, _slug(key)):
        if k in problems:
            why = problems[k]
            try:  # the package's folder is outside the project: name files relative to it
                why = why.replace(str(erd_robots_dir()) + os.sep, "").replace(str(erd_robots_dir()), "")
            except RobotNotFound:
                pass
            raise RobotNotFound(f"example-robot-data robot '{k}' does not load: {why[:300]}")
    close = difflib.get_close_matches(key, list(entries), n=5, cutoff=0.5) or \
        difflib.get_close_matches(_slug(key), list(entries), n=5, cutoff=0.5)
    if close:
        hint = f"did you mean {', '.join(close)}?"
    else:
        names = sorted(entries)
        hint = "known: " + ", ".join(names[:25]) + (f", ... ({len(names)} robots)" if len(names) > 25 else "")
    raise RobotNotFound(f"unknown example-robot-data robot '{key}'; {hint}")


ERD_PREFIX = "example-robot-data:"
"""a robot source naming a robot of the catalogue; any other source is a relative URDF path"""

_LOCATED: dict[str, list[str]] = {}
"""absolute URDF path -> its package_dirs, for every source :func:`located_robots`
rewrote: the only absolute sources :func:`resolve_source` accepts"""
_LOCATED_LOCK = threading.Lock()


def resolve_source(source: str, folder: str | os.PathLike | None = None
                   ) -> tuple[Path, Path | None, list[str], CatalogEntry | None]:
    """(urdf, srdf or None, package_dirs, catalog entry) of a robot source.

    ``example-robot-data:<name>``: the catalogue's robot (its URDF, SRDF and
    entry; package_dirs let its ``package://example-robot-data/...`` meshes
    resolve). Anything else is a URDF path relative to the task file's
    ``folder`` (None: the task was not read from a file), a
    ``TASKSPEC_ROBOT_PATH`` folder or the project (``assets/...``), looked up
    in that order (``spec.assets.locate_file``); package_dirs are the URDF's
    folder and its parents up to the folder it was found in, every
    ``TASKSPEC_ROBOT_PATH`` folder and the shipped assets/, so that
    ``package://<pkg>/...`` resolves to ``<folder>/<pkg>/...`` as in ROS.
    An absolute path is accepted only as :func:`located_robots` wrote it.

    Raises :class:`RobotNotFound`: an unknown robot (with close names), a
    path that is absolute, has '..' or leads out of its folder, or a file
    found nowhere (every folder searched is named)."""
    if source.startswith(ERD_PREFIX):
        key = source.split(":", 1)[1]
        entry = _lookup(key)
        root = erd_robots_dir()
        srdf = root / entry.srdf if entry.srdf else None
        # URDFs say package://example-robot-data/robots/...: the package dir is share/.
        return root / entry.urdf, srdf, [str(root.parent.parent), str(root)], entry
    with _LOCATED_LOCK:
        dirs = _LOCATED.get(source)
    if dirs is not None:
        path = Path(source)
        if not path.is_file():
            raise RobotNotFound(f"URDF '{source}' is gone (deleted since the task was compiled?)")
        return path, None, list(dirs), None
    found = _find(source, "URDF", folder)
    return found.path, None, package_dirs(found), None


def _find(relative: str, what: str, folder: str | os.PathLike | None):
    try:
        return locate_file(relative, what, folder)
    except ValueError as e:
        raise RobotNotFound(str(e)) from None


def located_robots(spec: TaskSpec) -> list[RobotSpec]:
    """``spec.robots`` with every URDF path source replaced by the absolute
    path it resolves to now (:func:`resolve_source` with the task's folder,
    ``spec.assets.task_folder``), for :func:`build_system`: the model cache
    is keyed on the source, and the same relative path means another URDF
    for a task in another folder or under another ``TASKSPEC_ROBOT_PATH``.
    The spec itself keeps the source as written (it is what is saved);
    example-robot-data sources pass unchanged.

    Raises :class:`RobotNotFound` with an issue at ``robots[i].source`` per
    source that does not resolve."""
    folder = task_folder(spec)
    out: list[RobotSpec] = []
    issues: list[Issue] = []
    for i, robot in enumerate(spec.robots):
        if robot.source.startswith(ERD_PREFIX):
            out.append(robot)
            continue
        try:
            urdf, _, dirs, _ = resolve_source(robot.source, folder)
        except RobotNotFound as e:
            issues.extend(Issue(f"robots[{i}].source", x.message) for x in e.issues)
            continue
        with _LOCATED_LOCK:
            _LOCATED[str(urdf)] = dirs
        out.append(robot.model_copy(update={"source": str(urdf)}))
    if issues:
        raise RobotNotFound(issues)
    return out


def robot_mesh_roots(urdf: str | os.PathLike, dirs: list[str] | tuple[str, ...]) -> list:
    """The folders the meshes of the URDF at ``urdf`` (with its package folders ``dirs``, as
    :func:`resolve_source` gives them) may be read from, symbolic links resolved: for a
    catalogue robot, the example-robot-data folder; for a robot file of the user's, its
    package folders (its own folder up to the one it was found in); and always
    ``TASKSPEC_ROBOT_PATH`` and assets/ (``spec.assets.mesh_roots``)."""
    real = Path(os.path.realpath(urdf))
    try:
        erd = Path(os.path.realpath(erd_robots_dir().parent))
    except RobotNotFound:
        erd = None
    if erd is not None and real.is_relative_to(erd):
        return mesh_roots((), [erd])
    return mesh_roots(dirs, [erd] if erd is not None else [])


def check_robot_meshes(urdf: str | os.PathLike, dirs: list[str] | tuple[str, ...], path: str) -> None:
    """Refuse (:class:`RobotNotFound` at ``path``) a URDF naming a visual or collision mesh outside
    :func:`robot_mesh_roots` (an absolute or ``..`` path, a symbolic link out)."""
    problems = urdf_mesh_issues(urdf, dirs, robot_mesh_roots(urdf, dirs))
    if problems:
        raise RobotNotFound([Issue(path, p) for p in problems[:5]])


def project_file(relative: str, what: str = "file", folder: str | os.PathLike | None = None) -> Path:
    """The absolute path of a file a task names (a URDF, a mesh): in the task
    file's ``folder``, a ``TASKSPEC_ROBOT_PATH`` folder or the shipped assets/
    (``spec.assets.asset_file``); :class:`RobotNotFound` says why not."""
    return _find(relative, what, folder).path


__all__ = ["ALIASES", "CATALOG", "CatalogEntry", "ERD_PREFIX", "EXTRA_ALIASES", "PROJECT_ROOT", "catalog",
           "catalog_problems", "check_robot_meshes", "erd_robots_dir", "located_robots", "project_file",
           "resolve_source", "robot_mesh_roots"]
