"""``taskspec``: run | sweep | gui | validate | schema | analyze | instantiate | frames.

The benchmarks are scripts of their own (``bench/``), not a subcommand.

Exit codes: 0 done (``run``: success, see below); 2 bad input (the reason is
printed, with JSON paths or the argument), or a run stopped by a non-finite
value; 3 a run that ended in an error phase (the phase and its message are
printed); 130 / 143 / 129 a run interrupted by SIGINT / SIGTERM / SIGHUP
(``run`` still writes the log of what it did); 1 an internal error (a bug:
one line is printed; ``TASKSPEC_DEBUG=1`` shows the traceback).
``taskspec run`` prints its outcome line (``ok: ...``, ``failure: ...``,
``error: ...``, ``interrupted: ...``) in every case, the same as
``summary.json``'s ``outcome_line``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path

from taskspec.solver import TaskError, TaskSpec, TaskspecError, instantiate, load_task, simulate, validate
from taskspec.solver.inspect import (SignalGuard, check_run_length, compile_task, describe_robot, kinds, make_plant,
                                     set_aside, write_outputs)

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def _print_issues(err: TaskError) -> None:
    where = f"{err.source}: " if err.source else ""
    print(f"error: {where}invalid task ({len(err.issues)} problem{'s' if len(err.issues) != 1 else ''})",
          file=sys.stderr)
    for issue in err.issues:
        print(f"  {issue}", file=sys.stderr)


def _load(path: str, params: list[str] | None, **kw):
    """A task file, or a template instantiated with ``-p name=value`` (its defaults otherwise)."""
    from .templates import parse_param_args  # late: cli.templates imports this module

    values = parse_param_args(params or [])
    if values or _is_template_file(path):
        return instantiate(path, values)
    return load_task(path, **kw)


def _is_template_file(path: str) -> bool:
    try:
        with open(path, "rb") as f:
            head = f.read(1 << 16)
    except OSError:
        return False
    return b'"parameters"' in head


def cmd_validate(args) -> int:
    status = EXIT_OK
    for f in args.files:
        try:
            spec = _load(f, args.params)
            issues = validate(spec, compile=not args.no_compile)
            if issues:
                raise TaskError(issues, source=f)
        except TaskError as e:
            if e.source is None:
                e.source = f
            _print_issues(e)
            status = EXIT_BAD_INPUT
            continue
        print(f"{f}: ok ({len(spec.robots)} robots, {len(spec.features)} features, "
              f"{len(spec.constraints)} constraints)")
    return status


def cmd_schema(args) -> int:
    print(json.dumps(TaskSpec.model_json_schema(), indent=2))
    return EXIT_OK


def _prepare_out(out: Path) -> str | None:
    """Create the output folder and check it can be written; the reason if not."""
    if out.exists() and not out.is_dir():
        return f"'{out}' exists and is not a folder"
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as e:
        return f"cannot write into '{out}': {e.strerror or e}"
    return None


def _run_inputs(args):
    """(spec, task, plant) of ``taskspec run``, or the exit code of bad input (printed)."""
    try:
        spec = _load(args.file, args.params, max_ticks=args.max_ticks)
        task = compile_task(spec)
        issues = check_run_length(task, args.duration, where="--duration" if args.duration is not None
                                  else "control.duration")
        if issues:
            raise TaskError(issues)
        plant = make_plant(task, args.plant)  # built here: a task this plant cannot realise is bad input
    except TaskError as e:
        if e.source is None:
            e.source = args.file
        _print_issues(e)
        return EXIT_BAD_INPUT
    return spec, task, plant


def cmd_run(args) -> int:
    with SignalGuard() as guard:  # SIGINT, SIGTERM, SIGHUP: stop, write what was done, exit 128 + N
        guard.hold()  # until the first tick (simulate lets go): a signal meanwhile stops the run at tick 0
        code = _run(args, guard)
    return code


def _run(args, guard) -> int:
    inputs = _run_inputs(args)
    if isinstance(inputs, int):
        return 128 + guard.first if guard.first is not None else inputs
    spec, task, plant = inputs
    out = Path(args.out) if args.out else Path("out") / Path(args.file).stem
    problem = _prepare_out(out)
    if problem:
        print(f"error: --out: {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        aside = set_aside(out, task=task)  # the previous run's outputs out of the way before this one runs
    except OSError as e:
        print(f"error: --out: cannot move the previous outputs in '{out}' aside: {e.strerror or e}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    progress = {"auto": None, "bar": True, "lines": "lines", "none": False}[args.progress]
    log = simulate(task, duration=args.duration, progress=False if args.quiet else progress, plant=plant,
                   guard=guard)
    try:
        summary = write_outputs(log, out, plots=not args.no_plots and log.outcome == "ok", guard=guard,
                                aside=aside)
    except OSError as e:
        print(f"error: --out: {e.strerror or e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    _print_run(spec, log, summary, out)
    return int(summary["exit_code"])


def _path_line(path: dict) -> str:
    """Which code ran the tick, from summary.json's solver.path: 'compiled kinematics, hierarchy, laws and
    QP levels, the rest in Python' or 'Python (why)'."""
    kin, plans = path.get("kinematics", {}), list(path.get("hierarchy", {}).values())
    native = [kin.get("path") == "native"] + [p.get("path") == "native" for p in plans]
    why = list(dict.fromkeys([kin.get("why_python", "")] + [p.get("why_python", "") for p in plans]))
    why = [w for w in why if w]
    if not any(native):
        return f"Python ({'; '.join(why)})" if why else "Python"
    parts = []
    if native[0]:
        extra = kin.get("python_charts") or []
        parts.append("kinematics" + (f" (charts {', '.join(extra)} in Python)" if extra else ""))
    n = sum(native[1:])
    if n:
        parts.append("hierarchy" if n == len(plans) else f"hierarchy of {n} of {len(plans)} phases")
    laws = sum(p.get("laws") == "native" for p in plans)
    if laws:
        parts.append("laws" if laws == len(plans) else f"laws of {laws} of {len(plans)} phases")
        why += [w for w in dict.fromkeys(p.get("why_laws_python", "") for p in plans) if w and w not in why]
    qps = sum(p.get("qp") == "native" for p in plans)
    if qps:
        parts.append("QP levels" if qps == len(plans) else f"QP levels of {qps} of {len(plans)} phases")
    why += [w for w in dict.fromkeys(p.get("why_qp_python", "") for p in plans if p.get("path") == "native")
            if w and w not in why]
    listed = parts[0] if len(parts) == 1 else f"{', '.join(parts[:-1])} and {parts[-1]}"
    line = f"compiled {listed}, the rest in Python"
    return line + (f" (Python where: {'; '.join(why)})" if why else "")


def _print_run(spec, log, summary: dict, out: Path) -> None:
    """The console's account of a run: the figures, the constraint table, where the outputs are, and the
    outcome line (on stdout for 'ok', else on stderr)."""
    s = summary["solver"]
    if summary["ticks"]:
        print(f"{spec.name} on the {log.plant} plant: {summary['duration_s']:.3f} s simulated in "
              f"{summary['wall_s']:.2f} s ({summary['realtime_factor']:.1f}x real time); tick median "
              f"{s['tick_us_median']:.0f} us, p99 {s['tick_us_p99']:.0f} us; non-optimal ticks: "
              f"{s['non_optimal_ticks']}")
    if s.get("path"):
        print(f"  tick: {_path_line(s['path'])}")
    for name, c in summary["constraints"].items():
        print(f"  {name:24s} {_constraint_line(c)}")
    files = ", ".join(summary["files"] + ["summary.json"])
    partial = "" if summary.get("complete") else f" (partial: not written {', '.join(summary.get('not_written', []))})"
    print(f"outputs in {out}/: {files}{partial}")
    ok = summary["outcome"] == "ok"
    print(summary["outcome_line"], file=sys.stdout if ok else sys.stderr)
    if not ok and summary["ticks"]:
        print(f"  the log of the {summary['ticks']} ticks done ({summary['duration_s']:.6g} s) is in {out}/",
              file=sys.stderr)


def _constraint_line(c: dict) -> str:
    if c.get("status", "ok") != "ok":
        return f"{c['status']}: {c.get('why', '')}"
    if c["final_abs_error"] is None:
        return "no ticks"
    unit = "N" if c["kind"] == "force" else ""

    def fmt(values):
        return ", ".join("no reading" if v is None else f"{v:.3g}" for v in values)

    at = f" (at t = {c['final_t']:.6g} s)" if "final_t" in c else ""
    line = f"final |err| [{fmt(c['final_abs_error'])}]{unit}{at}  max [{fmt(c['max_abs_error'])}]{unit}"
    if "reading_ticks" in c:
        line += f"  ({c['reading_ticks']} ticks with a reading of '{c['measured_by']}')"
    return line


def cmd_frames(args) -> int:
    try:
        d = describe_robot(args.robot, base=args.base)
    except TaskError as e:
        e.source = e.source or args.robot
        _print_issues(e)
        return EXIT_BAD_INPUT
    if args.json:
        print(json.dumps(d, indent=2))
        return EXIT_OK
    head = f"{d['source']}" + (f": {d['description']}" if d["description"] else "")
    print(f"{head} (nq {d['nq']}, nv {d['nv']}; base {d['base']})")
    if d["end_effector"] or d["reference"]:
        print(f"  end effector {d['end_effector'] or '-'}, reference configuration {d['reference'] or '-'}")

    def num(v, unit=""):
        return "-" if v is None else f"{v:.4g}{unit}"

    print(f"joints ({len(d['joints'])}), as initial_q and locked_joints name them:")
    for j in d["joints"]:
        rng = f"[{num(j['lower'])}, {num(j['upper'])}]" if j["lower"] is not None else "unlimited"
        print(f"  {j['name']:32s} {j['type']:18s} {rng:24s} velocity {num(j['velocity'])}  effort {num(j['effort'])}")
    print(f"frames ({len(d['frames'])}), as features name them ('<robot>/<frame>'):")
    for f in d["frames"]:
        print(f"  {f['name']:40s} {f['type']:12s} moved by {f['joint'] or 'nothing (the base)'}")
    return EXIT_OK


def cmd_gui(args) -> int:
    try:
        from taskspec.app import ReplayError, run_gui, run_replay
    except ImportError as e:  # pragma: no cover - the app package ships with the project
        print(f"error: the GUI is not available: {e}", file=sys.stderr)
        return 1
    if args.replay:
        if args.file or len(args.replay) > 2:
            print("error: --replay takes one or two run folders and no task file", file=sys.stderr)
            return EXIT_BAD_INPUT
        try:
            run_replay(args.replay, host=args.host, port=args.port)
        except ReplayError as e:
            print(f"error: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        return EXIT_OK
    try:
        run_gui(args.file, host=args.host, port=args.port, folder=args.folder, operator=args.operator)
    except TaskError as e:
        _print_issues(e)
        return EXIT_BAD_INPUT
    return EXIT_OK


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0 (got {text!r})")
    return v


def _ticks(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 1 <= v <= 1_000_000_000:
        raise argparse.ArgumentTypeError(f"must be between 1 and 1000000000 (got {text!r})")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="taskspec", description="Constraint-based robot task specification")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="simulate a task file headless and write log, summary and plots")
    r.add_argument("file")
    r.add_argument("--out", help="output folder (default out/<file stem>)")
    r.add_argument("--duration", type=_seconds, help="simulated seconds (default: the task's control.duration)")
    r.add_argument("--max-ticks", type=_ticks, help="the longest run allowed, in ticks (default: the task's "
                                                      "control.max_ticks, 10 million unless it says otherwise)")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    r.add_argument("--plant", choices=sorted(kinds("plant")), help="the robot side to run on: kinematic (the task's model "
                   "as the world), mujoco (rigid-body physics); default: the task file's plant, else kinematic")
    r.add_argument("--quiet", action="store_true", help="no progress bar (--progress none)")
    r.add_argument("--progress", choices=["auto", "bar", "lines", "none"], default="auto",
                   help="auto (default): a bar when stderr is a terminal; bar; lines: a plain line on stderr each "
                        "5 %% of the ticks (for logs); none")
    r.set_defaults(func=cmd_run)

    v = sub.add_parser("validate", help="check task files; exit 2 if any is invalid")
    v.add_argument("files", nargs="+")
    v.add_argument("--no-compile", action="store_true", help="schema and references only (no robot loading)")
    v.set_defaults(func=cmd_validate)

    s = sub.add_parser("schema", help="print the task file JSON Schema")
    s.set_defaults(func=cmd_schema)

    g = sub.add_parser("gui", help="serve the authoring GUI in the browser")
    g.add_argument("file", nargs="?", help="task to open (default saved_tasks/seam_following.json)")
    g.add_argument("--host", default="127.0.0.1")
    g.add_argument("--port", type=int, default=8080)
    g.add_argument("--folder", default="saved_tasks", help="where Save writes")
    g.add_argument("--operator", action="store_true",
                   help="the operator's view of FILE (a task, or a template by file or name: its parameter "
                        "form, Start / Stop, the phase in words, the outcome), without the editor")
    g.add_argument("--replay", action="append", metavar="OUT_DIR",
                   help="show a finished run (taskspec run's --out folder) instead of a live simulation; "
                        "given twice, the second is drawn as a ghost and compared; a sweep's --out folder: its "
                        "table of runs, any of them replayed")
    g.set_defaults(func=cmd_gui)

    f = sub.add_parser("frames", help="list a robot's joints (with their limits) and frames",
                       description="List the joints (type, position, velocity and effort limits) and the frames "
                                   "of a robot, as task files name them.")
    f.add_argument("robot", help="a catalogue name (panda, ur5, talos...), example-robot-data:<name>, or a URDF path")
    f.add_argument("--base", choices=["fixed", "free-flyer", "planar"], default="fixed",
                   help="the base to load it with (default fixed)")
    f.add_argument("--json", action="store_true", help="print the list as JSON")
    f.set_defaults(func=cmd_frames)

    from .analyze import add_parser as add_analyze
    from .sweep import add_parser as add_sweep
    from .templates import add_param_option, add_parser as add_instantiate

    add_param_option(r)
    add_param_option(v)
    add_analyze(sub)
    add_instantiate(sub)
    add_sweep(sub)

    return p


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit code (argparse's usage errors
    included: they are 2, never a SystemExit)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # --help (0) or a usage error (2), already printed by argparse
        return e.code if isinstance(e.code, int) else EXIT_BAD_INPUT
    try:
        return args.func(args)
    except BrokenPipeError:  # `taskspec run ... | head`: the reader left, which is fine
        sys.stdout = open(os.devnull, "w")
        return EXIT_OK
    except TaskError as e:
        _print_issues(e)
        return EXIT_BAD_INPUT
    except TaskspecError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as e:
        print("interrupted", file=sys.stderr)
        return 128 + getattr(e, "signum", EXIT_INTERRUPTED - 128)
    except Exception as e:  # a bug: one clear line, the traceback on request
        if os.environ.get("TASKSPEC_DEBUG"):
            raise
        print(f"error: internal error (a bug in taskspec; TASKSPEC_DEBUG=1 shows where): {type(e).__name__}: "
              f"{str(e)[:300]}", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
