"""Step time of taskspec's solver against placo (Rhoban's C++ whole-body
kinematics solver) on the same IK problems.

placo pins its own Pinocchio (``pin==3.8.0`` for placo 0.10.2), so it is not
installed into the project's venv: run this script from a venv of its own
with taskspec and placo (the ``bench`` extra), e.g.

    python3.11 -m venv build/venv-placo
    build/venv-placo/bin/pip install -e '.[bench]'
    build/venv-placo/bin/python bench/bench_vs_placo.py [--quick] [--json OUT]

Both sides then run in that one process, on that one Pinocchio.

Method. The scenarios of ``_problems.SCENARIOS`` (Panda: hand pose on a 5 cm
circle; Talos: both soles fixed, both grippers on circles; posture, joint
position and velocity limits), with ``limit_gain = 1`` (placo's position
limits close the whole distance to a limit in one step; in these runs no
limit is ever active, see ``checks``). Three sides run their own closed loop
from the same configuration:

    taskspec        Simulation.step(): the whole tick pipeline (sense, laws, QP levels, integrate, record)
    taskspec (QP)   the same with control.shortcut off: piqp is called every tick
    placo           set the targets; solver.solve(True); robot.update_kinematics()

placo has no task gains (a task's b is the whole error: gain 1); the gains of
the other sides reach it through its targets, computed from the current pose
in Python each step (``_problems.PlacoSide``), which is part of its step. The
``placo_core`` times are ``solve(True)`` and ``update_kinematics()`` alone:
placo's own cost, what its step would be with native gains. Ratios are given
against both; ``ratio_core`` is the one most favourable to placo.

Interleaved blocks of steps, the side order rotated every block, the first
step of each block untimed (cold caches after the other sides' blocks); see
``bench_vs_pink.py`` for why the blocks are short. Reported: median and p99
per side, the ratios taskspec / placo of the medians, and, to show that the
sides solve the same problem, every side's tracking errors evaluated with one
Pinocchio model and how far its joint trajectory is from taskspec's.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _problems beside this script

from _problems import (  # noqa: E402
    SCENARIOS, PlacoSide, Scenario, TaskspecSide, frame_poses, joint_gap, pink_model, task_frames, taskspec_spec,
    python_path_side, tracking_errors,
)

SIDES = {"taskspec": "taskspec", "taskspec_py": "taskspec (Python)", "taskspec_qp": "taskspec (QP)", "placo": "placo"}
PACKAGES = ("numpy", "pin", "placo", "piqp", "example-robot-data")


def placo_scenario(sc: Scenario) -> Scenario:
    """The scenario with placo's position-limit formulation (q_min <= q + dq <= q_max: limit gain 1)."""
    return dataclasses.replace(sc, limit_gain=1.0)


def build_sides(sc: Scenario):
    """(model, initial poses, {side key: side}); checks that both start from the same model and q."""
    model, q0 = pink_model(sc)
    poses = frame_poses(model, q0, task_frames(sc))
    sides = {
        "taskspec": TaskspecSide(taskspec_spec(sc, q0, poses)),
        "taskspec_py": python_path_side(taskspec_spec(sc, q0, poses)),
        "taskspec_qp": TaskspecSide(taskspec_spec(sc, q0, poses, shortcut=False)),
        "placo": PlacoSide(sc, model, q0, poses),
    }
    ts = sides["taskspec"]
    if (ts.model.nq, ts.model.nv) != (model.nq, model.nv) or not np.allclose(ts.q, q0, atol=1e-12):
        raise SystemExit(f"{sc.name}: taskspec's model or initial configuration differs from the reference")
    if not np.allclose(sides["placo"].q, q0, atol=1e-12):
        raise SystemExit(f"{sc.name}: placo's initial configuration differs from the reference")
    return model, poses, sides


def run_interleaved(sides: dict, *, blocks: int, steps: int, warmup: int):
    """Per side: step times [ns] (and placo's core times), q after every step."""
    for side in sides.values():
        for _ in range(warmup):
            side.step()
        side.reset()
    times = {k: np.empty(blocks * steps, dtype=np.int64) for k in sides}
    core = np.empty(blocks * steps, dtype=np.int64)
    qs: dict[str, list[np.ndarray]] = {k: [] for k in sides}
    keys = list(sides)
    for b in range(blocks):
        for key in keys[b % len(keys):] + keys[: b % len(keys)]:
            side, out, traj = sides[key], times[key], qs[key]
            side.step()  # untimed: the other sides' blocks left the caches cold
            traj.append(side.q)
            for i in range(b * steps, (b + 1) * steps):
                t0 = time.perf_counter_ns()
                side.step()
                out[i] = time.perf_counter_ns() - t0
                if key == "placo":
                    core[i] = side.core_ns
                traj.append(side.q.copy())
    times["placo_core"] = core
    return times, qs


def bench_scenario(sc: Scenario, *, blocks: int, steps: int, warmup: int) -> tuple[dict, dict]:
    sc = placo_scenario(sc)
    model, poses, sides = build_sides(sc)
    times, qs = run_interleaved(sides, blocks=blocks, steps=steps, warmup=warmup)
    stats = {}
    for key, t in times.items():
        stats[f"{key}_us"] = float(np.median(t)) / 1e3
        stats[f"{key}_p99_us"] = float(np.percentile(t, 99)) / 1e3
    for ref, name in (("placo", "ratio"), ("placo_core", "ratio_core")):
        stats[name] = stats["taskspec_us"] / stats[f"{ref}_us"]
        stats[f"{name}_p99"] = stats["taskspec_p99_us"] / stats[f"{ref}_p99_us"]
        stats[f"{name}_qp"] = stats["taskspec_qp_us"] / stats[f"{ref}_us"]
        stats[f"{name}_python_path"] = stats["taskspec_py_us"] / stats[f"{ref}_us"]
    checks = {
        "nv": model.nv,
        "ticks": sides["taskspec"].n,
        "taskspec_qp_ticks": sides["taskspec"].qp_ticks,
        "taskspec_non_optimal_ticks": sides["taskspec"].non_optimal_ticks + sides["taskspec_qp"].non_optimal_ticks,
        "tracking": {key: {**tracking_errors(sc, model, poses, traj),
                           "joint_gap_to_taskspec": joint_gap(model, traj, qs["taskspec"])}
                     for key, traj in qs.items()},
    }
    return stats, checks


def machine() -> dict:
    return {"python": sys.version.split()[0], "cpus": os.cpu_count(),
            **{p: importlib.metadata.version(p) for p in PACKAGES}}


def print_times(stats: dict, checks: dict, blocks: int, steps: int) -> None:
    print(f"\nStep time [us], median / p99 over {blocks} interleaved blocks x {steps} steps per side")
    cols = {**SIDES, "placo_core": "placo core"}
    print(f"{'scenario':<9}{'nv':>4}" + "".join(f"{label:>18}" for label in cols.values())
          + f"{'ts/placo':>10}{'ts/core':>9}{'py/core':>9}")
    for name, r in stats.items():
        cells = "".join(f"{r[f'{k}_us']:>10.1f} /{r[f'{k}_p99_us']:>6.1f}" for k in cols)
        print(f"{name:<9}{checks[name]['nv']:>4}{cells}{r['ratio']:>10.2f}{r['ratio_core']:>9.2f}"
              f"{r['ratio_core_python_path']:>9.2f}")
    print("ratios: taskspec median / placo median (placo: its step with the gains set through its targets;\n"
          "core: solve(True) + update_kinematics() alone, placo's own cost); py/core: taskspec on its Python\n"
          "path (TASKSPEC_TICK=python) / placo core")
    for name, r in checks.items():
        print(f"{name}: taskspec called the QP solver in {r['taskspec_qp_ticks']} of {r['ticks']} ticks "
              f"(closed form otherwise: no limit active); non-optimal ticks: {r['taskspec_non_optimal_ticks']}")


def print_tracking(checks: dict) -> None:
    print("\nSame problem? Max over the run: circle frames' position [mm] and orientation [mrad] error,"
          "\nfixed frames' drift [mm, mrad], and the joint trajectory's max distance to taskspec's [mrad or mm]")
    print(f"{'scenario':<9}{'side':<15}{'circle pos':>11}{'circle rot':>11}{'fixed pos':>11}{'fixed rot':>11}"
          f"{'gap':>10}")
    for name, r in checks.items():
        for key, label in SIDES.items():
            e = r["tracking"][key]
            print(f"{name:<9}{label:<15}{e['circle_pos'] * 1e3:>11.4f}{e['circle_rot'] * 1e3:>11.4f}"
                  f"{e['fixed_pos'] * 1e3:>11.4f}{e['fixed_rot'] * 1e3:>11.4f}"
                  f"{e['joint_gap_to_taskspec'] * 1e3:>10.6f}")
    print("Formulation differences: taskspec's errors are position and ZYX Euler angles relative to the start\n"
          "pose, placo's the world-frame position error and log3(R_target R^T); both get the same gains and\n"
          "feedforward (placo through its targets). placo solves every step with eiquadprog (active set),\n"
          "taskspec in closed form when no bound is active.")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="smoke run: 4 blocks x 25 steps")
    p.add_argument("--blocks", type=int, help="interleaved blocks per side (default 40)")
    p.add_argument("--steps", type=int, help="steps per block (default 50)")
    p.add_argument("--json", metavar="OUT", help="write the results as JSON")
    args = p.parse_args(argv)
    try:
        import placo  # noqa: F401
    except ImportError:
        raise SystemExit("placo is not installed here. It pins its own Pinocchio, so give it a venv of its own:\n"
                         "  python3.11 -m venv build/venv-placo && build/venv-placo/bin/pip install -e '.[bench]'\n"
                         "  build/venv-placo/bin/python bench/bench_vs_placo.py") from None
    blocks = args.blocks or (4 if args.quick else 40)
    steps = args.steps or (25 if args.quick else 50)
    warmup = 10 if args.quick else 100

    env = machine()
    print("  ".join(f"{k} {v}" for k, v in env.items()))
    stats, checks = {}, {}
    for sc in SCENARIOS:
        stats[sc.name], checks[sc.name] = bench_scenario(sc, blocks=blocks, steps=steps, warmup=warmup)
    print_times(stats, checks, blocks, steps)
    print_tracking(checks)
    if args.json:
        out = {"scenarios": stats, "checks": checks, "machine": env,
               "method": {"blocks": blocks, "steps_per_block": steps, "warmup": warmup, "limit_gain": 1.0}}
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
