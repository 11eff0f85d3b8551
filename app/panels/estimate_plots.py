"""The plots of estimate against truth (the Plots tab): per coordinate of
the chosen uncertainty the estimate, the truth and a +-3 sigma band, from
the rolling history of the core's log keys.
"""

from __future__ import annotations

import math

import numpy as np

from taskspec.solver import TaskSpec

from ..binding import is_syncing, set_options
from .common import NONE
from .timeline import STEPS, WINDOW_DEFAULT, X_LABEL, padded, window_indices, x_of, x_scale, x_span
from .uncertainties import ANGULAR

BAND_FILL = "rgba(55, 126, 184, 0.18)"
MIN_SPAN = 1.0
"""smallest y span shown [mm or deg]"""


class EstimatePlots:
    """Per coordinate of the chosen uncertainty, one uPlot: the estimate,
    the truth, and the +-3 sigma band around the estimate (from the log
    keys ``U/<name>/estimate``, ``U/<name>/sigma``, ``U/<name>/truth`` of
    the rolling history), in mm and degrees. Made again when the choice or
    its coordinates change, otherwise only the data is replaced."""

    def __init__(self, gui, state, seconds=lambda: WINDOW_DEFAULT):
        self.gui = gui
        self.state = state
        self.seconds = seconds
        """() -> [s] the window shown (the plots panel's setting)"""
        self.select = gui.add_dropdown("plot uncertainty", (NONE,), hint="estimate and truth, +-3 sigma band")
        self.select.on_update(lambda _: None if is_syncing() else self.update(force=True))
        self.folder = gui.add_folder("estimate vs truth (±3σ)", expand_by_default=True)
        self.plots: list = []
        self._key = None
        self._version = -1
        self._ranges: dict[int, tuple[float, float]] = {}
        self._spans: dict[int, float] = {}

    def refresh(self, spec: TaskSpec) -> None:
        names = [u.name for u in spec.uncertainties] or [NONE]
        set_options(self.select, names, self.select.value if self.select.value in names else names[0])
        self.select.visible = self.folder.visible = bool(spec.uncertainties)

    def update(self, force: bool = False) -> None:
        with self.state.lock:
            st = self.state
            hist = st.history
            u = next((u for u in st.spec.uncertainties if u.name == self.select.value), None)
            key = (id(hist), None if u is None else (u.name, tuple(u.coords)), self.seconds())
            if not force and key == self._key and hist.version == self._version:
                return
            self._version = hist.version
            data = None
            if u is not None and hist.sensing.active:
                idx = window_indices(hist, self.seconds())
                if len(idx):
                    arr = hist.sensing.arrays(idx)
                    t = x_of(hist.t[idx])
                    est, sig, tru = (arr[f"U/{u.name}/{k}"] for k in ("estimate", "sigma", "truth"))
                    data = (t, est, sig, tru)
        if key != self._key:
            self._remake(key, u)
        if u is None:
            return
        for i, (c, plot) in enumerate(zip(u.coords, self.plots)):
            k = 180.0 / math.pi if c in ANGULAR else 1000.0
            if data is None:
                t = np.zeros(1)
                cols = [np.zeros(1)] * 4
            else:
                t, est, sig, tru = data
                e, s = est[:, i] * k, sig[:, i] * k
                cols = [e, tru[:, i] * k, e + 3.0 * s, e - 3.0 * s]
            plot.data = padded(np.ascontiguousarray(t), *(np.ascontiguousarray(x) for x in cols))
            self._range(i, plot, cols, x_span(float(-t[0]), self.seconds()))

    def _range(self, i: int, plot, cols, span: float) -> None:
        lo = float(min(np.nanmin(x) for x in cols)) if all(np.isfinite(x).any() for x in cols) else -0.5
        hi = float(max(np.nanmax(x) for x in cols)) if all(np.isfinite(x).any() for x in cols) else 0.5
        if hi - lo < MIN_SPAN:
            mid = 0.5 * (lo + hi)
            lo, hi = mid - 0.5 * MIN_SPAN, mid + 0.5 * MIN_SPAN
        cur = self._ranges.get(i)
        rerange = cur is None or lo < cur[0] or hi > cur[1] or (hi - lo) < 0.25 * (cur[1] - cur[0])
        if rerange or span != self._spans.get(i):
            if rerange:
                pad = 0.1 * (hi - lo)
                cur = (lo - pad, hi + pad)
            self._ranges[i], self._spans[i] = cur, span
            plot.scales = {"x": x_scale(span), "y": {"auto": False, "range": cur}}

    def _remake(self, key, u) -> None:
        self._key = key
        self._ranges, self._spans = {}, {}
        for p in self.plots:
            p.remove()
        self.plots = []
        if u is None:
            return
        with self.folder:
            for c in u.coords:
                unit = "deg" if c in ANGULAR else "mm"
                series = ({"label": X_LABEL},
                          {"label": f"{c} estimate", "stroke": "#377eb8", "width": 1.5},
                          {"label": f"{c} truth", "stroke": "#e41a1c", "width": 1.0, "dash": [6, 4]},
                          {"label": "+3σ", "stroke": "rgba(55, 126, 184, 0.35)", "width": 0.5},
                          {"label": "-3σ", "stroke": "rgba(55, 126, 184, 0.35)", "width": 0.5})
                empty = padded(np.zeros(0), *(np.zeros(0) for _ in range(4)))
                self.plots.append(self.gui.add_uplot(
                    empty, series, title=f"{u.name}.{c}: estimate, truth, ±3σ [{unit}]", aspect=1.8,
                    bands=({"series": (3, 4), "fill": BAND_FILL},), scales={"x": x_scale(STEPS[0])}))
