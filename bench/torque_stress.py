"""The torque-mode stress set of issue "Reliability 3": a Panda, dt 1 ms,
4 s, in torque mode at torque_scale / acceleration_limit = 1/30, 1/200,
0.5/30 and 0.5/200, on three tasks:

- unreachable: the hand to a point 1.5 m out, and a conflicting beta/gamma
  target at priority 1;
- fold: the hand 5 cm from the base at priority 0, the tool's tail pulled
  1.5 m away at priority 1;
- fast_sine: the hand on a 0.4 m x 0.2 m sine at 1.5 Hz.

Per case: how far q went past a URDF position limit and qdot past a
velocity limit (relative: of the range, of the limit), the largest
|tau| / tau_max, the ticks per solver status (optimal, relaxed, fallback,
error) and the first message. The issue asks for <= 1e-6 on both and
tau / tau_max <= 1.

    python bench/torque_stress.py [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from taskspec.solver import api
from taskspec.solver.inspect import compile_task, joint_limits

FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
OBJECTS = [{"name": "base", "parent": "panda/panda_link0"}, {"name": "tool", "parent": "panda/panda_hand_tcp"},
           {"name": "tail", "parent": "panda/panda_hand_tcp", "pose": {"xyz": [0, 0, -0.2]}}]
FEATURES = [{"name": "w", "object": "base"}, {"name": "ee", "object": "tool"}, {"name": "tail", "object": "tail"}]
CASES = [(1.0, 30.0), (1.0, 200.0), (0.5, 30.0), (0.5, 200.0)]


def _c(name, f2, coords, target, priority=0):
    return {"name": name, "f1": "w", "f2": f2, "coords": list(coords), "priority": priority, "gain": 50.0,
            "target": target}


SCENES = {
    "unreachable": [_c("far", "ee", "xyz", {"type": "constant", "value": [1.5, 0.3, 0.6]}),
                    _c("tilt", "ee", ("beta", "gamma"), {"type": "constant", "value": [1.2, -1.0]}, priority=1)],
    "fold": [_c("near", "ee", "xyz", {"type": "constant", "value": [0.05, 0.0, 0.02]}),
             _c("pull", "tail", "xyz", {"type": "constant", "value": [1.5, 0.0, 0.5]}, priority=1)],
    "fast_sine": [_c("sine", "ee", ("y", "z"), {"type": "sine", "offset": [0.0, 0.5], "amplitude": [0.2, 0.1],
                                                "period": 1 / 1.5}),
                  _c("hold_x", "ee", ("x",), {"type": "constant", "value": 0.45})],
}


def spec_of(scene: str, torque_scale: float, a_max: float):
    ctl = {"mode": "torque", "dt": 0.001, "duration": 4.0, "torque_scale": torque_scale, "acceleration_limit": a_max}
    robot = {"name": "panda", "source": "example-robot-data:panda", "locked_joints": FINGERS}
    return api.parse_task({"format": 1, "name": f"stress_{scene}", "robots": [robot], "objects": OBJECTS,
                           "features": FEATURES, "constraints": [dict(c) for c in SCENES[scene]], "control": ctl})


def measure(scene: str, torque_scale: float, a_max: float) -> dict:
    spec = spec_of(scene, torque_scale, a_max)
    task = compile_task(spec)
    t0 = time.perf_counter()
    log = api.simulate(spec, progress=False)
    wall = time.perf_counter() - t0
    lo, hi, _, vmax = joint_limits(task.model)
    vmax = vmax * spec.control.velocity_scale
    q, v = log["q"], log["qdot"]
    span = hi - lo
    tau_max = np.asarray(task.model.effortLimit) * torque_scale
    status = np.bincount(log["solver/status"].astype(int), minlength=4)[:4]
    return {"scene": scene, "torque_scale": torque_scale, "acceleration_limit": a_max,
            "position_over": float(max(((lo - q) / span).max(), ((q - hi) / span).max(), 0.0)),
            "velocity_over": float(max((np.abs(v) / vmax - 1.0).max(), 0.0)),
            "tau_ratio": float((np.abs(log["tau"]) / tau_max).max()),
            "status": [int(s) for s in status], "first_message": log.messages[0][1] if log.messages else "",
            "wall_s": round(wall, 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    rows = []
    print("| task | torque_scale / a_max | q past limit | qdot past limit | max tau/tau_max | "
          "ticks optimal/relaxed/fallback/error |")
    print("| --- | --- | --- | --- | --- | --- |")
    for scene in SCENES:
        for ts, a in CASES:
            r = measure(scene, ts, a)
            rows.append(r)
            print(f"| {scene} | {ts:g} / {a:g} | {r['position_over']:.1e} | {r['velocity_over']:.1e} | "
                  f"{r['tau_ratio']:.3f} | {'/'.join(map(str, r['status']))} |", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
