"""``taskspec instantiate``: a plain task file from a template.

    taskspec instantiate TEMPLATE [-p NAME=VALUE ...] [-o FILE]   # FILE atomic; stdout without -o
    taskspec instantiate TEMPLATE --list                          # the parameters, as an operator sees them

:func:`parse_param_args` and :func:`add_param_option` are for every
subcommand that takes ``-p`` (``run``, ``validate``). Exit codes as
``taskspec``: 0 done, 2 bad input (every problem printed with its path).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from typing import Any

from taskspec.solver import (Issue, TaskError, TaskspecError, dumps, instantiate, load_template, save_task,
                             template_parameters)
from taskspec.solver.inspect import MAX_FILE_BYTES, check_values, is_template, template_description

EXIT_OK, EXIT_BAD_INPUT = 0, 2


def parse_param_args(items: list[str] | None) -> dict[str, str]:
    """``["force=15", "shape=circle"]`` -> ``{"force": "15", "shape": "circle"}``.
    The values stay text; the template types and checks them. Raises
    :class:`TaskError` with issues at ``-p <item>``."""
    out: dict[str, str] = {}
    issues: list[Issue] = []
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            issues.append(Issue(f"-p {item}", "expected -p NAME=VALUE, e.g. -p force=15"))
        elif name in out:
            issues.append(Issue(f"-p {item}", f"'{name}' is given twice (also -p {name}={out[name]})"))
        else:
            out[name] = value.strip()
    if issues:
        raise TaskError(issues)
    return out


def add_param_option(parser: argparse.ArgumentParser) -> None:
    """``-p/--param NAME=VALUE`` (repeatable) into ``args.params``."""
    parser.add_argument("-p", "--param", dest="params", action="append", default=[], metavar="NAME=VALUE",
                        help="a template parameter (repeatable); see `taskspec instantiate TEMPLATE --list`")


def _print_issues(err: TaskError) -> None:
    from .main import _print_issues as core_print  # late: cli.main imports this module

    core_print(err)


def _table(rows: list[list[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]


def format_parameter_list(data: dict, source: str | None = None) -> str:
    """What ``--list`` prints: the task's description with the defaults, and
    every parameter with its type, default, limits and description."""

    params = template_parameters(data)
    name = data.get("name", "task")
    lines = [f"{name}" + (f" ({source})" if source else "")]
    desc = template_description(data)
    if desc:
        lines += textwrap.wrap(desc, 96, initial_indent="  ", subsequent_indent="  ")
    if not is_template(data):
        lines += ["", "a plain task: it has no parameters"]
        return "\n".join(lines)
    if not params:
        lines += ["", "no parameters"]
        return "\n".join(lines)
    lines += ["", "parameters (set with -p NAME=VALUE):"]
    rows = [["NAME", "TYPE", "DEFAULT", "ALLOWED"]]
    rows += [[p.name, p.type, p.display(p.default), p.limits()] for p in params]
    table = _table(rows)
    lines.append(table[0])
    for p, row in zip(params, table[1:]):
        lines.append(row)
        if p.description:
            lines += textwrap.wrap(p.description, 96, initial_indent="      ", subsequent_indent="      ")
    return "\n".join(lines)


def format_values(data: dict, given: dict[str, Any]) -> str:
    """The parameters used, one a line: ``force = 15 N  (-p)`` or ``(default)``."""

    params = template_parameters(data)
    if not params:
        return "  (no parameters)"
    values = check_values(params, given)
    w = max(len(p.name) for p in params)
    shown = [p.display(values[p.name]) for p in params]
    wv = max(len(s) for s in shown)
    return "\n".join(f"  {p.name:<{w}} = {s:<{wv}}  {'(-p)' if p.name in given else '(default)'}"
                     for p, s in zip(params, shown))


def cmd_instantiate(args) -> int:

    try:
        data = load_template(args.template)
        if args.list:
            if args.params or args.output:
                print("error: --list takes no -p and no -o", file=sys.stderr)
                return EXIT_BAD_INPUT
            print(format_parameter_list(data, args.template))
            return EXIT_OK
        given = parse_param_args(args.params)
        spec = instantiate(data, given, source=args.template)
    except TaskError as e:
        if e.source is None:
            e.source = args.template
        _print_issues(e)
        return EXIT_BAD_INPUT
    used = format_values(data, given)
    text = dumps(spec)
    size = len(text.encode("utf-8"))
    if size > MAX_FILE_BYTES:  # a file the loader would refuse is never written
        print(f"error: {args.template}: the task it makes is {size / 2**20:.1f} MiB, more than the "
              f"{MAX_FILE_BYTES // 2**20} MiB a task file may have (the loader would refuse it); nothing written",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.output:
        try:
            out = save_task(spec, args.output)
        except TaskspecError as e:
            print(f"error: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        print(f"wrote {out} ({spec.name}: {len(spec.robots)} robots, {len(spec.features)} features, "
              f"{len(spec.constraints)} constraints) with")
        print(used)
    else:
        sys.stdout.write(text)
        print(f"{spec.name} from {args.template} with", file=sys.stderr)
        print(used, file=sys.stderr)
    return EXIT_OK


def _arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("template", help="a template file (saved_tasks/templates/*.json) or a plain task file")
    add_param_option(p)
    p.add_argument("-o", "--output", metavar="FILE", help="write the task here (atomically); default: stdout")
    p.add_argument("--list", action="store_true",
                   help="print the template's parameters (units, defaults, limits, descriptions) and exit")
    p.set_defaults(func=cmd_instantiate)
    return p


def add_parser(sub) -> argparse.ArgumentParser:
    """Add ``instantiate`` to the subcommands of ``taskspec`` (an
    ``add_subparsers()`` object)."""
    return _arguments(sub.add_parser(
        "instantiate", help="write a plain task file from a template and parameter values (-p NAME=VALUE)",
        description="Write a plain task file from a template: -p NAME=VALUE for each parameter not at its "
                    "default; --list shows them."))


def main(argv: list[str] | None = None) -> int:
    """``taskspec instantiate`` on its own."""
    p = _arguments(argparse.ArgumentParser(prog="taskspec instantiate",
                                           description="Write a plain task file from a template."))
    args = p.parse_args(sys.argv[1:] if argv is None else list(argv))
    try:
        return args.func(args)
    except BrokenPipeError:  # pragma: no cover - `... | head`
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
