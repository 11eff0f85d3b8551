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


def x_scale(seconds: float) -> dict:
    """uPlot's x scale for a window of ``seconds``: fixed, never auto."""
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
