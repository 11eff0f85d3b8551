"""app.wire: the hot-path pose setters queue what viser's own setters queue."""

import numpy as np
import pytest
import viser
from conftest import free_port

from taskspec.app import wire


@pytest.fixture
def server():
    s = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield s
    s.stop()


def _last(server):
    buf = server._websock_server.get_message_buffer()
    with buf.buffer_lock:
        return buf.message_from_id[max(buf.message_from_id)]


def test_set_pose_queues_the_messages_the_public_setters_queue_and_reads_back(server):
    a = server.scene.add_frame("/a", show_axes=False)
    b = server.scene.add_frame("/b", show_axes=False)
    wxyz, xyz = (float(np.cos(0.3)), 0.0, float(np.sin(0.3)), 0.0), (0.1, -0.2, 0.3)
    a.wxyz = wxyz
    public_q = _last(server)
    a.position = xyz
    public_p = _last(server)
    wire.set_wxyz(b, wxyz)
    fast_q = _last(server)
    wire.set_position(b, xyz)
    fast_p = _last(server)
    for pub, fast in ((public_q, fast_q), (public_p, fast_p)):
        assert type(fast) is type(pub)
        assert fast.name == "/b" and pub.name == "/a"
        assert fast.owner == pub.owner
    assert np.allclose(fast_q.wxyz, public_q.wxyz) and np.allclose(fast_p.position, public_p.position)
    assert np.allclose(b.wxyz, wxyz) and np.allclose(b.position, xyz)  # the handle reads back what was sent
    # a later public assignment of the same value is seen as "no change" (the state was written)
    n = server._websock_server.get_message_buffer().message_counter
    b.position = xyz
    assert server._websock_server.get_message_buffer().message_counter == n


def test_a_removed_node_is_refused_as_by_viser(server):
    h = server.scene.add_frame("/gone", show_axes=False)
    h.remove()
    with pytest.raises(RuntimeError, match="removed"):
        wire.set_position(h, (0.0, 0.0, 1.0))
    with pytest.raises(RuntimeError, match="removed"):
        wire.set_wxyz(h, (1.0, 0.0, 0.0, 0.0))
