"""A sweep's folder: one file per finished run, written atomically, and the table built from them.

    DIR/sweep.json          what the sweep is (a resumed sweep must be the same one)
    DIR/runs/r0000017.json  run 17's row, written when it finished (temporary file + rename)
    DIR/runs.csv            the table, one row per finished run, sorted by run (always)
    DIR/runs.parquet        the same table, when pyarrow is installed (``taskspec[ray]`` brings it)
    DIR/cases/run_0000017.json  the task of a failed or worst run, a plain task file

The run files are the truth: a sweep stopped by Ctrl-C, a kill or a crash loses only the runs in
flight, and ``--resume`` runs exactly the indices without a file. The table and the report are
rebuilt from the run files at every stop.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
from pathlib import Path

from ..run.outputs import atomic_write

_RUN = re.compile(r"^r(\d{7,})\.json$")
FIRST = ["run", "cell", "rep"]
OUTCOME = ["success", "task_success", "unmet", "outcome", "final_phase", "error_phase", "exit_code", "time_to_success", "ticks", "duration_s",
           "non_optimal_ticks"]
LAST = ["wall_s", "message", "case"]
KPI_ORDER = ("peak_force.", "rms_force.", "final_error.", "max_error.", "nees.", "status.")


class RunStore:
    """The run files of a sweep folder."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.dir = self.out / "runs"

    def path(self, index: int) -> Path:
        return self.dir / f"r{index:07d}.json"

    def write(self, row: dict) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        text = json.dumps(row, allow_nan=False, sort_keys=True).encode()
        atomic_write(self.path(int(row["run"])), lambda f: f.write(text))

    def done(self) -> set[int]:
        if not self.dir.is_dir():
            return set()
        return {int(m.group(1)) for m in map(_RUN.match, os.listdir(self.dir)) if m}

    def rows(self) -> list[dict]:
        out = []
        for i in sorted(self.done()):
            try:
                out.append(json.loads(self.path(i).read_text()))
            except (OSError, ValueError):
                continue  # (cannot happen with atomic writes; a hand-edited file is skipped, not fatal)
        return out

    def clean(self) -> None:
        """Remove the temporary files of writes a kill cut short."""
        if self.dir.is_dir():
            for name in os.listdir(self.dir):
                if name.endswith(".tmp"):
                    (self.dir / name).unlink(missing_ok=True)


def columns(rows: list[dict], varied: list[str]) -> list[str]:
    """The table's columns: index, varied quantities, outcome, KPIs (grouped by kind), then time and message."""
    keys: dict[str, None] = {}
    for r in rows:
        keys.update(dict.fromkeys(r))
    fixed = FIRST + varied + OUTCOME + LAST
    outcome = [c for c in OUTCOME if c in keys or c not in ("task_success", "unmet")]
    kpis = sorted((k for k in keys if k not in fixed),
                  key=lambda k: (next((i for i, p in enumerate(KPI_ORDER) if k.startswith(p)), len(KPI_ORDER)), k))
    return FIRST + varied + outcome + kpis + LAST


def write_table(out: Path, rows: list[dict], varied: list[str]) -> list[str]:
    """runs.csv (and runs.parquet with pyarrow); the file names written."""
    cols = columns(rows, varied)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else r.get(c) for c in cols])
    data = buf.getvalue().encode()
    atomic_write(out / "runs.csv", lambda f: f.write(data))
    written = ["runs.csv"]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    schema = _schema(pa, rows, cols)
    text = {f.name for f in schema if f.type == pa.string()}
    table = pa.Table.from_pylist([{c: _cell(r.get(c), c in text) for c in cols} for r in rows], schema=schema)
    atomic_write(out / "runs.parquet", lambda f: pq.write_table(table, f))
    return written + ["runs.parquet"]


def table_kind() -> str:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return "runs.csv (pyarrow is not installed: no runs.parquet)"
    return "runs.parquet and runs.csv"


def _cell(v, text: bool):
    if v is None or not text:
        return v
    return ("true" if v else "false") if isinstance(v, bool) else str(v)


def _schema(pa, rows: list[dict], cols: list[str]):
    """A column's type from its values: bool, int, float (int and float together: float), else string."""
    fields = []
    for c in cols:
        vals = [r.get(c) for r in rows if r.get(c) is not None]
        if vals and all(isinstance(v, bool) for v in vals):
            t = pa.bool_()
        elif vals and all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
            t = pa.int64()
        elif vals and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            t = pa.float64()
        else:
            t = pa.string()
        fields.append(pa.field(c, t))
    return pa.schema(fields)


def read_meta(out: Path) -> dict | None:
    p = Path(out) / "sweep.json"
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return None


def write_meta(out: Path, meta: dict) -> None:
    text = (json.dumps(meta, indent=2, allow_nan=False) + "\n").encode()
    atomic_write(Path(out) / "sweep.json", lambda f: f.write(text))


__all__ = ["RunStore", "columns", "read_meta", "table_kind", "write_meta", "write_table"]
