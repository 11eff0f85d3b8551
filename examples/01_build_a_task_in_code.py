"""Build a task in code

The task model of the JSON files, as Python objects (``taskspec.solver.model``):
a Panda presses a tool on a plate with 10 N, through the plate's contact
stiffness (a force constraint, F = k sign z, paper eqs. 11-12), measured by a
noisy force sensor at 500 Hz, while a geometric constraint keeps the tool over
the middle of the plate with its axis along the plate's normal (pose chart:
x = y = 0, beta = gamma = 0; alpha, the turn about the normal, is free).

Three phases: ``approach`` (towards the plate at 5 cm/s until the sensor
feels 1 N), ``press`` (10 N until the force stays within 0.3 N of it for
0.5 s), ``done`` (final: the run ends in success). The simulation is stepped
by hand, the way a GUI or a robot driver would, reading each tick's
TickRecord; then the task is saved and read back.

    .venv/bin/python examples/01_build_a_task_in_code.py
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

import taskspec.solver as ts
from taskspec.solver import model as m

spec = m.TaskSpec(
    format=ts.FORMAT_VERSION,
    name="press_on_plate",
    description="Press the tool on the plate with 10 N, its axis along the plate normal, after an approach.",
    robots=[m.RobotSpec(name="panda", source="example-robot-data:panda",
                        locked_joints=["panda_finger_joint1", "panda_finger_joint2"])],
    objects=[
        m.ObjectSpec(name="plate", pose=m.Pose(xyz=(0.4, 0.1, 0.25)), shape=m.Box(type="box", size=(0.3, 0.3, 0.01))),
        m.ObjectSpec(name="tool", parent="panda/panda_hand_tcp",
                     shape=m.Cylinder(type="cylinder", radius=0.01, length=0.05)),
    ],
    features=[
        m.FeatureSpec(name="plate_top", object="plate", pose=m.Pose(xyz=(0.0, 0.0, 0.005))),
        # The TCP's z points out of the gripper, down at the plate; turn the feature over so that
        # its z is parallel to the plate's normal (the angles are then 0, not pi).
        m.FeatureSpec(name="tool_tip", object="tool", pose=m.Pose(rpy=(math.pi, 0.0, 0.0))),
    ],
    constraints=[
        m.ConstraintSpec(name="press", f1="plate_top", f2="tool_tip", coords=["z"], kind="force",
                         target=m.Constant(type="constant", value=10.0), gain=100.0,
                         force=m.ForceSpec(stiffness=1e4), measured_by="ft"),
        m.ConstraintSpec(name="over_the_middle", f1="plate_top", f2="tool_tip", coords=["x", "y", "beta", "gamma"],
                         target=m.Constant(type="constant", value=[0.0, 0.0, 0.0, 0.0]), gain=5.0),
    ],
    sensors=[m.ForceSensorSpec(name="ft", kind="force", sigma=0.05, rate=500.0, seed=1)],
    phases=[
        m.Phase(name="approach", initial=True, overrides={"press": m.ConstraintOverride(max_rate=0.05)}),
        m.Phase(name="press"),
        m.Phase(name="done", final=True, message="10 N held"),
    ],
    transitions=[
        m.Transition.model_validate({"from": "approach", "to": "press",
                                     "when": m.Threshold(type="threshold", signal="press/F", above=1.0)}),
        m.Transition.model_validate({"from": "press", "to": "done",
                                     "when": m.ErrorBelow(type="error_below", constraint="press", tolerance=0.3,
                                                          dwell=0.5)}),
    ],
    control=m.ControlSpec(duration=10.0),
)
problems = ts.validate(spec)
assert not problems, problems

sim = ts.Simulation(spec)
ticks = int(round(spec.control.duration / sim.task.dt))
statuses, flags, phase = set(), ts.Flag.NONE, None
print("   t [s]  phase      F [N]")
for n in range(ticks):
    rec = sim.step()
    statuses.add(rec.status)
    flags |= rec.flags
    if sim.phases.phase != phase or n % 1000 == 0:
        phase = sim.phases.phase
        print(f"  {rec.t:6.3f}  {phase:9s} {rec.F[0]:6.2f}")
    if sim.finished is not None:
        break
outcome, why = sim.finished or ("unfinished", "")
print(f"outcome: {outcome} ({why}) at t = {rec.t:.3f} s")
print(f"phases: {' -> '.join([sim.events[0]['from']] + [e['to'] for e in sim.events])}")
print(f"final force: {rec.F_true[0]:.3f} N true, {rec.F[0]:.3f} N measured")
geometric = np.abs(rec.error[sim.task.constraint("over_the_middle").rows])
print(f"final max |error| of over_the_middle: {geometric.max():.3e}")
print(f"statuses: {sorted(s.label for s in statuses)}; flags seen: {flags.labels or 'none'}")

with tempfile.TemporaryDirectory() as tmp:
    path = ts.save_task(spec, Path(tmp) / "press_on_plate.json")
    print(f"saved {path.name}: {len(path.read_text())} characters")
    again = ts.load_task(path)
print(f"load_task(save_task(spec)) == spec: {again == spec}")

assert outcome == "success", (outcome, why)
assert abs(rec.F_true[0] - 10.0) < 0.3, rec.F_true
assert geometric.max() < 1e-4, geometric
assert statuses == {ts.Status.OPTIMAL}, statuses
assert again == spec and ts.dumps(again) == ts.dumps(spec)
