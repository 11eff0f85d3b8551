"""``taskspec analyze FILE [--at T] [--json OUT]``: the specification analysis
(:func:`taskspec.solver.analyze`), headless.

Prints one line per priority level (rows, rank, redundant and conflicting
rows by name), each followed by what it means, then the free DOF; ``--json``
writes :meth:`SpecAnalysis.to_dict`. ``--at T`` simulates the task to T
seconds first (default: the initial configuration); T outside [0, the
task's control.duration] is refused (exit 2).

Exit codes as ``taskspec``'s: 0 done, 2 bad input (an invalid task is
printed with the JSON path of every problem).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from taskspec.solver import TaskError, analyze, load_task
from taskspec.solver.inspect import compile_task

EXIT_OK, EXIT_BAD_INPUT = 0, 2

HELP = "rank, redundant and conflicting rows per priority level, free DOF"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file")
    p.add_argument("--at", type=float, default=None, metavar="T",
                   help="simulate to T seconds first, then analyse (default: the initial configuration)")
    p.add_argument("--json", metavar="OUT", help="also write the analysis as JSON to OUT")
    p.add_argument("--rtol", type=float, default=None,
                   help="rank tolerance, relative to the largest singular value of J_Z (default 1e-6)")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``analyze`` on the ``taskspec`` sub-command parsers."""
    p = subparsers.add_parser("analyze", help=HELP, description=HELP)
    add_arguments(p)
    p.set_defaults(func=cmd_analyze)
    return p


def _bad(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def cmd_analyze(args) -> int:
    from taskspec.cli.main import _print_issues  # late: cli.main registers this module

    if args.at is not None and not (args.at >= 0.0 and args.at < float("inf")):
        return _bad(f"--at must be a time in [0, the task's duration] (got {args.at})")
    kw = {} if args.rtol is None else {"rtol": args.rtol}
    if args.rtol is not None and not (0.0 < args.rtol < 1.0):
        return _bad(f"--rtol must be in (0, 1) (got {args.rtol})")
    try:
        spec = load_task(args.file)
        task = compile_task(spec)
    except TaskError as e:
        if e.source is None:
            e.source = args.file
        _print_issues(e)
        return EXIT_BAD_INPUT
    duration = spec.control.duration
    if args.at is not None and args.at > duration:
        return _bad(f"--at {args.at:g}: the task runs {duration:g} s (control.duration); give a time in "
                    f"[0, {duration:g}]")
    a = analyze(task, args.at, **kw)
    print(f"{spec.name} at t = {a.t:.3f} s: nv {a.nv}, {len(a.levels)} level{'s' if len(a.levels) != 1 else ''}"
          f"{' (a chart is at a singular point)' if a.chart_singular else ''}")
    for line, meaning in zip(a.lines(), a.meanings()):
        print(line)
        if meaning:
            print(f"    {meaning}")
    if args.json:
        out = Path(args.json)
        try:
            if out.parent != Path(""):
                out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(a.to_dict(), indent=2) + "\n")
        except OSError as e:
            return _bad(f"cannot write {out}: {e}")
        print(f"written {out}")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """``analyze`` on its own: ``python -m taskspec.cli.analyze FILE [--at T] [--json OUT]``."""
    p = argparse.ArgumentParser(prog="taskspec analyze", description=HELP)
    add_arguments(p)
    args = p.parse_args(sys.argv[1:] if argv is None else list(argv))
    return cmd_analyze(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
