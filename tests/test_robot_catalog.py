"""The example-robot-data catalogue (discovered from the installed package)
and build_system's model cache.

The 12 historical short names are a compatibility contract (shipped tasks
say ``example-robot-data:panda``), so their entries are written out here as
they were before discovery existed."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from taskspec.solver.compile import robots as R
from taskspec.solver.spec.errors import RobotNotFound, TaskError
from taskspec.solver.compile.robots import CATALOG, CatalogEntry, build_system, catalog_problems, erd_robots_dir, resolve_source
from taskspec.solver.spec.task import RobotSpec

LEGACY = {
    "panda": CatalogEntry("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf", "default",
                          "panda_hand_tcp"),
    "ur3": CatalogEntry("ur_description/urdf/ur3_robot.urdf", None, None, "tool0"),
    "ur5": CatalogEntry("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf", None, "tool0"),
    "ur10": CatalogEntry("ur_description/urdf/ur10_robot.urdf", None, None, "tool0"),
    "xarm7": CatalogEntry("xarm_description/urdf/xarm7.urdf", "xarm_description/srdf/xarm7.srdf", None, "link_eef"),
    "kinova": CatalogEntry("kinova_description/robots/kinova.urdf", "kinova_description/srdf/kinova.srdf", None,
                           "j2s6s200_end_effector"),
    "z1": CatalogEntry("z1_description/urdf/z1.urdf", "z1_description/srdf/z1.srdf", None, "gripperMover"),
    "talos_arm": CatalogEntry("talos_data/robots/talos_left_arm.urdf", None, None, "gripper_left_joint"),
    "talos": CatalogEntry("talos_data/robots/talos_reduced.urdf", "talos_data/srdf/talos.srdf", "half_sitting",
                          "gripper_left_joint", base="free-flyer"),
    "tiago": CatalogEntry("tiago_description/robots/tiago_no_hand.urdf", None, None, "arm_tool_link"),
    "baxter": CatalogEntry("baxter_description/urdf/baxter.urdf", None, None, "left_gripper"),
    "so101": CatalogEntry("so_arm_description/urdf/so101.urdf", None, None, "gripper_frame_link"),
}

NEW_ROBOTS = ["allegro_hand", "allegro_left_hand", "g1", "g1_hand", "pr2", "tiago_pro", "romeo", "icub", "anymal",
              "anymal_c", "solo12", "go2", "hyq", "human", "centauro", "baxter", "tiago_dual", "b1_z1", "hector",
              "borinot", "double_pendulum_continuous"]
"""robots the old hand-written catalogue did not have (or whose discovered
variants are new), covering arms, hands, humanoids, quadrupeds, flyers"""


def spec(name: str = "r", robot: str = "ur10", **extra) -> RobotSpec:
    return RobotSpec(name=name, source=f"example-robot-data:{robot}", **extra)


@pytest.fixture
def fresh_cache():
    R.clear_cache()
    yield
    R.clear_cache()


# --------------------------------------------------------------------------- catalogue


@pytest.mark.parametrize("name", sorted(LEGACY))
def test_legacy_alias_keeps_its_files_and_defaults(name):
    want = LEGACY[name]
    got = CATALOG[name]
    assert (got.urdf, got.srdf, got.reference, got.end_effector, got.base) == \
        (want.urdf, want.srdf, want.reference, want.end_effector, want.base)
    urdf, srdf, _, entry = resolve_source(f"example-robot-data:{name}")
    root = erd_robots_dir()
    assert urdf == root / want.urdf and urdf.is_file()
    assert srdf == (root / want.srdf if want.srdf else None)
    assert entry == got


def test_every_installed_urdf_is_discovered_once_named_or_reported():
    root = erd_robots_dir()
    on_disk = {p.relative_to(root).as_posix() for p in root.rglob("*.urdf")}
    listed = {e.urdf for e in CATALOG.values()}
    broken = {msg.split(":", 1)[0] for msg in catalog_problems().values()}
    assert listed | broken == on_disk
    assert not listed & broken
    assert len(CATALOG) > len(LEGACY) + 30
    for name in CATALOG:  # the GUI uses catalogue names as robot names
        RobotSpec(name=name, source=f"example-robot-data:{name}")
        assert re.fullmatch(r"[a-z0-9_]+", name)


def test_naming_scheme_stems_and_family_qualified_collisions():
    # a unique stem is the name
    assert CATALOG["tiago_pro"].urdf == "tiago_pro_description/robots/tiago_pro.urdf"
    assert CATALOG["anymal_kinova"].urdf == "anymal_b_simple_description/robots/anymal-kinova.urdf"
    # two anymal.urdf: both qualified by their family; 'anymal' is ERD's anymal (B)
    assert CATALOG["anymal_b_simple_anymal"].urdf == "anymal_b_simple_description/robots/anymal.urdf"
    assert CATALOG["anymal_c_simple_anymal"].urdf == "anymal_c_simple_description/urdf/anymal.urdf"
    assert CATALOG["anymal"] == CATALOG["anymal_b_simple_anymal"]
    # a stem taken by an alias of another file is qualified
    assert CATALOG["tiago_tiago"].urdf == "tiago_description/robots/tiago.urdf"
    assert CATALOG["allegro_hand"].urdf == "allegro_hand_description/urdf/allegro_right_hand.urdf"
    # lookups forgive case and dashes
    assert resolve_source("example-robot-data:TwoDofs")[0] == resolve_source("example-robot-data:twodofs")[0]


def test_discovery_guesses_srdf_reference_base_and_tool():
    c = CATALOG
    assert (c["talos_reduced"].srdf, c["talos_reduced"].reference, c["talos_reduced"].base) == \
        ("talos_data/srdf/talos.srdf", "half_sitting", "free-flyer")
    assert c["talos_left_arm"].base == "fixed"  # shares the humanoid's SRDF, but is an arm
    assert c["ur5_robot"].srdf == "ur_description/srdf/ur5.srdf" and c["ur5_robot"].reference is None
    assert (c["go2"].reference, c["go2"].base) == ("standing", "free-flyer")
    assert (c["icub"].reference, c["icub"].base) == ("half_sitting", "free-flyer")
    assert c["borinot"].reference == "home" and c["borinot"].base == "free-flyer"
    assert c["romeo"].base == "free-flyer"  # its SRDF has no root joint: its feet tell
    assert c["pr2"].base == c["tiago_pro"].base == c["allegro_hand"].base == "fixed"
    assert c["pr2"].end_effector == "l_gripper_tool_frame"
    assert c["tiago_pro"].end_effector == "arm_left_tool_link"
    assert c["panda_collision"].end_effector == "panda_hand_tcp"
    assert c["allegro_hand"].end_effector.endswith("_tip")
    assert c["solo12"].end_effector == "FL_FOOT"


@pytest.mark.parametrize("name", NEW_ROBOTS)
def test_new_robot_builds_with_its_end_effector(name):
    entry = CATALOG[name]
    system = build_system([spec(name, name, base=entry.base)])
    assert system.model.nv > 0
    assert system.model.existFrame(f"{name}/{entry.end_effector}")
    assert system.q0.shape == (system.model.nq,)
    if entry.reference:  # it starts in its reference configuration
        np.testing.assert_allclose(system.q0, system.model.referenceConfigurations[entry.reference], atol=1e-12)


def test_unknown_robot_lists_close_matches():
    with pytest.raises(RobotNotFound) as e:
        resolve_source("example-robot-data:pandaa")
    assert "panda" in str(e.value) and "pandaa" in str(e.value)
    with pytest.raises(RobotNotFound) as e:
        build_system([spec("x", "tiago_pr")])
    assert "robots[0].source" in str(e.value) and "tiago_pro" in str(e.value)


def test_unloadable_urdf_is_reported_not_listed():
    problems = catalog_problems()
    if not problems:
        pytest.skip("every URDF of this example-robot-data loads")
    for name in problems:
        assert name not in CATALOG
        with pytest.raises(TaskError) as e:
            build_system([spec("x", name)])
        assert name in str(e.value) and "robots[0].source" in str(e.value)
    if "ur_ur3" in problems:  # ur3.urdf: <robot> without a name
        assert "ur3.urdf" in problems["ur_ur3"]


# --------------------------------------------------------------------------- cache


def test_cache_is_bounded_lru(fresh_cache):
    n = R.CACHE_SIZE + 4
    for i in range(n):
        build_system([spec(f"r{i}")])  # the name prefixes frames: part of the key
    info = R.cache_info()
    assert info["size"] == R.CACHE_SIZE and info["builds"] == n
    build_system([spec(f"r{n - 1}")])  # most recent: a hit
    assert R.cache_info()["builds"] == n
    build_system([spec("r0")])  # evicted first: rebuilt
    assert R.cache_info()["builds"] == n + 1
    assert R.cache_info()["size"] == R.CACHE_SIZE


def test_free_joint_initial_q_reuses_the_model(fresh_cache):
    a = build_system([spec(initial_q={"shoulder_lift_joint": 0.3})])
    builds = R.cache_info()["builds"]
    b = build_system([spec(initial_q={"shoulder_lift_joint": -0.7, "elbow_joint": 1.1})])
    assert b.model is a.model and R.cache_info()["builds"] == builds
    j = b.model.joints[b.model.getJointId("r/shoulder_lift_joint")]
    assert b.q0[j.idx_q] == -0.7 and a.q0[j.idx_q] == 0.3
    assert b.q0[b.model.joints[b.model.getJointId("r/elbow_joint")].idx_q] == 1.1
    # a fresh q0 every call
    b.q0[:] = 9.0
    assert build_system([spec(initial_q={"shoulder_lift_joint": -0.7})]).q0[j.idx_q] == -0.7
    # an unknown joint is still reported on a cache hit
    with pytest.raises(TaskError, match=r"robots\[0\]\.initial_q\.nope"):
        build_system([spec(initial_q={"nope": 1.0})])


def test_cached_q0_equals_an_uncached_build(fresh_cache):
    kw = dict(base="free-flyer", base_pose={"xyz": [0.1, 0.0, 1.0], "rpy": [0.0, 0.0, 0.3]},
              locked_joints=["head_1_joint"])
    build_system([spec("t", "talos", **kw, initial_q={"head_1_joint": 0.2, "arm_left_4_joint": -1.0})])
    hit = build_system([spec("t", "talos", **kw, initial_q={"head_1_joint": 0.2, "arm_left_4_joint": -0.5})])
    R.clear_cache()
    miss = build_system([spec("t", "talos", **kw, initial_q={"head_1_joint": 0.2, "arm_left_4_joint": -0.5})])
    assert miss.model is not hit.model and miss.model == hit.model
    np.testing.assert_array_equal(miss.q0, hit.q0)


def test_locked_joint_value_changes_the_model(fresh_cache):
    def tool_z(system):
        data = system.model.createData()
        pin.framesForwardKinematics(system.model, data, system.q0)
        return data.oMf[system.model.getFrameId("r/tool0")].translation[2]

    lock = ["shoulder_lift_joint"]
    a = build_system([spec(locked_joints=lock, initial_q={"shoulder_lift_joint": 0.0})])
    b = build_system([spec(locked_joints=lock, initial_q={"shoulder_lift_joint": -1.2})])
    assert b.model is not a.model and b.model != a.model
    assert a.model.nv == b.model.nv == 5
    assert abs(tool_z(a) - tool_z(b)) > 0.1
    assert build_system([spec(locked_joints=lock, initial_q={"shoulder_lift_joint": 0.0})]).model is a.model


def test_reference_of_unlocked_robot_only_changes_q0(fresh_cache):
    home = build_system([spec("z", "z1", reference="home")])
    up = build_system([spec("z", "z1", reference="arm_up")])
    assert up.model is home.model
    assert not np.array_equal(up.q0, home.q0)
    np.testing.assert_array_equal(up.q0, up.model.referenceConfigurations["arm_up"])
    with pytest.raises(TaskError, match="no reference configuration 'nope'"):
        build_system([spec("z", "z1", reference="nope")])
