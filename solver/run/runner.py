"""The headless runner: simulate a task file and write what happened.

Outputs in ``out_dir``:

- ``log.npz``: ``t`` (T,), ``q`` (T, nq), ``qdot`` (T, nv) (and ``qddot``, and
  ``tau`` in torque mode); per constraint C
  ``C/z``, ``C/z_d``, ``C/error`` (T, k) in the order of its coordinates; per
  force constraint ``C/F``, ``C/F_true``, ``C/F_d`` (T, k); ``solver/time_us``,
  ``solver/status``, ``solver/flags`` (T,).
- ``log.csv``: the same columns for spreadsheets.
- ``summary.json``: ``outcome`` ('ok', 'error' or 'interrupted', with the
  ``reason``); per constraint final and max absolute error; forces; solver
  statistics (median/p99 tick time, non-optimal ticks); real-time factor.
- PNG plots: ``<C>.png`` (z against z_d), ``forces.png`` (the paper's Fig. 4
  for force tasks).

Row n of the log is tick n: the state q at t = n dt, what the controller saw
(z, F_m) and what it commanded (qdot).

A run that cannot finish still leaves a valid log of what it did: a
non-finite command or state stops it (outcome 'error', the tick, t and the
cause in ``reason``; the log holds the finite ticks before it), and so does
Ctrl-C (outcome 'interrupted'). Every file is written atomically.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..compile.task import CompiledTask, compile_task
from ..spec.errors import Issue, TaskError
from .report import csv_columns, estimator_plots, summarize_sensing
from .recorder import Recorder
from .simulation import Simulation
from ..plants.base import Plant
from ..spec.task import TaskSpec
from ..control.status import Flag, Status


@dataclass
class RunLog:
    """Arrays of a run, one row per tick (see module docstring)."""

    task: CompiledTask
    arrays: dict[str, np.ndarray]
    wall_s: float
    messages: list[tuple[float, str]]
    events: list[dict] = field(default_factory=list)
    """phase transitions: tick, t, from, to, monitor"""
    finished: tuple[str, str] | None = None
    """('success' | 'failure', message) if the run ended in a final or error phase"""
    outcome: str = "ok"
    """'ok' (every tick ran), 'error' (stopped: a non-finite command or state) or 'interrupted' (Ctrl-C);
    the arrays hold the ticks done before it stopped, all finite"""
    reason: str = ""
    """why the run stopped early: the tick, t and the cause"""
    plant: str = "kinematic"
    """the name of the plant it ran on"""

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    @property
    def realtime_factor(self) -> float:
        t = self.arrays["t"]
        sim_s = len(t) * self.task.dt
        return sim_s / self.wall_s if self.wall_s > 0 else math.inf


def run_ticks(task: CompiledTask, duration: float | None = None) -> int:
    """The number of ticks of a run of ``duration`` seconds (default: the task's)."""
    duration = task.spec.control.duration if duration is None else duration
    return max(1, int(round(duration / task.dt)))


def log_bytes_per_tick(task: CompiledTask) -> int:
    """What one tick of the runner's log takes in memory (the Recorder preallocates every row)."""
    nq, nv, nr, nf = task.model.nq, task.nv, task.n_rows, task.n_force
    floats = 2 + nq + nv * (1 + len(task.mode.logs)) + 3 * nr + 3 * nf
    return 8 * floats + 4


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_run_length(task: CompiledTask, duration: float | None = None, *, where: str = "control.duration",
                     max_ticks: int | None = None) -> list[Issue]:
    """A run is at most control.max_ticks ticks, and its log must fit in memory."""
    T = run_ticks(task, duration)
    limit = task.spec.control.max_ticks if max_ticks is None else max_ticks
    shown = task.spec.control.duration if duration is None else duration
    if T > limit:
        return [Issue(where, f"{shown:g} s at dt = {task.dt:g} s is {T:.4g} ticks, more than the maximum of {limit} "
                             "(control.max_ticks, or `taskspec run --max-ticks`)")]
    need, avail = T * log_bytes_per_tick(task), _available_memory()
    if avail is not None and need > 0.8 * avail:
        return [Issue(where, f"{shown:g} s is {T:.4g} ticks: their log needs {need / 2**30:.3g} GiB, more than the "
                             f"{avail / 2**30:.3g} GiB of memory available; run a shorter duration")]
    return []


_CHECK_EVERY = 1024
"""ticks between two finiteness checks of the whole log rows (the state is checked every tick)"""


def _first_bad(rec: Recorder, lo: int, hi: int, names: dict[str, list[str]]) -> tuple[int, str] | None:
    """The first row in [lo, hi) of the recorder with a non-finite number, and what it is."""
    if hi <= lo:
        return None
    found = None
    for key in ("q", "qdot", "qddot", "tau", "z", "z_d", "error", "F", "F_true", "F_d"):
        a = getattr(rec, key, None)
        if a is None or not a.size:
            continue
        seg = a[lo:hi]
        ok = np.isfinite(seg)
        if ok.all():
            continue
        rows = np.flatnonzero(~ok.reshape(len(seg), -1).all(axis=1))
        n = lo + int(rows[0])
        if found is None or n < found[0]:
            col = int(np.flatnonzero(~np.isfinite(a[n]))[0])
            label = names.get(key, [])
            label = label[col] if col < len(label) else str(col)
            found = (n, f"{key} is {a[n, col]} at {label}")
    return found


def _labels(task: CompiledTask) -> dict[str, list[str]]:
    qn, vn = _coordinate_names(task.model)
    rows = [""] * task.n_rows
    for c in task.constraints:
        for j, x in zip(range(c.rows.start, c.rows.stop), c.coords):
            rows[j] = f"constraint '{c.name}', {x}"
    forces = [""] * task.n_force
    for c in task.constraints:
        if c.force_slice is not None:
            for j, x in zip(range(c.force_slice.start, c.force_slice.stop), c.coords):
                forces[j] = f"constraint '{c.name}', {x}"
    return {"q": qn, "qdot": vn, "qddot": vn, "tau": vn, "z": rows, "z_d": rows, "error": rows, "F": forces,
            "F_true": forces, "F_d": forces}


def simulate(task: CompiledTask | TaskSpec, *, duration: float | None = None, progress: bool | None = None,
             plant: str | Plant | None = None) -> RunLog:
    """Run ``duration`` seconds (default: the task's) on ``plant`` (a Plant, the name of a registered one, or
    None: the task file's ``plant``, default kinematic) and collect the log.

    Every tick's next state (q, qdot) is checked for finiteness, and the
    logged rows (commands, coordinates, forces) every few hundred ticks: a
    non-finite value stops the run with ``outcome`` 'error' and the log of
    the ticks before it. Ctrl-C stops it with ``outcome`` 'interrupted' and
    the log of the ticks done. Raises :class:`TaskError` if the run is longer
    than control.max_ticks or its log cannot fit in memory."""
    if isinstance(task, TaskSpec):
        task = compile_task(task)
    issues = check_run_length(task, duration)
    if issues:
        raise TaskError(issues)
    sim = Simulation(task, plant=plant)
    dt = task.dt
    T = run_ticks(task, duration)
    rec = Recorder(task, T)
    sim.recorders.append(rec)
    if progress is None:
        progress = sys.stderr.isatty()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=T, unit="tick", desc=task.spec.name, unit_scale=True, leave=False)
    chunk = max(1, T // 200)
    step = sim.step
    dot, finite = np.dot, math.isfinite
    outcome, reason, keep = "ok", "", None
    checked = 0
    wall0 = time.perf_counter()
    phased = sim.phases is not None
    try:
        for n in range(T):
            r = step()
            q, v = sim.q, sim.qdot
            if not (finite(dot(q, q)) and finite(dot(v, v))):  # NaN, inf, or beyond 1e154: stop here
                outcome = "error"
                keep, reason = _diverged(task, rec, checked, n, q, v, r)
                break
            if rec.count - checked >= _CHECK_EVERY:
                bad = _first_bad(rec, checked, rec.count, _labels(task))
                if bad is not None:
                    outcome, keep = "error", bad[0]
                    reason = _reason(task, bad[0], bad[1], None)
                    break
                checked = rec.count
            if bar is not None and n % chunk == 0:
                bar.update(chunk if n + chunk <= T else T - n)
            if phased and sim.finished is not None:  # a final or error phase ends the run
                break
        if outcome == "ok":  # the rows since the last check
            bad = _first_bad(rec, checked, rec.count, _labels(task))
            if bad is not None:
                outcome, keep = "error", bad[0]
                reason = _reason(task, bad[0], bad[1], None)
    except KeyboardInterrupt:
        outcome = "interrupted"
        bad = _first_bad(rec, checked, rec.count, _labels(task))
        keep = bad[0] if bad else rec.count
        reason = f"interrupted (Ctrl-C) at tick {keep} (t = {keep * dt:.6g} s)"
    wall = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    arrays = rec.arrays()
    if keep is not None and keep < len(arrays["t"]):
        arrays = {k: v[:keep] for k, v in arrays.items()}
    return RunLog(task, arrays, wall, list(rec.messages), list(sim.events), sim.finished, outcome, reason,
                  sim.plant.name)


def _diverged(task: CompiledTask, rec: Recorder, checked: int, n: int, q, v, r) -> tuple[int, str]:
    """(the ticks to keep, the reason) when tick n's next state is not finite: the first non-finite
    logged row since the last check, else the state itself, named by its joint."""
    labels = _labels(task)
    bad = _first_bad(rec, checked, rec.count, labels)
    if bad:
        return bad[0], _reason(task, bad[0], bad[1], r)
    cause = f"the state diverged (|q| = {np.linalg.norm(q):.3g}, |qdot| = {np.linalg.norm(v):.3g})"
    for key, a in (("q", q), ("qdot", v)):
        nonfinite = np.flatnonzero(~np.isfinite(a))
        if len(nonfinite):
            j = int(nonfinite[0])
            name = labels[key][j] if j < len(labels[key]) else str(j)
            cause = (f"integrating its command gives a non-finite {key}: {a[j]} at {name}"
                     + (f" (and {len(nonfinite) - 1} more)" if len(nonfinite) > 1 else ""))
            break
    return rec.count, _reason(task, n, cause, r)


def _reason(task: CompiledTask, n: int, cause: str, rec) -> str:
    msg = f"tick {n} (t = {n * task.dt:.6g} s): {cause}"
    if rec is not None and rec.message:
        msg += f"; the controller said: {rec.message}"
    return msg + "; stopped there"


def summarize(log: RunLog) -> dict:
    """What ``summary.json`` says of a run: outcome, per constraint the final and max errors, forces,
    solver statistics, real-time factor, phases and estimation."""
    task = log.task
    a = log.arrays
    T = len(a["t"])
    out: dict = {"task": task.spec.name, "plant": log.plant, "outcome": log.outcome, "duration_s": float(T * task.dt), "dt": task.dt,
                 "ticks": int(T), "constraints": {}}
    if log.reason:
        out["reason"] = log.reason
    for c in task.constraints:
        e = np.abs(a[f"{c.name}/error"])
        entry = {
            "coords": c.coords,
            "kind": c.kind,
            "final_abs_error": e[-1].tolist() if T else None,
            "max_abs_error": e.max(axis=0).tolist() if T else None,
        }
        if c.force_slice is not None and T:
            F, Fd, Ft = a[f"{c.name}/F"], a[f"{c.name}/F_d"], a[f"{c.name}/F_true"]
            entry.update({
                "final_force": Ft[-1].tolist(),
                "max_force": Ft.max(axis=0).tolist(),
                "final_abs_force_error": np.abs(Ft[-1] - Fd[-1]).tolist(),
                "max_abs_measured_force_error": np.abs(F - Fd).max(axis=0).tolist(),
            })
        out["constraints"][c.name] = entry
    us, st, fl = a["solver/time_us"], a["solver/status"], a["solver/flags"]
    out["solver"] = {
        "name": task.spec.control.solver,
        "tick_us_median": float(np.median(us)) if T else None,
        "tick_us_p99": float(np.percentile(us, 99)) if T else None,
        "non_optimal_ticks": int(np.count_nonzero(st != Status.OPTIMAL)),
        "status_counts": {Status(int(s)).label: int(np.count_nonzero(st == s)) for s in np.unique(st)},
        "qp_ticks": int(np.count_nonzero(fl & Flag.QP)),
        "retry_ticks": int(np.count_nonzero(fl & Flag.RETRY)),
        "retry_rescued_ticks": int(np.count_nonzero((fl & Flag.RETRY) & (st == Status.OPTIMAL))),
        "limit_active_ticks": int(np.count_nonzero(fl & Flag.LIMIT)),
        "singular_ticks": int(np.count_nonzero(fl & Flag.SINGULAR)),
        "infeasible_ticks": int(np.count_nonzero(fl & Flag.INFEASIBLE)),
    }
    if task.spec.phases:
        out["phases"] = phase_summary(log)
    sensing = summarize_sensing(log)
    if sensing is not None:
        out["estimation"] = sensing
    out["wall_s"] = log.wall_s
    out["realtime_factor"] = log.realtime_factor
    if log.messages:
        out["messages"] = [{"t": t, "message": m} for t, m in log.messages[:20]]
    return out


def phase_summary(log: RunLog) -> dict:
    """The phases visited in order with their durations, the transitions and the outcome."""
    names = [p.name for p in log.task.spec.phases]
    ph = log.arrays["phase"]
    t = log.arrays["t"]
    visits = []
    start = 0
    for i in range(1, len(ph) + 1):
        if i == len(ph) or ph[i] != ph[start]:
            visits.append({"phase": names[int(ph[start])], "t0": float(t[start]),
                           "duration_s": float((i - start) * log.task.dt)})
            start = i
    outcome, message = log.finished if log.finished else ("incomplete", "the run ended before a final phase")
    return {"visited": visits, "events": log.events, "outcome": outcome, "message": message}


def _csv(log: RunLog, path: Path) -> None:
    a = log.arrays
    model = log.task.model
    cols = [a["t"][:, None]]
    names = ["t"]
    qn, vn = _coordinate_names(model)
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
    more, more_names = csv_columns(log)  # sensing and estimation (U/, S/, E/, z_true)
    cols += more
    names += more_names
    for key in ("phase", "solver/time_us", "solver/status", "solver/flags"):
        if key not in a:
            continue
        cols.append(a[key][:, None].astype(float))
        names.append(key)
    table = np.hstack(cols)
    np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")


def _coordinate_names(model) -> tuple[list[str], list[str]]:
    qn, vn = [], []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        name = model.names[j]
        qn += [name] if jm.nq == 1 else [f"{name}:{i}" for i in range(jm.nq)]
        vn += [name] if jm.nv == 1 else [f"{name}:{i}" for i in range(jm.nv)]
    return qn, vn


def phase_spans(log: RunLog) -> list[tuple[float, float, str, int]]:
    """(t_start, t_end, phase, phase index) of every visit, in order ([] without phases)."""
    if not log.task.spec.phases:
        return []
    index = {p.name: i for i, p in enumerate(log.task.spec.phases)}
    return [(v["t0"], v["t0"] + v["duration_s"], v["phase"], index[v["phase"]])
            for v in phase_summary(log)["visited"]]


def shade_phases(axes, spans) -> None:
    """Every panel shaded per phase visit (one colour per phase, the same in
    every plot of the run), the phase names along the top panel."""
    if not spans:
        return
    import matplotlib.transforms as mtransforms

    for ax in axes[:, 0]:
        for t0, t1, _, i in spans:
            ax.axvspan(t0, t1, color=f"C{i % 10}", alpha=0.07, lw=0, zorder=0)
    top = axes[0, 0]
    trans = mtransforms.blended_transform_factory(top.transData, top.transAxes)
    for k, (t0, t1, name, i) in enumerate(spans):  # two rows, so that short neighbours do not overlap
        top.text(0.5 * (t0 + t1), 1.0 + 0.08 * (k % 2), name, transform=trans, ha="center", va="bottom", fontsize=7,
                 color=f"C{i % 10}", clip_on=False)


def _finish(plt, fig, axes, title: str, legend: str, path: Path, spans=()) -> Path:
    """Phases shaded, legend and title on the top panel, time axis on the bottom
    one; save and close."""
    shade_phases(axes, spans)
    axes[0, 0].legend(loc=legend, fontsize=8)
    axes[0, 0].set_title(title, pad=22 if spans else 6)  # room for the phase names
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _plots(log: RunLog, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = log.arrays
    t = a["t"]
    files = []
    spans = phase_spans(log)

    def finish(plt, fig, axes, title, legend, path):
        return _finish(plt, fig, axes, title, legend, path, spans)
    for c in log.task.constraints:
        k = len(c.coords)
        fig, axes = plt.subplots(k, 1, figsize=(7, 1.8 + 1.6 * k), sharex=True, squeeze=False)
        for i, coord in enumerate(c.coords):
            ax = axes[i, 0]
            unit = c.chart.unit(coord)
            ax.plot(t, a[f"{c.name}/z"][:, i], label="z", lw=1.2)
            ax.plot(t, a[f"{c.name}/z_d"][:, i], "--", label="z_d", lw=1.0)
            ax.set_ylabel(f"{coord} [{unit}]")
            ax.grid(alpha=0.3)
        title = f"{c.name}: {c.kind}, f2={log.task.features[c.f2].name} in f1={log.task.features[c.f1].name}"
        files.append(finish(plt, fig, axes, title, "best", out / f"{c.name}.png"))
    force = [(c, i, coord) for c in log.task.constraints if c.force_slice is not None
             for i, coord in enumerate(c.coords)]
    if force:
        # The paper's Fig. 4: one panel per contact force, measured and desired.
        fig, axes = plt.subplots(len(force), 1, figsize=(8, 1.2 + 2.2 * len(force)), sharex=True, squeeze=False)
        for ax, (c, i, coord) in zip(axes[:, 0], force):
            label = c.name if len(c.coords) == 1 else f"{c.name}.{coord}"
            ax.plot(t, a[f"{c.name}/F"][:, i], lw=0.6, color="0.6", label="F measured")
            ax.plot(t, a[f"{c.name}/F_true"][:, i], lw=1.2, color="C0", label="F")
            ax.plot(t, a[f"{c.name}/F_d"][:, i], "--", lw=1.0, color="C3", label="F_d")
            ax.set_ylabel(f"{label} [N]")
            ax.grid(alpha=0.3)
        files.append(finish(plt, fig, axes, f"{log.task.spec.name}: contact forces", "lower right",
                            out / "forces.png"))
    files += estimator_plots(log, out, plt, finish)
    return files


def _json_safe(v):
    """JSON has no NaN or infinity: they become null."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    return v


def _atomic(path: Path, write) -> Path:
    """``write(file)`` into a temporary file beside ``path``, then rename: an
    interrupted or failed write never leaves a half-written output."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def write_outputs(log: RunLog, out_dir: str | Path, *, plots: bool = True) -> dict:
    """log.npz, summary.json, log.csv, then the plots; each file is written
    atomically and summary.json lists what was written, so a second Ctrl-C
    while writing still leaves a valid log and summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(log)
    written = [_atomic(out / "log.npz", lambda f: np.savez_compressed(f, **log.arrays))]

    def write_summary():
        summary["files"] = sorted(p.name for p in written)
        text = json.dumps(_json_safe(summary), indent=2, allow_nan=False) + "\n"
        _atomic(out / "summary.json", lambda f: f.write(text.encode()))

    write_summary()
    written.append(_atomic(out / "log.csv", lambda f: _csv(log, f)))
    if plots and len(log.arrays["t"]):
        written += _plots(log, out)
    write_summary()
    return summary


def run_task(task: TaskSpec | CompiledTask, out_dir: str | Path, *, duration: float | None = None,
             progress: bool | None = None, plots: bool = True, plant: str | Plant | None = None) -> dict:
    """Simulate (on ``plant``, see :func:`simulate`) and write every output; returns the summary."""
    log = simulate(task, duration=duration, progress=progress, plant=plant)
    return write_outputs(log, out_dir, plots=plots)
