"""A custom law: constraints on a rate

A law turns a constraint into rows of the QP. The built-in ones servo a
position (geometric) or a force. This file adds kind "rate": the target
profile is a desired RATE v_d(t) of the coordinate, with no position
feedback, "move along the seam at 2 cm/s" rather than "be at x(t)":

    first order    J_Z qdot  = v_d
    second order   J_Z qddot = vdot_d + K_D (v_d - zdot) - Jdot_Z qdot

(K_D is the constraint's ``gain_d``; ``gain`` is not used). The row's error
is the rate error zdot - v_d [m/s, rad/s], with zdot = J_Z qdot (first order:
the velocity commanded at the last tick); it adds no Levenberg-Marquardt
damping (err_z = 0), and z_d shows z itself, since no position is asked for.
Inequalities (a speed limit) are refused with a TaskError.

The task: a Panda's hand slides along x at v_d, a trapezoid 0 -> 2 cm/s ->
0, while a geometric constraint holds y, z and the orientation. Run in
velocity and in acceleration mode; the rate measured from the log (finite
differences of z) must match v_d.

    .venv/bin/python examples/03_custom_law.py
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import taskspec.solver as api
from taskspec.solver.inspect import compile_task, feature_poses


@api.register_law
class RateLaw(api.Law):
    kind = "rate"

    def __init__(self, task, constraints, out):
        super().__init__(task, constraints, out)
        mine = {c.name for c in constraints}
        issues = [api.Issue(f"constraints[{i}].relation", f"a rate constraint takes relation '=', not '{c.relation}'")
                  for i, c in enumerate(task.spec.constraints) if c.name in mine and c.relation != "="]
        if issues:  # the law is built with the Simulation: that is where a task hears of it
            raise api.TaskError(issues)

    def evaluate(self, ctx, order):
        out, kin = self.out, ctx.kin
        for c in self.constraints:
            r = c.rows
            v_d, vdot_d, _ = c.target.at(ctx.t)
            zdot = kin.J[r] @ ctx.qdot if order == 1 else ctx.zdot[r]
            out.z_d[r] = kin.z[r]
            out.err[r] = zdot - v_d
            out.err_z[r] = 0.0
            out.rate[r] = v_d if order == 1 else vdot_d + c.gain_d * (v_d - zdot) - ctx.drift[r]


TIMES, SPEEDS = [0.0, 0.5, 3.5, 4.0], [0.0, 0.02, 0.02, 0.0]  # [s], v_d [m/s]
DISTANCE = sum((t1 - t0) * (v0 + v1) / 2 for t0, t1, v0, v1 in zip(TIMES, TIMES[1:], SPEEDS, SPEEDS[1:]))


def task_spec(mode: str, start: pin.SE3 | None = None, relation: str = "=") -> api.TaskSpec:
    start = pin.SE3.Identity() if start is None else start
    quat = pin.Quaternion(start.rotation).coeffs().tolist()  # x y z w
    return api.parse_task({
        "format": 1,
        "name": f"slide_{mode}",
        "robots": [{"name": "panda", "source": "example-robot-data:panda",
                    "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"]}],
        "objects": [
            {"name": "start", "pose": {"xyz": start.translation.tolist(), "quat_xyzw": quat}},
            {"name": "hand", "parent": "panda/panda_hand_tcp"},
        ],
        "features": [{"name": "start", "object": "start"}, {"name": "tcp", "object": "hand"}],
        "constraints": [
            {"name": "slide", "kind": "rate", "f1": "start", "f2": "tcp", "coords": ["x"], "relation": relation,
             "target": {"type": "waypoints", "times": TIMES, "values": SPEEDS}, "gain_d": 20.0},
            {"name": "hold", "f1": "start", "f2": "tcp", "coords": ["y", "z", "alpha", "beta", "gamma"],
             "target": {"type": "constant", "value": 0.0}},
        ],
        "control": {"mode": mode, "duration": 4.5},
    })


def main() -> None:
    # The start frame is the hand's pose at q0: every held coordinate starts at 0.
    probe = compile_task(task_spec("velocity"))
    R, p = feature_poses(probe, probe.q0)[probe.feature_index["tcp"]]
    start = pin.SE3(R, p)
    print(f"hand at q0: {np.round(p, 4)} m; sliding along its x axis {np.round(R[:, 0], 3)}")

    worst = {}
    for mode in ("velocity", "acceleration"):
        log = api.simulate(task_spec(mode, start), progress=False)
        t, x = log["t"], log["slide/z"][:, 0]
        rate = np.diff(x) / probe.dt  # the rate measured over each tick
        v_d = np.interp(t[:-1], TIMES, SPEEDS)
        cruise = (t[:-1] >= 1.0) & (t[:-1] <= 3.4)  # on the ramps the tick's rate lags by up to vdot_d dt
        worst[mode] = float(np.abs(rate - v_d)[cruise].max())
        hold = float(np.abs(log["hold/error"][-1]).max())
        print(f"{mode:>12}: measured rate at t = 2 s {rate[int(2.0 / probe.dt)] * 100:.4f} cm/s (v_d 2 cm/s); "
              f"max |rate - v_d| cruising {worst[mode]:.2e} m/s")
        print(f"{'':>12}  travelled {x[-1]:.5f} m (the integral of v_d: {DISTANCE:.5f} m); "
              f"held coordinates final |error| {hold:.1e}; non-optimal ticks "
              f"{np.count_nonzero(log['solver/status'] != api.Status.OPTIMAL)}")
        assert hold < 1e-4, f"{mode}: y, z or orientation drifted ({hold:.2e})"
        assert abs(x[-1] - DISTANCE) < 1e-4, f"{mode}: travelled {x[-1]:.5f} m, not {DISTANCE:.5f} m"
        assert np.all(log["solver/status"] == api.Status.OPTIMAL)
    print(f"max |measured rate - v_d| while cruising: {max(worst.values()):.2e} m/s")

    try:
        api.Simulation(task_spec("velocity", start, relation="<="))
    except api.TaskError as e:
        print(f"a speed limit is refused: {e}")
    else:
        raise AssertionError("the rate law accepted an inequality")

    assert max(worst.values()) < 1e-6, worst


if __name__ == "__main__":
    main()
