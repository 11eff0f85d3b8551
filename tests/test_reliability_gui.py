"""Issue 21, "The GUI is the user's alone": only the served page with its
token gets a tab, and the GUI's writes never hit the wrong file.

- the websocket: a client with a foreign Origin, or without the token, is
  refused in the handshake (403): no state, no edit, no tab, even if it sends
  its edit right behind the request; the page itself (and its cookie) only
  with the token; the printed URL works;
- the files: Save writes only the file that was opened (outside --folder it
  asks, naming it; it never writes F/x.json for O/x.json); every write that
  replaces a file asks and keeps its mode; bad names are said in the tab;
  nothing is written that the loader would refuse (its 16 MiB limit).

Waits are on state (a deadline only bounds them), never on time.
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import msgspec
import pytest
import viser
import websockets
from conftest import ROOT, TIMED_SEAM, free_port, press
from viser import _messages as vm

from taskspec.app import TaskspecApp
from taskspec.app.access import Access, guarded_server, is_loopback, page_url
from taskspec.app.files import Stamp, write_task
from taskspec.app.server import banner
from taskspec.solver import SaveError, load_task

PROTOCOL = f"viser-v{viser.__version__}"
DEADLINE = 60.0
"""[s] the longest a wait on state may take before the test fails (a loaded 2-core machine)"""


def wait_for(condition, what: str, deadline: float = DEADLINE) -> None:
    end = time.monotonic() + deadline
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def message(ui) -> str:
    return ui.sim.message.content


# --------------------------------------------------------------------------- the websocket


@pytest.fixture
def guarded(tmp_path):
    """(app, access, port): a TaskspecApp with per-tab sessions and one on the server's GUI, on a
    guarded server (simulation not running)."""
    access = Access("127.0.0.1", quiet=True)
    server = guarded_server("127.0.0.1", free_port(), access, verbose=False)
    app = TaskspecApp(server, TIMED_SEAM, tmp_path / "tasks", start=False)
    app.attach()
    yield app, access, server.get_port()
    app.stop()
    server.stop()


def tabs(app) -> list:
    """The sessions of browser tabs (not the one on the server's GUI)."""
    return [k for k in app.sessions if not (isinstance(k, tuple) and k[0] == "local")]


def _encode(msg) -> bytes:
    return msgspec.msgpack.encode(msg.as_serializable_dict())


def _camera() -> bytes:
    return _encode(vm.ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.0, 1.0, 1.0), fov=1.0, near=0.01,
                                          far=100.0, image_height=480, image_width=640, look_at=(0.0, 0.0, 0.0),
                                          up_direction=(0.0, 0.0, 1.0)))


def _rename(app, name: str) -> bytes:
    """What a tab sends when the task's name is typed into the server-GUI session's field."""
    return _encode(vm.GuiUpdateMessage(uuid=app.ui.task.name._impl.uuid, updates={"value": name}))


async def _client(port: int, *, origin: str | None, query: str = "", send=()) -> int:
    """Connect, send ``send``, read what comes in within the first message; the number of messages read."""
    async with websockets.connect(f"ws://127.0.0.1:{port}/{query}", origin=origin, subprotocols=[PROTOCOL],
                                  open_timeout=DEADLINE, max_size=2**28) as ws:
        for data in send:
            await ws.send(data)
        await asyncio.wait_for(ws.recv(), DEADLINE)
        return 1


def _refused(port: int, **kw) -> None:
    with pytest.raises(websockets.exceptions.InvalidStatus) as e:
        asyncio.run(_client(port, **kw))
    assert e.value.response.status_code == 403


def test_a_foreign_origin_or_no_token_gets_no_state_no_edit_and_no_tab(guarded):
    app, access, port = guarded
    st = app.state
    own = f"http://127.0.0.1:{port}"
    token = f"?token={access.token}"
    name, revision = st.spec.name, st.revision

    # refused in the handshake: nothing of the state can come (no websocket), the edit is not read
    _refused(port, origin="http://evil.example", query=token, send=(_camera(), _rename(app, "evil")))
    _refused(port, origin=f"http://127.0.0.1:{port + 1}", query=token)  # another port is another origin
    _refused(port, origin=own, send=(_camera(), _rename(app, "evil")))  # no token
    _refused(port, origin=own, query="?token=" + access.token[:-1] + "x")  # a wrong token
    _refused(port, origin=None, query=token)  # no Origin at all
    assert access.refused == 5 and not tabs(app) and (st.spec.name, st.revision) == (name, revision)

    # the same client with its own origin and the token: the state, a tab, and the edit (so the above can fail)
    assert asyncio.run(_client(port, origin=own, query=token, send=(_camera(), _rename(app, "renamed")))) == 1
    wait_for(lambda: st.spec.name == "renamed", "the authorised edit")
    wait_for(lambda: tabs(app), "the authorised tab's session")
    # loopback names are one origin: localhost and [::1] pages of this port are this server's
    assert asyncio.run(_client(port, origin=f"http://localhost:{port}", query=token)) == 1
    assert access.refused == 5


def _frame(payload: bytes) -> bytes:
    """A masked binary websocket frame (what a browser sends)."""
    mask, n = b"\x01\x02\x03\x04", len(payload)
    header = bytes([0x82]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + n.to_bytes(2, "big"))
    return header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


def _raw_upgrade(port: int, origin: str, path: str, payloads, then=None) -> bytes:
    """An upgrade request with the websocket frames of ``payloads`` right behind it, on a plain
    socket (a client that does not wait for the answer); the answer's head. A refused one is read
    to its end (the server closes the connection); an accepted one stays open while ``then()``."""
    key = "dGhlIHNhbXBsZSBub25jZQ=="
    request = (f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {PROTOCOL}\r\n"
               f"Origin: {origin}\r\n\r\n").encode()
    with socket.create_connection(("127.0.0.1", port), timeout=DEADLINE) as s:
        s.sendall(request + b"".join(_frame(p) for p in payloads))
        answer = b""
        while b"\r\n\r\n" not in answer:
            chunk = s.recv(65536)
            if not chunk:
                break
            answer += chunk
        if answer.startswith(b"HTTP/1.1 101"):
            if then is not None:
                then()
        else:
            while chunk := s.recv(65536):  # to the end: the server closes a refused connection
                answer += chunk
    return answer


def test_an_edit_sent_behind_a_refused_handshake_is_not_read(guarded):
    app, access, port = guarded
    before = app.state.spec.name
    edit = (_camera(), _rename(app, "evil"))
    answer = _raw_upgrade(port, "http://evil.example", f"/?token={access.token}", edit)
    assert answer.startswith(b"HTTP/1.1 403") and b"Origin" in answer and b"\r\n\r\n" in answer
    answer = _raw_upgrade(port, f"http://127.0.0.1:{port}", "/", edit)  # no token
    assert answer.startswith(b"HTTP/1.1 403") and b"token" in answer
    two = f"http://127.0.0.1:{port}\r\nOrigin: http://evil.example"  # two Origin headers: which is it? refused
    assert _raw_upgrade(port, two, f"/?token={access.token}", edit).startswith(b"HTTP/1.1 403")
    # the server closed these connections (read to their end): nothing more is read from them
    assert app.state.spec.name == before and not tabs(app)
    # the same bytes with this page's origin and the token are read: the frames above were a valid edit
    answer = _raw_upgrade(port, f"http://127.0.0.1:{port}", f"/?token={access.token}", (_camera(), _rename(app, "ok")),
                          then=lambda: wait_for(lambda: app.state.spec.name == "ok", "the edit behind the handshake"))
    assert answer.startswith(b"HTTP/1.1 101")


def _get(url: str, headers=None):
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=DEADLINE) as r:
            return r.status, r.headers.get("Set-Cookie"), r.read()
    except urllib.error.HTTPError as e:
        return e.code, None, e.read()


def test_the_page_needs_the_token_and_its_cookie_lets_the_page_s_websocket_in(guarded):
    app, access, port = guarded
    status, cookie, body = _get(f"http://127.0.0.1:{port}/")
    assert status == 403 and b"token" in body and cookie is None
    assert _get(f"http://127.0.0.1:{port}/?token=nope")[0] == 403
    status, cookie, body = _get(page_url("127.0.0.1", port, access.token))
    assert status == 200 and b"<html" in body.lower()
    assert cookie.startswith(f"taskspec-token-{port}={access.token};") and "HttpOnly" in cookie \
        and "SameSite=Strict" in cookie
    jar = cookie.split(";")[0]
    assert _get(f"http://127.0.0.1:{port}/", {"Cookie": jar})[0] == 200  # a reload without the token in the URL

    async def with_cookie(origin):
        async with websockets.connect(f"ws://127.0.0.1:{port}", origin=origin, subprotocols=[PROTOCOL],
                                      additional_headers={"Cookie": jar}, open_timeout=DEADLINE,
                                      max_size=2**28) as ws:
            return len(await asyncio.wait_for(ws.recv(), DEADLINE)) > 0

    assert asyncio.run(with_cookie(f"http://127.0.0.1:{port}"))  # what the browser sends on the page's websocket
    with pytest.raises(websockets.exceptions.InvalidStatus):  # the cookie does not make another origin this one
        asyncio.run(with_cookie("http://evil.example"))


def test_allowed_origins_follow_the_host():
    loop = Access("127.0.0.1", "t")
    assert loop.allowed_origins(8080) == {"http://127.0.0.1:8080", "http://localhost:8080", "http://[::1]:8080"}
    assert "http://evil.example:8080" not in loop.allowed_origins(8080, "evil.example:8080")  # DNS rebinding
    wide = Access("0.0.0.0", "t")
    assert wide.allowed_origins(8080, "mybox.lan:8080") == {"http://mybox.lan:8080"}
    assert Access("192.168.1.5", "t").allowed_origins(8080, None) == {"http://192.168.1.5:8080"}
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1") and is_loopback("127.1.2.3")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5") and not is_loopback("example.com")
    assert Access("127.0.0.1").token != Access("127.0.0.1").token and len(Access("127.0.0.1").token) >= 40


def test_a_network_host_prints_the_token_it_made_and_says_what_it_exposes():
    text = banner("0.0.0.0", 8080, "T0KEN", "saved_tasks")
    assert "http://127.0.0.1:8080/?token=T0KEN" in text and "serves the network" in text and "plain http" in text
    assert "serves the network" not in banner("127.0.0.1", 8080, "T0KEN", "saved_tasks")


def test_taskspec_gui_prints_the_url_with_its_token_and_that_url_opens(tmp_path):
    port = free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "taskspec.cli.main", "gui", str(TIMED_SEAM), "--port", str(port),
                             "--folder", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=ROOT)
    try:
        lines = []
        for line in proc.stdout:  # until the URL (the server is up when it is printed)
            lines.append(line)
            if "taskspec GUI on" in line:
                break
        url = re.search(r"http://\S+", "".join(lines))
        assert url, "".join(lines)
        url = url.group(0)
        assert re.fullmatch(rf"http://127\.0\.0\.1:{port}/\?token=[\w-]{{40,}}", url), url
        assert _get(url)[0] == 200 and _get(f"http://127.0.0.1:{port}/")[0] == 403
        assert not any(f"http://127.0.0.1:{port}\n" in x or "Websocket" in x for x in lines)  # no tokenless URL
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=DEADLINE)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_the_guard_is_installed_or_the_server_does_not_start(monkeypatch):
    """Pinned: viser (1.1.1) serves through websockets.asyncio.server.serve; if it ever stops doing
    so, the server is stopped and an error said instead of serving unguarded."""
    import websockets.asyncio.server as ws_server

    real = ws_server.serve
    access = Access("127.0.0.1", quiet=True)
    server = guarded_server("127.0.0.1", free_port(), access, verbose=False)
    try:
        assert access.installed and ws_server.serve is real  # websockets' own serve is back once built
    finally:
        server.stop()

    def serve_without_process_request(handler, *args, process_request=None, **kw):  # a viser that bypasses it
        return real(handler, *args, **kw)

    monkeypatch.setattr(ws_server, "serve", serve_without_process_request)
    monkeypatch.setattr(Access, "process_request", lambda self, inner: inner)  # the wrapper never runs
    with pytest.raises(RuntimeError, match="access check could not be installed"):
        guarded_server("127.0.0.1", free_port(), Access("127.0.0.1", quiet=True), verbose=False)


# --------------------------------------------------------------------------- the files


@pytest.fixture
def gui(tmp_path):
    """make(file) -> an app on a plain server with --folder tmp_path/F (the simulation not running)."""
    made = []

    def make(file):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
        app = TaskspecApp(server, file, tmp_path / "F", start=False)
        app.attach()
        made.append((app, server))
        return app

    yield make
    for app, server in made:
        app.stop()
        server.stop()


def _copy(src: Path, dst: Path, mode: int = 0o644) -> Path:
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(src.read_text())
    dst.chmod(mode)
    return dst


def _rename_task(ui, name: str) -> None:
    ui.task.name.value = name


def test_save_of_a_file_opened_outside_the_folder_asks_and_never_writes_the_folder_s_namesake(gui, tmp_path):
    mine = _copy(TIMED_SEAM, tmp_path / "O" / "x.json")
    theirs = _copy(TIMED_SEAM, tmp_path / "F" / "x.json")
    theirs_text = theirs.read_text()
    app = gui(mine)
    ui, st = app.ui, app.state
    assert st.path == mine.resolve() and "outside the task folder" in ui.task.file.content
    _rename_task(ui, "edited")
    press(ui.task.save)
    assert ui.modal is not None and not ui.modal.closed and set(ui.modal_buttons) == {"Save", "Cancel"}
    title, text = ui.modal_text
    assert "x.json" in title and str(mine.resolve()) in text and "outside the task folder" in text
    press(ui.modal_buttons["Cancel"])
    assert load_task(mine).name != "edited" and theirs.read_text() == theirs_text and st.dirty
    press(ui.task.save)
    press(ui.modal_buttons["Save"])
    assert load_task(mine).name == "edited" and theirs.read_text() == theirs_text and not st.dirty
    assert "(saved" in ui.task.file.content and "unsaved" not in ui.task.file.content
    # a save without the question answered writes nothing (the API as the button)
    _rename_task(ui, "again")
    assert st.save() is None and "not confirmed" in message(ui) and load_task(mine).name == "edited"
    assert theirs.read_text() == theirs_text and not list((tmp_path / "F").glob(".*.tmp"))


def test_save_of_the_own_file_asks_if_it_changed_on_disk_and_a_changed_file_is_not_overwritten(gui, tmp_path):
    mine = _copy(TIMED_SEAM, tmp_path / "F" / "x.json")
    app = gui(mine)
    ui, st = app.ui, app.state
    _rename_task(ui, "one")
    press(ui.task.save)  # its own file, in the folder, unchanged: no question
    assert ui.modal is None and load_task(mine).name == "one"
    other = json.loads(mine.read_text())
    other["name"] = "written by someone else"
    mine.write_text(json.dumps(other))
    os.utime(mine, ns=(1, 1))  # a different version even on a coarse clock
    assert "changed on disk" in _refresh(ui)
    _rename_task(ui, "two")
    press(ui.task.save)
    assert ui.modal_buttons.keys() == {"Overwrite", "Cancel"} and ui.modal_text[0] == "Overwrite x.json?"
    assert str(mine.resolve()) in ui.modal_text[1] and "changed on disk" in ui.modal_text[1]
    # it changes again before the answer: the answer was about another file, nothing is written
    other["name"] = "third version"
    mine.write_text(json.dumps(other))
    os.utime(mine, ns=(2, 2))
    press(ui.modal_buttons["Overwrite"])
    assert load_task(mine).name == "third version" and "changed since the question" in message(ui)
    press(ui.task.save)
    press(ui.modal_buttons["Overwrite"])
    assert load_task(mine).name == "two"


def _refresh(ui) -> str:
    ui.task.refresh(ui.task.state.spec)
    return ui.task.file.content


def test_every_replacing_write_asks_names_the_file_and_keeps_its_mode(gui, tmp_path):
    app = gui(TIMED_SEAM)
    ui, st = app.ui, app.state
    secret = _copy(TIMED_SEAM, tmp_path / "F" / "secret.json", 0o600)
    ui.task.save_name.value = "secret.json"
    press(ui.task.save_as)
    assert ui.modal_text[0] == "Overwrite secret.json?" and set(ui.modal_buttons) == {"Overwrite", "Cancel"}
    assert str(secret.resolve()) in ui.modal_text[1] and "permissions are kept" in ui.modal_text[1]
    press(ui.modal_buttons["Overwrite"])
    assert st.path == secret.resolve() and secret.stat().st_mode & 0o777 == 0o600
    _rename_task(ui, "kept private")
    press(ui.task.save)  # Save of its own unchanged file: no question, and still 0600
    assert load_task(secret).name == "kept private" and secret.stat().st_mode & 0o777 == 0o600
    # a new file: the usual document mode (not mkstemp's 0600)
    ui.task.save_name.value = "fresh.json"
    press(ui.task.save_as)
    umask = os.umask(0o022)
    os.umask(umask)
    assert (tmp_path / "F" / "fresh.json").stat().st_mode & 0o777 == 0o666 & ~umask


def test_a_file_that_appears_during_a_write_is_not_overwritten(tmp_path):
    spec = load_task(TIMED_SEAM)
    target = tmp_path / "x.json"
    target.write_text("not mine\n")
    with pytest.raises(SaveError, match="appeared"):
        write_task(spec, target, replace=False)
    assert target.read_text() == "not mine\n" and not list(tmp_path.glob(".*.tmp"))
    assert Stamp.of(tmp_path / "none.json") is None


@pytest.mark.parametrize("name", ["bad\x00name.json", "x" * 300 + ".json", "é" * 200, "tab\there.json"])
def test_save_as_names_the_file_system_refuses_are_said_in_the_tab(gui, tmp_path, name):
    app = gui(TIMED_SEAM)
    ui = app.ui
    ui.task.save_name.value = name
    press(ui.task.save_as)  # no exception out of the callback (viser would print a traceback)
    assert "not saved" in message(ui) and ui.modal is None
    assert not (tmp_path / "F").exists() or not list((tmp_path / "F").iterdir())


def test_nothing_is_written_that_the_loader_would_refuse(gui, tmp_path):
    app = gui(TIMED_SEAM)
    ui, st = app.ui, app.state
    assert st.edit("a huge description", lambda d: d.__setitem__("description", "x" * (16 * 2**20 + 1)))
    ui.task.save_name.value = "huge.json"
    press(ui.task.save_as)
    assert "not saved" in message(ui) and "would not load" in message(ui) and "MiB" in message(ui)
    assert not (tmp_path / "F" / "huge.json").exists() and not list((tmp_path / "F").glob(".*.tmp"))
    assert st.dirty and st.path == TIMED_SEAM.resolve()


def test_save_over_a_task_of_the_shipped_library_asks(tmp_path):
    """``make gui`` opens saved_tasks/seam_following.json with saved_tasks/ as the folder: a Save
    over it asks (the tests and the golden logs read it). Only Cancel is pressed: nothing is written."""
    shipped = ROOT / "saved_tasks" / "seam_following.json"
    before = shipped.read_bytes()
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    app = TaskspecApp(server, shipped, ROOT / "saved_tasks", start=False)
    try:
        ui = app.attach()
        ui.task.description.value = "an edit that must not reach the library"
        press(ui.task.save)
        assert set(ui.modal_buttons) == {"Overwrite", "Cancel"} and "shipped library" in ui.modal_text[0]
        press(ui.modal_buttons["Cancel"])
        assert app.state.save() is None and "not confirmed" in message(ui)
        assert shipped.read_bytes() == before and app.state.dirty
    finally:
        app.stop()
        server.stop()
