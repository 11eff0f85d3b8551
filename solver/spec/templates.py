"""Task templates: a task file with parameters (the paper's "library of common
tasks, with parameterized specification").

A template is a task file (``format: 1``) with one more top-level key,
``parameters``, and expressions in place of numbers::

    {
      "format": 1,
      "name": "press",
      "description": "Press with {=force:g} N on the plate.",
      "parameters": [
        {"name": "force", "type": "number", "unit": "N", "default": 10, "min": 1, "max": 30,
         "description": "the normal force"},
        {"name": "tilt", "type": "number", "unit": "deg", "default": 0, "min": -20, "max": 20},
        {"name": "path", "type": "choice", "options": ["line", "circle"], "default": "line"}
      ],
      ...
      "objects": [{"name": "plate", "pose": {"xyz": [0.4, 0, 0.3], "rpy": ["=radians(tilt)", 0, 0]}}],
      "constraints": [
        {"name": "push", ..., "kind": "force", "target": {"type": "constant", "value": "=force"}},
        {"name": "trace", ..., "target": {"$choose": "path",
                                           "line":   {"type": "sine", "amplitude": [0.05, 0], "period": 4},
                                           "circle": {"type": "sine", "amplitude": 0.05, "period": 4,
                                                      "phase": ["=pi/2", 0]}}}
      ]
    }

**Parameters**: each ``{name, type, unit, default, min, max, options,
description}``; ``type`` is ``number``, ``integer``, ``choice`` (with
``options``, a list of strings) or ``boolean``; ``name`` is an identifier;
``default`` is required; ``min``/``max`` only for numbers and integers.
The unit is what the user types: a ``deg`` parameter is given in degrees
and the template converts it itself (``"=radians(tilt)"``); nothing is
converted behind the user's back.

**Expressions**: a string that begins with ``=`` is an expression, replaced
by its value: ``"=force"``, ``"=-standoff"``, ``"=2*size"``,
``"=radians(90 - seam_angle)"``. They may stand for any value anywhere in
the task (an element of a list too). An expression has numbers, parameter
names, ``+ - * / **``, unary ``-``, parentheses, ``pi`` and the functions
``sin cos tan sqrt radians degrees min max abs``; nothing else (no
attribute access, no other calls, no strings). A bare name of a choice or
boolean parameter gives its value (``"=mode"``); only numbers take part in
arithmetic. An expression never yields ``-0.0``. No string of a plain task
file begins with ``=`` except the relation ``"="`` itself, which has nothing
after it and stays as it is; ``"==x"`` is the literal text ``"=x"``.

**Text**: inside any other string, ``{=expr}`` or ``{=expr:spec}`` is
replaced by the value formatted with the Python format ``spec`` (default
``g``), so descriptions say the numbers of the instance:
``"then {=force:g} N at both contacts"``.

**Structural choices**: an object with the key ``$choose`` is replaced by
one of its other entries, picked by a choice parameter (a key per option)
or a boolean parameter (keys ``true`` and ``false``)::

    "target": {"$choose": "shape", "circle": {...}, "rectangle": {...}, "polyline": {...}}

Every option needs its branch; branches may hold expressions and further
``$choose``. Branches not chosen are still checked (syntax, names).

**Errors** are :class:`TaskError` issues with JSON paths, as for task files:
a bad parameter definition at ``parameters[2].default``, a bad value at
``parameters.<name>`` (``parameters.force: must be <= 30 N (got 50 N)``),
a bad expression where it stands (``constraints[0].target.value: unknown
parameter 'forse' (parameters: force, tilt, path)``), and a value that
makes the instantiated task invalid at its path in that task, with the
template's path if a ``$choose`` makes them differ and the parameters that
went into it: ``constraints[3].target: t1 (20.0) must be > t0 (50.0)
(from ..., path_start = 50 s, duration = 20 s)``.

A plain task file (no ``parameters``) passes through :func:`instantiate`
unchanged, so one loader serves both.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import keyword
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import Issue, TaskError
from .task import TaskSpec
from .reading import parse_task, read_document, read_file

PARAMETER_TYPES = ("number", "integer", "choice", "boolean")
FUNCTIONS: dict[str, tuple[Any, int | None]] = {
    "sin": (math.sin, 1), "cos": (math.cos, 1), "tan": (math.tan, 1), "sqrt": (math.sqrt, 1),
    "radians": (math.radians, 1), "degrees": (math.degrees, 1), "abs": (abs, 1),
    "min": (min, None), "max": (max, None),
}
"""name -> (function, number of arguments; None: two or more)"""
CONSTANTS = {"pi": math.pi}
CHOOSE = "$choose"
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_PLACEHOLDER = re.compile(r"\{=([^{}:]*)(?::([^{}]*))?\}")
_SPEC = re.compile(r"^[<>^]?[+\- ]?\d{0,2}(\.\d{1,2})?[eEfFgGd%]?$")
_MAX_EXPR = 500
_TRUE = {"true", "yes", "on", "1"}
_FALSE = {"false", "no", "off", "0"}


# --------------------------------------------------------------------------- parameters


def _num_text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


@dataclass(frozen=True)
class Parameter:
    """One parameter of a template (see the module docstring)."""

    name: str
    type: str
    default: Any
    unit: str = ""
    min: float | None = None
    max: float | None = None
    options: tuple[str, ...] = ()
    description: str = ""

    def display(self, value: Any) -> str:
        """``15 N``, ``circle``, ``true``: a value as an operator reads it."""
        text = _num_text(value)
        return f"{text} {self.unit}" if self.unit and self.type in ("number", "integer") else text

    def limits(self) -> str:
        """``1 .. 30 N``, ``>= 0 m``, ``circle | rectangle``, ``true | false`` or ``any``."""
        if self.type == "choice":
            return " | ".join(self.options)
        if self.type == "boolean":
            return "true | false"
        unit = f" {self.unit}" if self.unit else ""
        if self.min is not None and self.max is not None:
            return f"{_num_text(self.min)} .. {_num_text(self.max)}{unit}"
        if self.min is not None:
            return f">= {_num_text(self.min)}{unit}"
        if self.max is not None:
            return f"<= {_num_text(self.max)}{unit}"
        return "any"

    def check(self, value: Any) -> Any:
        """The value as this parameter's type (strings are parsed, as typed on a
        command line); raises ValueError with the reason."""
        if self.type == "choice":
            if not isinstance(value, str) or value not in self.options:
                raise ValueError(f"must be one of {', '.join(self.options)} (got {value!r})")
            return value
        if self.type == "boolean":
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.strip().lower() in _TRUE | _FALSE:
                return value.strip().lower() in _TRUE
            raise ValueError(f"must be true or false (got {value!r})")
        # number, integer
        v = value
        if isinstance(v, str):
            try:
                v = float(v.strip())
            except ValueError:
                raise ValueError(f"must be {'an integer' if self.type == 'integer' else 'a number'} "
                                 f"(got {value!r})") from None
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"must be {'an integer' if self.type == 'integer' else 'a number'} (got {value!r})")
        if not math.isfinite(v):
            raise ValueError(f"must be a finite number (got {value!r})")
        if self.type == "integer":
            if v != int(v):
                raise ValueError(f"must be an integer (got {value!r})")
            v = int(v)
        else:
            v = float(v)
        if self.min is not None and v < self.min:
            raise ValueError(f"must be >= {self.display(self.min)} (got {self.display(v)})")
        if self.max is not None and v > self.max:
            raise ValueError(f"must be <= {self.display(self.max)} (got {self.display(v)})")
        return v


_FIELDS = ("name", "type", "unit", "default", "min", "max", "options", "description")


def _parse_parameter(d: Any, path: str, issues: list[Issue]) -> Parameter | None:
    if not isinstance(d, dict):
        issues.append(Issue(path, f"a parameter is an object {{name, type, default, ...}}, got {type(d).__name__}"))
        return None
    n0 = len(issues)
    for k in d:
        if k not in _FIELDS:
            issues.append(Issue(f"{path}.{k}", f"unknown field; a parameter has {', '.join(_FIELDS)}"))
    name, typ = d.get("name"), d.get("type")
    if not isinstance(name, str) or not _NAME.match(name):
        issues.append(Issue(f"{path}.name", f"must be an identifier (letters, digits, _), got {name!r}"))
    elif keyword.iskeyword(name) or name in FUNCTIONS or name in CONSTANTS:
        issues.append(Issue(f"{path}.name", f"'{name}' is reserved (a keyword, function or constant)"))
    if typ not in PARAMETER_TYPES:
        issues.append(Issue(f"{path}.type", f"must be one of {', '.join(PARAMETER_TYPES)} (got {typ!r})"))
    for k in ("unit", "description"):
        if not isinstance(d.get(k, ""), str):
            issues.append(Issue(f"{path}.{k}", f"must be a string (got {d[k]!r})"))
    options: tuple[str, ...] = ()
    if typ == "choice":
        opts = d.get("options")
        if (not isinstance(opts, list) or not opts or not all(isinstance(o, str) and o for o in opts)
                or len(set(opts)) != len(opts)):
            issues.append(Issue(f"{path}.options", f"a choice needs a list of distinct non-empty strings (got {opts!r})"))
        else:
            options = tuple(opts)
    elif "options" in d:
        issues.append(Issue(f"{path}.options", "only a choice parameter has options"))
    lim: dict[str, float | None] = {"min": None, "max": None}
    for k in ("min", "max"):
        if k not in d:
            continue
        v = d[k]
        if typ not in ("number", "integer"):
            issues.append(Issue(f"{path}.{k}", f"only number and integer parameters have {k}"))
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            issues.append(Issue(f"{path}.{k}", f"must be a finite number (got {v!r})"))
        else:
            lim[k] = v
    if lim["min"] is not None and lim["max"] is not None and lim["min"] > lim["max"]:
        issues.append(Issue(f"{path}.max", f"must be >= min ({lim['min']}) (got {lim['max']})"))
    if "default" not in d:
        issues.append(Issue(f"{path}.default", "every parameter needs a default"))
    if len(issues) > n0:
        return None
    p = Parameter(name=name, type=typ, default=None, unit=d.get("unit", ""), min=lim["min"], max=lim["max"],
                  options=options, description=d.get("description", ""))
    raw = d["default"]
    if isinstance(raw, str) and typ in ("number", "integer", "boolean"):
        issues.append(Issue(f"{path}.default", f"must be a {'number' if typ != 'boolean' else 'boolean'}, "
                                               f"not a string (got {raw!r})"))
        return None
    try:
        return dataclasses.replace(p, default=p.check(raw))
    except ValueError as e:
        issues.append(Issue(f"{path}.default", str(e)))
        return None


def _parameters(data: dict, source: str | None) -> list[Parameter]:
    raw = data.get("parameters")
    if not isinstance(raw, list):
        raise TaskError([Issue("parameters", f"a list of parameters, got {type(raw).__name__}")], source=source)
    issues: list[Issue] = []
    out: list[Parameter] = []
    seen: dict[str, int] = {}
    for i, d in enumerate(raw):
        p = _parse_parameter(d, f"parameters[{i}]", issues)
        if p is None:
            continue
        if p.name in seen:
            issues.append(Issue(f"parameters[{i}].name", f"duplicate name '{p.name}' (also parameters[{seen[p.name]}])"))
            continue
        seen[p.name] = i
        out.append(p)
    if issues:
        raise TaskError(issues, source=source)
    return out


def is_template(data: Any) -> bool:
    """True if ``data`` (a task document) has top-level ``parameters``."""
    return isinstance(data, dict) and "parameters" in data


def template_parameters(data: dict) -> list[Parameter]:
    """The parameters of a template, in file order ([] for a plain task).
    Raises :class:`TaskError` (paths ``parameters[i].<field>``) if they are malformed."""
    return _parameters(data, None) if is_template(data) else []


def check_values(parameters: list[Parameter] | dict, values: dict[str, Any] | None = None, *,
                 source: str | None = None) -> dict[str, Any]:
    """Every parameter's value: ``values`` (typed, or strings as from ``-p``)
    checked against type, min, max and options, and defaults for the rest.
    Raises :class:`TaskError` with issues at ``parameters.<name>``."""
    params = template_parameters(parameters) if isinstance(parameters, dict) else list(parameters)
    by_name = {p.name: p for p in params}
    issues: list[Issue] = []
    out = {p.name: p.default for p in params}
    for name, raw in (values or {}).items():
        p = by_name.get(name)
        if p is None:
            known = ", ".join(by_name) if by_name else "none"
            issues.append(Issue(f"parameters.{name}", f"unknown parameter (parameters: {known})"))
            continue
        try:
            out[name] = p.check(raw)
        except ValueError as e:
            issues.append(Issue(f"parameters.{name}", str(e)))
    if issues:
        raise TaskError(issues, source=source)
    return out


# --------------------------------------------------------------------------- expressions


class ExpressionError(ValueError):
    """A bad expression: the message is the reason (no path)."""


_NOT_ALLOWED = {
    "Attribute": "attribute access ('.')", "Subscript": "indexing ('[]')", "Compare": "comparisons",
    "BoolOp": "'and' / 'or'", "IfExp": "'if' / 'else'", "Lambda": "lambda", "List": "lists", "Tuple": "tuples",
    "Dict": "dicts", "Set": "sets", "JoinedStr": "f-strings", "NamedExpr": "':='", "Starred": "'*'",
    "ListComp": "comprehensions", "GeneratorExp": "comprehensions", "DictComp": "comprehensions",
    "SetComp": "comprehensions", "Await": "await", "Yield": "yield", "YieldFrom": "yield", "Slice": "slices",
}
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_ALLOWED = ("numbers, parameter names, + - * / **, parentheses, pi and "
            + " ".join(f"{f}()" for f in FUNCTIONS))


@functools.lru_cache(maxsize=2048)
def compile_expression(text: str) -> tuple[ast.Expression, frozenset[str]]:
    """Parse and check an expression (without its leading '='): the tree and
    the parameter names it uses. Raises :class:`ExpressionError`."""
    if len(text) > _MAX_EXPR:
        raise ExpressionError(f"expression longer than {_MAX_EXPR} characters")
    if not text.strip():
        raise ExpressionError("empty expression")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ExpressionError(f"invalid syntax in '{text.strip()}'" + (f" ({e.msg})" if e.msg else "")) from None
    names: set[str] = set()

    def check(node: ast.AST) -> None:
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                what = "strings" if isinstance(node.value, str) else repr(node.value)
                raise ExpressionError(f"{what} not allowed in an expression (only {_ALLOWED})")
        elif isinstance(node, ast.Name):
            if node.id in FUNCTIONS:
                raise ExpressionError(f"'{node.id}' is a function: call it, {node.id}(...)")
            if node.id not in CONSTANTS:
                names.add(node.id)
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, (ast.USub, ast.UAdd)):
                raise ExpressionError(f"operator '{ast.unparse(node).split()[0]}' is not allowed (only {_ALLOWED})")
            check(node.operand)
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _BINOPS:
                raise ExpressionError(f"operator in '{ast.unparse(node)}' is not allowed (only {_ALLOWED})")
            check(node.left)
            check(node.right)
        elif isinstance(node, ast.Call):
            f = node.func
            if not isinstance(f, ast.Name) or f.id not in FUNCTIONS:
                what = ast.unparse(f)
                raise ExpressionError(f"'{what}' cannot be called; the functions are {', '.join(FUNCTIONS)}")
            if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
                raise ExpressionError(f"{f.id}() takes plain arguments")
            n = FUNCTIONS[f.id][1]
            if (n is None and len(node.args) < 2) or (n is not None and len(node.args) != n):
                raise ExpressionError(f"{f.id}() takes {'two or more arguments' if n is None else f'{n} argument'}"
                                      f" (got {len(node.args)}: {ast.unparse(node)})")
            for a in node.args:
                check(a)
        else:
            what = _NOT_ALLOWED.get(type(node).__name__, type(node).__name__)
            raise ExpressionError(f"{what} not allowed in an expression (only {_ALLOWED})")

    check(tree.body)
    return tree, frozenset(names)


def _number(v: Any, node: ast.AST) -> int | float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ExpressionError(f"'{ast.unparse(node)}' is {_num_text(v)!r}, not a number; "
                              "only numbers take part in arithmetic")
    return v


def _finite(v: Any, node: ast.AST) -> Any:
    if isinstance(v, complex):
        raise ExpressionError(f"'{ast.unparse(node)}' is not a real number")
    if isinstance(v, float) and not math.isfinite(v):
        raise ExpressionError(f"'{ast.unparse(node)}' is not finite")
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 1e300:
        raise ExpressionError(f"'{ast.unparse(node)}' is too large")
    return v


def _eval(node: ast.AST, env: dict[str, Any]) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        return CONSTANTS[node.id] if node.id in CONSTANTS else env[node.id]
    if isinstance(node, ast.UnaryOp):
        v = _number(_eval(node.operand, env), node.operand)
        return -v if isinstance(node.op, ast.USub) else +v
    if isinstance(node, ast.BinOp):
        a = _number(_eval(node.left, env), node.left)
        b = _number(_eval(node.right, env), node.right)
        op = type(node.op)
        try:
            if op is ast.Add:
                r = a + b
            elif op is ast.Sub:
                r = a - b
            elif op is ast.Mult:
                r = a * b
            elif op is ast.Div:
                r = a / b
            elif isinstance(a, int) and isinstance(b, int) and 0 <= b <= 64:
                r = a**b  # exact integer powers, bounded
            else:
                r = float(a) ** b
        except ZeroDivisionError:
            raise ExpressionError(f"division by zero in '{ast.unparse(node)}'") from None
        except OverflowError:
            raise ExpressionError(f"'{ast.unparse(node)}' is too large") from None
        return _finite(r, node)
    if isinstance(node, ast.Call):
        fn = node.func.id  # type: ignore[attr-defined]
        args = [_number(_eval(a, env), a) for a in node.args]
        try:
            r = FUNCTIONS[fn][0](*args)
        except (ValueError, OverflowError):
            raise ExpressionError(f"'{ast.unparse(node)}' is outside the domain of {fn}()") from None
        return _finite(r, node)
    raise ExpressionError(f"cannot evaluate '{ast.unparse(node)}'")  # pragma: no cover - compile_expression refused it


def evaluate(text: str, env: dict[str, Any]) -> Any:
    """Evaluate an expression (without its leading '=') with parameter values
    ``env``. Raises :class:`ExpressionError` (unknown names included)."""
    tree, names = compile_expression(text)
    unknown = sorted(names - env.keys())
    if unknown:
        raise ExpressionError(_unknown(unknown[0], list(env)))
    v = _eval(tree.body, env)
    return 0.0 if isinstance(v, float) and v == 0 else v  # never -0.0


def _unknown(name: str, known: list[str]) -> str:
    return f"unknown parameter '{name}' ({'parameters: ' + ', '.join(known) if known else 'the template has no parameters'})"


# --------------------------------------------------------------------------- substitution


def _key(path: str, k: Any) -> str:
    return f"{path}.{k}" if path else str(k)


def _under(path: str, prefix: str) -> bool:
    return path == prefix or (prefix == "" and path != "") or path.startswith((prefix + ".", prefix + "["))


@dataclass
class _Substitution:
    params: dict[str, Parameter]
    env: dict[str, Any]
    issues: list[Issue] = field(default_factory=list)
    used: set[str] = field(default_factory=set)
    deps: list[tuple[str, frozenset[str]]] = field(default_factory=list)
    """(instantiated path, parameters used there)"""
    maps: list[tuple[str, str]] = field(default_factory=list)
    """(instantiated path, template path) of every chosen branch"""

    def walk(self, node: Any, ipath: str, tpath: str, live: bool = True) -> Any:
        if isinstance(node, dict):
            if CHOOSE in node:
                return self.choose(node, ipath, tpath, live)
            out = {}
            for k, v in node.items():
                if isinstance(k, str) and k.startswith("$"):
                    self.issues.append(Issue(_key(tpath, k), f"unknown directive '{k}' (the only one is '{CHOOSE}')"))
                    continue
                out[k] = self.walk(v, _key(ipath, k), _key(tpath, k), live)
            return out
        if isinstance(node, list):
            return [self.walk(v, f"{ipath}[{i}]", f"{tpath}[{i}]", live) for i, v in enumerate(node)]
        if isinstance(node, str):
            return self.string(node, ipath, tpath, live)
        return node

    def _names(self, text: str, tpath: str) -> frozenset[str] | None:
        try:
            _, names = compile_expression(text)
        except ExpressionError as e:
            self.issues.append(Issue(tpath, str(e)))
            return None
        self.used |= names
        unknown = sorted(names - self.params.keys())
        if unknown:
            self.issues.append(Issue(tpath, _unknown(unknown[0], list(self.params))))
            return None
        return names

    def _value(self, text: str, ipath: str, tpath: str, live: bool) -> tuple[bool, Any]:
        names = self._names(text, tpath)
        if names is None or not live:
            return False, None
        self.deps.append((ipath, names))
        try:
            return True, evaluate(text, self.env)
        except ExpressionError as e:
            self.issues.append(Issue(tpath, str(e)))
            return False, None

    def string(self, s: str, ipath: str, tpath: str, live: bool) -> Any:
        if s == "=":
            return s  # the relation '='
        if s.startswith("=="):
            return s[1:]
        if s.startswith("="):
            ok, v = self._value(s[1:], ipath, tpath, live)
            return v if ok else s
        if "{=" not in s:
            return s

        def sub(m: re.Match) -> str:
            ok, v = self._value(m.group(1), ipath, tpath, live)
            if not ok:
                return m.group(0)
            spec = m.group(2)
            if spec is None:
                spec = "" if isinstance(v, str) else "g"
            if isinstance(v, bool):
                return "true" if v else "false"
            if not _SPEC.match(spec):
                self.issues.append(Issue(tpath, f"bad format '{spec}' in '{m.group(0)}' (e.g. g, .2f, .0f)"))
                return m.group(0)
            try:
                return format(v, spec)
            except ValueError as e:
                self.issues.append(Issue(tpath, f"cannot format '{m.group(0)}': {e}"))
                return m.group(0)

        return _PLACEHOLDER.sub(sub, s)

    def choose(self, node: dict, ipath: str, tpath: str, live: bool) -> Any:
        name = node[CHOOSE]
        here = _key(tpath, CHOOSE)
        branches = {k: v for k, v in node.items() if k != CHOOSE}
        p = self.params.get(name) if isinstance(name, str) else None
        if isinstance(name, str):
            self.used.add(name)
        if p is None:
            self.issues.append(Issue(here, _unknown(name, list(self.params)) if isinstance(name, str)
                                     else f"names a choice or boolean parameter (got {name!r})"))
            keys: tuple[str, ...] = tuple(branches)
        elif p.type == "choice":
            keys = p.options
        elif p.type == "boolean":
            keys = ("true", "false")
        else:
            self.issues.append(Issue(here, f"'{name}' is a {p.type} parameter; {CHOOSE} takes a choice or a boolean"))
            p, keys = None, tuple(branches)
        if p is not None:
            missing = [k for k in keys if k not in branches]
            if missing:
                self.issues.append(Issue(tpath, f"no branch for {', '.join(repr(k) for k in missing)} of '{name}'"))
            for k in branches:
                if k not in keys:
                    self.issues.append(Issue(_key(tpath, k), f"'{k}' is not an option of '{name}' "
                                                             f"(options: {', '.join(keys)})"))
        chosen = None
        if p is not None and live:
            v = self.env[name]
            chosen = ("true" if v else "false") if p.type == "boolean" else v
        result = None
        for k, v in branches.items():
            if k == chosen:
                self.maps.append((ipath, _key(tpath, k)))
                result = self.walk(v, ipath, _key(tpath, k), True)
            else:
                self.walk(v, ipath, _key(tpath, k), False)  # checked, not used
        return result

    def explain(self, issue: Issue) -> Issue:
        """An issue of the instantiated task, with the template's path (if a
        $choose makes it differ) and the parameters that went into it."""
        p = issue.path
        best = max((m for m in self.maps if _under(p, m[0])), key=lambda m: len(m[0]), default=None)
        msg = issue.message
        if best is not None:
            msg += f" (template: {best[1] + p[len(best[0]):]})"
        if p:
            names = set()
            for ip, ns in self.deps:
                if _under(ip, p) or _under(p, ip):
                    names |= ns
            if names:
                msg += " (from " + ", ".join(f"{n} = {self.params[n].display(self.env[n])}"
                                             for n in self.params if n in names) + ")"
        return Issue(p, msg)


# --------------------------------------------------------------------------- API


def _document(data: Any, source: str | None) -> dict:
    """The document of a template's bytes, text or dict, through every guard a task file gets
    (size is :func:`load_template`'s; UTF-8, nesting, integer length, NaN, keys given twice)."""
    if not isinstance(data, (dict, str, bytes)):
        raise TaskError([Issue("", f"a task is a JSON object, got {type(data).__name__}")], source=source)
    return read_document(data, source=source)


def _substitute(data: dict, values: dict[str, Any] | None, source: str | None):
    params = _parameters(data, source)
    env = check_values(params, values, source=source)
    sub = _Substitution({p.name: p for p in params}, env)
    body = {k: v for k, v in data.items() if k != "parameters"}
    out = sub.walk(body, "", "")
    for i, p in enumerate(params):
        if p.name not in sub.used:
            sub.issues.append(Issue(f"parameters[{i}].name", f"'{p.name}' is not used anywhere in the template"))
    if sub.issues:
        raise TaskError(sub.issues, source=source)
    return out, sub


def instantiate(data: dict | str | bytes, values: dict[str, Any] | None = None, *, source: str | None = None,
                folder: str | os.PathLike | None = None, max_ticks: int | None = None) -> TaskSpec:
    """The task a template describes with these parameter values (defaults for
    the rest), validated like a task file (``folder``: where its relative
    URDF and mesh paths are looked up first, the template file's;
    ``max_ticks`` as for :func:`parse_task`). A plain task (no
    ``parameters``) passes through unchanged and takes no values. Raises
    :class:`TaskError`."""
    data = _document(data, source)
    if not is_template(data):
        if values:
            raise TaskError([Issue(f"parameters.{n}", "unknown parameter (this task has no parameters)")
                             for n in values], source=source)
        return parse_task(data, source=source, folder=folder, max_ticks=max_ticks)
    out, sub = _substitute(data, values, source)
    try:
        return parse_task(out, source=source, folder=folder, max_ticks=max_ticks)
    except TaskError as e:
        raise TaskError([sub.explain(i) for i in e.issues], source=e.source) from None


def template_description(data: dict, values: dict[str, Any] | None = None) -> str:
    """The task description with the values filled in (defaults for the rest)."""
    if not is_template(data):
        d = data.get("description", "")
        return d if isinstance(d, str) else ""
    out, _ = _substitute(data, values, None)
    d = out.get("description", "")
    return d if isinstance(d, str) else ""


def load_template(path: str | os.PathLike) -> dict:
    """Read a template (or plain task) file: the JSON document, its parameters
    checked. Raises :class:`TaskError` with the file as source."""
    path = Path(path)
    data = _document(read_file(path), str(path))
    if is_template(data):
        _parameters(data, str(path))
    return data


def instantiate_file(path: str | os.PathLike, values: dict[str, Any] | None = None) -> TaskSpec:
    """:func:`instantiate` of a file; for a plain task file the same as ``load_task``."""
    path = Path(path)
    return instantiate(load_template(path), values, source=str(path), folder=path.parent)
