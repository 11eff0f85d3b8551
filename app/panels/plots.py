"""Live plots (viser's uPlot): z against z_d for the selected constraint,
and F against F_d when it is a force constraint, over the last T seconds
(the tab's "plot window", 10 s by default; x is the time before the newest
sample, see :mod:`.timeline`), read from the rolling history (the core's
:class:`Recorder` attached to the simulation).

uPlot fixes the number of series when a chart is made, so a chart is
re-made when the selection (or its number of coordinates) changes and
otherwise only its data is replaced. Positions are plotted in mm and angles
in degrees, and the y range is set here with a minimum span (1 mm, 1 deg,
1 N): uPlot's auto range zooms into sub-millimetre wiggles and then labels
every tick "0.001". The y axis is made wide enough for its longest label
(uPlot's default 50 px cut "-100.25" to "00.25")."""

from __future__ import annotations

import numpy as np

from taskspec.solver import TaskSpec

from ..binding import is_syncing, set_options
from ..convert import display_scales
from ..state import AppState
from .estimate_plots import EstimatePlots
from .timeline import (STEPS, WINDOW_DEFAULT, WINDOW_MAX, WINDOW_MIN, X_LABEL, clamp_window, window_indices,
                       padded, x_of, x_scale, x_span)

COLORS = ("#e41a1c", "#377eb8", "#4daf4a", "#984ea3", "#ff7f00", "#a65628")
MIN_SPAN = 1.0
"""smallest y span shown [mm, deg or N]"""
CHAR_PX = 7.5
"""width of one tick-label character [px] (uPlot's 12 px sans-serif)"""
NONE = "—"


class PlotsPanel:
    def __init__(self, gui, state: AppState):
        self.gui = gui
        self.state = state
        self.select = gui.add_dropdown("plot constraint", (NONE,))
        self.select.on_update(lambda _: None if is_syncing() else self.update(force=True))
        self.seconds = WINDOW_DEFAULT
        """[s of sim] the plots show (this tab's setting)"""
        self.window = gui.add_number("plot window [s]", WINDOW_DEFAULT, min=WINDOW_MIN, max=WINDOW_MAX, step=0.5,
                                     hint="the plots show the last this many seconds of simulated time")
        self.window.on_update(lambda _: None if is_syncing() else self.set_window(self.window.value))
        self.z_plot = None
        self.f_plot = None
        self._key = None
        self._version = -1
        self._ranges: dict[str, tuple[float, float]] = {}
        self._spans: dict[str, float] = {}
        """[s] the x range each chart shows (see timeline.x_span)"""
        self.folder = gui.add_folder("plots", expand_by_default=True)
        self.estimates = EstimatePlots(gui, state, lambda: self.seconds)
        """estimate vs truth, +-3 sigma, per coordinate of an uncertainty (tasks with estimators)"""

    def set_window(self, seconds) -> None:
        """Show the last ``seconds`` [s] (clamped to what the history keeps); the charts are made again."""
        self.seconds = clamp_window(seconds)
        if self.window.value != self.seconds:
            self.window.value = self.seconds
        self.update(force=True)
        self.estimates.update(force=True)

    def refresh(self, spec: TaskSpec) -> None:
        names = [c.name for c in spec.constraints if c.enabled] or [NONE]
        set_options(self.select, names, self.select.value if self.select.value in names else names[0])
        self.estimates.refresh(spec)

    def _series(self, coords, suffix_unit: str):
        s = [{"label": X_LABEL}]
        for i, x in enumerate(coords):
            color = COLORS[i % len(COLORS)]
            s.append({"label": f"{x}{suffix_unit}", "stroke": color, "width": 1.5})
            s.append({"label": f"{x}_d", "stroke": color, "width": 1.0, "dash": [6, 4]})
        return tuple(s)

    def update(self, force: bool = False) -> None:
        """Redraw from the recorder if it changed (called a few times a second)."""
        self.estimates.update(force)
        with self.state.lock:
            st = self.state
            hist = st.history
            try:
                c = st.task.constraint(self.select.value)
            except KeyError:
                c = None
            key = (id(hist), c.name if c else None, c.rows if c else None, c.kind if c else None,
                   tuple(c.coords) if c else None, self.seconds)
            if not force and key == self._key and hist.version == self._version:
                return
            self._version = hist.version
            idx = window_indices(hist, self.seconds)
            t = x_of(hist.t[idx])
            if c is not None:
                unit = display_scales(c)  # mm and degrees
                z = hist.z[idx][:, c.rows] * unit if len(idx) else np.zeros((1, len(c.coords)))
                zd = hist.z_d[idx][:, c.rows] * unit if len(idx) else np.zeros((1, len(c.coords)))
                if c.force_slice is not None and len(idx):
                    F, Fd = hist.F[idx][:, c.force_slice], hist.F_d[idx][:, c.force_slice]
                else:
                    F = Fd = np.zeros((len(t), len(c.coords)))
        if key != self._key:
            self._remake(key, c)
        if c is None:
            return
        self._show(self.z_plot, "z", t, z, zd)
        if self.f_plot is not None:
            self._show(self.f_plot, "F", t, F, Fd)

    def _show(self, plot, which: str, t, a, b) -> None:
        plot.data = padded(t, *_interleave(a, b))
        lo, hi = float(min(a.min(), b.min())), float(max(a.max(), b.max()))
        if hi - lo < MIN_SPAN:
            mid = 0.5 * (lo + hi)
            lo, hi = mid - 0.5 * MIN_SPAN, mid + 0.5 * MIN_SPAN
        cur = self._ranges.get(which)
        span = x_span(float(-t[0]), self.seconds)
        # re-range y only when the data leaves the range or fills under a quarter of it, x by steps
        if (cur is None or lo < cur[0] or hi > cur[1] or (hi - lo) < 0.25 * (cur[1] - cur[0])
                or span != self._spans.get(which)):
            if cur is None or lo < cur[0] or hi > cur[1] or (hi - lo) < 0.25 * (cur[1] - cur[0]):
                pad = 0.1 * (hi - lo)
                cur = (lo - pad, hi + pad)
            self._ranges[which] = cur
            self._spans[which] = span
            plot.scales = {"x": x_scale(span), "y": {"auto": False, "range": cur}}
            axes = axes_for(cur)
            if plot.axes != axes:
                plot.axes = axes

    def _remake(self, key, c) -> None:
        self._key = key
        self._ranges, self._spans = {}, {}
        for p in (self.z_plot, self.f_plot):
            if p is not None:
                p.remove()
        self.z_plot = self.f_plot = None
        if c is None:
            return
        k = len(c.coords)
        empty = padded(np.zeros(0), *(np.zeros(0) for _ in range(2 * k)))  # (as long as every push: see padded)
        with self.folder:
            self.z_plot = self.gui.add_uplot(empty, self._series(c.coords, ""), title=f"{c.name}: z and z_d [mm, deg]",
                                             aspect=1.6, scales={"x": x_scale(STEPS[0])})
            if c.force_slice is not None:
                self.f_plot = self.gui.add_uplot(empty, self._series(c.coords, " F"),
                                                 title=f"{c.name}: F and F_d [N]", aspect=1.6,
                                                 scales={"x": x_scale(STEPS[0])})


def label_width(lo: float, hi: float) -> int:
    """[px] room the y tick labels of the range [lo, hi] need: the longest
    integer part, a sign, and the decimals uPlot uses for ~5 ticks."""
    span = max(hi - lo, 1e-12)
    step = span / 5.0
    decimals = max(0, -int(np.floor(np.log10(step)))) if step < 1 else 0
    integer = len(str(int(max(abs(lo), abs(hi)))))
    chars = integer + (1 if lo < 0 else 0) + (decimals + 1 if decimals else 0)
    return int(max(50, min(110, 16 + CHAR_PX * chars)))


def axes_for(y_range: tuple[float, float]) -> tuple[dict, dict]:
    """uPlot axes (x, y) with the y axis sized for the range's labels."""
    return ({}, {"size": label_width(*y_range)})


def _interleave(a: np.ndarray, b: np.ndarray) -> list[np.ndarray]:
    out = []
    for i in range(a.shape[1]):
        out += [np.ascontiguousarray(a[:, i]), np.ascontiguousarray(b[:, i])]
    return out
