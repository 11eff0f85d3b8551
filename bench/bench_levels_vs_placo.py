"""taskspec against placo on a Talos problem with three priority levels and active inequalities.

    build/venv-placo/bin/python bench/bench_levels_vs_placo.py [--steps 600] [--blocks 30] [--json OUT]

(placo pins Pinocchio 3.8: run from its own venv, as ``bench_vs_placo.py``.)

The problem, at dt = 5 ms from Talos's half-sitting configuration, floating base:

    level 0   both soles fixed (6D each); the centre of mass (x, y) inside a rectangle
              round the feet (an inequality: the range constraint of taskspec, placo's
              CoM polygon constraint)
    level 1   the right gripper reaches for a point 1 m ahead of it and 10 cm lower, out of reach (position,
              K_P 2 /s): the arm's joints run into their limits and the CoM into its bound;
              the left gripper holds its pose (6D, K_P 20 /s)
    level 2   the posture (K_q 1 /s)

with joint position and velocity limits. The levels are taskspec's strict priorities; placo has
two (hard tasks and constraints, and weighted soft tasks), so its soft tasks get weights 1
(level 1) and 1e-4 (the posture): the same problem where the levels do not conflict, a weighted
approximation where they do. The gains reach placo through its targets (``_problems.PlacoSide``).

Both sides run their closed loop for ``--steps`` steps; their steps are timed in interleaved
blocks, and the report gives the medians, the ratios, and what was active: the ticks taskspec
solved with its QP (a bound or an inequality active), the share of steps with the CoM on its
bound, the joints at a limit at the end, and how close each side's gripper got.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _problems import SCENARIOS, TaskspecSide, _pose, frame_poses, pink_model, placo_urdf  # noqa: E402
from taskspec.solver.spec.taskfile import parse_task  # noqa: E402

SC = next(s for s in SCENARIOS if s.name == "talos")
SOLES = ("left_sole_link", "right_sole_link")
LEFT, RIGHT = "gripper_left_base_link", "gripper_right_base_link"
REACH = np.array([1.0, 0.0, -0.1])
"""[m] how far ahead of the right gripper's start the reach target is (world axes)"""
K_REACH, K_HOLD, K_POSTURE = 2.0, 20.0, 1.0


def support(poses) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners [m, world x y] of the CoM's rectangle: the soles' centres -4/+2 cm in x,
    +-4 cm outside them in y (a reach forward soon meets the front edge)."""
    c = np.array([poses[s].translation[:2] for s in SOLES])
    return np.array([c[:, 0].min() - 0.04, c[:, 1].min() - 0.04]), np.array([c[:, 0].max() + 0.02,
                                                                              c[:, 1].max() + 0.04])


def taskspec_levels(q0, poses):
    lo, hi = support(poses)
    goal = pin.SE3(np.eye(3), poses[RIGHT].translation + REACH)
    objects = [{"name": "floor"}, {"name": "com", "parent": "talos/@com"}, {"name": "goal", "pose": _pose(goal)}]
    features = [{"name": "floor", "object": "floor"}, {"name": "com", "object": "com"},
                {"name": "goal", "object": "goal"}]
    constraints = []
    for frame in (*SOLES, LEFT, RIGHT):
        objects += [{"name": f"{frame}_start", "pose": _pose(poses[frame])}, {"name": frame, "parent": f"talos/{frame}"}]
        features += [{"name": f"{frame}_start", "object": f"{frame}_start"}, {"name": frame, "object": frame}]
    for s in SOLES:
        constraints.append({"name": s, "f1": f"{s}_start", "f2": s, "coords": ["x", "y", "z", "alpha", "beta", "gamma"],
                            "target": {"type": "constant", "value": 0.0}, "gain": K_HOLD, "priority": 0})
    constraints.append({"name": "balance", "f1": "floor", "f2": "com", "coords": ["x", "y"], "relation": "range",
                        "lower": {"type": "constant", "value": lo.tolist()},
                        "upper": {"type": "constant", "value": hi.tolist()}, "gain": K_HOLD, "priority": 0})
    constraints.append({"name": "reach", "f1": "goal", "f2": RIGHT, "coords": ["x", "y", "z"],
                        "target": {"type": "constant", "value": 0.0}, "gain": K_REACH, "priority": 1})
    constraints.append({"name": "hold_left", "f1": f"{LEFT}_start", "f2": LEFT,
                        "coords": ["x", "y", "z", "alpha", "beta", "gamma"],
                        "target": {"type": "constant", "value": 0.0}, "gain": K_HOLD, "priority": 1})
    return parse_task({
        "format": 1, "name": "bench_talos_levels",
        "robots": [{"name": "talos", "source": "example-robot-data:talos", "reference": SC.reference,
                    "base": "free-flyer"}],
        "objects": objects, "features": features, "constraints": constraints,
        "posture": {"weight": 1.0, "gain": K_POSTURE, "joint_weights": {"talos/root_joint": 0.0}},
        "control": {"dt": SC.dt, "solver": "piqp", "damping": 0.0, "lm_damping": 0.0, "limit_gain": 1.0},
    }), goal, (lo, hi)


class PlacoLevels:
    """The same problem for placo (see the module docstring); ``core_ns``: solve + update_kinematics."""

    def __init__(self, q0, poses, goal, box):
        import placo

        path, text = placo_urdf(SC)
        self.robot = robot = placo.RobotWrapper(path, placo.Flags.ignore_collisions, text)
        self.q0 = q0.copy()
        self.solver = s = placo.KinematicsSolver(robot)
        s.dt = SC.dt
        s.enable_joint_limits(True)
        s.enable_velocity_limits(True)
        s.problem.regularization = 1e-12
        for sole in SOLES:
            s.add_frame_task(sole, poses[sole].homogeneous).configure(sole, "hard", 1.0, 1.0)
        lo, hi = box
        s.add_com_polygon_constraint([np.array(v) for v in ([lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]],
                                                            [lo[0], hi[1]])], 0.0)
        self.reach = s.add_position_task(RIGHT, goal.translation.copy())
        self.reach.configure("reach", "soft", 1.0)
        self.hold = s.add_frame_task(LEFT, poses[LEFT].homogeneous)
        self.hold.configure("hold_left", "soft", 1.0, 1.0)
        self.posture = s.add_joints_task()
        self.posture.configure("posture", "soft", 1e-4)
        self.names = list(robot.model.names)[2:]
        self._q_index = np.array([robot.get_joint_offset(n) for n in self.names])
        self.goal, self.left = goal.translation.copy(), poses[LEFT]
        self.reset()
        self.q_rest = self.q0[self._q_index]

    def reset(self):
        self.robot.state.q = self.q0.copy()
        self.robot.state.qd = np.zeros(self.robot.model.nv)
        self.robot.update_kinematics()
        self.core_ns = 0

    @property
    def q(self):
        return self.robot.state.q.copy()

    def step(self):
        r, dt = self.robot, SC.dt
        p = r.get_T_world_frame(RIGHT)[:3, 3]
        self.reach.target_world = p + K_REACH * dt * (self.goal - p)
        M = r.get_T_world_frame(LEFT)
        R, p = M[:3, :3], M[:3, 3]
        T = np.eye(4)
        T[:3, :3] = pin.exp3(K_HOLD * dt * pin.log3(self.left.rotation @ R.T)) @ R
        T[:3, 3] = p + K_HOLD * dt * (self.left.translation - p)
        self.hold.T_world_frame = T
        qj = r.state.q[self._q_index]
        self.posture.set_joints(dict(zip(self.names, (qj + K_POSTURE * dt * (self.q_rest - qj)).tolist())))
        t0 = time.perf_counter_ns()
        self.solver.solve(True)
        r.update_kinematics()
        self.core_ns = time.perf_counter_ns() - t0


def _facts(model, qs, goal, box) -> dict:
    """What was active over a run of configurations qs (Pinocchio's model with a free flyer)."""
    data = model.createData()
    lo, hi = box
    on_bound, dist = 0, []
    fid = model.getFrameId(RIGHT)
    for q in qs:
        com = pin.centerOfMass(model, data, q)
        on_bound += bool(np.any(com[:2] <= lo + 1e-3) or np.any(com[:2] >= hi - 1e-3))
        pin.framesForwardKinematics(model, data, q)
        dist.append(float(np.linalg.norm(data.oMf[fid].translation - goal.translation)))
    q = qs[-1]
    at_limit = int(np.sum((q[7:] <= model.lowerPositionLimit[7:] + 1e-4) | (q[7:] >= model.upperPositionLimit[7:] - 1e-4)))
    return {"com_on_bound_share": on_bound / len(qs), "joints_at_a_limit_at_the_end": at_limit,
            "reach_distance_start_m": dist[0], "reach_distance_end_m": dist[-1]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--blocks", type=int, default=30)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    model, q0 = pink_model(SC)
    poses = frame_poses(model, q0, (*SOLES, LEFT, RIGHT))
    spec, goal, box = taskspec_levels(q0, poses)
    ts = TaskspecSide(spec)  # TASKSPEC_QP as the caller's environment says (python by default)
    before = os.environ.get("TASKSPEC_QP")
    os.environ["TASKSPEC_QP"] = "native"  # the same problem with the QP levels compiled (read at construction)
    try:
        tq = TaskspecSide(spec)
    finally:
        if before is None:
            del os.environ["TASKSPEC_QP"]
        else:
            os.environ["TASKSPEC_QP"] = before
    pl = PlacoLevels(q0, poses, goal, box)
    if ts.task.model.nq != model.nq:
        raise SystemExit(f"taskspec's model nq {ts.task.model.nq} differs from Pinocchio's {model.nq}")
    # the closed loops, timed in interleaved blocks of steps (the order rotating)
    per = max(1, a.steps // a.blocks)
    objs = {"taskspec": ts, "taskspec_qp_native": tq, "placo": pl}
    names = list(objs)
    times = {"taskspec": [], "taskspec_qp_native": [], "placo": [], "placo_core": []}
    qs = {n: [] for n in names}
    for b in range(a.blocks):
        for side in names[b % 3:] + names[:b % 3]:
            obj = objs[side]
            for k in range(per):
                t0 = time.perf_counter_ns()
                obj.step()
                dt = time.perf_counter_ns() - t0
                if k:  # the first step of a block is cold (the other side's block ran before it)
                    times[side].append(dt / 1e3)
                    if side == "placo":
                        times["placo_core"].append(pl.core_ns / 1e3)
                qs[side].append(obj.q)
    med = {k: float(np.median(v)) for k, v in times.items()}
    out = {"steps": per * a.blocks, "median_us": med, "p99_us": {k: float(np.percentile(v, 99)) for k, v in times.items()},
           "ratio_taskspec_placo": med["taskspec"] / med["placo"],
           "ratio_taskspec_placo_core": med["taskspec"] / med["placo_core"],
           "ratio_taskspec_qp_native_placo": med["taskspec_qp_native"] / med["placo"],
           "ratio_taskspec_qp_native_placo_core": med["taskspec_qp_native"] / med["placo_core"],
           "taskspec_qp_ticks": int(ts.qp_ticks), "taskspec_non_optimal_ticks": int(ts.non_optimal_ticks),
           "taskspec_qp_native_qp_ticks": int(tq.qp_ticks),
           "taskspec_path": ts.sim.controller.tick_path, "taskspec_qp_native_path": tq.sim.controller.tick_path,
           "max_dq_qp_native_python": float(np.max(np.abs(np.array(qs["taskspec"]) - np.array(qs["taskspec_qp_native"])))),
           **{n: _facts(model, qs[n], goal, box) for n in names}}
    print(f"Talos, 3 levels, CoM box and joint limits active: {out['steps']} steps per side, medians [us]")
    print(f"  taskspec {med['taskspec']:.1f}  placo {med['placo']:.1f}  placo core {med['placo_core']:.1f}   "
          f"ts/placo {out['ratio_taskspec_placo']:.2f}  ts/core {out['ratio_taskspec_placo_core']:.2f}")
    print(f"  taskspec, QP levels compiled (TASKSPEC_QP=native) {med['taskspec_qp_native']:.1f}   "
          f"ts/placo {out['ratio_taskspec_qp_native_placo']:.2f}  ts/core {out['ratio_taskspec_qp_native_placo_core']:.2f}"
          f"   max |dq| against the Python QP {out['max_dq_qp_native_python']:.1e} rad")
    print(f"  taskspec solved {ts.qp_ticks} of {ts.sim.n} ticks with its QP (non-optimal: {ts.non_optimal_ticks}); "
          f"compiled {tq.qp_ticks} of {tq.sim.n}")
    for side in names:
        f = out[side]
        print(f"  {side:18s} CoM on its bound {100 * f['com_on_bound_share']:.0f} % of the steps, "
              f"{f['joints_at_a_limit_at_the_end']} joints at a limit at the end, the gripper "
              f"{f['reach_distance_start_m']:.3f} -> {f['reach_distance_end_m']:.3f} m from its target")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
