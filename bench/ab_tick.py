"""The tick of an older checkout against this tree's, in one process,
interleaved: is a refactor free?

    python bench/ab_tick.py --old /path/to/old/checkout [--rounds 5] [--blocks 40] [--ticks 500] [TASK.json ...]

The old checkout's ``solver/`` is imported as ``taskspec_old.solver`` (its
imports are relative, so it runs beside this tree's ``taskspec.solver``);
both simulate the same task files (default: the bench tasks that
``golden_logs.py freeze`` writes, and the shipped seam tasks). Per task and
round: ``blocks`` blocks of ``ticks`` ``Simulation.step()`` per side, the
order alternated, the wall time of each block; the median tick [us] of
each side and their ratio new / old. A ratio below 1 is faster.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _old_package(old: Path) -> None:
    tmp = Path(tempfile.mkdtemp(prefix="taskspec_old_"))
    pkg = tmp / "taskspec_old"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "solver").symlink_to((old / "solver").resolve())
    sys.path.insert(0, str(tmp))


def _side(api, data: dict, duration_ticks: int):
    spec = api.parse_task(data)
    sim = api.Simulation(spec)
    return sim


def _blocks(sim, ticks: int, horizon: int) -> float:
    if sim.n + ticks > horizon:
        sim.reset()
    step = sim.step
    t0 = time.perf_counter()
    for _ in range(ticks):
        step()
    return (time.perf_counter() - t0) / ticks * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", type=Path, required=True, help="an older checkout (its solver/ is imported)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--blocks", type=int, default=30)
    ap.add_argument("--ticks", type=int, default=500)
    ap.add_argument("--json", type=Path, help="write the medians and ratios here")
    ap.add_argument("tasks", nargs="*", type=Path)
    a = ap.parse_args(argv)
    _old_package(a.old)
    import taskspec.solver as new
    import taskspec_old.solver as old

    tasks = a.tasks or [ROOT / "saved_tasks" / n for n in ("seam_following.json", "seam_following_geometric.json",
                                                            "seam_following_uncertain.json", "bimanual_carry.json")]
    out = {}
    for f in tasks:
        data = json.loads(Path(f).read_text())
        horizon = int(round(data.get("control", {}).get("duration", 10.0) / data.get("control", {}).get("dt", 1e-3)))
        sims = {"old": _side(old, data, horizon), "new": _side(new, data, horizon)}
        ratios, med = [], {"old": [], "new": []}
        for r in range(a.rounds):
            times = {"old": [], "new": []}
            for b in range(a.blocks):
                order = ("old", "new") if (b + r) % 2 == 0 else ("new", "old")
                for side in order:
                    times[side].append(_blocks(sims[side], a.ticks, horizon))
            m = {k: statistics.median(v) for k, v in times.items()}
            med["old"].append(m["old"])
            med["new"].append(m["new"])
            ratios.append(m["new"] / m["old"])
        row = {"old_us": [round(x, 2) for x in med["old"]], "new_us": [round(x, 2) for x in med["new"]],
               "ratio": [round(x, 3) for x in ratios], "ratio_median": round(statistics.median(ratios), 3)}
        out[Path(f).name] = row
        print(f"{Path(f).name:40s} old {statistics.median(med['old']):7.1f} us  new "
              f"{statistics.median(med['new']):7.1f} us  new/old {row['ratio_median']:.3f}  (rounds {row['ratio']})",
              flush=True)
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
