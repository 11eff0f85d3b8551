"""Your own robot loop

The controller driving a robot that is not taskspec's: here a MuJoCo model
this script loads and steps itself (example-robot-data's Panda URDF, read by
MuJoCo's own URDF importer, no taskspec plant), through the public
``Controller`` API only, at 1 kHz in wall-clock real time. Put a real robot
where ``read_state`` and ``send`` are (a ros2_control hardware interface, a
vendor SDK's 1 kHz callback): the controller needs q and qdot each tick
(and the sensors' readings, if the task has sensors) and returns the
command of the task's control mode (here velocity: qdot to track).

    .venv/bin/python examples/04_external_loop.py               # 10 s at 1 kHz
    .venv/bin/python examples/04_external_loop.py --seconds 1   # shorter

It prints the deadline misses (ticks whose work ended after the next tick
was due) and the tick jitter (how late each tick started: p50, p99, max),
and the task's final error. The MuJoCo robot here has no actuators of its
own: the script's joint servo is computed torque on the velocity command,
tau = M (kp (q_ref - q) + kd (qdot_ref - qdot)) + bias, as a robot's
inner joint loop would track it.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

import taskspec.solver as api

ROOT = Path(__file__).resolve().parent.parent

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--seconds", type=float, default=10.0, help="wall-clock seconds to run (default 10)")
parser.add_argument("--task", default="saved_tasks/underconstrained_reach.json", help="relative to the repo root")
args = parser.parse_args()

# ------------------------------------------------------------------ the robot (not taskspec's)


def erd_file(relative: str) -> Path:
    """A file of example-robot-data, wherever its package put it (pip: <site-packages>/cmeel.prefix/share)."""
    for entry in sys.path:
        p = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots" / relative
        if p.is_file():
            return p
    raise SystemExit(f"example-robot-data's {relative} not found on sys.path")


urdf = erd_file("panda_description/urdf/panda_collision.urdf")
share = urdf.parents[3]  # .../share: package://example-robot-data/... resolves under it
text = re.sub(r"package://", f"{share}/", urdf.read_text())
with tempfile.NamedTemporaryFile("w", suffix=".urdf", dir=urdf.parent, delete=False) as f:
    f.write(text)
try:
    robot = mujoco.MjModel.from_xml_path(f.name)
finally:
    Path(f.name).unlink()
robot.opt.timestep = 1e-3
data = mujoco.MjData(robot)

# ------------------------------------------------------------------ the controller (taskspec's)

spec = api.load_task(ROOT / args.task)
spec = spec.model_copy(update={"control": spec.control.model_copy(update={"dt": 1e-3})})  # 1 kHz
controller = api.Controller(spec)
dt = spec.control.dt
names = list(controller.model.names)[1:]  # the controlled joints, '<robot>/<joint>'
dof = np.array([robot.jnt_dofadr[mujoco.mj_name2id(robot, mujoco.mjtObj.mjOBJ_JOINT, n.split("/", 1)[1])]
                for n in names])
qpos = np.array([robot.jnt_qposadr[mujoco.mj_name2id(robot, mujoco.mjtObj.mjOBJ_JOINT, n.split("/", 1)[1])]
                 for n in names])
data.qpos[qpos] = controller.q0  # the task's initial configuration (the fingers stay at 0)
mujoco.mj_forward(robot, data)

KP, KD = 1e4, 200.0  # [1/s^2], [1/s]: the inner joint loop, as stiff as a position-controlled arm
q_ref = controller.q0.copy()


def read_state() -> tuple[np.ndarray, np.ndarray]:
    return data.qpos[qpos].copy(), data.qvel[dof].copy()


def send(qdot_cmd: np.ndarray) -> None:
    """Track the velocity command for one tick: computed torque on every dof (the fingers held where they are)."""
    global q_ref
    q_ref = q_ref + qdot_cmd * dt
    acc = np.zeros(robot.nv)
    acc[dof] = KP * (q_ref - data.qpos[qpos]) + KD * (qdot_cmd - data.qvel[dof])
    others = np.setdiff1d(np.arange(robot.nv), dof)
    acc[others] = -KD * data.qvel[others]
    mujoco.mj_forward(robot, data)
    Macc = np.zeros(robot.nv)
    mujoco.mj_mulM(robot, data, Macc, acc)
    data.qfrc_applied[:] = Macc + data.qfrc_bias
    mujoco.mj_step(robot, data)


# ------------------------------------------------------------------ the loop at 1 kHz, wall clock

controller.reset()
ticks = int(round(args.seconds / dt))
late = np.zeros(ticks)   # [s] how late each tick started
work = np.zeros(ticks)   # [s] read, step the controller, send
misses = 0
start = time.perf_counter() + 0.05
for n in range(ticks):
    due = start + n * dt
    while (now := time.perf_counter()) < due:  # sleep most of the wait, spin the last 0.2 ms
        if due - now > 2e-4:
            time.sleep(due - now - 2e-4)
    late[n] = now - due
    q, qdot = read_state()
    command = controller.step(n * dt, q, qdot, {})
    send(command.x)
    end = time.perf_counter()
    work[n] = end - now
    if end > due + dt:
        misses += 1

err = np.abs(command.record.error)
print(f"{spec.name}: {ticks} ticks at {1 / dt:.0f} Hz on the script's own MuJoCo Panda")
print(f"deadline misses: {misses} of {ticks} ticks")
print(f"tick jitter (start - due): p50 {1e6 * np.percentile(late, 50):.0f} us, p99 {1e6 * np.percentile(late, 99):.0f} us, "
      f"max {1e6 * late.max():.0f} us")
print(f"work per tick: median {1e6 * np.median(work):.0f} us, p99 {1e6 * np.percentile(work, 99):.0f} us")
print(f"final max |error|: {err.max():.3g} m")
