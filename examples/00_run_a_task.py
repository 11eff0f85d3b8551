"""Run a task

Load a shipped task file and run it headless: no GUI, no wall clock in the
loop, the same ticks as the GUI and ``taskspec run``. The task is the
geometric seam following of De Schutter et al. (Sec. II.C): a Panda holds a
bar tool in a V-seam and slides contact point a along it.

    .venv/bin/python examples/00_run_a_task.py                 # 4 s of the task
    .venv/bin/python examples/00_run_a_task.py --duration 12 --out /tmp/seam

It prints the final error of every constraint and the real-time factor, and
writes the log, a summary and plots (to ``--out``; without it, to a temporary
folder that is removed at the end).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import taskspec.solver as api
from taskspec.solver.inspect import write_outputs

ROOT = Path(__file__).resolve().parent.parent

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--task", default="saved_tasks/seam_following_geometric.json", help="relative to the repo root")
parser.add_argument("--duration", type=float, default=4.0, help="simulated seconds (the file says 12)")
parser.add_argument("--out", type=Path, default=None, help="folder for log.npz, log.csv, summary.json, plots")
args = parser.parse_args()

spec = api.load_task(ROOT / args.task)
print(f"{spec.name}: {len(spec.constraints)} constraints, dt = {spec.control.dt} s, running {args.duration} s")
log = api.simulate(spec, duration=args.duration, progress=False)

worst = 0.0
for c in log.task.constraints:
    final = np.abs(log[f"{c.name}/error"][-1])
    unit = [c.chart.unit(x) for x in c.coords]
    print(f"  {c.name:14s} final |error| " + "  ".join(f"{x}={e:.2e} {u}" for x, e, u in zip(c.coords, final, unit)))
    worst = max(worst, float(final.max()))
status = log["solver/status"]
print(f"worst final |error|: {worst:.3e}")
print(f"non-optimal ticks: {np.count_nonzero(status != api.Status.OPTIMAL)} of {len(status)}")
print(f"real-time factor: {log.realtime_factor:.1f}")

with tempfile.TemporaryDirectory(prefix="taskspec_") as tmp:
    out = args.out if args.out is not None else Path(tmp)
    summary = write_outputs(log, out)
    kept = "" if args.out is not None else " (a temporary folder: pass --out to keep them)"
    print(f"wrote {', '.join(summary['files'])} to {out}{kept}")

# The seam is reached within a second and tracked from then on.
assert worst < 1e-4, f"constraints did not converge: worst final |error| {worst:.3e}"
assert np.all(status == api.Status.OPTIMAL), "the solver reported a non-optimal tick"
