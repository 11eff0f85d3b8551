"""A sweep's folder as a table of runs (``taskspec gui --replay SWEEP_DIR``): pick a row and it is
replayed below the table.

The table is ``runs.csv``: per run its success, outcome, final or error phase and the first KPIs. A
picked run is simulated again, headless, from its task (its case file, or built from the sweep:
run i is a pure function of the sweep and i: the core's sweep reopen module), into a folder of
the session's own (the sweep's folder is only read), and shown by a :class:`~.viewer.ReplayViewer`,
which replaces the previous run's. The simulation runs in a thread of its own: the page stays live,
and a second pick while one runs waits for it.
"""

from __future__ import annotations

import shutil
import tempfile
import threading
from pathlib import Path

from taskspec.solver import run_task
from taskspec.solver.inspect import SweepFolder, open_sweep

from .run import ReplayError, load_run
from .viewer import ReplayViewer

MAX_LISTED = 500
"""runs in the table and the picker (the rest by number)"""
KPI_COLUMNS = 3
KPI_PREFIXES = ("peak_force.", "max_error.", "final_error.", "rms_force.", "nees.")
"""the KPI columns of runs.csv, in the order the table shows the first of them (the sweep's own --kpi first)"""


class SweepBrowser:
    """The page of a sweep's folder (see the module docstring)."""

    def __init__(self, server, folder: str | Path):
        self.server = server
        self.sweep: SweepFolder = open_sweep(folder)
        self.viewer: ReplayViewer | None = None
        self.shown: int | None = None
        """the run replayed now"""
        self._work = Path(tempfile.mkdtemp(prefix="taskspec-sweep-replay-"))
        self._lock = threading.Lock()
        self._runs: dict[int, Path] = {}
        self._busy = threading.Lock()
        self._build_gui()

    # ------------------------------------------------------------------ the table

    def _kpis(self) -> list[str]:
        rows = self.sweep.rows
        if not rows:
            return []
        chosen = [k for k in self.sweep.meta.get("kpis", []) if k in rows[0]]
        found = [k for k in rows[0] if k.startswith(KPI_PREFIXES) and k not in chosen]
        return (chosen + found)[:KPI_COLUMNS]

    def table_markdown(self) -> str:
        """The runs as a markdown table (at most :data:`MAX_LISTED`)."""
        rows, kpis = self.sweep.rows, self._kpis()
        varied = [v["name"] for v in self.sweep.meta.get("vary", [])][:2]
        head = ["run", "success", "outcome", "phase", *varied, *kpis]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in rows[:MAX_LISTED]:
            phase = r.get("error_phase") or r.get("final_phase") or ""
            cells = [r.get("run", ""), "yes" if r.get("success") == "True" else "no", r.get("outcome", ""), phase,
                     *[_short(r.get(v, "")) for v in varied], *[_short(r.get(k, "")) for k in kpis]]
            lines.append("| " + " | ".join(cells) + " |")
        more = len(rows) - MAX_LISTED
        if more > 0:
            lines.append(f"\n… and {more} more runs: give a run's number")
        return "\n".join(lines)

    def label(self, r: dict) -> str:
        verdict = "success" if r.get("success") == "True" else (r.get("error_phase") or r.get("outcome") or "failure")
        return f"run {r.get('run')}: {verdict}"

    def _build_gui(self) -> None:
        gui, s = self.server.gui, self.sweep
        ok = sum(r.get("success") == "True" for r in s.rows)
        self.header = gui.add_markdown(f"**sweep** {s.name} · {len(s.rows)} runs · {ok} succeeded · `{s.folder}`")
        with gui.add_folder("runs", expand_by_default=True):
            self.table = gui.add_markdown(self.table_markdown())
        labels = [self.label(r) for r in s.rows[:MAX_LISTED]] or ["(no runs)"]
        self.picker = gui.add_dropdown("replay run", labels, hint="a run of the table: simulated again and replayed")
        self.picker.on_update(lambda _: self.pick(self.picker.value))
        last = max((int(r["run"]) for r in s.rows), default=0)
        self.number = gui.add_number("run number", 0, min=0, max=max(last, 0), step=1)
        self.go = gui.add_button("Replay run number")
        self.go.on_click(lambda _: self._start(int(self.number.value)))
        self.status = gui.add_markdown("pick a run to replay it")

    # ------------------------------------------------------------------ replay

    def pick(self, label: str) -> None:
        """The picker's choice: the run its label names."""
        if label.startswith("run ") and ":" in label:
            self._start(int(label[4:label.index(":")]))

    def _start(self, run: int) -> None:
        threading.Thread(target=self._replay_safely, args=(run,), name="taskspec-sweep-replay", daemon=True).start()

    def _replay_safely(self, run: int) -> None:
        try:
            self.replay(run)
        except Exception as e:  # the page never dies: it says why
            self.status.content = f"⛔ run {run}: {e}"

    def replay(self, run: int) -> ReplayViewer:
        """Simulate run ``run`` again (once per session) and show it in place of the previous run."""
        with self._busy:
            try:
                self.sweep.row(run)
            except KeyError:
                raise ReplayError(f"the table has no run {run}") from None
            out = self._runs.get(run)
            if out is None:
                self.status.content = f"simulating run {run} …"
                spec = self.sweep.task(run)
                out = self._work / f"run_{run:07d}"
                run_task(spec, out, plots=False, progress=False)
                self._runs[run] = out
            loaded = load_run(out)
            with self._lock:
                if self.viewer is not None:
                    self.viewer.close()
                self.viewer = ReplayViewer(self.server, [loaded], title=f"run {run}")
                self.shown = run
            row = self.sweep.row(run)
            self.status.content = f"run {run}: {self.label(row).split(': ', 1)[1]} · {loaded.ticks} ticks"
            return self.viewer

    def stop(self) -> None:
        with self._lock:
            if self.viewer is not None:
                self.viewer.stop()
        shutil.rmtree(self._work, ignore_errors=True)


def _short(v: str) -> str:
    try:
        return f"{float(v):.4g}"
    except ValueError:
        return v


__all__ = ["SweepBrowser"]
