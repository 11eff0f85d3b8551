"""Every shipped task and template on the kinematic plant and on MuJoCo: the
README's results table, and the MuJoCo plant's cost per tick.

    python bench/plants.py                 # every file, both plants, a markdown table
    python bench/plants.py --json out.json saved_tasks/seam_following.json
    python bench/plants.py --plants mujoco --jobs 1 --repeat 5 saved_tasks/seam_following.json

Per run: how it ended (the final or error phase it reached, else 'ran' for
the task's whole duration, or the error that stopped it), the largest final
|error| of its geometric rows [m, rad], the peak contact force [N], the
largest |F - F_d| after the first contact [N], and the wall time per tick
[us] with the plant's own share (what ``Plant.readings`` (or
``Plant.samples``, in process) and ``Plant.apply`` cost). Templates run with their default parameters.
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
    from taskspec.solver import TaskError, instantiate, load_task, simulate
    from taskspec.solver.inspect import compile_task, make_plant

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
    box = [0.0]
    if plant != "kinematic":
        _timed(p, "readings", box)
        _timed(p, "apply", box)
        if callable(getattr(p, "samples", None)):  # the in-process readings, when the simulation takes them
            _timed(p, "samples", box)
    log = simulate(task, duration=duration, progress=False, plant=p)  # the runner's loop, checks and stop
    a, ticks = log.arrays, len(log.arrays["t"])
    if log.outcome != "ok":
        outcome = f"{log.outcome}: {log.reason}"[:120]
    elif log.finished is not None:
        outcome = f"{log.finished[0]} ({spec.phases[int(a['phase'][-1])].name})"
    else:
        outcome = "ran"
    row.update(outcome=outcome, ticks=ticks, sim_s=ticks * task.dt, wall_s=log.wall_s,
               us_per_tick=1e6 * log.wall_s / ticks, plant_us_per_tick=1e6 * box[0] / ticks,
               realtime=ticks * task.dt / log.wall_s)
    geometric = [c for c in task.constraints if c.force_slice is None]
    row["final_max_abs_error"] = max((float(np.max(np.abs(a[f"{c.name}/error"][-1]))) for c in geometric),
                                     default=0.0)
    forced = [c for c in task.constraints if c.force_slice is not None]
    if forced:
        F = np.hstack([a[f"{c.name}/F_true"] for c in forced])
        Fd = np.hstack([a[f"{c.name}/F_d"] for c in forced])
        row["peak_force"] = float(F.max())
        touched = np.flatnonzero(F.max(axis=1) > 0.5)
        if len(touched):
            row["max_abs_force_error_after_contact"] = float(np.max(np.abs(F[touched[0]:] - Fd[touched[0]:])))
        names = [ph.name for ph in spec.phases]
        if "follow" in names:
            f = F[a["phase"] == names.index("follow")]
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
    ap.add_argument("--repeat", type=int, default=1,
                    help="run each (file, plant) this many times, interleaved; report the median time (the "
                         "machine's speed drifts: one run is a sample, not a figure)")
    a = ap.parse_args(argv)
    paths = [str(Path(f).resolve()) for f in a.files] or [str(p) for p in files()]
    jobs = [(p, pl) for p in paths for pl in a.plants.split(",")] * max(1, a.repeat)
    with ProcessPoolExecutor(a.jobs) as ex:
        runs = list(ex.map(run_one, *zip(*jobs)))
    rows = []
    for key in dict.fromkeys((r["file"], r["plant"]) for r in runs):
        same = [r for r in runs if (r["file"], r["plant"]) == key]
        row = dict(same[0])
        if "us_per_tick" in row and len(same) > 1:
            for k in ("us_per_tick", "plant_us_per_tick", "realtime", "wall_s"):
                row[k] = float(np.median([r[k] for r in same]))
            row["repeats"] = len(same)
        rows.append(row)
    print(table(rows))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
