"""Scene-node poses to viser on the hot path (every frame, for every moving mesh).

viser's public setters (``handle.wxyz = ...``, ``handle.position = ...``)
cast and validate the value, compare it with ``np.allclose`` to the last one
and only then queue the message: ~45 us per assignment, 90 us per pose, most
of a frame's scene cost. The scene already sends a pose only when it moved by
its step (:data:`app.scene.MESH_STEP`), so here the value, a tuple of plain
floats, is written into the node's state and its message queued directly:
~11 us per assignment, the same message on the wire, and the handle reads
back what was sent. This reaches into viser's internals (``handle._impl``,
``api._queue_scene_message``, ``_messages.Set{Orientation,Position}Message``);
if they are not there (another viser), the public setter is used: slower,
never wrong.
"""

from __future__ import annotations

try:
    from viser import _messages as _msg

    _ORIENT, _POS = _msg.SetOrientationMessage, _msg.SetPositionMessage
except (ImportError, AttributeError):  # another viser: the public setters
    _ORIENT = _POS = None


def set_wxyz(h, wxyz: tuple[float, float, float, float]) -> None:
    """``h.wxyz = wxyz`` (a unit quaternion, plain floats)."""
    impl = getattr(h, "_impl", None)
    if _ORIENT is None or impl is None or getattr(impl, "removed", True):
        h.wxyz = wxyz
        return
    try:
        impl.wxyz[:] = wxyz
        impl.api._queue_scene_message(_ORIENT(impl.name, wxyz))
    except AttributeError:
        h.wxyz = wxyz


def set_position(h, xyz: tuple[float, float, float]) -> None:
    """``h.position = xyz`` [m] (plain floats)."""
    impl = getattr(h, "_impl", None)
    if _POS is None or impl is None or getattr(impl, "removed", True):
        h.position = xyz
        return
    try:
        impl.position[:] = xyz
        impl.api._queue_scene_message(_POS(impl.name, xyz))
    except AttributeError:
        h.position = xyz


def set_pose(h, wxyz: tuple[float, float, float, float], xyz: tuple[float, float, float]) -> None:
    set_wxyz(h, wxyz)
    set_position(h, xyz)
