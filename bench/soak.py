"""Soak: every shipped task (saved_tasks/MANIFEST) for an hour of simulated time.

Each task runs in a process of its own: ``Simulation.step()`` at the task's
dt, with a ring :class:`Recorder` attached as the GUI does (the runner's
full log of an hour would be a gigabyte; it is not what is soaked). Checked:

- held equalities do not drift: for every enabled geometric ``=`` row, the
  largest |z - z_d| over a window W at the end of the soak (``late``)
  against the largest over W right after convergence (``ref``: from 10 s
  after the end of the task's own duration, when every shipped task has
  converged by design); drift = late - ref must be <= 1e-6. W is 10 s, or
  two periods of the slowest sine target if longer, so a moving target is
  compared over whole cycles. ``late`` itself is reported (<= 1e-6 for every
  row the task can meet; a lower priority in conflict keeps its residual).
  Force rows (|F_true - F_d|, N) and inequality violations are reported the
  same way;
- memory stays flat: VmRSS (``/proc/self/status``) at the start of the
  ``ref`` window against the end of the soak, growth <= 5 MB;
- every tick finite, and the count of non-optimal ticks.

Usage::

    .venv/bin/python bench/soak.py [--sim-seconds 3600] [--quick] [--tasks a.json,b.json] [--workers 1] [--json OUT]

``--quick`` soaks each task just long enough for both windows (a smoke run).
Exit code 1 if any check fails.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

DRIFT_TOL = 1e-6
"""[m, rad] allowed growth of a held equality's error after convergence"""
RSS_TOL_MB = 5.0

sys.path.insert(0, str(ROOT / "bench"))
from procstat import rss_mb  # noqa: E402


def soak_one(path: str, sim_seconds: float) -> dict:
    """Soak one task file; the figures as a dict (see the module docstring)."""
    from taskspec.solver.compile.task import EQ, compile_task
    from taskspec.solver.run.recorder import Recorder
    from taskspec.solver.run.simulation import Simulation
    from taskspec.solver.control.status import Status
    from taskspec.solver.spec.taskfile import load_task

    spec = load_task(path)
    task = compile_task(spec)
    dt = task.dt
    own = spec.control.duration
    periods = [prof.period for c in spec.constraints for prof in (c.target, c.lower, c.upper)
               if prof is not None and prof.type == "sine"]
    window = max(10.0, 2 * max(periods, default=0.0))
    settle = own + 10.0
    total = max(sim_seconds, settle + 2 * window)
    T = int(round(total / dt))
    ref0, W = int(round(settle / dt)), int(round(window / dt))
    T_own, late0 = ref0 + W, T - W  # the ref window is [ref0, T_own), the late one [late0, T)
    sim = Simulation(task)
    ring = Recorder(task, 2000, period=0.01, ring=True)  # the GUI's rolling history
    sim.recorders.append(ring)

    geo_eq, force, ineq = [], [], []
    for c in task.constraints:
        rows = list(range(c.rows.start, c.rows.stop))
        if c.force_slice is not None:
            force += [(c.name, x, j) for x, j in zip(c.coords, range(c.force_slice.start, c.force_slice.stop))]
        elif c.relation == EQ:
            geo_eq += [(c.name, x, r) for x, r in zip(c.coords, rows)]
        else:
            ineq += [(c.name, x, r) for x, r in zip(c.coords, rows)]
    ig = np.array([r for *_, r in geo_eq], dtype=int)
    ii = np.array([r for *_, r in ineq], dtype=int)
    jf = np.array([j for *_, j in force], dtype=int)
    ref = {"geo": np.zeros(len(ig)), "ineq": np.zeros(len(ii)), "force": np.zeros(len(jf))}
    late = {k: np.zeros_like(v) for k, v in ref.items()}
    zd_lo, zd_hi = np.full(len(ig), np.inf), np.full(len(ig), -np.inf)  # the targets over the late window
    non_optimal = non_finite = 0
    rss_start = rss_peak = None
    wall0 = time.perf_counter()
    step = sim.step
    for n in range(T):
        r = step()
        if r.status != Status.OPTIMAL:
            non_optimal += 1
        if n >= ref0:
            e_geo = np.abs(r.error[ig])
            e_in = np.abs(r.error[ii])
            e_f = np.abs(r.F_true[jf] - r.F_d[jf]) if len(jf) else ref["force"]
            if n >= late0:
                zd = r.z_d[ig]
                np.minimum(zd_lo, zd, out=zd_lo)
                np.maximum(zd_hi, zd, out=zd_hi)
            for acc, lo, hi in ((ref, ref0, T_own), (late, late0, T)):
                if lo <= n < hi:
                    np.maximum(acc["geo"], e_geo, out=acc["geo"])
                    np.maximum(acc["ineq"], e_in, out=acc["ineq"])
                    if len(jf):
                        np.maximum(acc["force"], e_f, out=acc["force"])
        if n % 4096 == 0 and not (np.isfinite(sim.q).all() and np.isfinite(sim.qdot).all()):
            non_finite += 1
            break
        if n == ref0:
            rss_start = rss_peak = rss_mb()
        elif n > ref0 and n % 100_000 == 0:
            rss_peak = max(rss_peak, rss_mb())
    wall = time.perf_counter() - wall0
    rss_end = rss_mb()
    rss_peak = max(rss_peak or rss_end, rss_end)

    def rows(kind, labels):
        return [{"constraint": name, "coord": x, "ref": float(ref[kind][i]), "late": float(late[kind][i]),
                 "drift": float(late[kind][i] - ref[kind][i])} for i, (name, x, _) in enumerate(labels)]

    geo_rows = rows("geo", geo_eq)
    for i, row in enumerate(geo_rows):
        row["held"] = bool(zd_hi[i] - zd_lo[i] <= 1e-12)  # a constant target (else tracking a moving one)
    drift_ok = all(r["drift"] <= DRIFT_TOL for r in geo_rows)
    growth = rss_end - (rss_start if rss_start is not None else rss_end)
    return {
        "task": Path(path).name, "dt": dt, "own_duration_s": own, "sim_seconds": T * dt, "ticks": T,
        "windows_s": {"ref": [settle, settle + window], "late": [T * dt - window, T * dt]},
        "wall_s": round(wall, 1), "realtime_factor": round(T * dt / wall, 2),
        "equalities": geo_rows, "inequalities": rows("ineq", ineq), "forces": rows("force", force),
        "max_late_equality_error": max((r["late"] for r in geo_rows), default=0.0),
        "max_late_held_error": max((r["late"] for r in geo_rows if r["held"]), default=0.0),
        "max_equality_drift": max((r["drift"] for r in geo_rows), default=0.0),
        "drift_ok": drift_ok,
        "rss_mb": {"start": rss_start, "end": rss_end, "peak": rss_peak, "growth": growth},
        "rss_ok": growth <= RSS_TOL_MB,
        "non_optimal_ticks": non_optimal, "non_finite": non_finite,
        "ok": drift_ok and growth <= RSS_TOL_MB and non_finite == 0,
    }


def _child(path, sim_seconds, conn):
    try:
        os.nice(5)
        conn.send(soak_one(path, sim_seconds))
    except BaseException as e:  # noqa: BLE001 - reported as the task's result
        conn.send({"task": Path(path).name, "ok": False, "error": f"{type(e).__name__}: {e}"})


def run(paths: list[Path], sim_seconds: float, workers: int = 1) -> list[dict]:
    """Each task in a fresh process (its RSS is its own), ``workers`` at a time."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    results, pending, running = [], list(paths), []
    while pending or running:
        while pending and len(running) < workers:
            p = pending.pop(0)
            a, b = ctx.Pipe()
            proc = ctx.Process(target=_child, args=(str(p), sim_seconds, b))
            proc.start()
            running.append((proc, a))
        from multiprocessing.connection import wait

        ready = wait([a for _, a in running])
        for proc, a in list(running):
            if a in ready:
                try:
                    res = a.recv()
                except EOFError:
                    res = {"task": "?", "ok": False, "error": "the soak process died"}
                proc.join()
                running.remove((proc, a))
                results.append(res)
                _print(res)
    return results


def _print(r: dict) -> None:
    if "error" in r:
        print(f"{r['task']}: FAILED: {r['error']}", flush=True)
        return
    m = r["rss_mb"]
    print(f"{r['task']}: {r['sim_seconds']:.0f} s simulated in {r['wall_s']:.0f} s ({r['realtime_factor']:.1f}x); "
          f"equalities: late max |e| held {r['max_late_held_error']:.2e}, all {r['max_late_equality_error']:.2e}, "
          f"drift {r['max_equality_drift']:+.2e} "
          f"({'ok' if r['drift_ok'] else 'DRIFT'}); RSS {m['start']:.1f} -> {m['end']:.1f} MB "
          f"({m['growth']:+.2f} MB, peak {m['peak']:.1f}; {'ok' if r['rss_ok'] else 'GROWS'}); "
          f"non-optimal ticks {r['non_optimal_ticks']}", flush=True)
    for row in r["forces"]:
        print(f"    force {row['constraint']}.{row['coord']}: late max |F - F_d| {row['late']:.3g} N "
              f"(ref {row['ref']:.3g} N)", flush=True)


def main(argv=None) -> int:
    from taskspec.solver.spec.taskfile import shipped_tasks

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim-seconds", type=float, default=3600.0, help="simulated seconds per task (default 1 h)")
    ap.add_argument("--quick", action="store_true", help="1.25 x each task's own duration")
    ap.add_argument("--tasks", help="comma-separated file names of the library (default: all of MANIFEST)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    paths = shipped_tasks()
    if args.tasks:
        wanted = args.tasks.split(",")
        paths = [p for p in paths if p.name in wanted or p.stem in wanted]
    results = run(paths, 0.0 if args.quick else args.sim_seconds, args.workers)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    bad = [r["task"] for r in results if not r.get("ok")]
    print(f"{len(results) - len(bad)}/{len(results)} tasks ok" + (f"; failed: {', '.join(bad)}" if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
