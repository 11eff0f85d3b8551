"""Feature kinematics and the constraint Jacobian J_Z (paper II, eqs. 3-6).

Two independent checks at seeded random configurations inside the joint
limits:

* every row of J_Z against central finite differences of z through
  ``pin.integrate`` (one tangent direction at a time, angle differences
  wrapped), max abs error <= 1e-6;
* the values z themselves against a reference built here from scratch: each
  robot loaded alone from its URDF with Pinocchio, frame placements from
  ``updateFramePlacements``, base and mount poses, object and feature poses
  composed with SE3 products (rotations built by hand from rpy/quaternions);
  then z must be the position of f2 in f1 and ZYX Euler angles with
  R1^T R2 = Rz(alpha) Ry(beta) Rx(gamma), beta in [-pi/2, pi/2].

Scenes: a feature on the world vs one on the end effector (both ways round),
a feature on an intermediate link (paper II.D), two features on one body,
two robots appended into one model (f1 on robot A, f2 on robot B), a robot
mounted on another robot's link, continuous joints (kinova, nq != nv) and a
free-flyer (talos).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from conftest import fd_jacobian, panda, random_configuration, task_dict
from taskspec.solver.compile.task import compile_task
from taskspec.solver.control.kinematics import Kinematics, relative_coordinates
from taskspec.solver.compile.robots import CATALOG, resolve_source
from taskspec.solver.spec.base import COORDINATES
from taskspec.solver.spec.taskfile import parse_task

FD_STEP = 1e-6
FD_TOL = 1e-6
N_CONFIGS = 6
BETA_MAX = 1.2
"""|beta| [rad] allowed at a test configuration: away from the Euler singularity at +-pi/2"""

ALL6 = list(COORDINATES)

# --------------------------------------------------------------------------- independent reference


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def pose_matrix(pose: dict | None) -> np.ndarray:
    """4x4 homogeneous transform of a task-file pose, written out by hand:
    rpy is roll about X, then pitch about Y, then yaw about Z, fixed axes
    (R = Rz(yaw) Ry(pitch) Rx(roll)); quat_xyzw the usual unit quaternion."""
    T = np.eye(4)
    if not pose:
        return T
    T[:3, 3] = pose.get("xyz", (0, 0, 0))
    if pose.get("rpy") is not None:
        r, p, y = pose["rpy"]
        T[:3, :3] = rot_z(y) @ rot_y(p) @ rot_x(r)
    elif pose.get("quat_xyzw") is not None:
        x, y, z, w = pose["quat_xyzw"]
        T[:3, :3] = [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    return T


def se3_matrix(M: pin.SE3) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = M.rotation
    T[:3, 3] = M.translation
    return T


class Reference:
    """World poses of the features of a task dict at a configuration q of
    the compiled model, computed without solver.kinematics: every robot is
    loaded alone and its frames placed with Pinocchio."""

    def __init__(self, d: dict, combined: pin.Model):
        self.d = d
        self.combined = combined
        self.robots = {}
        for r in d["robots"]:
            urdf = str(resolve_source(r["source"])[0])
            if r.get("base") == "free-flyer":
                m = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
            else:
                m = pin.buildModelFromUrdf(urdf)
            self.robots[r["name"]] = (r, m, m.createData())

    def _robot_q(self, name: str, m: pin.Model, q: np.ndarray) -> np.ndarray:
        qr = pin.neutral(m)
        for j in range(1, m.njoints):
            full = f"{name}/{m.names[j]}"
            if self.combined.existJointName(full):  # locked joints stay neutral (no feature hangs on them)
                jc = self.combined.joints[self.combined.getJointId(full)]
                jr = m.joints[j]
                assert jc.nq == jr.nq
                qr[jr.idx_q : jr.idx_q + jr.nq] = q[jc.idx_q : jc.idx_q + jc.nq]
        return qr

    def frame(self, ref: str, q: np.ndarray) -> np.ndarray:
        """World transform of 'world' or '<robot>/<frame>'."""
        if ref == "world":
            return np.eye(4)
        name, _, frame = ref.partition("/")
        r, m, data = self.robots[name]
        pin.framesForwardKinematics(m, data, self._robot_q(name, m, q))
        if r.get("base") == "free-flyer":
            base = np.eye(4)  # the base pose lives in q
        else:
            base = self.frame(r.get("mount", "world"), q) @ pose_matrix(r.get("base_pose"))
        return base @ se3_matrix(data.oMf[m.getFrameId(frame)])

    def feature(self, fname: str, q: np.ndarray) -> np.ndarray:
        f = next(f for f in self.d["features"] if f["name"] == fname)
        o = next(o for o in self.d["objects"] if o["name"] == f["object"])
        return self.frame(o.get("parent", "world"), q) @ pose_matrix(o.get("pose")) @ pose_matrix(f.get("pose"))


# --------------------------------------------------------------------------- scenes


def _pose(rng, scale=0.15, angle=math.pi) -> dict:
    return {"xyz": [float(v) for v in rng.uniform(-scale, scale, 3)],
            "rpy": [float(v) for v in rng.uniform(-angle, angle, 3)]}


def scene(robots, parents: dict[str, str], features: dict[str, str], pairs, *, seed: int) -> dict:
    """A task dict: objects {name: parent}, features {name: object} with
    seeded random poses, and one constraint per (f1, f2, coords) pair."""
    rng = np.random.default_rng(seed)
    objects = [{"name": o, "parent": p, "pose": _pose(rng)} for o, p in parents.items()]
    feats = [{"name": f, "object": o, "pose": _pose(rng)} for f, o in features.items()]
    cons = [{"name": f"c{i}", "f1": f1, "f2": f2, "coords": list(coords), "target": {"type": "constant", "value": 0.0}}
            for i, (f1, f2, coords) in enumerate(pairs)]
    return task_dict(robots=robots, objects=objects, features=feats, constraints=cons)


def single_arm(robot: dict, ee: str, mid: str, *, seed: int) -> dict:
    r = robot["name"]
    d = scene(
        [robot],
        {"table": "world", "tool": f"{r}/{ee}", "elbow": f"{r}/{mid}"},
        {"w": "table", "ee": "tool", "ee2": "tool", "mid": "elbow"},
        [
            ("w", "ee", ALL6),  # world -> end effector
            ("ee", "w", ALL6),  # end effector -> world
            ("mid", "ee", ALL6),  # intermediate link -> end effector, same robot
            ("w", "mid", ALL6),  # world -> intermediate link (paper II.D)
            ("ee", "ee2", ALL6),  # two features on one body
            ("w", "ee", ["gamma", "x", "beta", "z"]),  # a subset, in the user's order
        ],
        seed=seed,
    )
    # Same-body features: keep their relative rotation away from the Euler singularity.
    d["features"][2]["pose"] = {"xyz": [0.02, -0.03, 0.05], "quat_xyzw": [0.2, -0.1, 0.3, math.sqrt(1 - 0.14)]}
    d["features"][1]["pose"]["rpy"] = [0.3, -0.4, 0.5]
    return d


def erd(name: str, **extra) -> dict:
    return {"name": name, "source": f"example-robot-data:{name}", **extra}


SCENES = {
    "panda": lambda: single_arm(panda(), "panda_hand_tcp", "panda_link4", seed=1),
    "ur5": lambda: single_arm(erd("ur5"), "tool0", "forearm_link", seed=2),
    "xarm7": lambda: single_arm(erd("xarm7"), "link_eef", "link4", seed=3),
    "talos_arm": lambda: single_arm(erd("talos_arm"), "wrist_left_ft_tool_link", "arm_left_4_link", seed=4),
    # continuous joints: nq = 9 != nv = 6
    "kinova": lambda: single_arm(erd("kinova"), "j2s6s200_end_effector", "j2s6s200_link_3", seed=5),
    # free-flyer humanoid: features on both hands and a sole
    "talos": lambda: scene(
        [erd("talos", base="free-flyer", base_pose={"xyz": [0.1, 0.0, 1.0], "rpy": [0.0, 0.0, 0.3]})],
        {"table": "world", "lhand": "talos/arm_left_7_link", "rhand": "talos/arm_right_7_link",
         "foot": "talos/left_sole_link"},
        {"w": "table", "lh": "lhand", "rh": "rhand", "sole": "foot"},
        [("w", "lh", ALL6), ("sole", "lh", ALL6), ("lh", "rh", ALL6), ("rh", "w", ALL6)],
        seed=6,
    ),
    # two arms appended into one model, both with a base pose
    "panda+ur5": lambda: scene(
        [panda(base_pose={"xyz": [0.0, 0.3, 0.0], "rpy": [0.0, 0.0, 0.4]}),
         erd("ur5", base_pose={"xyz": [0.9, -0.2, 0.1], "rpy": [0.1, -0.2, 2.8]})],
        {"table": "world", "tool_a": "panda/panda_hand_tcp", "elbow_a": "panda/panda_link4", "tool_b": "ur5/tool0"},
        {"w": "table", "a": "tool_a", "a_mid": "elbow_a", "b": "tool_b"},
        [("a", "b", ALL6), ("b", "a", ALL6), ("a_mid", "b", ALL6), ("b", "w", ALL6)],
        seed=7,
    ),
    # the same URDF twice (names must be kept apart by the prefixes)
    "panda+panda": lambda: scene(
        [panda("left", base_pose={"xyz": [0.0, 0.4, 0.0], "rpy": [0.0, 0.0, -0.3]}),
         panda("right", base_pose={"xyz": [0.1, -0.4, 0.05], "quat_xyzw": [0.0, 0.0, 0.38268343236508984,
                                                                           0.9238795325112867]})],
        {"tl": "left/panda_hand_tcp", "tr": "right/panda_hand_tcp", "ml": "left/panda_link5"},
        {"l": "tl", "r": "tr", "lm": "ml"},
        [("l", "r", ALL6), ("lm", "r", ALL6)],
        seed=8,
    ),
    # a robot mounted on another robot's link (a mobile-manipulator-like chain)
    "ur5 on panda": lambda: scene(
        [panda(), erd("ur5", mount="panda/panda_link7", base_pose={"xyz": [0.0, 0.0, 0.1], "rpy": [0.2, 0.0, 0.0]})],
        {"table": "world", "tool": "ur5/tool0", "wrist": "panda/panda_link4"},
        {"w": "table", "t": "tool", "m": "wrist"},
        [("w", "t", ALL6), ("m", "t", ALL6)],
        seed=9,
    ),
}


# --------------------------------------------------------------------------- helpers


def compiled(d: dict):
    task = compile_task(parse_task(d))
    return task, Kinematics(task)


def angular_rows(task) -> np.ndarray:
    ang = np.zeros(task.n_rows, dtype=bool)
    for c in task.constraints:
        ang[c.rows] = c.angular
    return ang


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def finite_difference_jacobian(task, kin: Kinematics, q: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    return fd_jacobian(task, kin, q, h)


def test_configurations(task, kin, seed: int, n: int = N_CONFIGS):
    """Seeded random configurations where every constraint's beta is away
    from +-pi/2 (rejection sampling, deterministic)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(500):
        q = random_configuration(task.model, rng)
        kin.update(q)
        betas = [relative_coordinates(task, kin, j)[4] for j in range(len(task.constraints))]
        if max(abs(b) for b in betas) < BETA_MAX:
            out.append(q)
            if len(out) == n:
                return out
    raise AssertionError("could not draw configurations away from the Euler singularity")


test_configurations.__test__ = False  # a helper, not a test


WORST = {}
"""scene -> worst |J_Z - J_fd| seen (printed with -s)"""


# --------------------------------------------------------------------------- tests


@pytest.mark.parametrize("name", list(SCENES))
def test_jz_matches_finite_differences(name):
    d = SCENES[name]()
    task, kin = compiled(d)
    worst = 0.0
    for k, q in enumerate(test_configurations(task, kin, seed=100 + list(SCENES).index(name))):
        kin.update(q)
        J = kin.J.copy()
        assert np.all(np.isfinite(J)) and not kin.singular
        J_fd = finite_difference_jacobian(task, kin, q)
        err = np.abs(J - J_fd)
        worst = max(worst, float(err.max()))
        if err.max() > FD_TOL:
            r, c = np.unravel_index(np.argmax(err), err.shape)
            con = task.constraints[task.row_constraint[r]]
            raise AssertionError(
                f"{name}, config {k}: row {r} ({con.name} {con.f1}->{con.f2} "
                f"{con.coords[r - con.rows.start]}), column {c}: J_Z {J[r, c]:.9g} vs finite differences "
                f"{J_fd[r, c]:.9g} (error {err.max():.3g})")
        # the Jacobian is not trivially zero: the check has teeth
        assert np.abs(J).max() > 1e-2
    WORST[name] = worst
    print(f"\n{name}: worst |J_Z - J_fd| = {worst:.3g}")


@pytest.mark.parametrize("name", list(SCENES))
def test_z_matches_independent_frames(name):
    """z = position of f2 in f1, and ZYX Euler angles of R1^T R2."""
    d = SCENES[name]()
    task, kin = compiled(d)
    ref = Reference(d, task.model)
    by_name = {c["name"]: c for c in d["constraints"]}
    for q in test_configurations(task, kin, seed=200):
        kin.update(q)
        for c in task.constraints:
            T1 = ref.feature(by_name[c.name]["f1"], q)
            T2 = ref.feature(by_name[c.name]["f2"], q)
            # feature world poses
            for fi, T in ((c.f1, T1), (c.f2, T2)):
                np.testing.assert_allclose(kin.p[fi], T[:3, 3], atol=1e-9)
                np.testing.assert_allclose(kin.R[fi], T[:3, :3], atol=1e-9)
            T12 = np.linalg.inv(T1) @ T2
            six = dict(zip(COORDINATES, relative_coordinates(task, kin, task.constraints.index(c))))
            np.testing.assert_allclose([six["x"], six["y"], six["z"]], T12[:3, 3], atol=1e-9)
            a, b, g = six["alpha"], six["beta"], six["gamma"]
            assert -math.pi / 2 <= b <= math.pi / 2
            np.testing.assert_allclose(rot_z(a) @ rot_y(b) @ rot_x(g), T12[:3, :3], atol=1e-9)
            # the tick's z holds the selected coordinates in the constraint's order
            z = kin.z[c.rows]
            np.testing.assert_allclose(z, [six[k] for k in c.coords], atol=1e-12)


@pytest.mark.parametrize("robot", sorted(CATALOG))
def test_every_catalog_robot_builds_and_its_end_effector_jacobian_checks(robot):
    """Every robot the catalog offers (the GUI lists them all) loads into a
    task, its catalog end-effector frame exists, and J_Z of a world -> end
    effector constraint matches finite differences."""
    entry = CATALOG[robot]
    r = erd(robot, base=entry.base)
    spec = parse_task(task_dict(robots=[r], objects=[{"name": "table"}], features=[{"name": "w", "object": "table"}]))
    task = compile_task(spec)  # must load (and raise nothing but TaskError if it cannot)
    frame = entry.end_effector
    if frame is None:  # no end effector named: the last body of the chain
        frame = [f.name for f in task.model.frames if f.type == pin.FrameType.BODY][-1].partition("/")[2]
    exists = task.model.existFrame(f"{robot}/{frame}")
    assert exists, f"catalog end effector '{frame}' is not a frame of {robot}"
    d = scene([r], {"table": "world", "tool": f"{robot}/{frame}"}, {"w": "table", "ee": "tool"},
              [("w", "ee", ALL6)], seed=11)
    task, kin = compiled(d)
    for q in test_configurations(task, kin, seed=400, n=2):
        kin.update(q)
        J = kin.J.copy()  # (update() refills kin.J in place)
        np.testing.assert_allclose(J, finite_difference_jacobian(task, kin, q), rtol=0, atol=FD_TOL)


def test_world_pose_of_feature_matches_added_pinocchio_frame():
    """Adding the feature as an explicit OP frame of the compiled model gives
    the same world pose and the same 6D Jacobian (LOCAL_WORLD_ALIGNED)."""
    d = SCENES["panda+ur5"]()
    task, kin = compiled(d)
    model = task.model.copy() if hasattr(task.model, "copy") else pin.Model(task.model)
    frames = {}
    for f in d["features"]:
        o = next(o for o in d["objects"] if o["name"] == f["object"])
        parent = o.get("parent", "world")
        if parent == "world":
            continue
        pf = model.frames[model.getFrameId(parent)]
        T = se3_matrix(pf.placement) @ pose_matrix(o["pose"]) @ pose_matrix(f["pose"])
        M = pin.SE3(T[:3, :3], T[:3, 3])
        frames[f["name"]] = model.addFrame(pin.Frame("feat_" + f["name"], pf.parentJoint, M, pin.FrameType.OP_FRAME))
    data = model.createData()
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = random_configuration(model, rng)
        kin.update(q)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for fname, fid in frames.items():
            i = task.feature_index[fname]
            np.testing.assert_allclose(kin.p[i], data.oMf[fid].translation, atol=1e-12)
            np.testing.assert_allclose(kin.R[i], data.oMf[fid].rotation, atol=1e-12)
            Jf = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(kin.Jv[i], Jf[:3], atol=1e-10)
            np.testing.assert_allclose(kin.Jw[i], Jf[3:], atol=1e-10)


def _rows(task, name):
    return task.constraint(name).rows


def test_intermediate_link_feature_ignores_later_joints():
    """Paper II.D: a feature on panda_link4 moves with joints 1-4 only, so
    its J_Z has exactly zero columns for joints 5-7, and non-zero ones for
    joints 1-4 (joint 1 moves everything except a point on its axis)."""
    d = SCENES["panda"]()
    task, kin = compiled(d)
    for q in test_configurations(task, kin, seed=300):
        kin.update(q)
        J = kin.J[_rows(task, "c3")]  # world -> link4 feature, all six coordinates
        assert np.all(J[:, 4:] == 0.0)
        assert np.all(np.abs(J[:, :4]).max(axis=0) > 1e-3)
        # and the end-effector rows do depend on joints 5-7
        assert np.all(np.abs(kin.J[_rows(task, "c0")][:, 4:]).max(axis=0) > 1e-3)


def test_humanoid_hand_feature_has_no_columns_of_other_limbs():
    d = SCENES["talos"]()
    task, kin = compiled(d)
    model = task.model
    cols = {}
    for limb in ("leg_left", "leg_right", "arm_right", "arm_left", "head", "torso", "root"):
        idx = []
        for j in range(1, model.njoints):
            if model.names[j].startswith(f"talos/{limb}"):
                jm = model.joints[j]
                idx += list(range(jm.idx_v, jm.idx_v + jm.nv))
        cols[limb] = idx
    for q in test_configurations(task, kin, seed=301, n=2):
        kin.update(q)
        J = kin.J[_rows(task, "c0")]  # world -> left hand
        for limb in ("leg_left", "leg_right", "arm_right", "head"):
            assert np.all(J[:, cols[limb]] == 0.0), limb
        for limb in ("arm_left", "torso", "root"):
            assert np.abs(J[:, cols[limb]]).max() > 1e-3, limb


def test_two_features_on_one_body_have_zero_jacobian():
    d = SCENES["xarm7"]()
    task, kin = compiled(d)
    for q in test_configurations(task, kin, seed=302, n=2):
        kin.update(q)
        assert np.abs(kin.J[_rows(task, "c4")]).max() < 1e-12
        z_before = kin.z[_rows(task, "c4")].copy()
        kin.update(random_configuration(task.model, np.random.default_rng(0)))
        np.testing.assert_allclose(kin.z[_rows(task, "c4")], z_before, atol=1e-12)


def test_two_robot_rows_split_between_the_robots():
    """f1 on robot A, f2 on robot B: J_Z has columns of both; with the
    reversed pair the position rows change sign when expressed in the same
    frame (no column of one robot leaks into the other's)."""
    d = SCENES["panda+ur5"]()
    task, kin = compiled(d)
    panda_cols = [task.model.joints[j].idx_v for j in range(1, task.model.njoints)
                  if task.model.names[j].startswith("panda/")]
    ur5_cols = [task.model.joints[j].idx_v for j in range(1, task.model.njoints)
                if task.model.names[j].startswith("ur5/")]
    assert len(panda_cols) == 7 and len(ur5_cols) == 6
    for q in test_configurations(task, kin, seed=303, n=2):
        kin.update(q)
        J = kin.J[_rows(task, "c0")]  # a -> b
        assert np.abs(J[:, panda_cols]).max() > 1e-3
        assert np.abs(J[:, ur5_cols]).max() > 1e-3
        Jb = kin.J[_rows(task, "c3")]  # b -> world: no panda columns
        assert np.all(Jb[:, panda_cols] == 0.0)


def test_subset_rows_are_the_selected_rows_of_the_full_constraint():
    d = SCENES["ur5"]()
    task, kin = compiled(d)
    for q in test_configurations(task, kin, seed=304, n=2):
        kin.update(q)
        full_J, full_z = kin.J[_rows(task, "c0")], kin.z[_rows(task, "c0")]
        sel = [COORDINATES.index(k) for k in ["gamma", "x", "beta", "z"]]
        np.testing.assert_allclose(kin.J[_rows(task, "c5")], full_J[sel], atol=1e-14)
        np.testing.assert_allclose(kin.z[_rows(task, "c5")], full_z[sel], atol=1e-14)


def test_euler_singularity_is_flagged_and_rows_stay_finite():
    """beta = pi/2 exactly: E^-1 blows up; the rows must stay finite and the
    singularity must be reported."""
    d = task_dict(
        objects=[{"name": "tool", "parent": "panda/panda_hand_tcp"}, {"name": "table"}],
        features=[{"name": "ee", "object": "tool"}, {"name": "w", "object": "table"}],
        constraints=[{"name": "c", "f1": "w", "f2": "ee", "coords": ALL6,
                      "target": {"type": "constant", "value": 0.0}}],
    )
    task, kin = compiled(d)
    kin.update(task.q0)
    # place the world feature so that R_w^T R_ee = Ry(pi/2)
    R_ee = kin.R[task.feature_index["ee"]]
    R_w = R_ee @ rot_y(math.pi / 2).T
    rpy = [float(v) for v in pin.rpy.matrixToRpy(R_w)]
    d["objects"][1]["pose"] = {"xyz": [0.3, 0.0, 0.2], "rpy": rpy}
    task, kin = compiled(d)
    kin.update(task.q0)
    assert kin.singular
    assert abs(kin.z[4] - math.pi / 2) < 1e-6
    assert np.all(np.isfinite(kin.J)) and np.all(np.isfinite(kin.z))
    assert np.abs(kin.J).max() < 1e4
