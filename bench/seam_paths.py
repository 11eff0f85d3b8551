"""The seam tasks' real-time factor on both paths of the tick, whole runs (log and summary included).

    python bench/seam_paths.py [--rounds 2] [--json OUT]

For seam_following_geometric, seam_following (phased, all its phases) and seam_following_uncertain:
``simulate`` + ``summarize`` timed whole, TASKSPEC_TICK=python and native alternated in one process,
``rounds`` times each after an untimed short run of each; reported: the median simulated seconds per wall second of each path, and the
ratio. The issue's targets: >= 100x for the phased seam, >= 30x for the uncertain one.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TASKS = ("seam_following_geometric.json", "seam_following.json", "seam_following_uncertain.json")


def run_once(spec, path: str) -> float:
    from taskspec.solver import simulate
    from taskspec.solver.run.summary import summarize

    os.environ["TASKSPEC_TICK"] = path
    try:
        t0 = time.perf_counter()
        log = simulate(spec, progress=False)
        summarize(log)
        wall = time.perf_counter() - t0
    finally:
        os.environ.pop("TASKSPEC_TICK", None)
    return len(log.arrays["t"]) * log.task.dt / wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    import taskspec.solver as api

    out = {}
    for name in TASKS:
        spec = api.load_task(ROOT / "saved_tasks" / name)
        rf = {"python": [], "native": []}
        for path in rf:  # untimed: the first run loads the robot and meshes
            run_once(api.load_task(ROOT / "saved_tasks" / name).model_copy(
                update={"control": spec.control.model_copy(update={"duration": 0.5})}), path)
        for r in range(args.rounds):
            for path in (("python", "native") if r % 2 == 0 else ("native", "python")):
                rf[path].append(run_once(spec, path))
        med = {k: float(np.median(v)) for k, v in rf.items()}
        out[name] = {"realtime_python": med["python"], "realtime_native": med["native"],
                     "speedup": med["native"] / med["python"]}
        print(f"{name:34s} real time x{med['python']:.1f} (Python path) -> x{med['native']:.1f} (compiled stages): "
              f"{med['native'] / med['python']:.2f}x", flush=True)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
