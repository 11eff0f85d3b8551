"""The runner's PNG plots and their file names.

One figure per constraint C (z against z_d per coordinate), ``forces.png``
(the paper's Fig. 4, for force tasks) and ``estimator_<E>.png`` per
estimator. File names never collide: the fixed ones (``forces.png``,
``estimator_<E>.png``) are taken first; a constraint gets ``<C>.png`` when
that name is free (case-insensitively: not every file system tells ``A``
from ``a``) and starts with a letter, digit or '_', else
``constraint_<C>.png``, else ``constraint_<C>_2.png``... summary.json
says which file is whose (``plots``). Every figure is saved to a temporary
name and renamed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from .report import estimator_plots
from .summary import phase_visits

MAX_SHADED = 200
"""phase visits beyond this are not shaded one by one (they would be thinner than a pixel)"""


@dataclass
class PlotNames:
    """Who gets which file: constraint name -> file, the forces figure's file (or None), estimator -> file."""

    constraints: dict[str, str] = field(default_factory=dict)
    forces: str | None = None
    estimators: dict[str, str] = field(default_factory=dict)

    def files(self, task) -> list[str]:
        """Every file the plots of ``task`` are written to."""
        out = list(self.constraints.values()) + ([self.forces] if self.forces else [])
        return out + [self.estimators[e.name] for e in task.spec.estimators if _has_panels(task, e)]

    def summary(self, task) -> dict:
        """What summary.json's ``plots`` says: file -> what it shows."""
        out = {f: f"constraint {c}" for c, f in self.constraints.items()}
        if self.forces:
            out[self.forces] = "contact forces"
        out.update({self.estimators[e.name]: f"estimator {e.name}" for e in task.spec.estimators
                    if _has_panels(task, e)})
        return out


def _has_panels(task, e) -> bool:
    units = {u.name: u for u in task.spec.uncertainties}
    return any(units[n].coords for n in e.uncertainties)


def plot_names(task) -> PlotNames:
    """The file of every plot of ``task`` (see the module docstring)."""
    taken: set[str] = set()

    def take(name: str) -> str:
        taken.add(name.lower())
        return name

    names = PlotNames()
    if any(c.force_slice is not None for c in task.constraints):
        names.forces = take("forces.png")
    for e in task.spec.estimators:
        base, n = f"estimator_{e.name}", 2
        name = f"{base}.png"
        while name.lower() in taken:
            name, n = f"{base}_{n}.png", n + 1
        names.estimators[e.name] = take(name)
    for c in task.constraints:
        name = f"{c.name}.png"
        if c.name[0] in ".-" or name.lower() in taken:
            base, n = f"constraint_{c.name}", 2
            name = f"{base}.png"
            while name.lower() in taken:
                name, n = f"{base}_{n}.png", n + 1
        names.constraints[c.name] = take(name)
    return names


def phase_spans(log) -> list[tuple[float, float, str, int]]:
    """(t_start, t_end, phase, phase index) of every visit, in order ([] without phases)."""
    if not log.task.spec.phases:
        return []
    index = {p.name: i for i, p in enumerate(log.task.spec.phases)}
    return [(v["t0"], v["t0"] + v["duration_s"], v["phase"], index[v["phase"]]) for v in phase_visits(log)]


def shade_phases(axes, spans) -> None:
    """Every panel shaded per phase visit (one colour per phase, the same in
    every plot of the run), the phase names along the top panel. More than
    :data:`MAX_SHADED` visits are not shaded (the title says how many)."""
    if not spans or len(spans) > MAX_SHADED:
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


def save_figure(fig, path: Path) -> Path:
    """``fig`` as a PNG at ``path``, through a temporary name and a rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        fig.savefig(tmp, dpi=90, format="png")
        os.replace(tmp, path)
    finally:
        if os.path.lexists(tmp):
            tmp.unlink()
    return path


def _finish(plt, fig, axes, title: str, legend: str, path: Path, spans=()) -> Path:
    """Phases shaded, legend and title on the top panel, time axis on the bottom one; save and close."""
    try:
        shade_phases(axes, spans)
        axes[0, 0].legend(loc=legend, fontsize=8)
        if len(spans) > MAX_SHADED:
            title += f" ({len(spans)} phase visits, not shaded)"
        axes[0, 0].set_title(title, pad=22 if 0 < len(spans) <= MAX_SHADED else 6)  # room for the phase names
        axes[-1, 0].set_xlabel("t [s]")
        fig.tight_layout()
        return save_figure(fig, path)
    finally:
        plt.close(fig)


def draw_plots(log, out: Path, names: PlotNames, written) -> list[Path]:
    """Every plot of ``log`` into ``out`` under ``names``; ``written(file name)`` is called as each one stands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = log.arrays
    t = a["t"]
    files = []
    spans = phase_spans(log)

    def finish(plt, fig, axes, title, legend, path):
        p = _finish(plt, fig, axes, title, legend, path, spans)
        written(p.name)
        files.append(p)
        return p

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
        finish(plt, fig, axes, title, "best", out / names.constraints[c.name])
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
            ax.set_ylabel(f"{label} [{'N m' if c.chart.unit(coord) == 'rad' else 'N'}]")  # on an angle: a moment
            ax.grid(alpha=0.3)
        finish(plt, fig, axes, f"{log.task.spec.name}: contact forces", "lower right", out / names.forces)
    estimator_plots(log, out, plt, finish, names.estimators)
    return files


__all__ = ["MAX_SHADED", "PlotNames", "draw_plots", "phase_spans", "plot_names", "save_figure", "shade_phases"]
