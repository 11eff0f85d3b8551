"""app.wire: the hot-path pose setters queue what viser's own setters queue, through viser's
internals where they are there (the fast path) and through the public setters where they are not
(the fallback: a viser without ``SceneApi._queue_scene_message``, as 1.0.x)."""

import importlib

import numpy as np
import pytest
import viser
from conftest import free_port
from viser._scene_api import SceneApi

from taskspec.app import wire

WXYZ, XYZ = (float(np.cos(0.3)), 0.0, float(np.sin(0.3)), 0.0), (0.1, -0.2, 0.3)


@pytest.fixture
def server():
    s = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield s
    s.stop()


def _buffer(server):
    return server._websock_server.get_message_buffer()


def _last(server):
    buf = _buffer(server)
    with buf.buffer_lock:
        return buf.message_from_id[max(buf.message_from_id)]


def _send_pose(server, h, set_q, set_p):
    """(orientation message, position message) that ``set_q`` and ``set_p`` queue for node ``h``."""
    n = _buffer(server).message_counter
    set_q(h, WXYZ)
    q = _last(server)
    set_p(h, XYZ)
    p = _last(server)
    assert _buffer(server).message_counter == n + 2  # one message each
    assert np.allclose(h.wxyz, WXYZ) and np.allclose(h.position, XYZ)  # the handle reads back what was sent
    return q, p


def _node(server, name: str):
    return server.scene.add_frame(name, show_axes=False)


def _public(server, name: str):
    return _send_pose(server, _node(server, name), lambda h, v: setattr(h, "wxyz", v),
                      lambda h, v: setattr(h, "position", v))


def _same_messages(fast, public, name: str) -> None:
    for f, pub in zip(fast, public):
        assert type(f) is type(pub) and f.name == name and f.owner == pub.owner
    assert np.allclose(fast[0].wxyz, public[0].wxyz) and np.allclose(fast[1].position, public[1].position)
    assert np.allclose(fast[0].wxyz, WXYZ) and np.allclose(fast[1].position, XYZ)


def test_the_fast_path_queues_the_messages_the_public_setters_queue(server, monkeypatch):
    assert wire._QUEUE is SceneApi._queue_scene_message  # the viser of pyproject.toml's range has it
    public = _public(server, "/a")
    b = _node(server, "/b")
    frame = type(b)

    def refuse(self, value):
        raise AssertionError("the fast path used the public setter")

    with monkeypatch.context() as m:  # the fast path does not go through the public setters
        for attr in ("wxyz", "position"):
            m.setattr(frame, attr, property(getattr(frame, attr).fget, refuse))
        fast = _send_pose(server, b, wire.set_wxyz, wire.set_position)
    _same_messages(fast, public, "/b")
    # a later public assignment of the same value is seen as "no change" (the state was written)
    n = _buffer(server).message_counter
    b.position = XYZ
    assert _buffer(server).message_counter == n


def test_without_the_private_queue_the_public_setter_sends_the_same_pose(server, monkeypatch):
    """viser 1.0.x has no SceneApi._queue_scene_message: wire, imported there, falls back, and the
    pose still goes out (the node's state is not written first, which would make the public
    setter see no change and send nothing)."""
    public = _public(server, "/a")
    b = _node(server, "/b")
    try:
        with monkeypatch.context() as m:
            m.delattr(SceneApi, "_queue_scene_message")
            importlib.reload(wire)
        assert wire._QUEUE is None
        fallback = _send_pose(server, b, wire.set_wxyz, wire.set_position)
    finally:
        importlib.reload(wire)
    assert wire._QUEUE is SceneApi._queue_scene_message
    _same_messages(fallback, public, "/b")


def test_a_removed_node_is_refused_as_by_viser(server):
    h = server.scene.add_frame("/gone", show_axes=False)
    h.remove()
    with pytest.raises(RuntimeError, match="removed"):
        wire.set_position(h, (0.0, 0.0, 1.0))
    with pytest.raises(RuntimeError, match="removed"):
        wire.set_wxyz(h, (1.0, 0.0, 0.0, 0.0))
