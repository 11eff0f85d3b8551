"""A sweep's folder read back (``taskspec gui --replay SWEEP_DIR``): its table of runs, and any run's
task built again.

Run i is a pure function of the sweep and i (:mod:`.definition`), so every row can be replayed, not
only those kept as case files: a row with a case file (``cases/run_NNNNNNN.json``, a failed or a worst
run) is that file; any other is built from ``sweep.json`` (the task file, the quantities and their
distributions, the seed, the truth, noise and plant settings), after checking that the task file is
still the one the sweep ran (its hash): a changed file would give other runs under the same numbers.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

from ..spec.errors import Issue, TaskError
from ..spec.task import TaskSpec
from ..spec.taskfile import load_task
from .definition import Sweep, SweepError, _sha, make_sweep
from .store import read_meta


def is_sweep_folder(folder: str | Path) -> bool:
    """Whether ``folder`` is what ``taskspec sweep --out`` wrote (its ``sweep.json`` and ``runs.csv``)."""
    folder = Path(folder)
    return (folder / "sweep.json").is_file() and (folder / "runs.csv").is_file()


@dataclass
class SweepFolder:
    """A sweep's output folder: ``rows`` (runs.csv, one dict of strings per run, sorted by run) and ``meta``
    (sweep.json)."""

    folder: Path
    meta: dict
    rows: list[dict]
    _sweep: Sweep | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return str(self.meta.get("name", self.folder.name))

    def row(self, run: int) -> dict:
        """runs.csv's row of run ``run`` (KeyError if the table has none)."""
        for r in self.rows:
            if r.get("run") == str(run):
                return r
        raise KeyError(f"the table has no run {run}")

    def task(self, run: int) -> TaskSpec:
        """Run ``run``'s task: its case file if the sweep kept one, else built from the sweep. SweepError says
        why it cannot be (the task file moved or changed since the sweep)."""
        case = self.row(run).get("case") or ""
        if case:
            path = self.folder / case
            if path.is_file():
                return load_task(path)
        return self.sweep().spec(run)[1]

    def sweep(self) -> Sweep:
        """The sweep, made again from sweep.json (once)."""
        if self._sweep is None:
            self._sweep = _remake(self.folder, self.meta)
        return self._sweep


def open_sweep(folder: str | Path) -> SweepFolder:
    """Read a sweep's folder. TaskError names what is missing or unreadable."""
    folder = Path(folder)
    meta = read_meta(folder)
    if not isinstance(meta, dict):
        raise TaskError([Issue(str(folder / "sweep.json"), "missing or not a sweep's description")])
    try:
        with open(folder / "runs.csv", newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise TaskError([Issue(str(folder / "runs.csv"), f"cannot be read ({e})")]) from None
    if rows and "run" not in rows[0]:
        raise TaskError([Issue(str(folder / "runs.csv"), "has no 'run' column: not a sweep's table")])
    rows.sort(key=lambda r: int(r["run"]) if r.get("run", "").isdigit() else -1)
    return SweepFolder(folder, meta, rows)


def _remake(folder: Path, meta: dict) -> Sweep:
    task = Path(str(meta.get("task", "")))
    found = next((p for p in (task, folder / task, folder.parent / task) if p.is_file()), None)
    if found is None:
        raise SweepError([Issue(f"{folder / 'sweep.json'}.task", f"the sweep's task file '{task}' is not found (from "
                                                                 "here or beside the sweep's folder): only the runs "
                                                                 "kept as case files can be replayed")])
    try:
        vary = [(v["name"], v["dist"]) for v in meta.get("vary", [])]
        sweep = make_sweep(found, vary, runs=int(meta["runs_per_cell"]), seed=int(meta["seed"]),
                           truth="prior" if meta.get("truth", "prior") != "file" else "file",
                           noise=str(meta.get("noise", "per-run")), plant=meta.get("plant"),
                           kpis=meta.get("kpis", []), worst_by=str(meta.get("worst_by") or ""),
                           require=[str(r).replace(" ", "") for r in meta.get("require", [])],
                           name=meta.get("name"), check=False)
    except (KeyError, TypeError, ValueError) as e:
        raise SweepError([Issue(str(folder / "sweep.json"), f"cannot be read as a sweep ({e})")]) from None
    if meta.get("task_text_sha256") and _sha(sweep.document) != meta["task_text_sha256"]:
        raise SweepError([Issue(str(found), "was changed after the sweep ran (its hash is not sweep.json's): "
                                            "only the runs kept as case files can be replayed")])
    return sweep


__all__ = ["SweepFolder", "is_sweep_folder", "open_sweep"]
