"""Fuzz the front door (issue 9): 1000 seeded mutations of the shipped task
library (saved_tasks/MANIFEST) through ``taskspec validate`` and, when
valid, a short ``taskspec run`` (10 ticks; 0.3 s for a tenth of them).
Every case must end in exit 0 with a finite log or exit 2 saying where (a
JSON path, an argument or a position in the file); no traceback, no
warning, no NaN. ``bench/fuzz.py --cases N`` runs the same mutator longer,
in worker processes with a time limit per case."""

from __future__ import annotations

import importlib.util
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
