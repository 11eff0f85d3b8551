"""The cost of collision rows in the tick: Talos (soles fixed, hands on circles, the scenario of
bench_vs_pink.py) without collision constraints, and with its self-collision (every link pair its SRDF
does not disable) where N pairs are active (within d_influence: an exact coal distance each tick).

    .venv/bin/python bench/bench_collision.py [--blocks 15] [--steps 300] [--pairs 0 10 25 50 100]

N active pairs: the self-collision constraint's pairs cut to its first N and d_influence widened to
10 m, so that every one of them passes the broad phase and gets a distance (its 8 closest hold rows,
with a xi that keeps their bounds from binding: the cost of the distances and rows, not of the QP a
binding row calls, which costs what any active inequality costs); "all, at rest" is the self-collision as a task writes it
(d_influence 10 cm at half_sitting: the broad phase leaves out most of the pairs). The sides are
interleaved block by block in one process (the first tick of every block is not timed); the figure is
the median tick over all blocks, and its ratio to the side without collision rows.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _problems import SCENARIOS, frame_poses, pink_model, task_frames, taskspec_spec  # noqa: E402

from taskspec.solver.compile.task import compile_task  # noqa: E402
from taskspec.solver.run.simulation import Simulation  # noqa: E402
from taskspec.solver.spec.task import CollisionSpec  # noqa: E402


XI_WIDE = 100.0
"""[m/s] the damper's xi with d_influence 10 m: its bound (-xi d / 10 m, -1 m/s at 10 cm) does not bind on
the circles, so the figure is the cost of the distances and rows, not of a QP the bound would call"""


def _talos_spec():
    sc = next(s for s in SCENARIOS if s.name == "talos")
    model, q0 = pink_model(sc)
    return taskspec_spec(sc, q0, frame_poses(model, q0, task_frames(sc)))


def _with_pairs(spec, n: int | None):
    """The spec with Talos's self-collision: its first n pairs, all within influence (None: as written)."""
    wide = CollisionSpec(rows=8, d_safe=0.0, d_influence=10.0, xi=XI_WIDE)
    robots = [r.model_copy(update={"self_collision": wide if n is not None else CollisionSpec(rows=8)})
              for r in spec.robots]
    task = compile_task(spec.model_copy(update={"robots": robots}))
    cc = task.collision
    if n is not None:
        n = min(n, cc.n_pairs)
        g = cc.groups[0]
        cc = dataclasses.replace(cc, pair_a=cc.pair_a[:n], pair_b=cc.pair_b[:n],
                                 groups=[dataclasses.replace(g, pairs=slice(0, n))])
        task = dataclasses.replace(task, collision=cc)
    return task


def _block(sim: Simulation, steps: int) -> np.ndarray:
    sim.step()  # not timed: the first tick of a block
    out = np.empty(steps)
    for i in range(steps):
        t0 = time.perf_counter_ns()
        sim.step()
        out[i] = time.perf_counter_ns() - t0
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=15)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--pairs", type=int, nargs="*", default=[10, 25, 50, 100])
    args = ap.parse_args(argv)
    spec = _talos_spec()
    sides = {"no collision": compile_task(spec), "all pairs, at rest": _with_pairs(spec, None)}
    for n in args.pairs:
        sides[f"{n} active pairs"] = _with_pairs(spec, n)
    sims = {k: Simulation(t) for k, t in sides.items()}
    times = {k: [] for k in sims}
    exact = {k: [] for k in sims}
    for _ in range(args.blocks):
        for k, sim in sims.items():
            times[k].append(_block(sim, args.steps))
            c = sim.kin.collision
            exact[k].append(0 if c is None else c.n_exact)
    base = float(np.median(np.concatenate(times["no collision"])))
    print(f"Talos (nv {sides['no collision'].nv}), dt {spec.control.dt * 1e3:g} ms, {args.blocks} blocks x "
          f"{args.steps} ticks per side, interleaved")
    print(f"{'side':>22} {'pairs':>6} {'exact/tick':>10} {'median us':>10} {'p90 us':>8} {'/ none':>7}")
    for k, t in times.items():
        t = np.concatenate(t) / 1e3
        cc = sides[k].collision
        print(f"{k:>22} {0 if cc is None else cc.n_pairs:>6} {np.median(exact[k]):>10.0f} {np.median(t):>10.1f} "
              f"{np.percentile(t, 90):>8.1f} {np.median(t) / (base / 1e3):>7.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
