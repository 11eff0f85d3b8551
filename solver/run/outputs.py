"""Writing a run's outputs into its folder, so that what is there is always
this run's, whole or marked partial.

- **The previous run's outputs go first.** Before a run (``taskspec run``
  calls :func:`set_aside` before it simulates; :func:`write_outputs` does it
  itself otherwise) the files an earlier run wrote there (``log.npz``,
  ``log.csv``, ``summary.json``, and the files its summary lists) and the
  files this run will write are moved into ``.taskspec-previous/``; nothing
  else in the folder is touched. That folder is removed as soon as this
  run's first ``summary.json`` stands; if not even that can be written (a
  full disk), the previous outputs are put back as they were.
- **Every file is written to a temporary name and renamed**, so none is
  ever half-written under its own name.
- **Order**: ``log.npz``, then ``summary.json`` with ``"complete": false``
  and the files still ``pending``, then ``log.csv``, the plots, and
  ``summary.json`` again with ``"complete": true`` and the ``files`` written.
  A summary that says ``"complete": false`` (and ``write_error``, or
  ``not_written``) is a partial set.
- **Signals** (see :mod:`.signals`): with a guard, a signal during a write
  is held until the file is renamed; the writer then stops, writes the
  summary (outcome ``interrupted``, with the signal, even if the run itself
  had completed) and returns. The plots, the slow part, may be cut short
  at any point. Without a guard (a library caller), a KeyboardInterrupt
  while writing is recorded the same way, then raised again.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np

from ..spec.assets import task_folder
from ..spec.taskfile import dumps
from .plots import draw_plots, plot_names
from .report import csv_columns
from .signals import NoGuard, interrupt_signal, signal_name
from .summary import json_safe, summarize

SET_ASIDE = ".taskspec-previous"
"""the folder, inside the output folder, the previous run's outputs are moved into"""
FIXED_NAMES = ("log.npz", "task.json", "log.csv", "summary.json")
_OUR_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]{0,250}\.(png|npz|csv|json)")
"""a name a summary may list that taskspec could have written (no folders, nothing hidden)"""
MAX_SUMMARY_READ = 16 * 2**20


class OutputError(OSError):
    """The outputs could not be written (a full disk, a folder that went away). ``restored``: the previous
    run's outputs were put back as they were; else what was written is marked partial in summary.json."""

    def __init__(self, message: str, err: int | None = None, *, restored: bool = False):
        super().__init__(err, message)
        self.restored = restored

    def __str__(self) -> str:
        return self.strerror or ""


def coordinate_names(model) -> tuple[list[str], list[str]]:
    """The q and qdot column names of a model: '<joint>' (or '<joint>:<i>' for joints of several coordinates)."""
    qn, vn = [], []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        name = model.names[j]
        qn += [name] if jm.nq == 1 else [f"{name}:{i}" for i in range(jm.nq)]
        vn += [name] if jm.nv == 1 else [f"{name}:{i}" for i in range(jm.nv)]
    return qn, vn


def write_csv(log, f) -> None:
    """log.csv: t, q, qdot (qddot, tau), every constraint's columns, sensing, phase and solver columns."""
    a = log.arrays
    cols = [a["t"][:, None]]
    names = ["t"]
    qn, vn = coordinate_names(log.task.model)
    cols += [a["q"], a["qdot"]]
    names += [f"q[{n}]" for n in qn] + [f"qdot[{n}]" for n in vn]
    for key in ("qddot", "tau"):
        if key in a:
            cols.append(a[key])
            names += [f"{key}[{n}]" for n in vn]
    for c in log.task.constraints:
        for key in ("z", "z_d", "error", "F", "F_true", "F_d"):
            k = f"{c.name}/{key}"
            if k in a:
                cols.append(a[k])
                names += [f"{k}[{x}]" for x in c.coords]
        k = f"{c.name}/deformation"
        if k in a:  # a compliant contact's mount: 6 in f2's axes, or one per coordinate
            cols.append(a[k])
            f2 = c.mount_real is not None and c.mount_real.frame == "f2"
            names += [f"{k}[{x}]" for x in (("dx", "dy", "dz", "rx", "ry", "rz") if f2 else c.coords)]
    more, more_names = csv_columns(log)  # sensing and estimation (U/, S/, E/, z_true)
    cols += more
    names += more_names
    for key in ("phase", "solver/time_us", "solver/status", "solver/flags"):
        if key in a:
            cols.append(a[key][:, None].astype(float))
            names.append(key)
    np.savetxt(f, np.hstack(cols), delimiter=",", header=",".join(names), comments="", fmt="%.9g")


def npz_arrays(log) -> dict[str, np.ndarray]:
    """What log.npz holds: the log arrays and, per measured_by constraint C, ``C/no_reading`` (T, k) bool."""
    out = dict(log.arrays)
    unread = getattr(log, "unread", None)
    if unread is not None:
        measured = {c.name for c in log.task.spec.constraints if c.measured_by}
        for c in log.task.constraints:
            if c.name in measured and c.force_slice is None:
                out[f"{c.name}/no_reading"] = unread[:, c.rows]
    return out


def atomic_write(path: Path, write) -> Path:
    """``write(file)`` into a temporary file beside ``path``, then rename: an interrupted or failed write
    never leaves a half-written output."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        if os.path.lexists(tmp):
            tmp.unlink()
    return path


# --------------------------------------------------------------------------- the previous run's outputs


def _listed(out: Path) -> set[str]:
    """The names the summary.json in ``out`` lists as written or pending (only names taskspec writes)."""
    f = out / "summary.json"
    try:
        if not f.is_file() or f.stat().st_size > MAX_SUMMARY_READ:
            return set()
        data = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return set()
    names: set[str] = set()
    if isinstance(data, dict):
        for key in ("files", "pending", "not_written", "plots"):
            items = data.get(key)
            if isinstance(items, (list, dict)):
                names |= {n for n in items if isinstance(n, str) and _OUR_NAME.fullmatch(n)}
    return names


class SetAside:
    """The previous run's outputs, moved out of the way (see the module docstring)."""

    def __init__(self, out: Path, folder: Path, moved: list[str]):
        self.out, self.folder, self.moved = out, folder, moved

    def discard(self) -> None:
        """This run's summary stands: the previous outputs go."""
        if self.moved:
            shutil.rmtree(self.folder, ignore_errors=True)
            self.moved = []

    def restore(self) -> bool:
        """Put the previous outputs back (nothing of this run stands); True if there were any."""
        back = False
        for n in self.moved:
            try:
                os.replace(self.folder / n, self.out / n)
                back = True
            except OSError:
                pass
        self.moved = []
        shutil.rmtree(self.folder, ignore_errors=True)
        return back


def set_aside(out: str | os.PathLike, names=(), task=None) -> SetAside:
    """Move the outputs of a previous run in ``out`` (the fixed names, what its summary lists, and
    ``names`` and the plots of ``task``: what this run may write) into ``out/.taskspec-previous/``; where
    that folder cannot be made, delete them. A stale ``.taskspec-previous`` (of a run killed before it
    ended) is removed."""
    out = Path(out)
    if task is not None:
        names = list(names) + plot_names(task).files(task)
    folder = out / SET_ASIDE
    if folder.is_symlink() or folder.is_file():
        folder.unlink()
    elif folder.exists():
        shutil.rmtree(folder, ignore_errors=True)
    wanted = set(FIXED_NAMES) | _listed(out) | {n for n in names if _OUR_NAME.fullmatch(n)}
    for n in wanted:  # our own temporary files of a run that was killed
        tmp = out / f".{n}.tmp"
        if os.path.lexists(tmp):
            tmp.unlink()
    present = sorted(n for n in wanted if os.path.lexists(out / n) and not (out / n).is_dir())
    moved: list[str] = []
    if present:
        try:
            folder.mkdir()
        except OSError:
            for n in present:
                (out / n).unlink()
            return SetAside(out, folder, [])
        for n in present:
            os.replace(out / n, folder / n)
            moved.append(n)
    return SetAside(out, folder, moved)


# --------------------------------------------------------------------------- writing


class _Writer:
    """The files of one run's outputs, one atomic write after another, and the summary that lists them."""

    def __init__(self, out: Path, summary: dict, planned: list[str], guard):
        self.out, self.summary, self.planned, self.guard = out, summary, planned, guard
        self.written: list[str] = []
        self.summary_written = False
        self.seen = len(guard.received)
        self.stop_signal: int | None = None
        self.stopped_at: str | None = None

    def new_signal(self) -> int | None:
        """A signal received since the writing began (the first of them), else None."""
        return self.guard.received[self.seen] if len(self.guard.received) > self.seen else None

    def file(self, name: str, write, *, always: bool = False) -> bool:
        """Write one file unless a signal came (``always``: even then); True if written."""
        if self.stopping(name) and not always:
            return False
        atomic_write(self.out / name, write)
        self.written.append(name)
        return True

    def stopping(self, name: str) -> bool:
        if self.stop_signal is None:
            s = self.new_signal()
            if s is not None:
                self.interrupt(s, name)
        return self.stop_signal is not None

    def interrupt(self, signum: int, at: str) -> None:
        """A signal stopped the writing before ``at``: the summary says so, whatever the run's outcome."""
        if self.stop_signal is not None:
            return
        self.stop_signal, self.stopped_at = signum, at
        s, name = self.summary, signal_name(signum)
        if s["outcome"] != "interrupted":
            s["outcome_of_run"], s["outcome_line_of_run"] = s["outcome"], s["outcome_line"]
            s["outcome"], s["exit_code"], s["signal"] = "interrupted", 128 + signum, name
            s["reason"] = f"interrupted by {name} while writing the outputs ({at}); the run itself had ended: " \
                          f"{s['outcome_line']}"
            s["outcome_line"] = f"interrupted: {s['reason']}"
        else:
            s["interrupted_again"] = f"{name} while writing the outputs ({at})"

    def write_summary(self, *, final: bool, error: str | None = None) -> None:
        s = self.summary
        # every planned name was moved aside before this run: one that exists now is this run's (a plot
        # renamed into place just before a signal stopped the drawing, too)
        self.written = [n for n in self.planned if n in self.written or os.path.lexists(self.out / n)]
        s["files"] = sorted(self.written)
        pending = [n for n in self.planned if n not in self.written]
        s.pop("pending", None)
        s.pop("not_written", None)
        if final:
            s["complete"] = not pending and error is None and self.stop_signal is None
            if pending:
                s["not_written"] = pending
        else:
            s["complete"] = False
            s["pending"] = pending
        if error is not None:
            s["write_error"] = error
        text = json.dumps(json_safe(s), indent=2, allow_nan=False) + "\n"
        atomic_write(self.out / "summary.json", lambda f: f.write(text.encode()))
        self.summary_written = True


def write_outputs(log, out_dir: str | os.PathLike, *, plots: bool = True, guard=None,
                  aside: SetAside | None = None) -> dict:
    """Write log.npz, summary.json, log.csv and the plots of ``log`` into ``out_dir`` (see the module
    docstring); returns the summary (``outcome``, ``exit_code``, ``files``, ``complete``...).

    ``guard``: the :class:`~.signals.SignalGuard` of the run (signals held during each write);
    ``aside``: the previous outputs already moved out of the way by :func:`set_aside` (else done here).
    Raises :class:`OutputError` when a file cannot be written (after restoring the previous outputs
    if nothing of this run could be, else after marking the summary partial)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    guard = guard if guard is not None else NoGuard()
    names = plot_names(log.task)
    draw = plots and len(log.arrays["t"]) > 0
    planned = ["log.npz", "task.json", "log.csv"] + (names.files(log.task) if draw else [])
    if aside is None:
        aside = set_aside(out, planned)
    summary = summarize(log)
    summary["plots"] = names.summary(log.task) if draw else {}
    task_text = dumps(log.task.spec)
    # what a replay needs to show this run again: the task as run (task.json), the folder its relative
    # robot and mesh paths are looked up in, and the hash that tells a later edit of the task apart
    folder = task_folder(log.task.spec)
    summary["task_folder"] = str(Path(folder).resolve()) if folder is not None else None
    summary["task_sha256"] = hashlib.sha256(task_text.encode()).hexdigest()
    w = _Writer(out, summary, planned, guard)
    guard.hold()
    try:
        _write_all(log, out, w, names, draw, aside, guard, task_text)
    except KeyboardInterrupt as e:  # no guard, or one that was released: recorded, then raised again
        w.interrupt(interrupt_signal(e), "writing")
        try:
            w.write_summary(final=True)
        except OSError:
            pass
        aside.discard()
        raise
    except OSError as e:
        raise _failed(e, out, w, aside) from None
    return summary


def _write_all(log, out: Path, w: _Writer, names, draw: bool, aside: SetAside, guard, task_text: str) -> None:
    w.file("log.npz", lambda f: np.savez_compressed(f, **npz_arrays(log)), always=True)  # the log comes first
    atomic_write(out / "task.json", lambda f: f.write(task_text.encode()))  # with the log, whatever came
    w.written.append("task.json")
    w.write_summary(final=False)
    aside.discard()
    w.file("log.csv", lambda f: write_csv(log, f))
    if draw and not w.stopping("the plots"):
        guard.release()
        try:
            draw_plots(log, out, names, lambda name: w.written.append(name))
        except KeyboardInterrupt as e:
            guard.hold()
            w.interrupt(interrupt_signal(e), "the plots")
        finally:
            guard.hold()
    w.stopping("summary.json")
    w.write_summary(final=True)


def _failed(e: OSError, out: Path, w: _Writer, aside: SetAside) -> OutputError:
    why = e.strerror or str(e)
    where = f"'{e.filename}'" if e.filename else f"'{out}'"
    if not w.summary_written:  # nothing of this run stands: back to the previous outputs
        for n in w.written:
            try:
                (out / n).unlink()
            except OSError:
                pass
        restored = aside.restore()
        return OutputError(f"cannot write the outputs into '{out}' ({where}: {why}); nothing of this run was kept"
                           + ("; the previous run's outputs are left as they were" if restored else ""),
                           e.errno, restored=True)
    try:
        w.write_summary(final=True, error=f"{where}: {why}")
        marked = "summary.json marks them partial (\"complete\": false, \"write_error\")"
    except OSError:
        marked = "the summary.json written before marks them partial (\"complete\": false, \"pending\")"
    done = ", ".join(sorted(w.written)) or "none"
    hint = "; the disk is full" if e.errno == errno.ENOSPC else ""
    return OutputError(f"cannot write all the outputs into '{out}' ({where}: {why}{hint}); written: {done}; "
                       f"{marked}", e.errno)


__all__ = ["FIXED_NAMES", "OutputError", "SET_ASIDE", "SetAside", "atomic_write", "coordinate_names", "npz_arrays",
           "set_aside", "write_csv", "write_outputs"]
