"""Fingerprints of the logs every shipped task gives, to prove a refactor
changed nothing: run it before and after, then compare the two files.

    python bench/golden_logs.py freeze CASES_DIR        # write the cases' task files (once, before)
    python bench/golden_logs.py run CASES_DIR OUT.json  # simulate every case, hash every log array
    python bench/golden_logs.py compare A.json B.json   # exit 1 on any difference, naming it

The cases (110 logs at this stop; 113 cases, 3 refused alike): every task of ``saved_tasks/MANIFEST``, every template
at its defaults and the four bench tasks (Panda and Talos, closed form and QP
forced), each for 2 s and 10 s in its own control mode and for 1 s forced into
acceleration and torque mode (the free-flyer tasks torque mode refuses are
recorded as refused), and ``seam_following.json`` through all its phases.
``freeze`` writes them as task files, so that the inputs stay the same bytes
whatever the code under test does with templates or the bench's builders.

Each log array (``solver/time_us``, the wall clock, excepted) is hashed with
its dtype and shape (SHA-256 of the raw bytes): equal hashes are equal bits.
The outcome, phase events and the end state are kept too.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))


def _api():
    import taskspec.solver as api

    return api


def _simulate(spec, duration):
    api = _api()
    run = getattr(api, "simulate", None)
    if run is None:  # after core v3 the runner is taskspec.solver.run
        from taskspec.solver.run import simulate as run
    return run(spec, duration=duration, progress=False)


def freeze(cases: Path) -> None:
    """Write every case's task file (mode and duration are applied at run time)."""
    api = _api()
    cases.mkdir(parents=True, exist_ok=True)
    names = [ln.strip() for ln in (ROOT / "saved_tasks" / "MANIFEST").read_text().splitlines()
             if ln.strip() and not ln.startswith("#")]
    for n in names:
        (cases / f"task_{n}").write_text((ROOT / "saved_tasks" / n).read_text())
    for t in sorted((ROOT / "saved_tasks" / "templates").glob("*.json")):
        (cases / f"template_{t.name}").write_text(api.dumps(api.instantiate(t)))
    import _problems as P

    for sc in P.SCENARIOS:
        model, q0 = P.pink_model(sc)
        poses = P.frame_poses(model, q0, P.task_frames(sc))
        for shortcut in (True, False):
            spec = P.taskspec_spec(sc, q0, poses, shortcut=shortcut)
            (cases / f"bench_{sc.name}_{'cf' if shortcut else 'qp'}.json").write_text(api.dumps(spec))
    print(f"{len(list(cases.glob('*.json')))} task files in {cases}")


def _hash(a) -> str:
    import numpy as np

    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()[:32]


def _fingerprint(spec, duration) -> dict:
    log = _simulate(spec, duration)
    arrays = {k: _hash(v) for k, v in sorted(log.arrays.items()) if k != "solver/time_us"}
    return {"arrays": arrays, "outcome": log.outcome, "reason": log.reason, "finished": log.finished,
            "events": [{k: e[k] for k in ("tick", "from", "to", "monitor")} for e in log.events]}


VARIANTS = (("2s", None, 2.0), ("10s", None, 10.0), ("acc1s", "acceleration", 1.0), ("tau1s", "torque", 1.0))
"""(label, control mode forced or None, duration [s]) of every case of a task file"""


def case_inputs(cases: Path):
    """(key, task document, duration or None: the task's own) of every case, in order: each task file in
    each of :data:`VARIANTS`, then the phased seam through all its phases."""
    for f in sorted(cases.glob("*.json")):
        text = f.read_text()
        for label, mode, duration in VARIANTS:
            data = json.loads(text)
            if mode is not None:
                data.setdefault("control", {})["mode"] = mode
            yield f"{f.stem}/{label}", data, duration
    seam = cases / "task_seam_following.json"
    if seam.exists():
        yield "task_seam_following/all_phases", json.loads(seam.read_text()), None


def run(cases: Path, out: Path) -> None:
    api = _api()
    result = {}
    for key, data, duration in case_inputs(cases):
        try:
            spec = api.parse_task(data, source=key)
            result[key] = _fingerprint(spec, duration)
        except api.TaskspecError as e:  # refused alike before and after
            result[key] = {"refused": str(e)}
        print(key, result[key].get("outcome", "refused"), flush=True)
    out.write_text(json.dumps(result, indent=1, sort_keys=True))
    print(f"{len(result)} logs -> {out}")


def compare(a: Path, b: Path) -> int:
    A, B = json.loads(a.read_text()), json.loads(b.read_text())
    bad = 0
    for key in sorted(set(A) | set(B)):
        x, y = A.get(key), B.get(key)
        if x is None or y is None:
            print(f"{key}: only in {'B' if x is None else 'A'}")
            bad += 1
            continue
        if "refused" in x or "refused" in y:
            if ("refused" in x) != ("refused" in y):
                print(f"{key}: refused on one side only: {x.get('refused') or y.get('refused')}")
                bad += 1
            continue
        for k in sorted(set(x["arrays"]) | set(y["arrays"])):
            if x["arrays"].get(k) != y["arrays"].get(k):
                print(f"{key}: array {k} differs")
                bad += 1
        for k in ("outcome", "finished", "events"):
            if x[k] != y[k]:
                print(f"{key}: {k} differs: {x[k]} != {y[k]}")
                bad += 1
    n = sum(1 for v in A.values() if "refused" not in v)
    print(f"{len(A)} cases ({n} logs, {len(A) - n} refused alike): {'identical' if not bad else f'{bad} differences'}")
    return 1 if bad else 0


if __name__ == "__main__":
    cmd, *args = sys.argv[1:] or ["help"]
    if cmd == "freeze":
        freeze(Path(args[0]))
    elif cmd == "run":
        run(Path(args[0]), Path(args[1]))
    elif cmd == "compare":
        sys.exit(compare(Path(args[0]), Path(args[1])))
    else:
        print(__doc__)
        sys.exit(2)
