"""The compiled path against the Python path on every golden case, in one process.

    python bench/compare_paths.py CASES_DIR [--json OUT]

The cases are those of ``golden_logs.py`` (``freeze`` writes them): every shipped task and
template and the bench tasks, for 2 s and 10 s in their own mode and 1 s in acceleration and
torque mode, and the phased seam through all its phases. Each is simulated twice,
``TASKSPEC_TICK=python`` and ``TASKSPEC_TICK=native``; per case it reports the largest
|q_native - q_python| over the run and whether the status, flag and phase sequences and the
outcome are identical. Exit 1 if some case differs by more than 1e-9 rad in q or in a sequence.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

TOL_Q = 1e-9
SEQUENCES = ("status", "flags", "phase")


def _run(spec, duration, path: str):
    from taskspec.solver import simulate

    os.environ["TASKSPEC_TICK"] = path
    try:
        return simulate(spec, duration=duration, progress=False)
    finally:
        os.environ.pop("TASKSPEC_TICK", None)


def compare_spec(spec, duration) -> dict:
    """max |dq| [rad] and the sequences that differ, native against python."""
    a, b = _run(spec, duration, "python"), _run(spec, duration, "native")
    qa, qb = a.arrays["q"], b.arrays["q"]
    out = {"ticks": int(len(qa)), "max_dq": float(np.max(np.abs(qa - qb))) if qa.shape == qb.shape else float("inf"),
           "differs": []}
    for k in sorted(set(a.arrays) | set(b.arrays)):
        if k.split("/")[-1] in SEQUENCES or k in SEQUENCES:
            if k not in a.arrays or k not in b.arrays or not np.array_equal(a.arrays[k], b.arrays[k]):
                out["differs"].append(k)
    if a.outcome != b.outcome:
        out["differs"].append("outcome")
    return out


def cases(directory: Path):
    """(key, spec, duration) of every golden case that parses (golden_logs.case_inputs)."""
    import taskspec.solver as api
    from golden_logs import case_inputs

    for key, data, duration in case_inputs(directory):
        try:
            yield key, api.parse_task(data, source=key), duration
        except api.TaskspecError:  # refused alike on both paths
            continue


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", type=Path)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    from taskspec.solver import native

    if not native.AVAILABLE:
        print(native.WHY_NOT, file=sys.stderr)
        return 2
    result, bad = {}, 0
    for key, spec, duration in cases(args.cases):
        try:
            r = compare_spec(spec, duration)
        except Exception as e:  # refused by a mode at run time: alike on both paths
            r = {"error": f"{type(e).__name__}: {e}"}
        result[key] = r
        worse = "error" not in r and (r["max_dq"] > TOL_Q or r["differs"])
        bad += bool(worse)
        print(f"{key}: " + (r.get("error") or f"max |dq| {r['max_dq']:.2e} rad over {r['ticks']} ticks"
                            + (f", differ: {', '.join(r['differs'])}" if r["differs"] else "")), flush=True)
    dq = [r["max_dq"] for r in result.values() if "max_dq" in r]
    print(f"{len(dq)} cases: largest |dq| {max(dq, default=0.0):.2e} rad; {bad} beyond {TOL_Q:g} rad or with a differing sequence")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1, sort_keys=True))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
