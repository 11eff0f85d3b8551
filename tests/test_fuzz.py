"""Fuzz the front door (issues 9 and 21): 1000 seeded mutations of the shipped
task library (saved_tasks/MANIFEST) and templates (saved_tasks/templates/)
through ``taskspec validate`` and, when
valid, a short ``taskspec run`` (10 ticks; 0.3 s for a tenth of them).
Every case must end in exit 0 with a finite log or exit 2 saying where (a
JSON path, an argument or a position in the file); no traceback, no
warning, no NaN. ``bench/fuzz.py --cases N`` runs the same mutator longer,
in worker processes with a time limit per case."""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from collections import Counter

import pytest

from conftest import ROOT

_spec = importlib.util.spec_from_file_location("taskspec_bench_fuzz", ROOT / "bench" / "fuzz.py")
fuzz = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = fuzz  # its dataclasses look their module up
_spec.loader.exec_module(fuzz)

CASES = 1000


@pytest.mark.slow
def test_mutated_library_exits_0_or_2_with_a_path(tmp_path):
    mutator = fuzz.Mutator(seed=9)
    counts: Counter[str] = Counter()
    failures = []
    t0 = time.perf_counter()
    for i in range(CASES):
        case = mutator.case(i)
        result = fuzz.run_case(case, tmp_path, duration=case.duration)
        counts[result.outcome] += 1
        if result.outcome not in ("valid+ran", "refused"):
            failures.append((i, case.source, case.mutations, result.outcome, result.detail, result.stderr[-1500:]))
    seconds = time.perf_counter() - t0
    assert not failures, f"{len(failures)} failures in {CASES} cases ({dict(counts)}); first: {failures[0]}"
    # the mutator must exercise both doors: a fair share of cases is valid and runs
    assert counts["valid+ran"] >= CASES // 10 and counts["refused"] >= CASES // 2, dict(counts)
    print(f"{CASES} cases in {seconds:.1f} s: {dict(counts)}")


def _template_lib():
    return [(n, d) for n, d in fuzz.library() if n.startswith("templates/")]


def test_the_mutator_covers_templates():
    names = [n for n, _ in fuzz.library()]
    assert any(n.startswith("templates/") for n in names) and any(not n.startswith("templates/") for n in names)
    ops = Counter(m.split()[0] for i in range(300) for m in fuzz.Mutator(seed=21, lib=_template_lib()).case(i).mutations)
    for op in ("parameter", "expression", "placeholder", "$choose", "parameters"):
        assert ops[op], (op, ops)


def _hostile_template_cases():
    lib = _template_lib()
    name, base = next((n, d) for n, d in lib if n.endswith("peg_in_hole.json"))
    pname = next(p["name"] for p in base["parameters"] if p["type"] == "number")
    cases = []
    for i, expr in enumerate(fuzz.HOSTILE_EXPRESSIONS + [None] * len(fuzz.HOSTILE_PLACEHOLDERS)):
        d = json.loads(json.dumps(base))
        if expr is not None:
            d["control"]["duration"] = expr.replace("NAME", pname)
        else:
            text = fuzz.HOSTILE_PLACEHOLDERS[i - len(fuzz.HOSTILE_EXPRESSIONS)].replace("NAME", pname)
            d["description"] = f"{d.get('description', '')} {text}"
        cases.append(fuzz.Case(i, name, [repr(expr)], json.dumps(d).encode()))
    return cases


def test_hostile_template_expressions_exit_0_or_2_with_a_path(tmp_path):
    """Every hostile expression and format spec of the mutator, in a template: a clean refusal
    (exit 2 with its JSON path) or a valid task that runs; never a crash ('=max(x)' was one)."""
    bad = []
    for case in _hostile_template_cases():
        result = fuzz.run_case(case, tmp_path, duration=0.01)
        if result.outcome not in ("valid+ran", "refused"):
            bad.append((case.mutations, result.outcome, result.detail, result.stderr[-600:]))
    assert not bad, bad


@pytest.mark.slow
def test_mutated_templates_exit_0_or_2_with_a_path(tmp_path):
    mutator = fuzz.Mutator(seed=21, lib=_template_lib())
    counts: Counter[str] = Counter()
    failures = []
    for i in range(400):
        case = mutator.case(i)
        result = fuzz.run_case(case, tmp_path, duration=case.duration)
        counts[result.outcome] += 1
        if result.outcome not in ("valid+ran", "refused"):
            failures.append((i, case.source, case.mutations, result.outcome, result.detail, result.stderr[-1500:]))
    assert not failures, f"{len(failures)} failures in 400 template cases ({dict(counts)}); first: {failures[0]}"
    assert counts["valid+ran"] >= 40 and counts["refused"] >= 200, dict(counts)
