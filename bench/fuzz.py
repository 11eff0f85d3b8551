"""Fuzz the task-file front door: mutated shipped tasks through ``taskspec
validate`` and short ``taskspec run``s.

A seeded mutator (:class:`Mutator`) starts from every file of the shipped
library (``saved_tasks/MANIFEST``) and every shipped template
(``saved_tasks/templates/``) and applies one to three mutations: delete
a key, change a value's type, extreme numbers (0, -1, 1e300, 1e-300, 5e-324,
huge integers, "nan" as a string, NaN literals), long and hostile strings,
deep nesting, duplicate names, swapped references, bytes that are not UTF-8,
truncated text; for templates also their parameters (defaults out of range,
min above max, reserved names, choices without options), hostile expressions
and format specs, ``$choose`` without its branches, and the ``parameters``
key moved past 64 KiB. Each case goes through ``taskspec validate`` in-process
(``taskspec.cli.main``, stderr captured) and, when valid, through a short
``taskspec run`` (``--duration 0.01 --no-plots`` into a temporary folder).

Outcomes:

- ``valid+ran``: validate exited 0 and the run exited 0 with a finite log;
- ``refused``: exit 2 (validate or run) with a JSON path, an argument or a
  position in the file in the message;
- ``refused-no-path``: exit 2 without saying where (a failure);
- ``crash``: an exception escaped, a traceback was printed, or an exit code
  other than 0 and 2 (a failure);
- ``nan``: a run exited 0 with a non-finite number in its log (a failure);
- ``warning``: a numpy/Python warning was emitted (overflow, invalid value)
  although the outcome was otherwise fine (a failure: the value was absurd
  and should have been refused);
- ``hang``: the case took longer than ``--timeout`` seconds (a failure).

Usage::

    .venv/bin/python bench/fuzz.py --cases 10000 --out results/fuzz [--workers 2] [--seed 0] [--timeout 60]
                                   [--duration S]

Every failing input is written to ``OUT/<outcome>/case-<i>.json`` (the exact
bytes) with ``case-<i>.txt`` (mutations, exit codes, stderr). The counts by
outcome are printed at the end (and written to ``OUT/counts.json``).
The tests run the same mutator on 500 cases (``tests/test_fuzz.py``).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import math
import os
import random
import re
import shutil
import sys
import tempfile
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

FAILURES = ("refused-no-path", "crash", "nan", "warning", "hang")

NAN_BY_DESIGN = ("/y", "/y_true", "/nis", "/nees")
"""log keys that are NaN by design where there is nothing to say: a sensor with no
sample (or no return) this tick, an estimator's NIS/NEES on ticks without an update"""


def _nan_allowed(key: str) -> bool:
    return (key.startswith("S/") or key.startswith("E/")) and key.endswith(NAN_BY_DESIGN)
OUTCOMES = ("valid+ran", "refused", *FAILURES)


# --------------------------------------------------------------------------- the shipped library


def library() -> list[tuple[str, dict]]:
    """(file name, parsed JSON) of every shipped task (saved_tasks/MANIFEST), then of every shipped
    template (``templates/<name>``, saved_tasks/templates/*.json)."""
    from taskspec.solver.spec.assets import SAVED_TASKS
    from taskspec.solver.spec.taskfile import shipped_tasks

    tasks = [(p.name, json.loads(p.read_text(encoding="utf-8"))) for p in shipped_tasks()]
    templates = [(f"templates/{p.name}", json.loads(p.read_text(encoding="utf-8")))
                 for p in sorted((SAVED_TASKS / "templates").glob("*.json"))]
    return tasks + templates


# --------------------------------------------------------------------------- the mutator

_DEEP = "\u0000DEEP\u0000"
"""placeholder string replaced by deep nesting in the text"""

EXTREME_NUMBERS = [0, 0.0, -0.0, -1, 1, -1.0, 1e300, -1e300, 1e-300, -1e-300, 5e-324, 1.7976931348623157e308,
                   1e20, -1e20, 1e6, 1e7, 1e-7, 2**31, 2**63, -2**63 - 1, 10**30, 3.0, 0.5, 1e-5, 2.0]
STRING_NUMBERS = ["nan", "NaN", "inf", "-inf", "Infinity", "1e300", "", "0", "1,5"]
OTHER_TYPES = [None, True, False, "text", [], {}, [1, 2, 3], {"a": 1}, [[0.0]], [None], "0.1"]
HOSTILE_STRINGS = [
    "a" * 100_000, "\u00e9\u00e8\u4e2d\u6587\U0001F600", "\x00", "bad\nname", "../../etc/passwd", "/etc/passwd",
    "assets/../../../etc/passwd.urdf", "/etc/hosts.urdf", "assets/robots/../../../x.urdf", "~/robot.urdf",
    "example-robot-data:", "example-robot-data:nope", "example-robot-data:../../x", "C:\\robot.urdf",
    "assets\\..\\..\\x.urdf", "assets/\x00.urdf", "world", "universe", "panda/universe", "panda/", "/",
    "panda/panda_hand_tcp", "panda/panda_joint1", "-", ".", "..", " ", "x" * 300,
]
TEMPLATE_VALUES = [None, True, "x", "", [], {}, ["a", "a"], [""], -1, 0, 1e300, -1e300, 10**30, 0.5, 3, "5",
                   "circle", 2**63, 1e-300]
HOSTILE_EXPRESSIONS = [
    "=max(NAME)", "=min(NAME)", "=max()", "=min(1)", "=1/0", "=NAME/0", "=10**10**10", "=9**9**9", "=NAME**1e9",
    "=__import__('os').system('true')", "=().__class__", "=NAME.real", "=[NAME]", "=NAME if 1 else 2",
    "=lambda: 1", "=" + "(" * 300 + "1" + ")" * 300, "=" + "-" * 400 + "1", "=" + "1+" * 260 + "1",
    "=sqrt(-1)", "=sqrt(-NAME)", "=radians(1e308)*1e308", "=1e308*10", "=-0.0", "=abs(NAME, 1)",
    "=sin(1e308)", "=tan(pi/2)", "=NAME == 1", "==NAME", "=", "= ", "=\x00", "=NAME\n+1", "=ghost",
    "=2**64", "=(-8)**(1/3)", "=degrees(1e308)", "=max(NAME, 'a')", "=NAME*1e308", "=1_0", "=0x10", "=1j",
]
HOSTILE_PLACEHOLDERS = [
    "{=NAME:>99}", "{=NAME:>999999}", "{=NAME:%}", "{=NAME:,}", "{=NAME:x}", "{=NAME:s}", "{=" + "x" * 600 + "}",
    "{=max(NAME)}", "{=NAME", "{=}", "{={=NAME}}", "{=1/0}", "{=NAME:.99f}", "{=NAME:e}", "{=10**300:g}",
]
NAMED_LISTS = ("robots", "objects", "features", "constraints")
REFERENCE_KEYS = ("f1", "f2", "object", "parent", "mount")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _paths(node, prefix=()):
    """Every (path, value) of a JSON tree, iteratively (root excluded)."""
    out, stack = [], [(prefix, node)]
    while stack:
        p, v = stack.pop()
        if isinstance(v, dict):
            for k, x in v.items():
                out.append(((*p, k), x))
                stack.append(((*p, k), x))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                out.append(((*p, i), x))
                stack.append(((*p, i), x))
    return out


def _get(tree, path):
    for k in path:
        tree = tree[k]
    return tree


def _parent(tree, path):
    return _get(tree, path[:-1]), path[-1]


@dataclass
class Case:
    index: int
    source: str
    """shipped file it was derived from"""
    mutations: list[str] = field(default_factory=list)
    data: bytes = b""
    """the bytes of the file"""
    duration: float = 0.01
    """[s] of the short run when the file is valid (a tenth of the cases run 0.3 s)"""


class Mutator:
    """Seeded: ``Mutator(seed).case(i)`` is a pure function of (seed, i)."""

    def __init__(self, seed: int = 0, lib: list[tuple[str, dict]] | None = None):
        self.seed = seed
        self.lib = lib if lib is not None else library()

    def case(self, i: int) -> Case:
        rng = random.Random(f"{self.seed}:{i}")
        name, base = self.lib[i % len(self.lib)]
        tree = copy.deepcopy(base)
        case = Case(i, name, duration=0.3 if rng.random() < 0.1 else 0.01)
        text_ops = []
        for _ in range(rng.choice((1, 1, 1, 2, 2, 3))):
            op = rng.choices(self.OPS, weights=self.WEIGHTS)[0]
            try:
                desc = op(self, rng, tree, text_ops)
            except (KeyError, IndexError, TypeError, ValueError):
                desc = None
            if desc:
                case.mutations.append(desc)
        text = _finish_text(json.dumps(tree, indent=rng.choice((None, 2)), ensure_ascii=rng.random() < 0.5))
        for t in text_ops:
            text, desc = t(rng, text)
            case.mutations.append(desc)
        case.data = text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text
        return case

    # ------------------------------------------------------------------ tree mutations (return a description)

    def _pick(self, rng, tree, pred=lambda p, v: True):
        cands = [(p, v) for p, v in _paths(tree) if pred(p, v)]
        return rng.choice(cands) if cands else (None, None)

    def op_delete(self, rng, tree, text_ops):
        p, _ = self._pick(rng, tree)
        if p is None:
            return None
        parent, key = _parent(tree, p)
        del parent[key]
        return f"delete {p}"

    def op_type(self, rng, tree, text_ops):
        p, _ = self._pick(rng, tree)
        if p is None:
            return None
        parent, key = _parent(tree, p)
        parent[key] = copy.deepcopy(rng.choice(OTHER_TYPES + STRING_NUMBERS))
        return f"type {p} = {parent[key]!r:.40}"

    def op_number(self, rng, tree, text_ops):
        p, v = self._pick(rng, tree, lambda p, v: _is_number(v))
        if p is None:
            return None
        parent, key = _parent(tree, p)
        r = rng.random()
        if r < 0.6:
            new = rng.choice(EXTREME_NUMBERS)
        elif r < 0.8:
            new = v * rng.choice((-1, 10, 1e3, 1e6, 0.5, 1e-3, 1e-6, 100.0, 2.0))
        elif r < 0.9:
            new = rng.choice(STRING_NUMBERS)
        else:
            new = _DEEP + rng.choice(("NaN", "Infinity", "-Infinity", "1e400", "1" * 5000, "-0", "1E-400"))
        parent[key] = new
        return f"number {p} = {new!r:.40}"

    def op_string(self, rng, tree, text_ops):
        p, v = self._pick(rng, tree, lambda p, v: isinstance(v, str))
        if p is None:
            return None
        parent, key = _parent(tree, p)
        parent[key] = rng.choice(HOSTILE_STRINGS)
        return f"string {p} = {parent[key]!r:.40}"

    def op_key(self, rng, tree, text_ops):
        """A dict gets an odd key (unknown key, hostile joint names)."""
        p, v = self._pick(rng, tree, lambda p, v: isinstance(v, dict))
        target = v if p is not None else tree
        key = rng.choice(["unknown", "universe", "panda/universe", "panda_joint1", "panda/panda_joint1",
                          "a" * 1000, "", "root_joint", "panda_finger_joint1"])
        target[key] = copy.deepcopy(rng.choice([0.0, 1e300, -1, "x", None, [0.1], {}]))
        return f"key {p}.{key!r:.20}"

    def op_deep(self, rng, tree, text_ops):
        p, _ = self._pick(rng, tree)
        if p is None:
            return None
        parent, key = _parent(tree, p)
        depth = rng.choice((40, 200, 1000, 5000, 100_000))
        parent[key] = _DEEP + ("[" * depth + "1" + "]" * depth if rng.random() < 0.5
                               else '{"a": ' * depth + "1" + "}" * depth)
        return f"deep {p} x{depth}"

    def op_duplicate(self, rng, tree, text_ops):
        lists = [k for k in NAMED_LISTS if isinstance(tree.get(k), list) and tree[k]]
        if not lists:
            return None
        k = rng.choice(lists)
        item = copy.deepcopy(rng.choice(tree[k]))
        tree[k].insert(rng.randrange(len(tree[k]) + 1), item)
        return f"duplicate {k}"

    def op_reference(self, rng, tree, text_ops):
        p, v = self._pick(rng, tree, lambda p, v: p and p[-1] in REFERENCE_KEYS and isinstance(v, str))
        if p is None:
            return None
        parent, key = _parent(tree, p)
        names = [x.get("name") for k in NAMED_LISTS for x in tree.get(k, []) if isinstance(x, dict)]
        if key in ("f1", "f2") and rng.random() < 0.4:
            parent["f1"], parent["f2"] = parent.get("f2"), parent.get("f1")
            return f"swap f1/f2 {p[:-1]}"
        parent[key] = rng.choice([n for n in names if isinstance(n, str)] + ["world", "panda/panda_link0",
                                                                           "panda/panda_hand_tcp", "ghost"])
        return f"reference {p} = {parent[key]!r}"

    def op_semantic(self, rng, tree, text_ops):
        """Values a user could plausibly write, valid or not."""
        choice = rng.randrange(24)
        control = tree.setdefault("control", {}) if isinstance(tree.get("control", {}), dict) else {}
        cons = [c for c in tree.get("constraints", []) if isinstance(c, dict)]
        robots = [r for r in tree.get("robots", []) if isinstance(r, dict)]
        c = rng.choice(cons) if cons else None
        r = rng.choice(robots) if robots else None
        if choice == 0:
            control["mode"] = rng.choice(["velocity", "acceleration", "torque", "position"])
            return f"control.mode = {control['mode']}"
        if choice == 1:
            control["dt"] = rng.choice([1e-300, 5e-324, 1e-6, 1e-5, 2e-5, 1e-4, 0.01, 0.05, 0.1, 0.2, 0])
            return f"control.dt = {control['dt']}"
        if choice == 2:
            control["duration"] = rng.choice([1e9, 1e300, 1e-9, 0.001, 3600.0, 1e5])
            return f"control.duration = {control['duration']}"
        if choice == 3 and c is not None:
            c["gain"] = rng.choice([0.0, 1e-9, 100.0, 499.0, 500.0, 999.0, 1000.0, 2000.0, 1e6, 1e300])
            return f"gain = {c['gain']}"
        if choice == 4:
            post = tree.setdefault("posture", {}) if isinstance(tree.get("posture", {}), dict) else {}
            key = rng.choice(["gain", "gain_d", "weight", "priority"])
            post[key] = rng.choice([0, 1, 50.0, 500.0, 999.0, 1000.0, 2000.0, 1e6, 1e300])
            return f"posture.{key} = {post[key]}"
        if choice == 5 and c is not None:
            c["coords"] = rng.choice([["beta"], ["alpha", "beta"], ["x", "y", "z", "alpha", "beta", "gamma"],
                                      ["r"], ["elevation"], ["x", "x"], []])
            c["target"] = {"type": "constant", "value": rng.choice([0.0, 1.0, 1.5707963267948966, 1.6, 2.0, -3.0])}
            if rng.random() < 0.3:
                c["chart"] = rng.choice(["pose", "distance", "cylindrical", "spherical", "nope"])
            return f"coords {c['coords']} target {c['target']['value']}"
        if choice == 6 and c is not None:
            c["target"] = {"type": "sine", "amplitude": rng.choice([0.01, 1e300, 1e6]),
                           "period": rng.choice([1e-160, 1e-3, 2e-3, 0.0015, 1.0, 1e300]),
                           "t0": rng.choice([0.0, 1e300, 0.005])}
            return f"sine {c['target']}"
        if choice == 7 and c is not None:
            c["target"] = {"type": "ramp", "start": rng.choice([0.0, 1e300]), "end": rng.choice([0.1, -1e300]),
                           "duration": rng.choice([1e-300, 1e-9, 0.001, 1.0]), "t0": rng.choice([0.0, 0.004])}
            return f"ramp {c['target']}"
        if choice == 8 and c is not None:
            c["target"] = {"type": "waypoints", "times": rng.choice([[0.0, 1e-300], [0.0, 0.0], [1e300, 1e301],
                                                                     [-1e308, 1e308], [0.0, 0.005]]),
                           "values": [0.0, rng.choice([1.0, 1e300, 1e6])]}
            return f"waypoints {c['target']}"
        if choice == 9 and r is not None:
            locked = r.setdefault("locked_joints", [])
            locked += rng.choice([["panda_finger_joint1"], ["universe"], [f"panda_joint{i}" for i in range(1, 8)],
                                  ["panda_joint1", "panda_joint1"], ["panda_finger_joint1", "panda_finger_joint2"]])
            return f"locked_joints {locked}"
        if choice == 10 and r is not None:
            r.setdefault("initial_q", {})[rng.choice(["universe", "panda_joint1", "panda_finger_joint1",
                                                      "root_joint"])] = rng.choice([0.5, 1e300, -10.0, 100.0])
            return f"initial_q {r['initial_q']}"
        if choice == 11:
            sim = tree.setdefault("simulation", {}) if isinstance(tree.get("simulation", {}), dict) else {}
            fs = sim.setdefault("force_sensor", {}) if isinstance(sim.get("force_sensor", {}), dict) else {}
            key = rng.choice(["seed", "noise_std", "filter_time_constant"])
            fs[key] = rng.choice([-1, 2**64, 1e300, 0.5, 0, 10**30])
            return f"force_sensor.{key} = {fs[key]}"
        if choice == 12 and r is not None:
            r["source"] = rng.choice(["/etc/passwd.urdf", "assets/../../x.urdf", "assets/robots/none.urdf",
                                      "../assets/x.urdf", "example-robot-data:ur5", "example-robot-data:talos",
                                      "example-robot-data:kinova", "example-robot-data:ur3", "assets/x.urdf"])
            if rng.random() < 0.3:
                r["base"] = "free-flyer"
            return f"source {r['source']}"
        if choice == 13:
            objs = [o for o in tree.get("objects", []) if isinstance(o, dict)]
            if objs:
                o = rng.choice(objs)
                o["shape"] = rng.choice([{"type": "mesh", "file": "/etc/passwd"},
                                         {"type": "mesh", "file": "assets/../../../etc/passwd"},
                                         {"type": "mesh", "file": "assets/nope.stl"},
                                         {"type": "box", "size": [-1, 0, 1e300]},
                                         {"type": "sphere", "radius": 1e-300}])
                return f"shape {o['shape']}"
        if choice == 14 and c is not None:
            c["relation"] = rng.choice(["<=", ">=", "range", "="])
            if c["relation"] == "range":
                c.pop("target", None)
                c["lower"] = {"type": "constant", "value": -0.1}
                c["upper"] = {"type": "constant", "value": rng.choice([0.1, -0.2])}
            return f"relation {c['relation']}"
        if choice == 15 and c is not None:
            c["priority"] = rng.choice([0, 1, 5, 10**6, 2**63])
            c["weight"] = rng.choice([0.0, 1e-300, 1e6, 1e300, [1.0, 2.0]])
            return f"priority {c['priority']} weight {c['weight']}"
        # valid but hard: what a run must survive
        if choice == 16 and r is not None:
            q = r.setdefault("initial_q", {})
            for j in range(1, 8):
                if rng.random() < 0.5:
                    q[f"panda_joint{j}"] = rng.choice([-3.0, 3.0, 0.0, 2.9, -2.9, 10.0, -6.3, 1e5])
            return f"initial_q {q}"
        if choice == 17 and c is not None:
            k = len(c.get("coords", [])) or 1
            c["target"] = {"type": "constant", "value": [rng.choice([10.0, -10.0, 1e3, 0.0, 1e5])] * k}
            c.pop("lower", None), c.pop("upper", None)
            c["relation"] = "="
            return "unreachable target"
        if choice == 18:
            key = rng.choice(["damping", "lm_damping", "limit_gain", "velocity_scale", "acceleration_limit",
                              "torque_scale"])
            control[key] = rng.choice([0.0, 1e-9, 1e-6, 1.0, 1e3, 1e6])
            return f"control.{key} = {control[key]}"
        if choice == 19:
            control["solver"] = rng.choice(["daqp", "osqp", "proxqp", "quadprog", "clarabel", "nope", "piqp"])
            control["shortcut"] = rng.random() < 0.5
            return f"solver {control['solver']} shortcut {control['shortcut']}"
        if choice == 20:
            post = tree.setdefault("posture", {}) if isinstance(tree.get("posture", {}), dict) else {}
            post["priority"] = rng.choice([0, 1, 2])
            post["weight"] = rng.choice([0.0, 1.0, 1e3])
            return f"posture {post}"
        if choice == 21 and c is not None:
            c["max_rate"] = rng.choice([1e-9, 1e-3, 1e6])
            c["gain_d"] = rng.choice([0.0, 1.0, 50.0])
            return f"max_rate {c['max_rate']} gain_d {c['gain_d']}"
        if choice == 22:
            control["mode"] = rng.choice(["acceleration", "torque"])
            for x in cons:
                x["gain"] = rng.choice([1.0, 25.0, 100.0, 1e4])
            return f"{control['mode']} with gains"
        if choice == 23:
            sim = tree.setdefault("simulation", {}) if isinstance(tree.get("simulation", {}), dict) else {}
            fs = sim.setdefault("force_sensor", {}) if isinstance(sim.get("force_sensor", {}), dict) else {}
            fs["noise_std"] = rng.choice([0.0, 1.0, 100.0, 1e5])
            fs["filter_time_constant"] = rng.choice([0.0, 0.001, 10.0, 1e6])
            return f"sensor {fs}"
        return None

    def op_template(self, rng, tree, text_ops):
        """A template's own parts: parameters, expressions, format specs, $choose (on a plain task:
        parameters added to it)."""
        params = tree.get("parameters")
        if not isinstance(params, list):
            tree["parameters"] = rng.choice([[], [{"name": "x", "type": "number", "default": 1}], {"a": 1}, None])
            return f"parameters on a plain task = {tree['parameters']!r:.40}"
        names = [q.get("name") for q in params if isinstance(q, dict) and isinstance(q.get("name"), str)] or ["x"]
        kind = rng.randrange(6)
        if kind == 0 and params:
            q = rng.choice([q for q in params if isinstance(q, dict)] or [{}])
            key = rng.choice(["default", "min", "max", "type", "name", "options", "unit"])
            q[key] = copy.deepcopy(rng.choice(TEMPLATE_VALUES))
            return f"parameter {q.get('name')!r:.20}.{key} = {q[key]!r:.40}"
        if kind == 1:
            strings = [p for p, v in _paths(tree) if isinstance(v, str) and v.startswith("=") and p[0] != "parameters"]
            expr = rng.choice(HOSTILE_EXPRESSIONS).replace("NAME", rng.choice(names))
            if strings:
                parent, key = _parent(tree, rng.choice(strings))
            else:
                p, _ = self._pick(rng, tree, lambda p, v: _is_number(v) and p[0] != "parameters")
                if p is None:
                    return None
                parent, key = _parent(tree, p)
            parent[key] = expr
            return f"expression = {expr!r:.60}"
        if kind == 2:
            text = rng.choice(HOSTILE_PLACEHOLDERS).replace("NAME", rng.choice(names))
            tree["description"] = f"{tree.get('description', '')} {text}"
            return f"placeholder {text!r:.60}"
        if kind == 3:
            p, _ = self._pick(rng, tree, lambda p, v: isinstance(v, dict) and p and p[0] != "parameters")
            if p is None:
                return None
            parent, key = _parent(tree, p)
            parent[key] = copy.deepcopy(rng.choice([
                {"$choose": rng.choice(names)}, {"$choose": "nope", "a": 1}, {"$choose": 3},
                {"$choose": rng.choice(names), "true": parent[key]}, {"$other": 1}, {"$choose": [1]}]))
            return f"$choose at {p}"
        if kind == 4:
            params.append(copy.deepcopy(rng.choice(params)) if params and rng.random() < 0.5 else
                          {"name": rng.choice(["pi", "sin", "if", "x y", "", "a" * 300, "ok"]),
                           "type": rng.choice(["number", "integer", "choice", "boolean", "text"]),
                           "default": rng.choice(TEMPLATE_VALUES)})
            return "parameter added"
        # the parameters key far from the start of the file (past 64 KiB), as a user's long description puts it
        tree.pop("parameters")
        tree["description"] = f"{tree.get('description', '')} " + "padding " * rng.choice((9000, 20000))
        tree["parameters"] = params
        return "parameters after 64 KiB"

    def op_text(self, rng, tree, text_ops):
        """Mutations of the bytes (applied after serialisation)."""
        kind = rng.randrange(5)

        def apply(rng2, text, kind=kind):
            data = text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text
            if kind == 0:
                pos = rng2.randrange(len(data) + 1)
                return data[:pos] + rng2.choice([b"\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\x80\x80"]) + data[pos:], \
                    "bytes not UTF-8"
            if kind == 1:
                return data[: rng2.randrange(len(data) + 1)], "truncated"
            if kind == 2:
                return b"\xef\xbb\xbf" + data, "UTF-8 BOM"
            if kind == 3:
                return data.replace(b'"name"', b'"name": "dup", "name"', 1), "duplicate key"
            return b"[" * 100_000 + b"]" * 100_000, "deep list"

        text_ops.append(apply)
        return "text mutation"

    OPS = [op_delete, op_type, op_number, op_string, op_key, op_deep, op_duplicate, op_reference, op_semantic,
           op_text, op_template]
    WEIGHTS = [3, 3, 5, 2, 1, 1, 1, 2, 6, 1, 3]


def _finish_text(text: str) -> str:
    """Replace the placeholders of raw JSON fragments (deep nesting, NaN literals)."""
    return re.sub(r'"\\u0000DEEP\\u0000((?:[^"\\]|\\.)*)"', lambda m: json.loads(f'"{m.group(1)}"'), text)


# --------------------------------------------------------------------------- running one case

WHERE = re.compile(r"^  (\S[^:\n]*?): |^error: --?[a-z-]+|^error: argument |line \d+ column \d+|offset \d+|"
                   r"^taskspec [a-z]+: error: argument ", re.M)
"""an exit-2 message must say where: a JSON path ('  constraints[0].gain: ...'), an argument, or a position"""


@dataclass
class Result:
    outcome: str
    detail: str = ""
    codes: tuple = ()
    stderr: str = ""


def _call(argv: list[str]) -> tuple[int | None, str, str, list[str]]:
    """taskspec.cli.main(argv) in-process: (exit code or None if it raised, stdout, stderr, warnings).
    TASKSPEC_DEBUG is set, so an internal error raises (and is caught here with its traceback)."""
    from taskspec.cli import main

    debug = os.environ.get("TASKSPEC_DEBUG")
    os.environ["TASKSPEC_DEBUG"] = "1"
    out, err = io.StringIO(), io.StringIO()
    try:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    code = main(argv)
                except SystemExit as e:
                    code = e.code if isinstance(e.code, int) else 1
                    err.write(f"\n[SystemExit {e.code!r} escaped main]\nTraceback (most recent call last):\n")
                except Exception:  # noqa: BLE001 - that is what we look for
                    err.write(traceback.format_exc())
                    code = None
    finally:
        if debug is None:
            os.environ.pop("TASKSPEC_DEBUG", None)
        else:
            os.environ["TASKSPEC_DEBUG"] = debug
    warn = [f"{x.category.__name__}: {x.message} ({Path(x.filename).name}:{x.lineno})" for x in w]
    return code, out.getvalue(), err.getvalue(), warn


def run_case(case: Case, work: Path, *, duration: float = 0.01) -> Result:
    import numpy as np

    f = work / f"case-{case.index}.json"
    f.write_bytes(case.data)
    codes = []
    try:
        code, _, err, warn = _call(["validate", str(f)])
        codes.append(code)
        if code != 0:
            return _judge_refusal(code, err, warn, codes)
        out = work / f"out-{case.index}"
        code, _, err, warn2 = _call(["run", str(f), "--duration", str(duration), "--no-plots", "--quiet",
                                     "--out", str(out)])
        warn += warn2
        codes.append(code)
        if code not in (0, 3):  # 3: the run ended in one of its error phases, which a task may well do
            return _judge_refusal(code, err, warn, codes)
        if "Traceback" in err:
            return Result("crash", "traceback printed on exit 0", tuple(codes), err)
        try:
            log = np.load(out / "log.npz")
            bad = [k for k in log.files if log[k].dtype.kind == "f" and not _nan_allowed(k)
                   and not np.isfinite(log[k]).all()]
            summary = json.loads((out / "summary.json").read_text())
        except Exception as e:  # noqa: BLE001
            return Result("crash", f"log unreadable: {e}", tuple(codes), err)
        if bad:
            return Result("nan", f"non-finite in {bad}", tuple(codes), err)
        if summary.get("outcome", "ok") != ("failure" if code == 3 else "ok"):
            return Result("crash", f"exit {code} with outcome {summary.get('outcome')}", tuple(codes), err)
        if warn:
            return Result("warning", "; ".join(dict.fromkeys(warn)), tuple(codes), err)
        return Result("valid+ran", "", tuple(codes), err)
    finally:
        shutil.rmtree(work / f"out-{case.index}", ignore_errors=True)
        f.unlink(missing_ok=True)


def _judge_refusal(code, err, warn, codes) -> Result:
    if code is None or "Traceback" in err:
        return Result("crash", err.strip().splitlines()[-1] if err.strip() else "exception", tuple(codes), err)
    if code != 2:
        return Result("crash", f"exit code {code}", tuple(codes), err)
    if not WHERE.search(err):
        return Result("refused-no-path", err.strip()[:300], tuple(codes), err)
    if warn:
        return Result("warning", "; ".join(dict.fromkeys(warn)), tuple(codes), err)
    return Result("refused", "", tuple(codes), err)


# --------------------------------------------------------------------------- many cases, in worker processes


def _worker(conn, seed: int, work: str, duration: float | None = None) -> None:
    os.nice(5)
    mut = Mutator(seed)
    work_p = Path(work)
    while True:
        i = conn.recv()
        if i is None:
            return
        case = mut.case(i)
        t0 = time.perf_counter()
        res = run_case(case, work_p, duration=duration or case.duration)
        conn.send((i, res, time.perf_counter() - t0))


def _save(out: Path, case: Case, res: Result, seconds: float | None = None) -> None:
    d = out / res.outcome
    d.mkdir(parents=True, exist_ok=True)
    (d / f"case-{case.index}.json").write_bytes(case.data)
    (d / f"case-{case.index}.txt").write_text(
        f"source: {case.source}\nmutations:\n" + "".join(f"  {m}\n" for m in case.mutations)
        + f"exit codes (validate, run): {res.codes}\n" + (f"seconds: {seconds:.1f}\n" if seconds else "")
        + f"detail: {res.detail}\n--- stderr ---\n{res.stderr[-20000:]}\n")


def fuzz(cases: int, out: Path, *, seed: int = 0, workers: int = 2, timeout: float = 60.0,
         start: int = 0, duration: float | None = None) -> dict[str, int]:
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="taskspec-fuzz-"))
    mut = Mutator(seed)
    counts = {k: 0 for k in OUTCOMES}
    todo = list(range(start, start + cases))
    procs: list[dict] = []

    def spawn():
        a, b = ctx.Pipe()
        p = ctx.Process(target=_worker, args=(b, seed, str(work), duration), daemon=True)
        p.start()
        return {"proc": p, "conn": a, "case": None, "t0": 0.0}

    def feed(w):
        if todo:
            w["case"] = todo.pop(0)
            w["t0"] = time.monotonic()
            w["conn"].send(w["case"])
        else:
            w["case"] = None

    from multiprocessing.connection import wait

    t_start = time.monotonic()
    done = last_report = 0
    tty = sys.stderr.isatty()
    try:
        for _ in range(max(1, workers)):
            w = spawn()
            procs.append(w)
            feed(w)
        while any(w["case"] is not None for w in procs):
            busy = [w for w in procs if w["case"] is not None]
            ready = wait([w["conn"] for w in busy], timeout=1.0)
            for w in busy:
                if w["conn"] in ready:
                    try:
                        i, res, secs = w["conn"].recv()
                    except EOFError:  # the worker died (a segfault): a crash
                        i, res, secs = w["case"], Result("crash", "worker process died"), 0.0
                        w["proc"].join(1)
                        procs[procs.index(w)] = w = spawn()
                    counts[res.outcome] += 1
                    if res.outcome in FAILURES:
                        _save(out, mut.case(i), res, secs)
                    done += 1
                    feed(w)
                elif time.monotonic() - w["t0"] > timeout:
                    i = w["case"]
                    w["proc"].kill()
                    w["proc"].join(5)
                    counts["hang"] += 1
                    _save(out, mut.case(i), Result("hang", f"> {timeout} s"))
                    done += 1
                    procs[procs.index(w)] = w = spawn()
                    feed(w)
            if tty or done - last_report >= 1000 or done == cases:
                last_report = done
                line = f"{done}/{cases} cases, {time.monotonic() - t_start:.0f} s: " + \
                    ", ".join(f"{k} {v}" for k, v in counts.items() if v)
                sys.stderr.write(f"\r{line}    " if tty else line + "\n")
    finally:
        for w in procs:
            try:
                w["conn"].send(None)
            except (BrokenPipeError, OSError):
                pass
        for w in procs:
            w["proc"].join(5)
            if w["proc"].is_alive():
                w["proc"].kill()
        shutil.rmtree(work, ignore_errors=True)
    sys.stderr.write("\n")
    (out / "counts.json").write_text(json.dumps({"cases": cases, "seed": seed, "start": start,
                                                  "seconds": round(time.monotonic() - t_start, 1),
                                                  "counts": counts}, indent=2) + "\n")
    return counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--out", default="results/fuzz", help="folder for failing inputs and counts.json")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--start", type=int, default=0, help="first case index")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per case before it counts as a hang")
    ap.add_argument("--duration", type=float, help="simulated seconds of every valid case's run (default: 0.01, "
                                                   "0.3 for a tenth of the cases)")
    args = ap.parse_args(argv)
    counts = fuzz(args.cases, Path(args.out), seed=args.seed, workers=args.workers, timeout=args.timeout,
                  start=args.start, duration=args.duration)
    width = max(len(k) for k in counts)
    for k in OUTCOMES:
        print(f"{k:{width}s} {counts[k]}")
    failures = sum(counts[k] for k in FAILURES)
    print(f"{'failures':{width}s} {failures} (inputs in {args.out}/)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
