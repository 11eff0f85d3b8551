"""The replay and the operator's view in a real browser (Chromium driven by
Playwright, as test_browser.py): the slider moved in the page puts the robot
at the log's q of that tick; the operator clicks Start in the page and the
template runs to its Done banner (the editor's toggle to the operator's view
and back is tested without a browser: tests/test_operator.py). Every wait is
on state, with a timeout."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from test_browser import CHROMIUM, ROOT, browser, free_port, slowness, wait_for  # noqa: F401 (browser: the fixture)

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium"),
]


def _serve():
    from taskspec.app.access import Access, guarded_server, page_url

    port = free_port()
    access = Access("127.0.0.1", quiet=True)
    server = guarded_server("127.0.0.1", port, access, verbose=False)
    return server, page_url("127.0.0.1", port, access.token)


def test_replay_scrubbing_puts_the_robot_at_the_logs_q(browser, tmp_path):
    from taskspec.app.replay.run import load_run
    from taskspec.app.replay.viewer import ReplayViewer
    from taskspec.cli.main import main

    out = tmp_path / "run"
    assert main(["run", str(ROOT / "saved_tasks" / "seam_following.json"), "--duration", "3", "--out", str(out),
                 "--no-plots"]) == 0
    server, url = _serve()
    viewer = ReplayViewer(server, [load_run(out)])
    page = browser.new_page(viewport={"width": 1100, "height": 760})
    try:
        page.goto(url)
        thumb = page.get_by_role("slider").first
        thumb.wait_for(timeout=int(60_000 * slowness()))
        thumb.focus()
        page.keyboard.press("End")  # the last tick
        last = viewer.main.ticks - 1
        wait_for(lambda: viewer.tick == last or None, 10, "the replay at the slider's last tick")
        for _ in range(40):  # then 40 ticks back, key by key (the slider's step is one tick)
            page.keyboard.press("ArrowLeft")
        k = last - 40
        wait_for(lambda: viewer.tick == k or None, 20, f"the replay at tick {k}")
        run = viewer.main
        model, data = run.task.model, run.task.model.createData()
        pin.framesForwardKinematics(model, data, run.q[k])
        for h, frame, offset in viewer.robot_nodes[0]:
            M = data.oMf[model.getFrameId(frame)] * offset
            assert np.allclose(h.position, M.translation, atol=1e-9)
        assert wait_for(lambda: thumb.get_attribute("aria-valuenow") == str(k) or None, 10, "the page's slider")
        page.get_by_text(f"tick {k} of {last}").first.wait_for(timeout=10_000)
    finally:
        page.close()
        viewer.stop()
        server.stop()


def test_the_operator_starts_a_template_in_the_page_and_sees_it_done(browser, tmp_path):
    from taskspec.app import TaskspecApp

    server, url = _serve()
    app = TaskspecApp(server, "peg_in_hole", tmp_path / "tasks", operator=True)
    app.state.set_speed(20.0)  # (set-up: the peg's search takes seconds of simulated time)
    page = browser.new_page(viewport={"width": 1100, "height": 760})
    try:
        page.goto(url)
        start = page.get_by_role("button", name="Start", exact=True)
        start.wait_for(timeout=int(60_000 * slowness()))
        page.get_by_role("button", name="Apply", exact=True).wait_for(timeout=10_000)
        try:
            start.click(timeout=30_000)
        except Exception:
            page.screenshot(path=str(ROOT / "out" / "debug_operator.png"))
            raise AssertionError(f"Start not clickable; playing={app.state.playing}, "
                                 f"disabled={app.ui.start_button.disabled if app.ui else '?'}") from None
        wait_for(lambda: app.state.playing or app.state.sim.finished is not None or None, 10, "Start to run it")
        wait_for(lambda: app.state.sim.finished is not None or None, 100, "the peg to finish")
        assert app.state.sim.finished[0] == "success", app.state.sim.finished
        page.get_by_text("Done", exact=False).first.wait_for(timeout=30_000)
        for expert in ("Constraints", "Features", "Analysis", "JSON"):  # none of the editor's tabs
            assert page.get_by_role("tab", name=expert, exact=True).count() == 0, expert
        for word in ("J_Z", "Jacobian", "chart"):  # nothing of the formalism
            assert page.get_by_text(word, exact=False).count() == 0, word
    finally:
        page.close()
        app.stop()
        server.stop()

