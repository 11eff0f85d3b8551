"""End to end in a real browser: Playwright driving Debian's /usr/bin/chromium
(never ``playwright install``) against the GUI served on a free port.

Software WebGL is slow (seconds for the first full render on a busy
machine), so every wait polls with a timeout; nothing sleeps for a fixed
time. What the tests do is what a user clicks: tabs, dropdowns, buttons,
text fields, and real mouse drags on the canvas.

- the authoring flow of issue 10 from an empty scene, saved and run headless;
- a gizmo drag with the left button (moves the object, the pose fields
  follow) and with the right button (pans the camera, the task is untouched);
- the plots show curves after an edit and after Open, and scroll for 40 s of simulated time;
- two tabs: each its own selection, the same simulation;
- only the page opened with the server's token connects (issue 21).

Screenshots go to out/ (gui_authoring.png, gui_drag.png, gui_plots.png).
"""

from __future__ import annotations

import io
import os
import re
import socket
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "out"
DEBUG = bool(__import__("os").environ.get("TASKSPEC_BROWSER_DEBUG"))
T_RE = re.compile(r"t = (\d+\.\d{3}) s")
UPLOTS = """() => Object.entries((window.__viserTestpoints || {}).uplots || {}).map(([id, u]) => {
    const x = u.chart.data[0], y = u.chart.data[1] || [];
    const valued = [...Array(x.length).keys()].filter(i => Number.isFinite(y[i]));
    return {id: id, n: valued.length, w: u.chart.width, x0: valued.length ? x[valued[0]] : null,
            x1: x[x.length - 1]}; })"""
"""per chart: the samples with a value (the plots pad every push to one length with samples without)"""

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium "
                                                     "(apt-get install chromium)"),
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


SETUP_SLACK = 3.0
"""waits of 5 s or more are set-up steps (the page reacting to a click), not bounds the
issue sets: with software WebGL they get 3x the time"""
MAX_SLOWNESS = 6.0


def slowness() -> float:
    """How much more work this machine has than it has cores, measured now: the 1-minute load per
    core, at least 1 (a quiet machine; the browser tier itself keeps about one core busy per page),
    at most MAX_SLOWNESS. Every wait is scaled by it when it starts: with a second copy of the suite
    beside this one the page answers about half as fast, and so does a person's browser."""
    try:
        load = os.getloadavg()[0] / (os.cpu_count() or 1)
    except OSError:
        return 1.0
    return float(min(max(load, 1.0), MAX_SLOWNESS))


def wait_for(predicate, timeout: float, what: str, poll: float = 0.1):
    t0 = time.monotonic()
    if timeout >= 5.0:
        timeout *= SETUP_SLACK
    timeout *= slowness()
    deadline = t0 + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value is not None and value is not False:
            if DEBUG:
                print(f"  {time.monotonic() - t0:5.2f} s  {what}")
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def gui(browser, tmp_path_factory):
    """One GUI server and one tab for the module: software WebGL's first
    render of the robot meshes costs seconds, so the tests share the page
    (each starts from the task it needs)."""
    from taskspec.app import TaskspecApp
    from taskspec.app.access import Access, guarded_server, page_url

    port = free_port()
    access = Access("127.0.0.1", quiet=True)  # as taskspec gui serves it: the page needs its token
    server = guarded_server("127.0.0.1", port, access, verbose=False)
    app = TaskspecApp(server, ROOT / "saved_tasks" / "seam_following.json", tmp_path_factory.mktemp("tasks"))
    url = page_url("127.0.0.1", port, access.token)
    ui = Page(browser, url, app)
    ui.url = url
    ui.access = access
    yield ui
    ui.page.close()
    app.stop()
    server.stop()


def open_template(ui: "Page", name: str) -> None:
    """Set-up, not under test: a library task in the shared state (every tab shows it)."""
    st = ui.app.state
    st.set_playing(False)
    st.new_from_template(name)
    wait_for(lambda: st.spec.name and ui.session.task.template is not None, 5, f"{name} opened")


# ---------------------------------------------------------------------- page helpers


def _timed(fn):
    """In debug runs, say what each page action cost."""
    def wrapper(self, *args, **kw):
        t0 = time.monotonic()
        out = fn(self, *args, **kw)
        if DEBUG:
            print(f"  {time.monotonic() - t0:5.2f} s  {fn.__name__}{args}")
        return out

    return wrapper


class Page:
    """What a user does in the page, by the labels and names they see."""

    def __init__(self, browser, url: str, app, *, width: int = 1100, height: int = 760):
        before = set(app.sessions.values())
        self.page = browser.new_page(viewport={"width": width, "height": height})
        self.app = app
        self.page.goto(url)
        self.page.get_by_role("tab", name="Task", exact=True).wait_for(timeout=int(30_000 * slowness()))
        self.session = wait_for(lambda: next((s for s in app.sessions.values() if s.client is not None
                                              and s not in before), None), 20, "the tab's session")
        # the first render of the meshes (software WebGL): until it is done the page takes no clicks
        wait_for(lambda: self.canvas().std() > 5 or None, 60, "the first render", poll=0.5)
        self.page.get_by_role("tab", name="Task", exact=True).click(timeout=int(60_000 * slowness()))

    @_timed
    def tab(self, name: str) -> None:
        self.page.get_by_role("tab", name=name, exact=True).click()

    def field(self, label: str):
        """The (first) input of the visible row labelled ``label``."""
        row = self.page.locator(
            f"xpath=//label[normalize-space()={_xpath_text(label)}]/ancestor::div[contains(@class, "
            "'mantine-Flex-root')][1]").filter(visible=True)
        return row.locator("input:not([type=hidden]), textarea").first

    @_timed
    def choose(self, label: str, option: str) -> None:
        self.field(label).click()
        self.page.get_by_role("option", name=option, exact=True).filter(visible=True).click()

    @_timed
    def fill(self, label: str, text: str) -> None:
        """Type ``text`` into the field and leave it; return once the server has the value. The page
        sends a typed value throttled, so a click right after the typing can reach the server first
        (a person is not that fast, a test is), and a refresh the server sent just before (a name
        filled in for a new item) can land on the typing: then it is typed again, as a person who
        sees the field change would."""
        handles = self.session.client.gui._gui_input_handle_from_uuid  # (viser's, read by the test only)

        def arrived():
            return any(getattr(h, "label", None) == label and _holds(h.value, text) for h in list(handles.values()))

        box = self.field(label)
        for attempt in range(3):
            box.fill(text)
            box.press("Tab")
            try:
                wait_for(lambda: arrived() or None, 3, f"the server to have {label!r} = {text!r}")
                return
            except AssertionError:
                if attempt == 2:
                    raise AssertionError(f"{label!r}: typed {text!r}, the page shows {box.input_value()!r}, "
                                         "the server never had it") from None

    @_timed
    def click(self, name: str, **_) -> None:
        self.page.get_by_role("button", name=name, exact=True).filter(visible=True).click()

    def click_in_scene(self, world_point) -> None:
        """A left click on the canvas where ``world_point`` is seen (the camera this tab reports)."""
        from taskspec.app.camera import project

        cam = self.session.client.camera
        box = self.page.locator("canvas").first.bounding_box()
        (u, v), = project(np.array([world_point]), cam.position, cam.look_at, fov=cam.fov,
                          aspect=box["width"] / box["height"])
        self.page.mouse.click(box["x"] + u * box["width"], box["y"] + v * box["height"])

    def status(self) -> str:
        """The whole status line (time, tick and solver, warnings, analysis)."""
        return self.page.get_by_text(T_RE).first.locator("xpath=ancestor-or-self::p[1]").inner_text()

    def shot(self, name: str) -> Path:
        OUT.mkdir(parents=True, exist_ok=True)
        path = OUT / name
        self.page.screenshot(path=str(path))
        return path

    def scene_part(self) -> int:
        """Canvas columns left of the control panel (which floats over the canvas)."""
        return int(self.page.get_by_role("tab", name="Task", exact=True).bounding_box()["x"] - 30)

    def still(self, quiet: float = 0.4) -> np.ndarray | None:
        """The canvas, once it shows the same picture in two screenshots ``quiet`` seconds apart (nothing
        moves; viser's once-a-second heartbeat draws the same picture), else None. The picture, not the
        renderer's frame counter: on a loaded machine a software-WebGL frame can take longer than any
        quiet window, and the frames then follow one another without a pause."""
        a = self.canvas()
        time.sleep(quiet)
        b = self.canvas()
        return b if np.mean(np.abs(a - b).max(axis=2) > 24) < 1e-3 else None

    def canvas(self) -> np.ndarray:
        """The canvas's pixels: a page screenshot clipped to it (an element screenshot first waits for the
        element to hold still over two animation frames, which a loaded machine may not give in time)."""
        box = self.page.locator("canvas").first.bounding_box()
        return pixels(self.page.screenshot(clip=box))


def _holds(value, text: str) -> bool:
    """A server-side input's value is what was typed (a vector field: its first box, the one typed in)."""
    if isinstance(value, (tuple, list)):
        value = value[0] if value else None
    if isinstance(value, (int, float)):
        try:
            return float(value) == float(text)
        except ValueError:
            return False
    return str(value) == text


def _xpath_text(text: str) -> str:
    return f"'{text}'" if "'" not in text else "concat('" + text.replace("'", "', \"'\", '") + "')"


def spec_where(app, predicate, timeout: float, what: str):
    return wait_for(lambda: (lambda s: s if predicate(s) else None)(app.state.spec), timeout, what)


# ---------------------------------------------------------------------- the authoring flow


def test_authoring_a_task_in_the_page_then_running_it_headless(gui):
    """Issue 10's first paragraph, clicked: New (empty), add a Panda, an
    object (plate), a feature on the hand link ('Add feature on this link'),
    a feature on the plate, a constraint 'hold z = 0.1' between them; Play
    until converged; Save As; the saved file run headless converges too."""
    from taskspec.solver.api import load_task, simulate

    t_start = time.monotonic()
    ui = gui
    app, st = ui.app, ui.app.state

    ui.tab("Task")
    ui.choose("template", "(empty)")
    ui.click("New")
    spec_where(app, lambda s: not s.robots and not s.objects, 10, "the empty task")

    ui.tab("Robots")
    ui.choose("catalogue", "panda")
    ui.click("Add robot")
    spec_where(app, lambda s: [r.name for r in s.robots] == ["panda"], 20, "the Panda")

    ui.tab("Objects")
    ui.click("Add object")
    spec_where(app, lambda s: [o.name for o in s.objects] == ["object"], 10, "a new object")
    wait_for(lambda: ui.field("new name").input_value() == "object" or None, 10,
             "the rename field to show the new object's name")  # (what a person sees before typing over it)
    ui.fill("new name", "plate")
    ui.click("Rename object")
    spec_where(app, lambda s: [o.name for o in s.objects] == ["plate"], 10, "the object renamed to plate")
    ui.choose("shape", "plane")
    ui.fill("xyz [m]", "0.5")  # the first of x, y, z: 50 cm in front of the robot
    spec_where(app, lambda s: s.objects[0].pose.xyz[0] == 0.5 and s.objects[0].shape is not None, 10,
               "the plate placed, with a shape")

    ui.tab("Features")
    ui.choose("robot link", "panda/panda_hand")
    ui.click("Add feature on this link")
    spec_where(app, lambda s: any(f.name == "panda_hand_f" for f in s.features), 10, "the hand feature")
    hand_obj = next(o for o in st.spec.objects if o.parent == "panda/panda_hand")
    assert hand_obj.name == "panda_hand"  # the object it needs, created and named for the user

    wait_for(lambda: ui.session.objects.selected == "panda_hand" or None, 5, "the new object selected")
    ui.click_in_scene((0.5, 0.12, 0.0))  # on the plate, beside the robot: this tab selects it
    wait_for(lambda: ui.session.objects.selected == "plate" or None, 10, "a click on the plate to select it")
    ui.click("Add feature")  # on the object selected
    spec_where(app, lambda s: any(f.name == "plate_f" for f in s.features), 10, "the plate feature")

    ui.tab("Constraints")
    ui.choose("new: f1", "plate_f")
    ui.choose("new: f2", "panda_hand_f")
    ui.choose("new: coordinates", "z: distance along f1's z axis (position of f2's origin) [m]")
    ui.fill("new: value", "0.1")
    ui.click("Add constraint between the selected features")
    c = spec_where(app, lambda s: len(s.constraints) == 1, 10, "the constraint").constraints[0]
    assert (c.f1, c.f2, c.coords, c.relation, c.target.value) == ("plate_f", "panda_hand_f", ["z"], "=", 0.1)

    ui.click("Play", anywhere=True)

    def converged():
        rec = st.last
        return rec is not None and st.sim.t > 0.5 and abs(rec.error[0]) < 1e-4

    wait_for(converged, 30, "the hand to hold 0.1 m above the plate")
    try:
        wait_for(lambda: "no warnings" in ui.status() or None, 10, "a status line without warnings")
    except AssertionError:
        raise AssertionError(f"status: {ui.status()!r}") from None
    table = wait_for(lambda: (lambda t: t if "+0.000" in t else None)(
        ui.page.locator("table").filter(visible=True).first.inner_text()), 10, "the live table to show it met")
    assert "z_panda_hand_f.z" in table and "100.000" in table and "mm" in table
    ui.shot("gui_authoring.png")
    st.set_playing(False)  # (housekeeping: software WebGL takes clicks faster when the scene is still)

    ui.tab("Task")
    ui.fill("save as", "authored")
    ui.click("Save As")
    saved = st.folder / "authored.json"
    wait_for(saved.is_file, 10, f"{saved} to be written")
    from taskspec.solver.spec.taskfile import process_umask

    assert saved.stat().st_mode & 0o777 == 0o666 & ~process_umask()  # 0644 under the usual umask, not 0600

    spec = load_task(saved)
    assert spec == st.spec
    log = simulate(spec, duration=3.0)
    final = log["z_panda_hand_f/error"][-1]
    assert abs(final[0]) < 1e-5, final  # the same constraint met headless: 0.1 m
    assert abs(log["z_panda_hand_f/z"][-1][0] - 0.1) < 1e-5
    if DEBUG:
        print(f"  authoring: {time.monotonic() - t_start:.1f} s")


# ---------------------------------------------------------------------- gizmo drags


def _gizmo_pixels(ui: Page) -> tuple[np.ndarray, np.ndarray]:
    """(mask of the pixels the gizmo draws, the picture with it): the View
    tab's 'gizmos' toggle switched off and on again."""
    box = ui.field("gizmos")
    with_gizmo = wait_for(ui.still, 15, "the picture to settle (gizmo shown)")
    box.uncheck()
    without = wait_for(lambda: (lambda img: img if img is not None and
                                np.mean(np.abs(img - with_gizmo).max(axis=2) > 40) > 2e-4 else None)(ui.still()),
                       15, "the gizmo to disappear (View: gizmos off)")
    box.check()

    def back():  # a settled picture in which the gizmo is drawn whole (its red x arrow among its pixels)
        img = ui.still()
        if img is None:
            return None
        mask = np.abs(img - without).max(axis=2) > 40
        mask[:, ui.scene_part():] = False  # the control panel floats over the canvas: its checkbox changed too
        return (mask, img) if np.count_nonzero(mask & _red(img)) > 20 else None

    return wait_for(back, 15, "the gizmo to come back (View: gizmos on)")


def _red(img: np.ndarray) -> np.ndarray:
    """drei's red of a gizmo's x axis (#ff2060): nothing else in the scene is that colour before the
    simulation has run (the constraint lines are grey until the first tick)."""
    return (img[..., 0] > 200) & (img[..., 1] < 110) & (img[..., 2] > 50) & (img[..., 2] < 160)


def _x_handle(ui: Page, obj: str = "plane_a"):
    """A point on the x arrow of the object's gizmo, in page pixels, and the
    arrow's direction on the screen: the arrow projected with the camera the
    tab reports, snapped to the nearest red pixel among the pixels the gizmo
    draws (View: gizmos off and on). Also returns the picture."""
    from taskspec.app.camera import project
    from taskspec.solver.inspect import pose_to_se3

    mask, img = _gizmo_pixels(ui)
    red = mask & _red(img)
    cam = ui.session.client.camera
    o = next(o for o in ui.app.state.spec.objects if o.name == obj)
    M = pose_to_se3(o.pose)  # world objects: the pose is the world pose
    scale = ui.session.tab_scene.object_gizmos[obj].scale
    pts = np.array([M.translation, M.translation + 0.85 * scale * M.rotation[:, 0]])
    h, w = img.shape[:2]
    (x0, y0), (x1, y1) = project(pts, cam.position, cam.look_at, fov=cam.fov, aspect=w / h) * [w, h]
    ry, rx = np.nonzero(red)
    assert len(rx) > 20, f"no red gizmo handle found ({len(rx)} pixels)"
    k = int(np.argmin(np.hypot(rx - x1, ry - y1)))
    assert np.hypot(rx[k] - x1, ry[k] - y1) < 12, "the projected x arrow is not where the gizmo is drawn"
    grab = np.array([rx[k], ry[k]], dtype=float)
    direction = np.array([x1 - x0, y1 - y0]) / max(np.hypot(x1 - x0, y1 - y0), 1.0)
    return grab, direction, img, mask


def _page_xy(ui: Page, grab) -> tuple[float, float]:
    box = ui.page.locator("canvas").first.bounding_box()
    return float(box["x"] + grab[0]), float(box["y"] + grab[1])


def _drag(ui: Page, start, direction, *, button: str, pixels: float = 60.0) -> None:
    m = ui.page.mouse
    m.move(*start)
    m.down(button=button)
    for k in range(1, 7):
        m.move(start[0] + direction[0] * pixels * k / 6, start[1] + direction[1] * pixels * k / 6)
    m.up(button=button)


def test_gizmo_drags_left_moves_the_object_right_moves_the_camera(gui):
    ui = gui
    open_template(ui, "seam_following.json")
    app, st, session = ui.app, ui.app.state, ui.session
    ui.tab("Objects")
    ui.choose("object", "plane_a")
    wait_for(lambda: session.tab_scene.object_gizmos.keys() == {"plane_a"} or None, 10,
             "the gizmo on the selected object only")
    ui.tab("View")
    grab, direction, picture, gizmo = _x_handle(ui)
    before = st.spec

    # left button: the object moves along its x axis, the pose fields follow, one undo step
    x0 = before.objects[0].pose.xyz[0]
    _drag(ui, _page_xy(ui, grab), direction, button="left")
    moved = spec_where(app, lambda s: abs(s.objects[0].pose.xyz[0] - x0) > 0.01, 10,
                       "plane_a to move along its x axis (left button)")
    assert moved.objects[0].pose.xyz[1:] == before.objects[0].pose.xyz[1:]
    ui.tab("Objects")
    shown = wait_for(lambda: (lambda v: v if abs(float(v) - st.spec.objects[0].pose.xyz[0]) < 1e-3 else None)(
        ui.field("xyz [m]").input_value()), 10, "the pose field to follow the drag")
    assert abs(float(shown) - x0) > 0.01
    assert len(st.undo_stack) == 1  # the whole drag is one undo step
    wait_for(lambda: not session.tab_scene.dragging or None, 10, "the drag's end to reach the server")
    ui.shot("gui_drag.png")

    ui.page.get_by_text(T_RE).first.click()  # focus outside any text field
    ui.page.keyboard.press("Control+z")
    spec_where(app, lambda s: s.objects[0].pose == before.objects[0].pose, 10, "Ctrl-Z to undo the drag")
    assert not st.undo_stack and len(st.redo_stack) == 1

    # right button, starting on the same handle (the gizmo is back where it was): the camera pans
    ui.tab("View")
    box = ui.page.locator("canvas").first.bounding_box()
    ui.page.mouse.move(box["x"] + 3, box["y"] + 3)  # off the gizmo: a hovered handle is drawn highlighted
    wait_for(lambda: (lambda img: img if np.mean(np.abs(img - picture).max(axis=2)[gizmo] > 24) < 0.05 else None)(
        ui.canvas()), 10, "the gizmo drawn where it was before the drag")
    camera_before = np.array(session.client.camera.position)
    _drag(ui, _page_xy(ui, grab), direction, button="right")
    wait_for(lambda: np.linalg.norm(np.array(session.client.camera.position) - camera_before) > 1e-3 or None, 10,
             "the camera to pan (right button)")
    wait_for(lambda: not session.tab_scene.dragging or None, 5, "the gesture to end")
    after = wait_for(ui.still, 10, "the picture to settle after the pan")
    assert np.mean(np.abs(after - picture).max(axis=2)[gizmo] > 24) > 0.2, "the picture did not move with the camera"
    assert st.spec == before, "a right-button drag on a gizmo changed the task"
    assert not st.undo_stack and len(st.redo_stack) == 1  # not even an undo step


# ---------------------------------------------------------------------- plots


SERIES = np.array([(0xE4, 0x1A, 0x1C), (0x37, 0x7E, 0xB8), (0x4D, 0xAF, 0x4A)])
"""the first plot colours (app.panels.plots.COLORS)"""


def _data(ui: Page, min_points: int, old=()):
    """Every uPlot chart in the page holds at least ``min_points`` samples, and none of them is one of
    the charts ``old`` (ids): a quick look, in the page's JavaScript, at the charts the server made
    after an edit or an Open (what the time limits are checked with; a chart of a hidden tab holds
    its data too)."""
    charts = ui.page.evaluate(UPLOTS)
    ui.last_curves = charts
    if not charts or any(c["id"] in old for c in charts):
        return None
    return charts if min(c["n"] for c in charts) >= min_points else None


def _chart_ids(ui: Page) -> set[str]:
    return {c["id"] for c in ui.page.evaluate(UPLOTS)}


def _curves(ui: Page, min_points: int = 10):
    """The plots' canvases show curves: every chart uPlot has in the page
    holds data, and the plot area has pixels of the series' colours."""
    charts = ui.page.evaluate(UPLOTS)
    ui.last_curves = charts
    if not charts or min(c["n"] for c in charts) < min_points or min(c["w"] for c in charts) < 50:
        return None
    best = 0
    canvases = ui.page.locator(".uplot-container canvas").filter(visible=True)
    for i in range(canvases.count()):  # every chart's canvas in the page (not only the first in the DOM)
        box = canvases.nth(i).bounding_box()
        if box is None or box["width"] < 50 or box["height"] < 20:
            continue
        # a page screenshot cropped to the plot (an element screenshot waits for the panel to hold still)
        img = pixels(ui.page.screenshot(clip=box))
        # within 80 of a series colour: a flat curve that lies on a pixel boundary (the symmetric y range
        # puts a constant 0 there) is drawn as two anti-aliased rows at ~3/4 of its colour, no pixel of it
        # within 40; the background and the grid are >= 150 away from every series colour
        near = np.min(np.abs(img[:, :, None, :] - SERIES[None, None]).max(axis=3), axis=2) < 80
        best = max(best, int(near.sum()))
    ui.last_curves = (charts, best)
    return charts if best > 30 else None


PLOT_BOUND = 2.0
"""[s] the issue's bound: curves within 2 s after an edit and after Open (on a machine with more work
than cores, times the measured :func:`slowness`, as every wait: printed with the figures)"""


def test_plots_show_curves_after_an_edit_and_after_open(gui):
    """The edit (the control mode) and the Open are clicked in the page while the simulation runs;
    within 2 s the page holds new charts with data (uPlot's own data, read in the page), and then
    their canvases show the curves. The page is steered to the controls while the simulation is
    paused (software WebGL draws every frame of a moving scene on the CPU: a page busy with that
    answers clicks in seconds); it runs from just before the click that is timed.
    (The one sample 2 s after a mode change seen before was the geometric seam's 12 s duration
    pausing the run in the middle of the test: the set-up gives it a longer run.)"""
    ui = gui
    open_template(ui, "seam_following_geometric.json")
    st = ui.app.state
    # (set-up) its 12 s would pause the run in the middle of the test; and a file to open later
    st.edit("a longer run", lambda d: d["control"].__setitem__("duration", 600.0))
    st.save("plots.json")
    try:
        ui.tab("Plots")
        ui.click("Play")
        try:
            wait_for(lambda: _curves(ui), 15, "the first curves")
        except AssertionError:
            ui.shot("debug_plots.png")
            raise AssertionError(f"no curves: {getattr(ui, 'last_curves', None)}") from None

        # the edit that restarts the plots' history: the control mode, in the page
        st.set_playing(False)
        ui.field("control mode").click()
        option = ui.page.get_by_role("option", name="acceleration", exact=True).filter(visible=True)
        option.wait_for()
        old = _chart_ids(ui)
        st.set_playing(True)
        option.click()
        t_edit = time.monotonic()
        spec_where(ui.app, lambda s: s.control.mode == "acceleration", 5, "the edit")
        try:
            wait_for(lambda: _data(ui, 5, old), PLOT_BOUND - (time.monotonic() - t_edit),
                     f"new charts with data within {PLOT_BOUND:g} s of the edit")
            ui.edit_s = time.monotonic() - t_edit
            charts = wait_for(lambda: _curves(ui, 5), 10, "the curves drawn")
        except AssertionError:
            ui.shot("debug_plots.png")
            raise AssertionError(f"no curves {PLOT_BOUND:g} s after the edit: {getattr(ui, 'last_curves', None)}") \
                from None
        assert all(c["x1"] == 0.0 for c in charts)  # the newest sample at the right edge
        ui.shot("gui_plots.png")

        # Open, in the page: the mode change is unsaved, so the modal asks first; Discard opens
        st.set_playing(False)
        ui.tab("Task")
        ui.choose("file", "plots.json")
        ui.click("Open")
        discard = ui.page.get_by_role("button", name="Discard", exact=True).filter(visible=True)
        discard.wait_for()
        old = _chart_ids(ui)
        st.set_playing(True)  # a running simulation runs on into the task opened
        discard.click()
        t_open = time.monotonic()
        spec_where(ui.app, lambda s: s.control.mode == "velocity", 10, "plots.json opened")
        wait_for(lambda: _data(ui, 5, old), PLOT_BOUND - (time.monotonic() - t_open),
                 f"new charts with data within {PLOT_BOUND:g} s of Open")
        ui.open_s = time.monotonic() - t_open
        st.set_playing(False)  # (the data is there: the page shows the tab sooner when the scene is still)
        ui.tab("Plots")
        wait_for(lambda: _curves(ui, 5), 10, "the curves drawn after Open")
        print(f"\nplots: new charts with data {ui.edit_s:.2f} s after the edit, {ui.open_s:.2f} s after Open "
              f"(bound {PLOT_BOUND:g} s x the machine's slowness now, {slowness():.2f})")
    finally:
        st.set_playing(False)


SCALES = """() => Object.entries((window.__viserTestpoints || {}).uplots || {}).map(([id, u]) => {
    const x = u.chart.data[0], y = u.chart.data[1];
    const first = y.findIndex(v => Number.isFinite(v));
    return {id: id, n: x.length, x0: first >= 0 ? x[first] : null, x1: x[x.length - 1], lo: u.chart.scales.x.min,
            hi: u.chart.scales.x.max, y1: y[y.length - 1], i1: u.chart.series[1].idxs ? u.chart.series[1].idxs[1] : null};
    })"""
SCROLL_S = 40.0
"""[s of sim] the plots are watched for (the blank plots came after ~15 s, when the history wrapped)"""


def test_plots_scroll_for_40_s_of_simulated_time(gui):
    """The default seam plays for 40 s of simulated time (its duration made longer: set-up); every
    second, uPlot's own state in the page has the x range within the plot window [-T, 0] (a step of
    its zoom-out at first), the newest sample at 0 and every sample inside; once T has gone by the
    range is the window and the data spans it; and the
    curves keep changing (the page is still drawn to). Then pause, Reset and Play: the same holds for
    the new data. Before the fix the x range drifted off the data once the rolling history wrapped."""
    ui = gui
    open_template(ui, "seam_following.json")
    st = ui.app.state
    st.edit("a longer run", lambda d: d["control"].__setitem__("duration", 600.0))
    window = ui.session.plots.seconds
    ui.tab("Plots")
    st.set_speed(4.0)
    seen: list[dict] = []

    def holds(min_t: float):
        if not st.playing:  # (set-up: the seam pauses in its final phase at ~34 s; Play runs on there)
            st.set_playing(True)
        charts = ui.page.evaluate(SCALES)
        if not charts:
            return None
        t = st.sim.t
        for c in charts:
            assert c["hi"] == 0.0 and -window - 1e-9 <= c["lo"] < 0.0, (t, c)  # [-T, 0], or a step on the way
            assert c["x1"] == 0.0 and c["lo"] - 1e-6 <= c["x0"] <= 0.0, (t, c)  # newest and oldest inside
            assert c["i1"] in (None, c["n"] - 1), (t, c)  # and uPlot draws up to the newest
        seen.append({"t": t, "charts": charts})
        return t >= min_t or None

    try:
        st.set_playing(True)
        wait_for(lambda: holds(SCROLL_S), SCROLL_S * 5.0, f"{SCROLL_S:g} s of simulated time", poll=1.0)
        # once the page's data has spanned the window (the page lags the simulation by up to seconds of
        # simulated time on a loaded machine: sim.t does not say when), it keeps spanning it, on [-T, 0]
        spans = [all(c["x0"] <= -0.95 * window and c["lo"] == -window for c in s["charts"]) for s in seen]
        assert True in spans, seen[-1:]
        first = spans.index(True)
        assert all(spans[first:]), [s for s, ok in zip(seen[first:], spans[first:]) if not ok][:1]
        assert seen[first]["t"] < SCROLL_S - 5.0, seen[first]  # and it got there with seconds to spare
        late = [tuple(c["y1"] for c in s["charts"]) for s in seen if s["t"] > SCROLL_S - 10.0]
        assert len(set(late)) > 1, "the curves stopped changing"
        st.set_playing(False)
        ui.click("Reset")
        wait_for(lambda: st.sim.t == 0.0 or None, 5, "the reset")
        st.set_playing(True)
        wait_for(lambda: st.sim.t > 1.0 or None, 10, "a second after the reset")
        seen.clear()
        wait_for(lambda: holds(1.5) and max(c["x0"] for c in seen[-1]["charts"]) >= -(st.sim.t + 0.5) or None,
                 10, "the plots restarted after Reset")
        print(f"\nplots: watched {len(seen)} times after Reset; x range [-{window:g}, 0] throughout")
    finally:
        st.set_playing(False)
        st.set_speed(1.0)


# ---------------------------------------------------------------------- two tabs, speed


def _procstat():
    """bench/procstat.py (the soaks' /proc readings: this process's CPU, its threads', the
    machine's, the processes it started), loaded by path: bench/ is scripts, not a package."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("taskspec_bench_procstat", ROOT / "bench" / "procstat.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


procstat = _procstat()

MEASURE_S = 15.0
"""[s] the speed figures are averaged over this long"""


def test_two_tabs_each_their_own_selection_one_simulation_and_the_server_cpu_recorded(gui, browser):
    import json

    ui = gui
    open_template(ui, "seam_following.json")
    app, st = ui.app, ui.app.state
    other = Page(browser, ui.url, app, width=800, height=560)
    try:
        ui.tab("Features")
        ui.choose("feature", "f1b")
        other.tab("Features")
        other.choose("feature", "f2b")
        # (the selection is set in the click's callback, on viser's thread, before the gizmo is made)
        wait_for(lambda: (other.session.tab_scene.selection == ("feature", "f2b")
                          and set(other.session.tab_scene.feature_gizmos) == {"f2b"}) or None, 5,
                 "tab 2's selection and its gizmo")
        assert ui.session.features.selected == "f1b" and ui.session.tab_scene.selection == ("feature", "f1b")
        assert set(ui.session.tab_scene.feature_gizmos) == {"f1b"}

        # view toggles are the tab's own: hiding labels, frames and lines in one leaves the other as it was
        ui.tab("View")
        mine, theirs = wait_for(ui.still, 10, "tab 1 at rest"), wait_for(other.still, 10, "tab 2 at rest")
        for label in ("labels", "feature frames", "constraint lines"):
            ui.field(label).uncheck()
        scene_1, scene_2 = ui.scene_part(), other.scene_part()

        def changed(img, ref, part):
            return np.mean(np.abs(img - ref).max(axis=2)[:, :part] > 40)

        wait_for(lambda: changed(ui.canvas(), mine, scene_1) > 2e-4 or None, 10,
                 "labels, frames and lines to go in tab 1")
        assert changed(other.canvas(), theirs, scene_2) < 1e-4, "tab 2 changed too"

        # Speed: speed 1, two tabs, the analysis panel on (as it is by default) and shown in tab 1
        ui.tab("Analysis")  # (before Play: a page drawing a moving scene takes clicks slowly)
        other.click("Play")
        wait_for(lambda: all(float(T_RE.search(p.status()).group(1)) > 0.5 for p in (ui, other)) or None, 15,
                 "both tabs to show the one simulation running")
        assert ui.session.analysis.on and app.diagnostics.analysis_on
        procstat.children_yield()
        time.sleep(1.0)  # (the first second after Play: the panels' first updates, the browsers' priority)
        c0, w0, u0, s0, th0, m0 = (procstat.cpu_seconds(), time.monotonic(), app.scene.updates, st.sim.t,
                                   procstat.thread_cpu(), (procstat.machine_busy(), procstat.tree_cpu()))
        time.sleep(MEASURE_S)
        c1, w1, u1, s1, th1, m1 = (procstat.cpu_seconds(), time.monotonic(), app.scene.updates, st.sim.t,
                                   procstat.thread_cpu(), (procstat.machine_busy(), procstat.tree_cpu()))
        cpu, scene_hz = (c1 - c0) / (w1 - w0), (u1 - u0) / (w1 - w0)
        others = max(0.0, (m1[0] - m0[0]) - (m1[1] - m0[1])) / (w1 - w0)
        import os

        load = os.getloadavg()[0] / (os.cpu_count() or 1)
        figures = {"server_cpu_share_of_one_core": round(cpu, 3), "scene_updates_per_s": round(scene_hz, 1),
                   "tabs": 2, "speed": st.speed, "analysis_on": True,
                   "sim_seconds_per_second": round((s1 - s0) / (w1 - w0), 3),
                   "task": "seam_following.json", "seconds": round(w1 - w0, 1),
                   "machine_load_per_core": round(load, 2), "other_work_cores": round(others, 2),
                   "threads": {k: round((v - th0.get(k, 0.0)) / (w1 - w0), 3) for k, v in th1.items()
                               if v - th0.get(k, 0.0) > 0.005}}
        OUT.mkdir(parents=True, exist_ok=True)
        (OUT / "gui_speed.json").write_text(json.dumps(figures, indent=2) + "\n")
        print(f"\nGUI server: {cpu:.1%} of one core, scene {scene_hz:.1f} Hz (two tabs, speed 1, analysis on)")
        assert "free:" in ui.page.get_by_text("free:").first.inner_text()  # the analysis panel, live
        # The CPU share and the frame rate are measured and recorded (out/gui_speed.json, and printed), not
        # held against the GUI here: they are speeds, which a loaded machine changes; bench/soak_gui.py
        # --speed-only checks them (<= 30 % of one core, >= 30 Hz) on a quiet one. What holds anywhere:
        # the simulation ran and the scene followed it.
        assert s1 > s0 and u1 > u0, figures
    finally:
        st.set_playing(False)
        other.page.close()


WS_PROBE = """(url) => new Promise((done) => {
    const ws = new WebSocket(url, ["viser-v" + VERSION]);
    ws.onopen = () => { ws.close(); done("open"); };
    ws.onerror = () => done("refused");
})"""


class _Elsewhere:
    """Another site on this machine (http://127.0.0.1:OTHER/): a blank page, as any page the user
    visits could be. Its websocket requests carry its Origin, and the cookie of 127.0.0.1 (cookies
    are not kept per port, and SameSite counts 127.0.0.1 as the same site)."""

    def __enter__(self):
        import http.server
        import threading

        class Blank(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                body = b"<!doctype html><title>elsewhere</title>"
                self.send_response(200)
                self.send_header("Content-Type", "text/html")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Blank)
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/"
        return self

    def __exit__(self, *exc):
        self.httpd.shutdown()
        self.httpd.server_close()


def test_only_the_page_opened_with_its_token_gets_a_websocket(gui, browser):
    """Issue 21 in a real browser (its own Origin and cookie handling): the page without the token
    is refused (403) and so is a websocket from it; a page of another origin on this machine
    cannot open the server's websocket, even with the cookie the token URL set (the browser sends
    it: only the Origin check stops it); a page of this origin with that cookie can (so the
    refusals can fail). A context of its own: the shared tab is untouched."""
    import viser

    ui, app = gui, gui.app
    port = int(re.search(r":(\d+)/", ui.url).group(1))
    ws_url = f"ws://127.0.0.1:{port}/"
    probe = WS_PROBE.replace("VERSION", repr(viser.__version__))
    before = set(app.sessions.values())  # (a tab of an earlier test may still be closing: fewer later)
    context = browser.new_context()
    try:
        page = context.new_page()
        answer = page.goto(f"http://127.0.0.1:{port}/")
        assert answer.status == 403 and "token" in page.content()
        assert page.evaluate(probe, ws_url) == "refused"  # this origin, no token
        assert "websocket refused: no valid token (open the URL printed at start)" in ui.access.reasons
        assert context.request.get(ui.url).status == 200  # the token URL: its cookie is in the context now
        assert any(c["name"] == f"taskspec-token-{port}" for c in context.cookies())
        with _Elsewhere() as other:
            page.goto(other.url)
            assert page.evaluate(probe, ws_url) == "refused"  # the cookie does not make another origin this one
            foreign = f"websocket refused: Origin {other.url[:-1]!r} is not this server's page"
            wait_for(lambda: foreign in ui.access.reasons, 5, "the server to refuse the other origin")
        assert page.goto(f"http://127.0.0.1:{port}/nothing-here").status == 404  # this origin, with the cookie
        assert page.evaluate(probe, ws_url) == "open"
    finally:
        context.close()
    assert set(app.sessions.values()) <= before  # no tab came of any of them (the probe sends no camera)
