"""A custom chart: the tilt of a tool axis

A chart turns the pose of feature f2 relative to f1 into coordinates a
constraint can name. The pose chart has x y z and ZYX Euler angles; "keep
the tool at 20 degrees to the surface normal, leaning any way" is awkward
there (it is cos(beta) cos(gamma) = cos 20deg, two coupled angles). This file
adds the chart "tilt": the direction of f2's z axis, u = R e3 (in f1), in
spherical coordinates about f1's z axis,

    tilt     = atan2(s, u_z)        in [0, pi]   the angle between the z axes
    azimuth  = atan2(u_y, u_x)      (-pi, pi]    the direction the axis leans to
    (s = sqrt(u_x^2 + u_y^2) = sin(tilt))

With udot = omega x u (omega: f2's angular velocity relative to f1, in f1),
their rates are z' = D_w omega (position plays no part, D_p = 0):

    tilt'    = (-u_y, u_x, 0) / s . omega                  (about the axis e3 x u)
    azimuth' = (-u_x u_z / s^2, -u_y u_z / s^2, 1) . omega

Both are singular at s = 0 (tilt 0 or pi: the axes are parallel and the
lean direction is undefined): there the chart uses s = SINGULAR_EPS and flags
the rows. A task should therefore not start with the axes exactly parallel.

The task: a Panda's laser holds its spot 12 cm above a slanted plate, tilts
its beam to 20 degrees off the plate's normal, then precesses half round the
normal at that tilt (an azimuth ramp of 180 degrees, across the +-pi wrap).
The example checks J_Z of the task against central finite differences and
the convergence of both coordinates.

    .venv/bin/python examples/02_custom_chart.py
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

import taskspec.solver as api
from taskspec.solver.inspect import Kinematics, compile_task, wrap_angle


@api.register_chart
class TiltChart(api.Chart):
    name = "tilt"
    coords = ("tilt", "azimuth")
    angular = frozenset(coords)
    descriptions = {
        "tilt": "tilt: angle between f1's z axis and f2's z axis (0 to pi; singular at 0 and pi)",
        "azimuth": "azimuth: direction f2's z axis leans to, about f1's z from f1's x (undefined at tilt 0)",
    }

    def local(self, d, R):
        ux, uy, uz = R[:, 2]
        s, singular = api.safe_radius(math.hypot(ux, uy))
        z = np.array([math.atan2(math.hypot(ux, uy), uz), math.atan2(uy, ux)])
        Dw = np.array([[-uy / s, ux / s, 0.0], [-ux * uz / s**2, -uy * uz / s**2, 1.0]])
        return z, np.zeros((2, 3)), Dw, singular


def task_spec(azimuth0: float = 0.0) -> api.TaskSpec:
    tilt = math.radians(20.0)
    return api.parse_task({
        "format": 1,
        "name": "tilted_laser",
        "robots": [{"name": "panda", "source": "example-robot-data:panda",
                    "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"]}],
        "objects": [
            # Slanted by 0.15 rad, so that the beam does not start parallel to the normal.
            {"name": "plate", "pose": {"xyz": [0.45, 0.0, 0.25], "rpy": [0.15, 0.0, 0.0]},
             "shape": {"type": "box", "size": [0.3, 0.3, 0.01]}},
            {"name": "laser", "parent": "panda/panda_hand_tcp",
             "shape": {"type": "cylinder", "radius": 0.01, "length": 0.06}},
        ],
        "features": [
            {"name": "plate_frame", "object": "plate", "pose": {"xyz": [0, 0, 0.005], "rpy": [math.pi, 0, 0]}},
            {"name": "nozzle", "object": "laser"},
        ],
        "constraints": [
            {"name": "spot", "f1": "plate_frame", "f2": "nozzle", "coords": ["x", "y", "z"],
             "target": {"type": "constant", "value": [0.0, 0.0, -0.12]}, "gain": 5.0},
            {"name": "beam_tilt", "f1": "plate_frame", "f2": "nozzle", "chart": "tilt", "coords": ["tilt"],
             "target": {"type": "constant", "value": tilt}, "gain": 5.0},
            {"name": "beam_azimuth", "f1": "plate_frame", "f2": "nozzle", "chart": "tilt", "coords": ["azimuth"],
             "target": {"type": "ramp", "start": azimuth0, "end": azimuth0 + math.pi, "t0": 2.0,
                        "duration": 4.0}, "gain": 5.0},
        ],
        "control": {"duration": 8.0},
    })


def main() -> None:
    # The azimuth ramp starts where the beam leans at q0.
    task = compile_task(task_spec())
    kin = Kinematics(task)
    kin.update(task.q0)
    tilt0, azimuth0 = (kin.z[task.constraint(c).rows.start] for c in ("beam_tilt", "beam_azimuth"))
    print(f"at q0: tilt = {math.degrees(tilt0):.2f} deg, azimuth = {math.degrees(azimuth0):.2f} deg")
    task = compile_task(task_spec(azimuth0=float(azimuth0)))

    # J_Z of every row against central finite differences of z, at seeded random configurations.
    kin = Kinematics(task)
    model, h = task.model, 1e-6
    angular = np.concatenate([c.angular for c in task.constraints])
    rng = np.random.default_rng(0)
    fd_error = 0.0
    for _ in range(5):
        q = task.q0 + rng.uniform(-0.5, 0.5, model.nq)  # the arm's 7 revolute joints: q is a vector
        kin.update(q)
        assert not kin.singular
        J = kin.J.copy()
        J_fd = np.zeros_like(J)
        for i in range(model.nv):
            e = np.zeros(model.nv)
            e[i] = h
            kin.update(pin.integrate(model, q, e))
            zp = kin.z.copy()
            kin.update(pin.integrate(model, q, -e))
            dz = zp - kin.z
            dz[angular] = wrap_angle(dz[angular])
            J_fd[:, i] = dz / (2 * h)
        fd_error = max(fd_error, float(np.abs(J - J_fd).max()))
    print(f"J_Z vs central finite differences: max abs error {fd_error:.2e}")

    log = api.simulate(task, progress=False)
    t = log["t"]
    tilt, azimuth = log["beam_tilt/z"][:, 0], log["beam_azimuth/z"][:, 0]
    for ts in (0.0, 1.0, 2.0, 4.0, 6.0, 8.0 - task.dt):
        n = int(round(ts / task.dt))
        print(f"  t = {t[n]:5.2f} s   tilt {math.degrees(tilt[n]):6.2f} deg"
              f"   azimuth {math.degrees(azimuth[n]):7.2f} deg   spot error {np.abs(log['spot/error'][n]).max():.1e} m")
    tracking = max(float(np.abs(log[f"{c}/error"][t >= 1.5]).max()) for c in ("beam_tilt", "beam_azimuth"))
    final = max(float(np.abs(log[f"{c.name}/error"][-1]).max()) for c in task.constraints)
    print(f"max |tilt, azimuth error| after 1.5 s: {tracking:.2e} rad")
    print(f"final max |error|: {final:.2e}")
    print(f"singular ticks: {np.count_nonzero(log['solver/flags'] & api.Flag.SINGULAR)}")

    assert fd_error <= 1e-6, f"J_Z of the tilt chart disagrees with finite differences by {fd_error:.2e}"
    assert final < 1e-5, f"did not converge: final max |error| {final:.2e}"
    assert tracking < 2e-3, f"tilt/azimuth not tracked: {tracking:.2e} rad"
    assert abs(tilt[-1] - math.radians(20.0)) < 1e-5


if __name__ == "__main__":
    main()
