"""Step time of taskspec's solver against Pink on the same IK problems.

Method. For every scenario of ``_problems.SCENARIOS`` (Panda: hand pose on a
5 cm circle; Talos: both soles fixed, both hands' poses on circles; posture
regularisation and joint position and velocity limits in both) four sides run
in one process, each its own closed loop from the same initial configuration:

    taskspec        Simulation.step(): the whole tick pipeline (sense, laws, QP levels, integrate, record)
    taskspec (QP)   the same with control.shortcut off: piqp is called every tick
    Pink+piqp       set targets; pink.solve_ik(..., solver="piqp"); integrate_inplace
    Pink+daqp       the same with solver="daqp"

Each side first runs a short warm-up and is reset. Then the sides run in
interleaved blocks of steps (side order rotated every block), so that machine
noise hits all of them alike; every whole step is timed with
``time.perf_counter_ns``, except the first step of every block, which runs
untimed: after the other sides' blocks the caches are cold and that step takes
2-3x longer. The blocks are short (default 40 blocks of 50 timed steps per
side) because this machine has slow phases lasting tens of milliseconds that
make a whole block up to 2x slower: with 10 blocks of 200 steps one side could
catch more of them than another.

Reported: median and p99 step time per side, the ratios taskspec / Pink of the
medians, the QP-solver ticks of taskspec, and, to show the sides solve the
same problem, each side's tracking errors and how far its joint trajectory
drifts from Pink+daqp's (see ``_problems`` for the formulation and its
remaining differences). A drift of taskspec above ~1 mrad means the two
formulations no longer match, e.g. after a change of a solver default.

Also measured: the tick rate of the seam-following tasks in ``saved_tasks/``
(``Simulation.step()`` at the task's dt), as simulated seconds per wall second.

    python bench/bench_vs_pink.py [--quick] [--json OUT] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import importlib.metadata
import json
import os
import pstats
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _problems beside this script

from _problems import (  # noqa: E402
    SCENARIOS, PinkSide, Scenario, TaskspecSide, frame_poses, joint_gap, pink_model, task_frames, taskspec_spec,
    python_path_side, tracking_errors,
)

from taskspec.solver import Simulation, load_task  # noqa: E402
from taskspec.solver.compile.robots import PROJECT_ROOT  # noqa: E402

SIDES = {"taskspec": "taskspec", "taskspec_py": "taskspec (Python)", "taskspec_qp": "taskspec (QP)",
         "pink_piqp": "Pink+piqp", "pink_daqp": "Pink+daqp"}
SEAM_TASKS = ("seam_following_geometric.json", "seam_following.json", "seam_following_uncertain.json")
PACKAGES = ("numpy", "pin", "pin-pink", "qpsolvers", "piqp", "daqp", "example-robot-data")


# --------------------------------------------------------------------------- building and running


def build_sides(sc: Scenario):
    """(model, initial poses, {side key: side}) for one scenario; checks that
    taskspec and Pink start from the same model and configuration."""
    model, q0 = pink_model(sc)
    poses = frame_poses(model, q0, task_frames(sc))
    sides = {
        "taskspec": TaskspecSide(taskspec_spec(sc, q0, poses)),
        "taskspec_py": python_path_side(taskspec_spec(sc, q0, poses)),
        "taskspec_qp": TaskspecSide(taskspec_spec(sc, q0, poses, shortcut=False)),
        "pink_piqp": PinkSide(sc, model, q0, poses, "piqp"),
        "pink_daqp": PinkSide(sc, model, q0, poses, "daqp"),
    }
    ts = sides["taskspec"]
    if (ts.model.nq, ts.model.nv) != (model.nq, model.nv):
        raise SystemExit(f"{sc.name}: taskspec's model has nq, nv = {ts.model.nq}, {ts.model.nv}, "
                         f"Pink's {model.nq}, {model.nv}")
    if not np.allclose(ts.q, q0, atol=1e-12):
        i = int(np.argmax(np.abs(ts.q - q0)))
        raise SystemExit(f"{sc.name}: taskspec starts at q[{i}] = {ts.q[i]}, Pink at {q0[i]}")
    return model, poses, sides


def run_interleaved(sides: dict, *, blocks: int, steps: int, warmup: int):
    """Per side: times [ns] of the timed steps, and q after every step, from
    interleaved blocks; each block starts with one untimed step."""
    for side in sides.values():
        for _ in range(warmup):
            side.step()
        side.reset()
    times = {k: np.empty(blocks * steps, dtype=np.int64) for k in sides}
    qs: dict[str, list[np.ndarray]] = {k: [] for k in sides}
    keys = list(sides)
    for b in range(blocks):
        for key in keys[b % len(keys):] + keys[: b % len(keys)]:
            side, out, traj = sides[key], times[key], qs[key]
            side.step()  # untimed: the other sides' blocks left the caches cold (2-3x slower step)
            traj.append(side.q)
            for i in range(b * steps, (b + 1) * steps):
                t0 = time.perf_counter_ns()
                side.step()
                out[i] = time.perf_counter_ns() - t0
                traj.append(side.q)
    return times, qs


def bench_scenario(sc: Scenario, *, blocks: int, steps: int, warmup: int) -> tuple[dict, dict]:
    """(step times: medians, p99s and ratios [us]; checks: QP ticks and tracking errors)."""
    model, poses, sides = build_sides(sc)
    times, qs = run_interleaved(sides, blocks=blocks, steps=steps, warmup=warmup)
    stats = {}
    for key, t in times.items():
        stats[f"{key}_us"] = float(np.median(t)) / 1e3
        stats[f"{key}_p99_us"] = float(np.percentile(t, 99)) / 1e3
    stats["ratio_python_path"] = stats["taskspec_us"] / stats["taskspec_py_us"]
    for pink_key, ratio_key in (("pink_piqp", "ratio_piqp"), ("pink_daqp", "ratio_daqp")):
        stats[ratio_key] = stats["taskspec_us"] / stats[f"{pink_key}_us"]
        stats[f"{ratio_key}_p99"] = stats["taskspec_p99_us"] / stats[f"{pink_key}_p99_us"]
    checks = {
        "nv": model.nv,
        "ticks": sides["taskspec"].n,
        "taskspec_qp_ticks": sides["taskspec"].qp_ticks,
        "taskspec_non_optimal_ticks": sides["taskspec"].non_optimal_ticks + sides["taskspec_qp"].non_optimal_ticks,
        "tracking": {key: {**tracking_errors(sc, model, poses, traj),
                           "joint_gap_to_daqp": joint_gap(model, traj, qs["pink_daqp"])}
                     for key, traj in qs.items()},
    }
    return stats, checks


def seam_rate(path: Path, seconds: float | None) -> dict:
    """Simulated seconds per wall second of Simulation.step() on a saved task."""
    sim = Simulation(load_task(path))
    dt = sim.task.dt
    sim_seconds = seconds if seconds is not None else sim.task.spec.control.duration
    n = round(sim_seconds / dt)
    ticks = np.empty(n, dtype=np.int64)
    start = time.perf_counter_ns()
    for i in range(n):
        t0 = time.perf_counter_ns()
        sim.step()
        ticks[i] = time.perf_counter_ns() - t0
    wall = (time.perf_counter_ns() - start) / 1e9
    return {"dt": dt, "simulated_s": n * dt, "wall_s": wall, "realtime_factor": n * dt / wall,
            "median_tick_us": float(np.median(ticks)) / 1e3, "p99_tick_us": float(np.percentile(ticks, 99)) / 1e3}


def profile_taskspec(sc: Scenario, steps: int, top: int = 25) -> None:
    """cProfile of the taskspec step (shortcut on), top functions by own time."""
    side = build_sides(sc)[2]["taskspec"]
    for _ in range(50):
        side.step()
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(steps):
        side.step()
    prof.disable()
    print(f"\n--- cProfile: taskspec step, {sc.name}, {steps} steps (tottime = own time) ---")
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)


# --------------------------------------------------------------------------- reporting


def taskspec_version() -> str | None:
    """The work tree's commit (with -dirty for local changes), if it is a git checkout."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=PROJECT_ROOT, capture_output=True,
                             text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.stdout.strip()


def machine() -> dict:
    return {
        "taskspec": taskspec_version(),
        "python": sys.version.split()[0],
        "cpus": os.cpu_count(),
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        **{p: importlib.metadata.version(p) for p in PACKAGES},
    }


def print_times(stats: dict, checks: dict, blocks: int, steps: int) -> None:
    print(f"\nStep time [us], median / p99 over {blocks} interleaved blocks x {steps} steps per side")
    head = f"{'scenario':<9}{'nv':>4}" + "".join(f"{label:>20}" for label in SIDES.values())
    print(head + f"{'ts/piqp':>9}{'ts/daqp':>9}{'ts/py':>7}")
    for name, r in stats.items():
        cells = "".join(f"{r[f'{k}_us']:>11.1f} /{r[f'{k}_p99_us']:>7.1f}" for k in SIDES)
        print(f"{name:<9}{checks[name]['nv']:>4}{cells}{r['ratio_piqp']:>9.2f}{r['ratio_daqp']:>9.2f}"
              f"{r['ratio_python_path']:>7.2f}")
    print("ratios: taskspec median / Pink median; required <= 0.5 (piqp) and <= 1.0 (daqp), aim 0.35 (piqp);"
          "\nts/py: taskspec (its compiled stages) / taskspec on the Python path (TASKSPEC_TICK=python)")
    for name, r in checks.items():
        print(f"{name}: taskspec called the QP solver in {r['taskspec_qp_ticks']} of {r['ticks']} ticks "
              f"(closed form otherwise: no limit active); non-optimal ticks: {r['taskspec_non_optimal_ticks']}")


def print_tracking(checks: dict) -> None:
    print("\nSame problem? Max over the run: circle frames' position [mm] and orientation [mrad] error,"
          "\nfixed frames' drift [mm, mrad], and the joint trajectory's max distance to Pink+daqp's [mrad or mm]")
    print(f"{'scenario':<9}{'side':<15}{'circle pos':>11}{'circle rot':>11}{'fixed pos':>11}{'fixed rot':>11}"
          f"{'gap':>9}")
    for name, r in checks.items():
        for key, label in SIDES.items():
            e = r["tracking"][key]
            print(f"{name:<9}{label:<15}{e['circle_pos'] * 1e3:>11.4f}{e['circle_rot'] * 1e3:>11.4f}"
                  f"{e['fixed_pos'] * 1e3:>11.4f}{e['fixed_rot'] * 1e3:>11.4f}{e['joint_gap_to_daqp'] * 1e3:>9.3f}")
    print("Formulation differences: taskspec's errors are position and ZYX Euler angles relative to the start\n"
          "pose, Pink's the body-frame SE(3) log; Pink gets taskspec's velocity feedforward through a target led\n"
          "by d'(t)/K_P. Joint gaps come from the QP tolerances in the weakly weighted posture null space\n"
          "(qpsolvers' default piqp tolerances are loosest), not from the tracked tasks.")


def print_seam(seam: dict) -> None:
    print("\nSeam following, Simulation.step() at the task's dt")
    for name, s in seam.items():
        print(f"{name:<34} dt {s['dt'] * 1e3:.1f} ms: {s['simulated_s']:.1f} s simulated in {s['wall_s']:.2f} s "
              f"wall = {s['realtime_factor']:.1f}x real time (tick median {s['median_tick_us']:.1f} us, "
              f"p99 {s['p99_tick_us']:.1f} us)")


# --------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="smoke run: 4 blocks x 25 steps, 1 s of seam following")
    p.add_argument("--blocks", type=int, help="interleaved blocks per side (default 40)")
    p.add_argument("--steps", type=int, help="steps per block (default 50)")
    p.add_argument("--json", metavar="OUT", help="write the results as JSON")
    p.add_argument("--profile", action="store_true", help="also print a cProfile of taskspec's step per scenario")
    args = p.parse_args(argv)
    blocks = args.blocks or (4 if args.quick else 40)
    steps = args.steps or (25 if args.quick else 50)
    warmup = 10 if args.quick else 100
    seam_seconds = 1.0 if args.quick else None

    env = machine()
    print("  ".join(f"{k} {v}" for k, v in env.items()))
    stats, checks = {}, {}
    for sc in SCENARIOS:
        stats[sc.name], checks[sc.name] = bench_scenario(sc, blocks=blocks, steps=steps, warmup=warmup)
    seam = {name: seam_rate(PROJECT_ROOT / "saved_tasks" / name, seam_seconds)
            for name in SEAM_TASKS if (PROJECT_ROOT / "saved_tasks" / name).is_file()}
    print_times(stats, checks, blocks, steps)
    print_tracking(checks)
    print_seam(seam)
    if args.profile:
        for sc in SCENARIOS:
            profile_taskspec(sc, blocks * steps)
    if args.json:
        out = {"scenarios": stats, "checks": checks, "seam_following": seam, "machine": env,
               "method": {"blocks": blocks, "steps_per_block": steps, "warmup": warmup}}
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
