"""The x axis of the live plots: the last ``T`` seconds of the rolling
history, as time before the newest sample.

Why relative time on a fixed range: viser's uPlot keeps an auto x scale
across data pushes by storing the view as fractions of the previous data
span, and once the rolling history is full (the data's start moves every
push) that bookkeeping drifts until the view lies before the oldest sample
and the plots go blank. A fixed x range is never rescaled by the page:
with the newest sample at x = 0 and the window at [-T, 0] the plot scrolls
because the data moves, not the scale, for as long as the simulation runs,
and after pause, Reset, an edit or Open (which only restart the data).
"""

from __future__ import annotations

import numpy as np

from ..runstate import HISTORY_SECONDS

WINDOW_DEFAULT = 10.0
"""[s of sim] shown by default"""
WINDOW_MAX = HISTORY_SECONDS
"""[s of sim] the longest window (as much as the rolling history keeps)"""
WINDOW_MIN = 0.5
MAX_POINTS = 1500
"""samples per series sent to the page at most (longer windows are thinned to this)"""
X_LABEL = "t - now [s]"


def window_indices(hist, seconds: float) -> np.ndarray:
    """The history rows of the last ``seconds`` of simulated time, oldest
    first, thinned evenly to at most MAX_POINTS (the newest row always kept)."""
    idx = hist.window()
    if len(idx) == 0:
        return idx
    t = hist.t[idx]
    idx = idx[t >= t[-1] - seconds - 1e-9]
    stride = -(-len(idx) // MAX_POINTS)
    return idx[::-1][::stride][::-1] if stride > 1 else idx


def x_of(t: np.ndarray) -> np.ndarray:
    """[s] each sample's time before the newest (0 at the newest)."""
    return np.ascontiguousarray(t - t[-1]) if len(t) else np.zeros(1)


def padded(x: np.ndarray, *series: np.ndarray) -> tuple[np.ndarray, ...]:
    """(x, *series) made exactly MAX_POINTS long by samples without values (NaN) just before the
    first one. Why: uPlot draws the index range it found when the x scale last changed, and on a
    fixed x range a data push does not change it, so while a restarted history grows, its newest
    samples would not be drawn. With every push as long as the chart's first data, the range
    stays all of it. (NaN is no value to uPlot's paths: the padding draws nothing.)"""
    n = MAX_POINTS - len(x)
    if n <= 0:
        return (x, *series)
    x0 = float(x[0]) if len(x) else 0.0
    pad_x = x0 - np.arange(n, 0, -1) * 1e-6
    nan = np.full(n, np.nan)
    return (np.concatenate([pad_x, x]), *(np.concatenate([nan, s]) for s in series))


STEPS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0)
"""[s] the x ranges shown while the history is shorter than the window (a restarted plot zooms out in
these steps, so a second of data after an edit fills half the plot, not a tenth of it)"""


def x_span(data_span: float, seconds: float) -> float:
    """[s] the x range to show for ``data_span`` s of data in a window of ``seconds``: the smallest step
    that holds the data, at most the window (a few changes after a restart, then none)."""
    return float(min(next((s for s in STEPS if s >= data_span - 1e-9), seconds), seconds))


def x_scale(seconds: float) -> dict:
    """uPlot's x scale showing the last ``seconds``: fixed, never auto."""
    return {"time": False, "range": (-float(seconds), 0.0)}


def clamp_window(seconds) -> float:
    """A window setting made valid ([s], within [WINDOW_MIN, WINDOW_MAX]; a bad value gives the default)."""
    try:
        s = float(seconds)
    except (TypeError, ValueError):
        return WINDOW_DEFAULT
    if not np.isfinite(s):
        return WINDOW_DEFAULT
    return float(min(max(s, WINDOW_MIN), WINDOW_MAX))
