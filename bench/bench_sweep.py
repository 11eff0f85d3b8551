"""Sweep throughput: runs per second of ``peg_in_hole`` at its defaults, on 1 and 2 workers, local and Ray.

    .venv/bin/python bench/bench_sweep.py                 # 3 rounds x 4 configurations x 16 runs, ~4 min on 2 cores
    .venv/bin/python bench/bench_sweep.py --runs 4 --rounds 1      # a quick look
    .venv/bin/python bench/bench_sweep.py --json out.json

For each (engine, workers) the whole sweep is timed from the call to the table (worker start-up, the
robot models loaded once per worker, every run, the run files; the report is left out: it is the
same for every engine). Three figures per configuration:

- runs/s: runs done / elapsed wall time;
- efficiency: the runs' own time (the sum of their ``wall_s``, what ``simulate`` took) / (elapsed x
  workers): what is left is start-up, scheduling and idle tails;
- overhead a run: (elapsed x workers - the runs' own time) / runs [s]: start-up (spawning, imports, the
  robot models), scheduling, the run files, idle tails; Ray's extra is its overhead minus local's.

The four configurations run in rounds, each round in a rotated order, and the figures are medians
over the rounds: this machine's speed drifts by tens of percent over minutes (a run took 0.9 s in one
sweep and 1.5 s in the next), which would otherwise read as scaling.

The scaling from 1 to 2 workers is runs/s(2) / runs/s(1) per engine. Every configuration runs the
same sweep (seed 0): the tables are compared too, and must be equal.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PEG = ROOT / "saved_tasks" / "templates" / "peg_in_hole.json"


def _table(out: Path) -> list[dict]:
    with open(out / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return rows


def measure(engine: str, workers: int, runs: int, root: Path) -> dict:
    from taskspec.solver.sweep import make_sweep, run_sweep

    sw = make_sweep(PEG, [], runs=runs, seed=0)
    out = root / f"{engine}_{workers}"
    t0 = time.perf_counter()
    r = run_sweep(sw, out, engine=engine, workers=workers, progress=False, report=False)
    elapsed = time.perf_counter() - t0
    rows = _table(out)
    own = [float(x["wall_s"]) for x in rows]
    return {"engine": engine, "workers": workers, "runs": r.done, "successes": r.successes, "elapsed_s": elapsed,
            "runs_per_s": r.done / elapsed, "run_s_median": statistics.median(own),
            "efficiency": sum(own) / (elapsed * workers),
            "overhead_s": (elapsed * workers - sum(own)) / r.done,
            "rows": [{k: v for k, v in x.items() if k != "wall_s"} for x in rows]}


def ray_task_overhead(batches: int = 12) -> dict:
    """Ray's own cost per task, actors warm (their start-up apart): a batch's round trip (submit, schedule,
    run, return the rows) minus the runs' own time, median over ``batches`` batches of the size the engine
    uses for a long sweep on 2 actors."""
    import ray

    from taskspec.solver.sweep import make_sweep
    from taskspec.solver.sweep.engines import _RayWorker, batch_size

    sw = make_sweep(PEG, [], runs=1000, seed=0)
    b = batch_size(sw.total, 2)
    actor = ray.remote(num_cpus=1)(_RayWorker).remote(sw)
    ray.get(actor.run.remote([0]))  # warm: the imports and the robot models
    over = []
    for k in range(batches):
        idx = list(range(1 + k * b, 1 + (k + 1) * b))
        t0 = time.perf_counter()
        rows = ray.get(actor.run.remote(idx))
        over.append((time.perf_counter() - t0 - sum(r["wall_s"] for r in rows)) / len(rows))
    ray.kill(actor)
    return {"batch": b, "overhead_s_per_run": statistics.median(over)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=16, help="runs per sweep (default 16)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the four configurations, interleaved (default 3)")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    import ray

    from taskspec.solver.sweep.engines import LOCAL_OBJECT_STORE, ONE_THREAD

    root = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    configs = [("local", 1), ("local", 2), ("ray", 1), ("ray", 2)]
    results: dict = {c: [] for c in configs}
    try:
        t0 = time.perf_counter()  # the runtime's own start-up apart (a cluster is up before a sweep comes to it)
        ray.init(num_cpus=2, object_store_memory=LOCAL_OBJECT_STORE, include_dashboard=False, log_to_driver=False,
                 configure_logging=False, runtime_env={"env_vars": ONE_THREAD})
        print(f"ray.init of a local runtime: {time.perf_counter() - t0:.1f} s (not in the figures below)")
        task = ray_task_overhead()
        print(f"ray, warm actor: batches of {task['batch']} runs, {1e3 * task['overhead_s_per_run']:.1f} ms a run beyond "
              f"the run itself = {task['overhead_s_per_run'] / 2.0:.2%} of a 2 s run", flush=True)
        for k in range(args.rounds):
            order = configs[k % 4:] + configs[:k % 4]  # rotated: a machine that slows down hits every config alike
            for engine, workers in order:
                m = measure(engine, workers, args.runs, root / f"round{k}")
                results[(engine, workers)].append(m)
                print(f"round {k}: {engine:5s} {workers} worker{'s' if workers > 1 else ' '}: {m['runs']} runs in "
                      f"{m['elapsed_s']:5.1f} s = {m['runs_per_s']:.3f} runs/s (a run {m['run_s_median']:.2f} s, "
                      f"overhead {m['overhead_s']:.3f} s a run)", flush=True)
    finally:
        ray.shutdown()
        shutil.rmtree(root, ignore_errors=True)
    med = {c: {k: statistics.median(m[k] for m in ms) for k in ("runs_per_s", "run_s_median", "overhead_s",
                                                               "efficiency")} for c, ms in results.items()}
    rows0 = results[configs[0]][0]["rows"]
    same = all(m["rows"] == rows0 for ms in results.values() for m in ms)
    print(f"\nmedians over {args.rounds} rounds of {args.runs} runs (peg_in_hole at its defaults):")
    print("| engine | workers | runs/s | a run [s] | overhead a run [s] | efficiency |")
    print("| --- | --- | --- | --- | --- | --- |")
    for (engine, workers), m in med.items():
        print(f"| {engine} | {workers} | {m['runs_per_s']:.2f} | {m['run_s_median']:.2f} | {m['overhead_s']:.3f} | "
              f"{m['efficiency']:.0%} |")
    print(f"\nthe tables of every sweep are {'equal' if same else 'DIFFERENT'}")
    for engine in ("local", "ray"):
        print(f"{engine}: 1 -> 2 workers scales {med[(engine, 2)]['runs_per_s'] / med[(engine, 1)]['runs_per_s']:.2f}x")
    for w in (1, 2):
        extra = med[("ray", w)]["overhead_s"] - med[("local", w)]["overhead_s"]
        print(f"ray's extra overhead at {w} worker{'s' if w > 1 else ''}: {extra:+.3f} s a run = {extra / 2.0:+.1%} of "
              f"a 2 s run (actor start-up included)")
    r2 = med[("local", 2)]["runs_per_s"]
    print(f"a 10,000-run study of peg_in_hole on local, 2 workers: {10000 / r2 / 3600:.2f} h")
    if args.json:
        Path(args.json).write_text(json.dumps({**{f"{e}_{w}": m for (e, w), m in med.items()}, "ray_task": task},
                                              indent=2))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
