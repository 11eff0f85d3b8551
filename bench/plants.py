"""Every shipped task and template on the kinematic plant and on MuJoCo: the
README's results table, and the MuJoCo plant's cost per tick.

    python bench/plants.py                 # every file, both plants, a markdown table
    python bench/plants.py --json out.json saved_tasks/seam_following.json

Per run: how it ended (the final or error phase it reached, else 'ran' for
the task's whole duration, or the error that stopped it), the largest final
|error| of its geometric rows [m, rad], the peak contact force [N], the
largest |F - F_d| after the first contact [N], and the wall time per tick
[us] with the plant's own share (what ``Plant.readings`` and
``Plant.apply`` cost). Templates run with their default parameters.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def files() -> list[Path]:
    shipped = sorted((ROOT / "saved_tasks").glob("*.json"))
    return shipped + sorted((ROOT / "saved_tasks" / "templates").glob("*.json"))


def _timed(obj, name: str, box: list) -> None:
    """Wrap obj.name so that its wall time adds up in box[0]."""
    f = getattr(obj, name)

    def timed(*a, **kw):
        t0 = time.perf_counter()
        try:
            return f(*a, **kw)
        finally:
            box[0] += time.perf_counter() - t0
    setattr(obj, name, timed)


def run_one(path: str, plant: str, duration: float | None = None) -> dict:
    from taskspec.solver import TaskError, load_task, instantiate
    from taskspec.solver.inspect import compile_task, make_plant
    from taskspec.solver.run.simulation import Simulation

    row = {"file": str(Path(path).relative_to(ROOT)), "plant": plant}
    try:
        spec = instantiate(path) if "/templates/" in path else load_task(path)
        task = compile_task(spec)
        p = make_plant(task, plant)
    except TaskError as e:
        row.update(outcome="refused", reason="; ".join(f"{i.path}: {i.message}" for i in e.issues)[:300])
        return row
    except Exception as e:  # a bench reports a crash as a row, and goes on
        row.update(outcome="refused", reason=f"crashed: {type(e).__name__}: {e}"[:300])
        return row
    sim = Simulation(task, plant=p)
    box = [0.0]
    if plant != "kinematic":
        _timed(p, "readings", box)
        _timed(p, "apply", box)
    geo = np.array([i for c in task.constraints if c.force_slice is None for i in range(c.rows.start, c.rows.stop)],
                   dtype=int)
    T = int(round((duration or spec.control.duration) / task.dt))
    Fs, Fd, err, ph = [], [], None, []
    t0 = time.perf_counter()
    outcome = "ran"
    n = 0
    for n in range(T):
        r = sim.step()
        if not (np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.qdot))):
            outcome = f"diverged at t = {r.t:.3f} s"
            break
        Fs.append(r.F_true.copy()); Fd.append(r.F_d.copy()); ph.append(r.phase)
        err = r.error.copy()
        if sim.finished is not None:
            outcome = f"{sim.finished[0]} ({spec.phases[r.phase].name})" if spec.phases else sim.finished[0]
            break
    wall = time.perf_counter() - t0
    ticks = n + 1
    F, Fd = np.array(Fs), np.array(Fd)
    row.update(outcome=outcome, ticks=ticks, sim_s=ticks * task.dt, wall_s=wall,
               us_per_tick=1e6 * wall / ticks, plant_us_per_tick=1e6 * box[0] / ticks,
               realtime=ticks * task.dt / wall)
    if err is not None:
        row["final_max_abs_error"] = float(np.max(np.abs(err[geo]))) if len(geo) else 0.0
    if F.size:
        row["peak_force"] = float(F.max())
        touched = np.flatnonzero(F.max(axis=1) > 0.5)
        if len(touched):
            k = touched[0]
            row["max_abs_force_error_after_contact"] = float(np.max(np.abs(F[k:] - Fd[k:])))
        if spec.phases:
            names = [p.name for p in spec.phases]
            if "follow" in names:
                f = F[np.array(ph) == names.index("follow")]
                if len(f):
                    row["follow_force_range"] = [float(f.min()), float(f.max())]
    return row


def table(rows: list[dict]) -> str:
    out = ["| file | plant | outcome | final max \\|err\\| | peak F [N] | F range in follow [N] | us/tick (plant) | x real time |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["outcome"] == "refused":
            out.append(f"| {r['file']} | {r['plant']} | refused: {r['reason'][:120]} | | | | | |")
            continue
        fr = r.get("follow_force_range")
        out.append(f"| {r['file']} | {r['plant']} | {r['outcome']} | {r.get('final_max_abs_error', 0):.2g} | "
                   f"{r.get('peak_force', 0):.3g} | {'' if not fr else f'{fr[0]:.2f} to {fr[1]:.2f}'} | "
                   f"{r['us_per_tick']:.0f} ({r['plant_us_per_tick']:.0f}) | {r['realtime']:.1f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--plants", default="kinematic,mujoco")
    ap.add_argument("--json")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    paths = [str(Path(f).resolve()) for f in a.files] or [str(p) for p in files()]
    jobs = [(p, pl) for p in paths for pl in a.plants.split(",")]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(run_one, *zip(*jobs)))
    print(table(rows))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
