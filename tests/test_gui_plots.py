"""The live plots scroll: they show the last T seconds (the tab's "plot
window", 10 s by default) as time before the newest sample, on a fixed x
range the page never rescales (see app/panels/timeline.py for why), and
keep doing so after the rolling history wraps, after Reset and after a
window change. The browser test of the same over 40 s of simulated time is
in test_browser.py."""

from __future__ import annotations

import numpy as np
import pytest

from taskspec.app.panels.timeline import MAX_POINTS, WINDOW_DEFAULT, WINDOW_MAX, WINDOW_MIN, window_indices, x_span
from taskspec.app.runstate import HISTORY_PERIOD, HISTORY_SAMPLES

from conftest import ROOT


class _Ring:
    """A rolling history's two members window_indices reads (t, window()), wrapped like the Recorder's ring."""

    def __init__(self, t: np.ndarray, capacity: int):
        self.t = np.zeros(capacity)
        n = len(t)
        start = n - min(n, capacity)
        self._idx = np.arange(start, n) % capacity
        self.t[self._idx] = t[start:]

    def window(self) -> np.ndarray:
        return self._idx


def valued(chart) -> np.ndarray:
    """The chart's x of the samples with a value (a push is padded to one length with samples without)."""
    return chart.data[0][np.isfinite(chart.data[1])]


def run(app, seconds: float) -> None:
    st = app.state
    end = st.sim.t + seconds
    while st.sim.t < end - 1e-9:
        st.step()


def test_window_indices_take_the_last_seconds_oldest_first_and_thin_long_windows_evenly():
    t = np.arange(9000) * 0.01  # 90 s sampled every 10 ms, in a ring of 6000 that wrapped
    hist = _Ring(t, 6000)
    idx = window_indices(hist, 10.0)
    assert np.all(np.diff(hist.t[idx]) > 0)
    assert hist.t[idx][-1] == t[-1] and hist.t[idx][0] == pytest.approx(t[-1] - 10.0)
    long = window_indices(hist, 60.0)
    assert len(long) <= MAX_POINTS and hist.t[long][-1] == t[-1]  # thinned, the newest kept
    steps = np.diff(hist.t[long])
    assert np.allclose(steps, steps[0]) and hist.t[long][0] <= t[-1] - 60.0 + steps[0] + 1e-9


def test_the_x_range_zooms_out_in_steps_until_it_is_the_window():
    assert [x_span(d, 10.0) for d in (0.0, 0.3, 0.5, 0.7, 1.5, 4.0, 9.99, 10.0, 30.0)] == \
        [0.5, 0.5, 0.5, 1.0, 2.0, 5.0, 10.0, 10.0, 10.0]
    assert x_span(3.0, 3.0) == 3.0 and x_span(50.0, 60.0) == 60.0  # a window between the steps is itself


def test_the_history_covers_the_longest_window():
    assert HISTORY_SAMPLES * HISTORY_PERIOD >= WINDOW_MAX


def test_plots_show_the_last_window_as_time_before_the_newest_sample(make_app):
    app = make_app()
    plots = app.ui.plots
    assert plots.seconds == WINDOW_DEFAULT and plots.window.value == WINDOW_DEFAULT
    plots.select.value = "contact_a"
    plots.set_window(1.0)
    run(app, 1.5)
    plots.update(force=True)
    for chart in (plots.z_plot, plots.f_plot):
        x = valued(chart)
        assert len(chart.data[0]) == MAX_POINTS  # every push as long as the chart's first data
        assert chart.scales["x"]["range"] == (-1.0, 0.0) and chart.scales["x"].get("auto") is not True
        assert x[-1] == 0.0 and np.all(np.diff(x) > 0)
        assert -1.0 - 1e-9 <= x[0] <= -0.98  # the whole window, and nothing older
    hist, c = app.state.history, app.state.task.constraint("contact_a")
    newest = hist.window()[-1]
    assert plots.z_plot.data[1][-1] == pytest.approx(hist.z[newest, c.rows][0] * 1000.0)  # [mm]
    assert plots.f_plot.data[1][-1] == pytest.approx(hist.F[newest, c.force_slice][0])

    plots.set_window(5.0)  # longer than the run so far: all of it, on the step that holds it (2 s)
    x = valued(plots.z_plot)
    assert plots.z_plot.scales["x"]["range"] == (-2.0, 0.0)
    assert x[0] == pytest.approx(-(hist.t[newest] - hist.t[hist.window()[0]]))


def test_the_plots_restart_after_reset_on_the_same_range(make_app):
    app = make_app()
    plots = app.ui.plots
    run(app, 0.5)
    app.ui.sim.press("Reset")
    run(app, 0.05)
    plots.update(force=True)
    x = valued(plots.z_plot)
    assert x[-1] == 0.0 and x[0] >= -0.06  # only what came after the reset
    assert plots.z_plot.scales["x"]["range"] == (-0.5, 0.0)  # the first step: the stub is a tenth of the plot


@pytest.mark.parametrize("given, shown", [(1e9, WINDOW_MAX), (0.0, WINDOW_MIN), (float("nan"), WINDOW_DEFAULT),
                                          (-3.0, WINDOW_MIN)])
def test_a_window_out_of_bounds_is_clamped_not_taken(make_app, given, shown):
    app = make_app()
    app.ui.plots.set_window(given)
    assert app.ui.plots.seconds == shown and app.ui.plots.window.value == shown
    assert app.ui.plots.z_plot.scales["x"]["range"] == (-min(0.5, shown), 0.0)  # no data yet: the first step


def test_estimate_plots_follow_the_same_window(make_app):
    app = make_app(ROOT / "saved_tasks" / "seam_following_uncertain.json")
    plots = app.ui.plots
    plots.set_window(0.5)
    run(app, 0.8)
    plots.update(force=True)
    est = plots.estimates.plots
    assert est, "the uncertain seam has estimate plots"
    for chart in est:
        x = valued(chart)
        assert chart.scales["x"]["range"] == (-0.5, 0.0)
        assert x[-1] == 0.0 and -0.5 - 1e-9 <= x[0] <= -0.45


def test_a_rotation_vector_is_plotted_in_degrees_not_as_millimetres(make_app):
    """rx ry rz of the rotation chart are radians the chart does not wrap (not 'angular'): the plots
    scale by the chart's unit, so they are in degrees."""
    app = make_app()
    st = app.state
    st.edit("a rotation constraint", lambda d: d["constraints"].append(
        {"name": "turn", "f1": "f1a", "f2": "f2a", "chart": "rotation", "coords": ["rx", "ry", "rz"],
         "relation": "<=", "target": {"type": "constant", "value": [3.0, 3.0, 3.0]}}))
    assert "turn" in [c.name for c in st.spec.constraints], "the rotation constraint was refused"
    c = st.task.constraint("turn")
    run(app, 0.05)
    plots = app.ui.plots
    plots.refresh(st.spec)
    plots.select.value = "turn"
    plots.update(force=True)
    z = plots.z_plot.data[1]
    hist = st.history
    assert z[-1] == pytest.approx(hist.z[hist.window()[-1], c.rows][0] * 180.0 / np.pi)
