"""Run a sweep into its folder: check, resume, run on an engine, then the table, the cases and the report.

Everything that can be wrong is checked before the folder is created (a sweep that cannot start
leaves nothing behind): the sweep itself (:func:`~.definition.make_sweep`), the folder (writable,
not a file, not another sweep's unless resuming the same one), the engine (ray installed, its
cluster reachable).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ..spec.errors import Issue
from ..spec.taskfile import save_task
from .definition import Sweep, SweepError, default_worst_by, kpi_units
from .report import write_report
from .engines import EngineError, check_address, ray_module, run_local, run_ray
from .store import RunStore, read_meta, table_kind, write_meta, write_table


@dataclass
class SweepResult:
    """What a sweep came to: where, how many runs of how many, the successes, whether it was interrupted, the
    files written and the time it took [s]."""

    out: Path
    total: int
    done: int
    successes: int
    interrupted: bool
    files: list[str]
    elapsed_s: float

    @property
    def complete(self) -> bool:
        return self.done == self.total


def check_out(out: Path, sweep: Sweep, resume: bool) -> set[int]:
    """The indices already done in ``out`` (resume), or SweepError; creates nothing."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError([Issue("--out", f"'{out}' exists and is not a folder")])
    meta = read_meta(out) if out.is_dir() else None
    if meta is not None:
        done = RunStore(out).done()
        if not resume:
            raise SweepError([Issue("--out", f"'{out}' holds a sweep already ({len(done)} of {meta.get('total')} runs "
                                             "done): --resume continues it, or choose another folder")])
        mine = sweep.describe()
        diff = [k for k in mine if meta.get(k) != mine[k]]
        if diff:
            raise SweepError([Issue("--resume", f"'{out}' holds a different sweep (it differs in "
                                                f"{', '.join(diff)}): resume it with its own arguments")])
        return done
    if out.is_dir() and any(out.iterdir()):
        raise SweepError([Issue("--out", f"'{out}' is not empty and holds no sweep: choose an empty or new folder")])
    parent = out if out.is_dir() else _existing_parent(out)
    try:  # a real write, then nothing left: os.access says yes to root on a read-only file system
        os.rmdir(tempfile.mkdtemp(prefix=".taskspec-sweep-check-", dir=parent))
    except OSError as e:
        raise SweepError([Issue("--out", f"cannot write into '{parent}': {e.strerror or e}")]) from None
    return set()


def _existing_parent(p: Path) -> Path:
    p = p.absolute()
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise SweepError([Issue("--out", f"'{p}' is a file: no folder can be made under it")])
    return p


def prepare(sweep: Sweep, out: Path, *, engine: str = "local", address: str | None = None,
            resume: bool = False) -> tuple[set[int], str | None]:
    """Every check of :func:`run_sweep` before anything is written: (indices done, the Ray address)."""
    if engine not in ("local", "ray"):
        raise SweepError([Issue("--engine", f"must be 'local' or 'ray' (got {engine!r})")])
    if resume and not (Path(out) / "sweep.json").exists():
        raise SweepError([Issue("--resume", f"'{out}' holds no sweep to resume")])
    done = check_out(Path(out), sweep, resume)
    addr = None
    if engine == "ray":
        try:
            ray_module()
            addr = check_address(address)
        except EngineError as e:
            raise SweepError([Issue("", str(e))]) from None
    return done, addr


def run_sweep(sweep: Sweep, out: str | os.PathLike, *, engine: str = "local", workers: int | None = None,
              address: str | None = None, resume: bool = False, progress: bool | None = None,
              report: bool = True) -> SweepResult:
    """Run every index of ``sweep`` not yet done in ``out``; write the table, the cases and the report, also
    when interrupted (Ctrl-C: KeyboardInterrupt is re-raised after they are written, with the result as
    its argument). Raises SweepError (nothing created) for a sweep that cannot start."""
    out = Path(out)
    done, addr = prepare(sweep, out, engine=engine, address=address, resume=resume)
    out.mkdir(parents=True, exist_ok=True)
    store = RunStore(out)
    store.clean()
    meta = sweep.describe()
    write_meta(out, meta)
    todo = [i for i in range(sweep.total) if i not in done]
    rows_ok = sum(1 for r in store.rows() if r.get("success")) if done else 0
    bar = _Progress(sweep.total, len(done), rows_ok, sweep.name,
                    sys.stderr.isatty() if progress is None else progress)
    t0 = time.perf_counter()
    interrupted: KeyboardInterrupt | None = None
    try:
        if todo:
            if engine == "ray":
                run_ray(sweep, todo, out, bar.row, workers=workers, address=addr)
            else:
                run_local(sweep, todo, out, bar.row, workers=workers)
    except KeyboardInterrupt as e:
        interrupted = e
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    rows = store.rows()
    files = finish(sweep, out, rows, engine=engine, workers=workers, elapsed=elapsed, report=report)
    result = SweepResult(out, sweep.total, len(rows), sum(1 for r in rows if r.get("success")),
                         interrupted is not None, files, elapsed)
    if interrupted is not None:
        stop = KeyboardInterrupt(result)
        stop.signum = getattr(interrupted, "signum", 2)  # SIGTERM exits 143, Ctrl-C 130
        raise stop
    return result


def finish(sweep: Sweep, out: Path, rows: list[dict], *, engine: str, workers: int | None, elapsed: float,
           report: bool = True) -> list[str]:
    """The table, the case files of the failed and worst runs, and the report, from the runs done."""
    worst_by = sweep.worst_by or default_worst_by(sweep.base)
    worst = worst_runs(rows, worst_by, sweep.worst_count)
    failed = [r["run"] for r in rows if not r.get("success")]
    cases = set(failed[: sweep.max_cases]) | set(worst)
    (out / "cases").mkdir(exist_ok=True)
    for r in rows:
        r["case"] = None
        if r["run"] in cases and r.get("outcome") != "invalid":
            name = f"cases/run_{r['run']:07d}.json"
            _, spec = sweep.spec(r["run"])
            save_task(spec, out / name)
            r["case"] = name
    varied = [q.name for q in sweep.quantities]
    files = write_table(out, rows, varied)
    if report:
        meta = {**sweep.describe(), "task": str(sweep.task_file), "runs_per_cell": sweep.runs, "done": len(rows),
                "complete": len(rows) == sweep.total, "worst_by": worst_by, "worst": worst, "engine": engine,
                "workers": workers or os.cpu_count() or 1, "elapsed_s": elapsed, "table": table_kind(),
                "kpis": list(sweep.kpis), "max_cases": sweep.max_cases, "units": kpi_units(sweep.base)}
        files += write_report(out, meta, rows)
    return files


def worst_runs(rows: list[dict], kpi: str, n: int) -> list[int]:
    """The ``n`` worst runs: failures first, each group by ``kpi`` (larger is worse), then by index."""
    def key(r):
        v = r.get(kpi) if kpi else None
        return (bool(r.get("success")), -(v if isinstance(v, (int, float)) else float("-inf")), r["run"])

    return [r["run"] for r in sorted(rows, key=key)[:n]]


class _Progress:
    """tqdm's bar with runs done, the success rate so far and an ETA (or nothing)."""

    def __init__(self, total: int, done: int, ok: int, name: str, show: bool):
        self.n, self.ok = done, ok
        self.bar = None
        if show:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="run", desc=name, dynamic_ncols=True)
            self._post()

    def row(self, row: dict) -> None:
        self.n += 1
        self.ok += bool(row.get("success"))
        if self.bar is not None:
            self.bar.update(1)
            self._post()

    def _post(self) -> None:
        self.bar.set_postfix_str(f"success {self.ok}/{self.n}" + (f" ({self.ok / self.n:.0%})" if self.n else ""))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


__all__ = ["SweepResult", "check_out", "finish", "prepare", "run_sweep", "worst_runs"]
