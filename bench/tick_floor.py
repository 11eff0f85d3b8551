"""Where the compiled tick's time goes, and the physical floor, on the bench scenarios.

    python bench/tick_floor.py [--rounds 15] [--n 2000] [--json OUT]

Per scenario (Panda, Talos: see _problems.py), in one process, interleaved rounds, medians [us]:

- ``floor_fk_jacobians``: Pinocchio's ``computeJointJacobians`` alone (through its Python binding:
  what no tick on this model can go below);
- ``floor_fk_frames``: the same plus the placement and Jacobian of every task frame
  (``updateFramePlacement`` + ``getFrameJacobian`` each);
- ``native_kinematics``: the compiled kinematics stage (the above in C++, and the rows of every
  chart), one call;
- ``native_hierarchy``: the compiled closed form of the levels, one call;
- ``native_laws_hierarchy``: the one call of a compiled tick after the targets: the laws' rows,
  the bounds and the posture rate where they are compiled, and the closed form;
- ``step_native`` / ``step_python``: the whole ``Simulation.step()`` on each path
  (``TASKSPEC_TICK``), record included.

``step_native - native_kinematics - native_laws_hierarchy`` is what is still Python in the tick.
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
from _problems import SCENARIOS, TaskspecSide, frame_poses, pink_model, task_frames, taskspec_spec  # noqa: E402


def _side(spec, path: str) -> TaskspecSide:
    os.environ["TASKSPEC_TICK"] = path
    try:
        return TaskspecSide(spec)
    finally:
        os.environ.pop("TASKSPEC_TICK", None)


def measure(sc, rounds: int, n: int) -> dict:
    model, q0 = pink_model(sc)
    poses = frame_poses(model, q0, task_frames(sc))
    spec = taskspec_spec(sc, q0, poses)
    nat, py = _side(spec, "native"), _side(spec, "python")
    for s in (nat, py):
        for _ in range(100):
            s.step()
    kin = nat.sim.kin
    qc = nat.sim.controller.qp
    if kin.path != "native" or qc.path != "native":
        raise SystemExit(f"{sc.name}: not on the native path ({kin.why_python or qc.why_python})")
    m, d = nat.task.model, nat.task.model.createData()
    q = nat.sim.q.copy()
    fids = [f.frame_id for f in nat.task.features if f.frame_id is not None]
    lwa = pin.LOCAL_WORLD_ALIGNED
    lb, ub = qc.mode.bounds(q, np.zeros(nat.task.nv))
    pr = qc.posture_rate(q, np.zeros(nat.task.nv)) if qc._native_posture else None
    x = np.empty(nat.task.nv)
    out = qc.out
    laws = qc._native_laws
    t_now = nat.sim.t

    def fk():
        pin.computeJointJacobians(m, d, q)

    def fk_frames():
        pin.computeJointJacobians(m, d, q)
        for f in fids:
            pin.updateFramePlacement(m, d, f)
            pin.getFrameJacobian(m, d, f, lwa)

    parts = {
        "floor_fk_jacobians": fk,
        "floor_fk_frames": fk_frames,
        "native_kinematics": lambda: kin._native.ext.update(q, False),
        "native_hierarchy": lambda: qc._native.solve(kin.J, out.rate, out.err_z, pr, lb, ub, x),
        # the one call of a compiled tick after the targets: the laws' rows, the bounds and posture rate
        # (where compiled; else given, as here for a floating base), the closed form
        "native_laws_hierarchy": (lambda: qc._native.tick(
            laws, t_now, kin.z, None, q, None, kin.J, None if laws.posture else pr, None if laws.bounds else lb,
            None if laws.bounds else ub, x)) if laws is not None else (lambda: None),
        "step_native": nat.step,
        "step_python": py.step,
    }
    times = {k: [] for k in parts}
    keys = list(parts)
    for r in range(rounds):
        for k in keys[r % len(keys):] + keys[: r % len(keys)]:
            f = parts[k]
            f()
            t0 = time.perf_counter_ns()
            for _ in range(n):
                f()
            times[k].append((time.perf_counter_ns() - t0) / n / 1e3)
    res = {k: float(np.median(v)) for k, v in times.items()}
    res["python_left_in_native_step"] = res["step_native"] - res["native_kinematics"] - res["native_laws_hierarchy"]
    res["ratio_native_python"] = res["step_native"] / res["step_python"]
    res["nv"] = int(nat.task.nv)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    result = {sc.name: measure(sc, args.rounds, args.n) for sc in SCENARIOS}
    for name, r in result.items():
        print(f"{name} (nv {r['nv']}): " + ", ".join(f"{k} {v:.1f}" for k, v in r.items()
                                                      if k not in ("nv", "ratio_native_python"))
              + f" us; native / python step {r['ratio_native_python']:.2f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
