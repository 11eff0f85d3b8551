"""Sweeps as files of their own: ``{"format": 1, "sweeps": [...]}``, checked like task files.

    {
      "format": 1,
      "sweeps": [
        {
          "name": "peg_sigma_radius",
          "task": "../templates/peg_in_hole.json",       (relative to this file's folder)
          "runs": 20,                                     (per grid cell)
          "seed": 1,
          "vary": {"sigma": "grid(0.001, 0.002, 0.003)",
                   "offset_x": "normal(0, sigma)",
                   "search_radius": "linspace(0.01, 0.02, 3)"},
          "kpis": ["peak_force.surface", "time_to_success"],
          "worst_by": "peak_force.surface"
        }
      ]
    }

Each sweep's fields are ``taskspec sweep``'s options (``truth``, ``noise``, ``plant``, ``cases``,
``worst``). A file of several sweeps writes each into ``OUT/<name>/``. Errors name their JSON path:
``sweeps[0].vary.offset_x: normal(0, -1): sigma must be >= 0 (got -1)``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..spec.errors import Issue
from .definition import MAX_RUNS, MAX_SEED, Sweep, SweepError, make_sweep

MAX_FILE_BYTES = 1 << 20


class SweepEntry(BaseModel):
    """One sweep of a sweep file: its task, runs, seed, what varies and how, what it reports."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.\-]{0,63}$")
    task: str = Field(min_length=1, description="the task or template file, relative to the sweep file's folder")
    runs: int = Field(ge=1, le=MAX_RUNS, description="runs per grid cell")
    seed: int = Field(0, ge=0, le=MAX_SEED)
    vary: dict[str, str | float | int | bool] = Field(default_factory=dict, description="NAME -> distribution, in order")
    truth: Literal["prior", "file"] = "prior"
    noise: Literal["per-run", "fixed"] = "per-run"
    plant: str | None = None
    kpis: list[str] = Field(default_factory=list)
    worst_by: str = ""
    require: list[str] = Field(default_factory=list, description="success also asks these: 'KPI <= VALUE'")
    cases: int = Field(100, ge=0, le=100_000, description="at most this many failed runs get a case file")
    worst: int = Field(5, ge=0, le=1000, description="the worst runs listed (and saved as cases)")


class SweepFile(BaseModel):
    """A sweep file: ``format`` 1 and its ``sweeps``."""

    model_config = ConfigDict(extra="forbid")

    format: Literal[1] = 1
    sweeps: list[SweepEntry] = Field(min_length=1)


def is_sweep_file(path: str | Path) -> bool:
    """Whether the file looks like a sweep file (a ``"sweeps"`` key near its start), not a task."""
    try:
        with open(path, "rb") as f:
            head = f.read(1 << 16)
    except OSError:
        return False
    return b'"sweeps"' in head


def load_sweeps(path: str | Path) -> list[Sweep]:
    """Every sweep of a sweep file, each bound to its task and checked; SweepError lists every problem."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise SweepError([Issue(str(path), f"cannot read: {e.strerror or e}")]) from None
    if len(raw) > MAX_FILE_BYTES:
        raise SweepError([Issue(str(path), f"larger than {MAX_FILE_BYTES >> 10} KiB: not a sweep file")])
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        raise SweepError([Issue(str(path), f"not JSON: {e}")]) from None
    try:
        doc = SweepFile.model_validate(data)
    except ValidationError as e:
        raise SweepError([Issue(".".join(str(p) if isinstance(p, str) else f"[{p}]" for p in err["loc"])
                                .replace(".[", "["), err["msg"]) for err in e.errors()]) from None
    names = [s.name for s in doc.sweeps]
    issues: list[Issue] = [Issue(f"sweeps[{i}].name", f"duplicate name '{n}'") for i, n in enumerate(names)
                           if n in names[:i]]
    out: list[Sweep] = []
    for i, s in enumerate(doc.sweeps):
        task = (path.parent / s.task)
        try:
            out.append(make_sweep(task, s.vary, runs=s.runs, seed=s.seed, truth=s.truth, noise=s.noise, plant=s.plant,
                                  kpis=s.kpis, worst_by=s.worst_by, name=s.name, max_cases=s.cases, worst_count=s.worst,
                                  require=s.require, where=f"sweeps[{i}].vary"))
        except SweepError as e:
            issues.extend(Issue(x.path if x.path.startswith("sweeps[") else f"sweeps[{i}]" +
                                (f" ({x.path})" if x.path else ""), x.message) for x in e.issues)
    if issues:
        raise SweepError(issues, source=str(path))
    return out


__all__ = ["SweepEntry", "SweepFile", "is_sweep_file", "load_sweeps"]
