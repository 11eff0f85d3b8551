"""The taskspec GUI: one viser server, one task, one simulation, a GUI per tab.

:class:`TaskspecApp` holds what every tab shares - the :class:`AppState`
(task, simulation), the :class:`SharedScene` and the diagnostics - and
builds a :class:`Session` (panels, selection, gizmos, camera) for every tab
that connects. It can be built on any viser server without blocking: tests
attach a session to the server's own GUI (:meth:`TaskspecApp.attach`),
drive its handles directly and call :meth:`TaskspecApp.step_once`.
:func:`run_gui` is what ``taskspec gui`` calls: it serves until interrupted.

Threads: viser's (websocket + callback pool), the simulation thread
(:mod:`app.simloop`, real time x speed) and the view thread here. A frame
(:meth:`TaskspecApp._frame`) pushes the scene, each tab's status line and
plots at lower rates, and diagnoses (joint limits, unreachable targets, the
specification analysis) at most twice a second; it runs ``SCENE_HZ`` times
a second, in the simulation thread right after each of its rounds of steps
while it plays on schedule, else in the view thread. All of them meet at
the state's lock.

What a frame costs is mostly viser's, per message and per tab: the scene
sends a pose, a line or an arrow only when it moved visibly (0.4 mm, see
:data:`app.scene.MESH_STEP`), in one atomic block, and each tab's panel
updates of a frame go out in one atomic block of that tab (a message
outside one wakes viser's event loop by itself).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import threading
import time
from pathlib import Path

import viser

from taskspec.solver import TaskError, load_task
from taskspec.solver.inspect import SAVED_TASKS
from taskspec.solver.inspect import is_sweep_folder, open_sweep

from .access import WILDCARD, Access, guarded_server, is_loopback, page_url
from .camera import framing
from .diagnostics import Diagnostics
from .document import EMPTY_TEMPLATE
from .operator import OperatorSession
from .replay.opener import RunOpener
from .replay.run import ReplayError, load_run
from .replay.sweep import SweepBrowser
from .replay.viewer import ReplayViewer
from .scene import SharedScene
from .session import STATUS_EVERY, Session
from .simloop import SimLoop
from .state import AppState, robots_signature

SCENE_HZ = 38.0
"""frames a second: the scene (and the simulation's wake-ups, which the frames follow). At least 30
are wanted; on a 2-core machine busy with two software-rendered tabs 4-5 % of the wake-ups come too
late for their frame (36-37 measured). Each frame costs a wake-up of two threads (the simulation's,
viser's event loop), and a thread that wakes from sleep runs its first milliseconds slower (cold
caches: ~1.5 ms of extra CPU per wake-up on that machine, measured on the seam's ticks)"""
FRAME_GAP = (0.5, 1.15)
"""[periods] a frame follows a round of the simulation's steps at least FRAME_GAP[0] periods after
the last frame; the view thread draws one when there was none for FRAME_GAP[1] periods"""
WATCHDOG = 0.1
"""[s] how often the view thread looks for frames while the simulation plays (and draws them)"""
TEMPLATES = SAVED_TASKS


def default_task() -> Path | None:
    """saved_tasks/seam_following.json (the geometric variant until the force one exists)."""
    for name in ("seam_following.json", "seam_following_geometric.json"):
        if (TEMPLATES / name).is_file():
            return TEMPLATES / name
    return None


class TaskspecApp:
    def __init__(self, server: viser.ViserServer, file: str | Path | None = None,
                 folder: str | Path = "saved_tasks", *, templates: str | Path = TEMPLATES, start: bool = True,
                 per_client: bool = True, operator: bool = False, runs: RunOpener | None = None):
        """``operator``: every tab is the operator's view (:mod:`app.operator`) of the task or template
        ``file`` (a template: its parameter form), not the expert's editor. ``runs``: where "Open run…"
        serves a replay (default: the loopback host, a token of its own)."""
        self.server = server
        self.operator = operator
        self.runs = runs if runs is not None else RunOpener()
        """'Open run…': the replay a tab opened, on a page of its own"""
        self.state = state = AppState(folder=folder, templates=templates)
        self.loop = SimLoop(state)
        self.diagnostics = Diagnostics(state)
        server.gui.configure_theme(control_width="large", show_share_button=False)
        server.gui.set_panel_label("taskspec")
        self.scene = SharedScene(server, state, on_pick=self._pick)
        self.sessions: dict[object, Session] = {}
        """client id -> its tab's session (('local', id) for a session on the server's own GUI: tests)"""
        self.ui: Session | None = None
        """the last session attached to the server's own GUI (tests)"""
        self._framed = (None, None)
        self.tick_stats = (state.flags_seen, None)
        """(flags of the ticks since the last status update OR-ed, their mean time [us]): read once for all tabs"""
        state.listeners.append(self._on_change)

        path = Path(file) if file else default_task()
        self.operator_template = operator_template(state, path) if operator and path is not None else None
        """the parametric template the operator's form fills in (None: a plain task file)"""
        if self.operator_template is not None:
            state.new_from_parameters(self.operator_template, {})
        elif path is None or not state.open_path(path):
            state.new_from_template(EMPTY_TEMPLATE)

        if per_client:
            server.on_client_connect(self._connect)
            server.on_client_disconnect(self._disconnect)
        self._stop = threading.Event()
        self._view = threading.Thread(target=self._view_loop, name="taskspec-view", daemon=True)
        self._frame_lock = threading.Lock()
        self._frame_no = 0
        self._last_frame = -1e9
        self._moved, self._rate_since = 0, time.perf_counter()
        _send_at_once(getattr(server, "_websock_server", None))
        self.loop.after_round = self._after_round
        self.loop.wake = 1.0 / SCENE_HZ
        self.scene_rate = 0.0
        """measured scene updates per second (frames in which something moved)"""
        if start:
            self.start()

    # ------------------------------------------------------------------ tabs

    def attach(self, gui=None, scene=None, client=None) -> Session:
        """A session on ``gui`` / ``scene`` (default: the server's own, which
        every tab would see: for tests without a browser)."""
        gui = gui if gui is not None else self.server.gui
        scene = scene if scene is not None else self.server.scene
        if self.operator:
            session = OperatorSession(self, gui, scene, client, template=self.operator_template)
        else:
            session = Session(self, gui, scene, client)
        with self.state.lock:
            self.sessions[session.client_id if client is not None else ("local", id(session))] = session
            session.refresh_all()
            session.tab_scene.sync()
        if client is None:
            self.ui = session
        return session

    def switch_view(self, session, *, operator: bool):
        """The toggle in the page: this tab (``session``) becomes the operator's view of the task, or the
        expert's editor again; every other tab, the task and the simulation stay as they are. The operator's
        view gets the template's form when the task is a library template, else none. Returns the new
        session (the old one if the tab is gone)."""
        with self.state.lock:
            key = next((k for k, v in self.sessions.items() if v is session), None)
            if key is None or session.closed:
                return session
            session.close()
            for g in list(session.tab_scene.gizmos.values()):
                if not g._impl.removed:
                    g.remove()
            gui, scene_api, client = session.gui, session.tab_scene.scene, session.client
            gui.reset()
            if operator:
                path = self.state.path
                template = operator_template(self.state, path) if path is not None else None
                new = OperatorSession(self, gui, scene_api, client, template=template, toggle=True)
            else:
                new = Session(self, gui, scene_api, client)
            self.sessions[key] = new
            self.state.forget_tab(session)
            new.refresh_all()
            new.tab_scene.sync()
            if client is None:
                self.ui = new
        return new

    def _connect(self, client) -> None:
        _send_at_once(getattr(client, "_websock_connection", None))
        session = self.attach(client.gui, client.scene, client)
        session.frame_camera()

    def _disconnect(self, client) -> None:
        with self.state.lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()
            self.state.forget_tab(session)

    def _sessions(self) -> list[Session]:
        return list(self.sessions.values())

    def _pick(self, client_id, kind: str, name: str) -> None:
        session = self.sessions.get(client_id) or self.ui
        if session is not None:
            session.pick(kind, name)

    # ------------------------------------------------------------------ wiring

    def _on_change(self, what: str, origin) -> None:
        # what a change redraws goes out as one websocket message per tab (viser sends the updates
        # of an atomic block together): the page applies a refresh of every panel at once
        if what == "task":
            with self.server.atomic():
                self.scene.sync()
        for s in self._sessions():
            with _atomic(s):
                s.on_change(what, origin)
        if what == "task":
            framed = (self.state.loads, robots_signature(self.state.spec))
            if framed != self._framed:  # a task was opened or made new, or robots were added or moved
                new_task = framed[0] != self._framed[0]
                self._framed = framed
                self.frame_cameras(origin, everyone=new_task and origin is None)

    def frame_cameras(self, origin=None, *, everyone: bool = False) -> None:
        """The camera of the tab that acted (every tab's if ``everyone``) and
        the one new tabs start with, pointed at the scene."""
        position, look_at = framing(self.scene.scene_points())
        self.server.initial_camera.position = position
        self.server.initial_camera.look_at = look_at
        for s in self._sessions():
            if everyone or s is origin:
                s.frame_camera()

    # ------------------------------------------------------------------ running

    def start(self) -> None:
        self.loop.start()
        self._view.start()

    def stop(self) -> None:
        self._stop.set()
        self.loop.stop()
        if self._view.is_alive():
            self._view.join(timeout=2.0)
        self.runs.stop()

    def step_once(self) -> None:
        """One control tick and one view update, in the caller's thread (tests)."""
        self.state.step()
        self.scene.update(force=True)  # every pose exact (the view loop sends what moved visibly)
        self.tick_stats = self.state.take_tick_stats()
        self.diagnostics.update(force=True)
        for s in self._sessions():
            s.sim.update()
            s.plots.update()
            s.live.update()
            s.analysis.update()

    def _view_loop(self) -> None:
        """The frames while the simulation does not draw them: paused (at ``SCENE_HZ``), or late
        (no frame for ``FRAME_GAP[1]`` periods). While it runs on schedule, the simulation thread
        draws each frame right after its round of steps (:meth:`_after_round`): one thread waking
        SCENE_HZ times a second, not two (each wake-up of a sleeping thread costs as much CPU as
        several ticks: cold caches)."""
        due = FRAME_GAP[1] / SCENE_HZ
        while not self._stop.is_set():
            since = time.perf_counter() - self._last_frame
            if since >= due:
                self._frame()
                since = 0.0
            # while playing, the simulation thread draws: look again in a while (a frame within
            # WATCHDOG s if it stops drawing: paused, or stuck)
            self._stop.wait(WATCHDOG if self.state.playing else max(0.001, due - since))

    def _after_round(self, caught_up: bool) -> None:
        """Called by the simulation thread after each round of steps: a frame, if one is due
        (``FRAME_GAP[0]`` periods after the last one when the round caught up with the clock, a
        whole period when it is late)."""
        since = time.perf_counter() - self._last_frame
        if since >= (FRAME_GAP[0] if caught_up else 1.0) / SCENE_HZ:
            self._frame()

    def _frame(self) -> None:
        """One frame: the scene, and every tab's panels at their rates (never two at once: the
        simulation thread skips a frame the view thread is drawing)."""
        if not self._frame_lock.acquire(blocking=False):
            return
        try:
            self._last_frame = now = time.perf_counter()
            frame = self._frame_no
            self._frame_no += 1
            sessions = self._sessions()
            status = frame % STATUS_EVERY == 0
            with contextlib.ExitStack() as atomic:
                # The frame's messages go out together: the scene's in one block, each tab's panel
                # updates in one block of that tab (a message outside a block wakes viser's event
                # loop by itself), all ending at once (one wake-up of the event loop for them all).
                atomic.enter_context(self.server.atomic())
                if status:
                    for s in sessions:
                        atomic.enter_context(_atomic(s))
                if self.scene.update():
                    self._moved += 1
                if status:
                    self.tick_stats = self.state.take_tick_stats()
                    self.diagnostics.analysis_on = any(s.analysis.on for s in sessions)
                    self.diagnostics.update()
                for s in sessions:
                    s.tick(frame)
            if now - self._rate_since >= 1.0:
                self.scene_rate = self._moved / (now - self._rate_since)
                self._moved, self._rate_since = 0, now
        except Exception as e:  # the view must survive anything, too
            self.state.say(f"view: {type(e).__name__}: {e}", error=True)
        finally:
            self._frame_lock.release()


def _send_at_once(handler) -> None:
    """viser waits 1/60 s after each websocket message it sends, to gather the updates pushed one by
    one after it; a frame here pushes its updates in atomic blocks, and an edit's redraw too, so the
    wait only costs a wake-up of viser's event loop (a timer) per message and tab. Best effort (a
    viser internal, ``AsyncMessageBuffer.window_duration_sec``): nothing changes if it is not there."""
    try:
        handler.get_message_buffer().window_duration_sec = 0.0
    except Exception:
        pass


def _atomic(session):
    """The tab's own atomic block (viser: its messages go out together), or nothing (a session on
    the server's GUI, in tests)."""
    client = session.client
    return client.atomic() if client is not None else contextlib.nullcontext()


def operator_template(state: AppState, path: Path) -> str | None:
    """The parametric template of the library that ``path`` names (its file in the library's
    templates/, or its name there, with or without .json), else None (a plain task file, or a
    template elsewhere: opened with its defaults, without the form)."""
    names = state.parametric_templates()
    if path.exists():
        inside = path.resolve().parent == (state.templates / "templates").resolve()
        return path.name if inside and path.name in names else None
    return next((n for n in (path.name, f"{path.name}.json") if n in names), None)


def run_gui(file: str | None, host: str = "127.0.0.1", port: int = 8080, folder: str = "saved_tasks", *,
            token: str | None = None, operator: bool = False) -> None:
    """Serve the GUI until Ctrl-C (``taskspec gui``). A FILE that does not
    load raises :class:`solver.errors.TaskError` before anything is served.

    Only this server's page, opened with its token, gets a tab (:mod:`app.access`): the token is
    ``token`` or a fresh one, printed in the URL to open. A host other than loopback serves the
    network, so it is said, with the token, that the traffic is plain http."""
    if file and (not operator or Path(file).exists()):  # (an operator may name a library template)
        load_task(file)
    _serve(host, port, token, "taskspec",
           lambda server, access: TaskspecApp(server, file, folder, operator=operator,
                                              runs=RunOpener(host, access.token)),
           lambda port_, token_: banner(host, port_, token_, folder))


def run_replay(folders: list[str], host: str = "127.0.0.1", port: int = 8080, *, token: str | None = None) -> None:
    """Serve the replay of one finished run, or two compared (``taskspec gui --replay OUT [--replay OUT2]``),
    or a sweep's folder as a table of runs, any of them replayed (:class:`~.replay.sweep.SweepBrowser`),
    until Ctrl-C. A folder that is not a replayable run raises :class:`ReplayError` before anything is
    served."""
    if any(is_sweep_folder(f) for f in folders):
        if len(folders) != 1:
            raise ReplayError("a sweep's folder is replayed alone (its table picks the run): give one --replay")
        try:
            open_sweep(folders[0])
        except TaskError as e:
            raise ReplayError(f"'{folders[0]}' is not a readable sweep: {e}") from None
        _serve(host, port, token, "taskspec sweep", lambda server, _: SweepBrowser(server, folders[0]),
               lambda port_, token_: f"taskspec sweep table of {folders[0]} on {page_url(host, port_, token_)}\n"
                                     "  (open this URL; Ctrl-C stops)")
        return
    runs = [load_run(f) for f in folders]
    _serve(host, port, token, "taskspec replay", lambda server, _: ReplayViewer(server, runs),
           lambda port_, token_: f"taskspec replay of {', '.join(str(r.folder) for r in runs)} on "
                                 f"{page_url(host, port_, token_)}\n  (open this URL; Ctrl-C stops)")


def _serve(host: str, port: int, token: str | None, label: str, make, says) -> None:
    """A guarded server (:mod:`app.access`) with ``make(server, access)`` on it (anything with ``stop()``),
    what ``says(port, token)`` printed, until Ctrl-C; then both stopped."""
    access = Access(host, token)
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: its URL has no token, which would not open
        server = guarded_server(host, port, access, label=label, verbose=False)
    served = make(server, access)
    print(says(server.get_port(), access.token), flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        served.stop()
        server.stop()


def banner(host: str, port: int, token: str, folder: str | Path) -> str:
    """What ``taskspec gui`` prints at start: the URL to open, with the token."""
    text = (f"taskspec GUI on {page_url(host, port, token)}\n"
            f"  (open this URL: the page needs its token; task folder {Path(folder).resolve()}; Ctrl-C stops)")
    if not is_loopback(host):
        text += (f"\n  --host {host} serves the network: anyone with this URL can edit and save tasks, and the "
                 "traffic is plain http (the token can be read on the way); a new token is made at every start")
        if host in WILDCARD:
            text += "\n  (from another machine: this machine's name or address in place of 127.0.0.1)"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="taskspec gui", description="author and simulate a task in the browser")
    parser.add_argument("file", nargs="?", help="task file (default: saved_tasks/seam_following.json)")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    parser.add_argument("--port", type=int, default=8080)
    parser.add_argument("--folder", default="saved_tasks", help="where Save writes task files")
    parser.add_argument("--operator", action="store_true",
                        help="the operator's view of FILE (a task, or a template by file or name: its "
                             "parameter form), without the editor")
    parser.add_argument("--replay", action="append", metavar="OUT_DIR",
                        help="show a finished run (the --out folder of taskspec run) instead of a live "
                             "simulation; twice: the second as a ghost, compared")
    args = parser.parse_args(argv)
    if args.replay:
        if args.file or len(args.replay) > 2:
            parser.error("--replay takes one or two run folders and no task file")
        try:
            run_replay(args.replay, args.host, args.port)
        except ReplayError as e:
            print(f"taskspec gui: {e}", file=sys.stderr)
            return 2
        return 0
    run_gui(args.file, args.host, args.port, args.folder, operator=args.operator)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
