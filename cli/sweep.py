"""``taskspec sweep FILE|TEMPLATE|SWEEP_FILE --runs N --out DIR [--vary NAME=DIST ...]``: a Monte-Carlo
study of a task (:mod:`taskspec.solver.sweep`).

FILE is a task file, a template file, a shipped template's name (``peg_in_hole``), or a sweep file
(``{"sweeps": [...]}``: then ``--runs``, ``--vary`` and the other sweep options come from the file).

Exit codes as ``taskspec``'s: 0 the sweep is complete (whatever its success rate: the report says
it), 2 bad input (nothing is created), 130 / 143 interrupted (the runs done are kept; ``--resume``
continues), 1 an internal error.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

EXIT_OK, EXIT_BAD_INPUT = 0, 2

HELP = "run a task many times over drawn parameters, truths and noise (local cores or Ray); table and report"

EPILOG = """distributions: uniform(a,b) normal(mu,sigma) choice(v1,v2,...) grid(v1,v2,...) linspace(a,b,n) or a value.
NAME: a template parameter, prior_scale, truth.OBJECT.COORD, or a path such as sensors.ft.sigma,
estimators.seam_ekf.enabled, objects.plate.friction, plant.type; a name of your own may be an argument of
later ones: --vary sigma=grid(0.001,0.003) --vary offset_x=normal(0,sigma).
example: taskspec sweep peg_in_hole --runs 50 --out out/peg --vary offset_x=normal(0,0.003)"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("sweep", help=HELP, description=HELP, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="a task or template file, a shipped template's name, or a sweep file")
    p.add_argument("--runs", type=int, help="runs per grid cell (the grids' product of cells times this in all)")
    p.add_argument("--out", required=True, help="the sweep's folder (created; --resume to continue one)")
    p.add_argument("--vary", action="append", default=[], metavar="NAME=DIST", help="a quantity and its distribution")
    p.add_argument("--seed", type=int, default=0, help="the sweep's seed (run i draws from (seed, i's repetition))")
    p.add_argument("--engine", choices=["local", "ray"], default="local",
                   help="local (default): a process pool on this machine; ray: a Ray cluster (--address)")
    p.add_argument("--workers", type=int, help="processes or Ray actors (default: every core / cluster CPU)")
    p.add_argument("--address", help="the Ray cluster (HOST:PORT, as `ray start --head` prints; default "
                                     "RAY_ADDRESS, else a local Ray runtime)")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out: only the runs not done")
    p.add_argument("--truth", choices=["prior", "file"], default="prior",
                   help="prior (default): uncertainties' truths drawn from their priors each run; file: as the file says")
    p.add_argument("--noise", choices=["per-run", "fixed"], default="per-run",
                   help="per-run (default): every sensor reseeded each run; fixed: the file's seeds")
    p.add_argument("--plant", help="run every run on this plant (kinematic, mujoco)")
    p.add_argument("--kpi", action="append", default=[], metavar="KPI", help="a KPI to draw in the report (default all)")
    p.add_argument("--worst-by", default="", metavar="KPI", help="ranks the worst runs (default: the first peak force)")
    p.add_argument("--require", action="append", default=[], metavar="'KPI<=VALUE'",
                   help="success also asks this of a run (e.g. 'peak_force.contact_a<=30'; <, <=, >, >=)")
    p.add_argument("--cases", type=int, default=100, help="case files for at most this many failed runs (default 100)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    return p


def _task_path(name: str) -> Path:
    p = Path(name)
    if p.exists() or p.suffix == ".json" or "/" in name:
        return p
    from taskspec.solver.inspect import SAVED_TASKS

    for candidate in (SAVED_TASKS / "templates" / f"{name}.json", SAVED_TASKS / f"{name}.json"):
        if candidate.is_file():
            return candidate
    return p


def _vary(items: list[str]) -> list[tuple[str, str]]:
    out = []
    for text in items:
        name, eq, dist = text.partition("=")
        if not eq or not name.strip():
            raise _Bad(f"--vary {text}: expected NAME=DIST, e.g. offset_x=normal(0,0.003)")
        out.append((name.strip(), dist.strip()))
    return out


class _Bad(Exception):
    pass


def _sweeps(args):
    from taskspec.solver.sweep import is_sweep_file, load_sweeps, make_sweep

    path = _task_path(args.file)
    if not path.exists():
        raise _Bad(f"{args.file}: no such task, template or sweep file (nor a shipped template of that name)")
    if is_sweep_file(path):
        given = [o for o, v in (("--runs", args.runs), ("--vary", args.vary), ("--plant", args.plant),
                                ("--kpi", args.kpi), ("--worst-by", args.worst_by),
                                ("--require", args.require)) if v]
        if given:
            raise _Bad(f"{', '.join(given)}: given by the sweep file {path}, not on the command line")
        sweeps = load_sweeps(path)
        multi = len(sweeps) > 1
        return [(s, Path(args.out) / s.name if multi else Path(args.out)) for s in sweeps]
    if args.runs is None:
        raise _Bad("--runs: required (runs per grid cell) for a task or template")
    if args.cases < 0:
        raise _Bad(f"--cases: must be >= 0 (got {args.cases})")
    if args.workers is not None and args.workers < 1:
        raise _Bad(f"--workers: must be >= 1 (got {args.workers})")
    s = make_sweep(path, _vary(args.vary), runs=args.runs, seed=args.seed, truth=args.truth, noise=args.noise,
                   plant=args.plant, kpis=args.kpi, worst_by=args.worst_by, max_cases=args.cases,
                   require=args.require)
    return [(s, Path(args.out))]


def cmd_sweep(args) -> int:
    from taskspec.solver.sweep import SweepError, prepare, run_sweep

    try:
        plan = _sweeps(args)
        for s, out in plan:  # every sweep checked before the first runs
            prepare(s, out, engine=args.engine, address=args.address, resume=args.resume)
    except _Bad as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SweepError as e:
        where = f"{e.source}: " if e.source else ""
        print(f"error: {where}cannot start the sweep ({len(e.issues)} problem{'s' if len(e.issues) != 1 else ''})",
              file=sys.stderr)
        for i in e.issues:
            print(f"  {i}", file=sys.stderr)
        return EXIT_BAD_INPUT
    signal.signal(signal.SIGTERM, _stop)  # a kill stops as Ctrl-C does: the runs done are kept, the table written
    for s, out in plan:
        print(f"{s.name}: {s.total} runs ({s.cells} cell{'s' if s.cells != 1 else ''} x {s.runs}) of {s.task_file} "
              f"on {args.engine} into {out}/", file=sys.stderr)
        try:
            r = run_sweep(s, out, engine=args.engine, workers=args.workers, address=args.address,
                          resume=args.resume, progress=not args.quiet and None)
        except KeyboardInterrupt as e:
            r = e.args[0] if e.args else None
            if r is not None:
                print(f"interrupted: {r.done} of {r.total} runs done and kept in {out}/ (taskspec sweep ... "
                      f"--resume continues)", file=sys.stderr)
            raise
        _print_result(s, r)
    return EXIT_OK


def _stop(signum, frame):
    e = KeyboardInterrupt()
    e.signum = signum
    raise e


def _print_result(s, r) -> None:
    from taskspec.solver.sweep import wilson_interval

    lo, hi = wilson_interval(r.successes, r.done)
    rate = r.successes / r.done if r.done else 0.0
    print(f"{s.name}: success {r.successes}/{r.done} = {rate:.1%} (95% interval {lo:.1%} .. {hi:.1%}); "
          f"{r.done / r.elapsed_s if r.elapsed_s > 0 else 0:.2f} runs/s over {r.elapsed_s:.1f} s")
    print(f"outputs in {r.out}/: {', '.join(f for f in r.files if not f.endswith('.png'))}, cases/, "
          f"{sum(f.endswith('.png') for f in r.files)} plots")


__all__ = ["add_parser", "cmd_sweep"]
