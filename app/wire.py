"""Scene-node poses to viser on the hot path (every frame, for every moving mesh).

viser's public setters (``handle.wxyz = ...``, ``handle.position = ...``)
cast and validate the value, compare it with ``np.allclose`` to the last one
and only then queue the message: ~45 us per assignment, 90 us per pose, most
of a frame's scene cost. The scene already sends a pose only when it moved by
its step (:data:`app.scene.MESH_STEP`), so here the value, a tuple of plain
floats, is written into the node's state and its message queued directly:
~11 us per assignment, the same message on the wire, and the handle reads
back what was sent.

This reaches into viser's internals: ``handle._impl``,
``_messages.Set{Orientation,Position}Message`` and
``SceneApi._queue_scene_message`` (which stamps the message with the scene's
owner), which viser has from 1.1 on (1.0.x queued through
``_websock_interface`` and had no owner stamp; pyproject.toml pins the
range this is tested against). They are looked up once, here; if one is
missing (another viser) every pose goes through the public setter: slower,
never wrong. The check comes before anything is written: a node's state
written in place and its message then not sent would make the public
setter see "no change" and the mesh freeze.
"""

from __future__ import annotations

try:
    from viser import _messages as _msg
    from viser._scene_api import SceneApi

    _ORIENT, _POS = _msg.SetOrientationMessage, _msg.SetPositionMessage
    _QUEUE = SceneApi._queue_scene_message
except (ImportError, AttributeError):  # another viser: the public setters
    _ORIENT = _POS = _QUEUE = None


def _set(h, attr: str, message, value: tuple) -> None:
    """``setattr(h, attr, value)`` the fast way: the node's state written in place, its ``message``
    class queued; viser's public setter if the internals are not there (or the node was removed:
    that setter raises as viser does)."""
    impl = getattr(h, "_impl", None)
    if _QUEUE is None or message is None or impl is None or getattr(impl, "removed", True):
        setattr(h, attr, value)
        return
    getattr(impl, attr)[:] = value
    _QUEUE(impl.api, message(impl.name, value))


def set_wxyz(h, wxyz: tuple[float, float, float, float]) -> None:
    """``h.wxyz = wxyz`` (a unit quaternion, plain floats)."""
    _set(h, "wxyz", _ORIENT, wxyz)


def set_position(h, xyz: tuple[float, float, float]) -> None:
    """``h.position = xyz`` [m] (plain floats)."""
    _set(h, "position", _POS, xyz)
