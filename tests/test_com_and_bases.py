"""The centre of mass as a feature (objects on '<robot>/@com') and planar
mobile bases (robots with "base": "planar"): positions against Pinocchio
computed independently, J_Z against central finite differences, and a
closed loop on each."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import fd_jacobian, panda, random_configuration
from taskspec.solver import api
from taskspec.solver.inspect import Kinematics, compile_task, euler_zyx, feature_poses

FD_STEP, FD_TOL = 1e-6, 1e-6


COM_TASKS = {
    "talos": [{"name": "talos", "source": "example-robot-data:talos", "base": "free-flyer"}],
    "panda_ur5": [panda("a"), {"name": "b", "source": "example-robot-data:ur5", "base_pose": {"xyz": [0.8, 0.0, 0.0]}}],
}


@pytest.mark.parametrize("scene", list(COM_TASKS))
def test_com_feature_position_and_jacobian(scene):
    robots = COM_TASKS[scene]
    r = robots[-1]["name"]
    spec = api.parse_task({
        "format": 1, "name": "com", "robots": robots,
        "objects": [{"name": "ground"}, {"name": "c", "parent": f"{r}/@com", "pose": {"xyz": [0.0, 0.0, -0.1]}}],
        "features": [{"name": "g", "object": "ground"}, {"name": "com", "object": "c"}],
        "constraints": [{"name": "balance", "f1": "g", "f2": "com", "coords": ["x", "y", "z"],
                         "target": {"type": "constant", "value": 0.0}}],
    })
    task = compile_task(spec)
    kin = Kinematics(task)
    rng = np.random.default_rng(3)
    # the robot alone, loaded independently: its centre of mass
    alone = compile_task(api.parse_task({"format": 1, "robots": [robots[-1]]}))
    for _ in range(4):
        q = random_configuration(task.model, rng)
        kin.update(q)
        qi = q[task.model.nq - alone.model.nq:]
        c = pin.centerOfMass(alone.model, alone.model.createData(), qi)  # base_pose is in its model already
        np.testing.assert_allclose(kin.z, c + [0.0, 0.0, -0.1], atol=1e-9)
        err = np.abs(kin.J - fd_jacobian(task, kin, q)).max()
        assert err <= FD_TOL, err
        if scene == "panda_ur5":  # the ur5's centre of mass does not move with the panda's joints
            assert np.abs(kin.J[:, :7]).max() == 0.0


def test_com_held_while_a_hand_reaches():
    """Talos, soles fixed: its CoM held over the feet (x, y) at priority 0 while
    the left hand reaches 15 cm forward at priority 1."""
    robots = COM_TASKS["talos"]
    objects = [{"name": "ground"}, {"name": "c", "parent": "talos/@com"},
               {"name": "lsole", "parent": "talos/left_sole_link"}, {"name": "rsole", "parent": "talos/right_sole_link"},
               {"name": "hand", "parent": "talos/gripper_left_base_link"}]
    features = [{"name": "g", "object": "ground"}, {"name": "com", "object": "c"}, {"name": "ls", "object": "lsole"},
                {"name": "rs", "object": "rsole"}, {"name": "h", "object": "hand"}]
    probe = compile_task(api.parse_task({"format": 1, "robots": robots, "objects": objects, "features": features}))
    poses = feature_poses(probe, probe.q0)
    idx = {f.name: i for i, f in enumerate(probe.features)}
    def hold(name, f):
        R, p = poses[idx[f]]
        return {"name": name, "f1": "g", "f2": f, "coords": ["x", "y", "z", "alpha", "beta", "gamma"],
                "target": {"type": "constant", "value": [*p, *euler_zyx(R)]}}
    c0 = poses[idx["com"]][1]
    hand = poses[idx["h"]][1]
    spec = api.parse_task({
        "format": 1, "name": "reach", "robots": robots, "objects": objects, "features": features,
        "constraints": [hold("left_foot", "ls"), hold("right_foot", "rs"),
                        {"name": "balance", "f1": "g", "f2": "com", "coords": ["x", "y"],
                         "target": {"type": "constant", "value": list(c0[:2])}},
                        {"name": "reach", "f1": "g", "f2": "h", "coords": ["x", "y", "z"], "priority": 1,
                         "target": {"type": "constant", "value": [hand[0] + 0.15, hand[1], hand[2]]}}],
        "control": {"dt": 0.002, "duration": 2.0},
    })
    log = api.simulate(spec, progress=False)
    # held to micrometres while the hand moves (what is left is the velocity-level loop's
    # integration error, second order in qdot dt, corrected by the feedback)
    assert np.abs(log["balance/error"]).max() < 1e-5
    assert np.abs(log["left_foot/error"]).max() < 1e-5
    assert np.abs(log["reach/error"][-1]).max() < 1e-3


def test_planar_base_jacobian_and_reach_beyond_the_arm():
    """TIAGo on a planar base (x, y, yaw): J_Z of its arm tool against finite
    differences, and a target 1.5 m away reached by base and arm in one QP."""
    robot = {"name": "tiago", "source": "example-robot-data:tiago", "base": "planar"}
    objects = [{"name": "ground"}, {"name": "tool", "parent": "tiago/arm_tool_link"}]
    features = [{"name": "g", "object": "ground"}, {"name": "t", "object": "tool"}]
    probe = compile_task(api.parse_task({"format": 1, "robots": [robot], "objects": objects, "features": features}))
    assert probe.model.joints[1].shortname() == "JointModelPlanar"
    p0 = feature_poses(probe, probe.q0)[1][1]
    target = [p0[0] + 1.5, p0[1] + 0.3, p0[2]]
    spec = api.parse_task({"format": 1, "name": "fetch", "robots": [robot], "objects": objects, "features": features,
                           "constraints": [{"name": "reach", "f1": "g", "f2": "t", "coords": ["x", "y", "z"],
                                            "target": {"type": "constant", "value": target}, "gain": 2.0}],
                           "posture": {"joint_weights": {"tiago/root_joint": 0.0}},
                           "control": {"dt": 0.01, "duration": 6.0}})
    task = compile_task(spec)
    kin = Kinematics(task)
    rng = np.random.default_rng(7)
    for _ in range(3):
        pin.seed(int(rng.integers(1 << 30)))
        q = pin.randomConfiguration(
            task.model, np.maximum(task.model.lowerPositionLimit, -2.0), np.minimum(task.model.upperPositionLimit, 2.0))
        kin.update(q)
        assert np.abs(kin.J - fd_jacobian(task, kin, q)).max() <= FD_TOL
    log = api.simulate(spec, progress=False)
    assert np.abs(log["reach/error"][-1]).max() < 1e-3
    base_xy = log["q"][-1, :2]
    assert np.linalg.norm(base_xy) > 0.5  # the base drove: the arm alone cannot stretch 1.5 m further
    assert np.all(np.abs(log["qdot"][:, :3]).max(axis=0) <= np.array([1.0, 1.0, 1.5]) + 1e-9)  # the base's limits
