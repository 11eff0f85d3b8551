"""Where the camera starts: the view that frames the scene (every robot
mesh, object and feature) in the part of the canvas the control panel leaves
free, looking from the front right, above, with +z up."""

from __future__ import annotations

import math

import numpy as np

VIEW_DIRECTION = np.array([0.9, -1.1, 0.55])
"""from the scene's centre towards the camera (front right, above)"""
PANEL_SHARE = 0.33
"""the right part of the canvas the control panel covers (the framing leaves it free)"""
DEFAULT_FOV = math.radians(75.0)
"""viser's (three.js') default vertical field of view"""
DEFAULT_ASPECT = 16 / 10


def framing(points: np.ndarray, *, fov: float = DEFAULT_FOV, aspect: float = DEFAULT_ASPECT,
            direction: np.ndarray = VIEW_DIRECTION, panel: float = PANEL_SHARE, margin: float = 1.15,
            min_radius: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """(camera position, look-at point) that show every point, looking along
    ``-direction`` with +z up, in the part of the canvas the control panel
    leaves free (the left ``1 - panel``). ``fov`` is the vertical field of
    view [rad], ``aspect`` the canvas' width / height."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if not len(pts):
        pts = np.zeros((1, 3))
    center = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    radius = max(min_radius, float(np.max(np.linalg.norm(pts - center, axis=1))))
    half_v = 0.5 * fov
    half_h = math.atan(math.tan(half_v) * aspect * (1.0 - panel))  # the visible part's half-width angle
    distance = margin * radius / math.sin(min(half_v, half_h))
    back = direction / np.linalg.norm(direction)
    position = center + distance * back
    # shift the look-at point to the right so that the centre lands in the middle of the free part
    right = np.cross(-back, np.array([0.0, 0.0, 1.0]))
    right /= np.linalg.norm(right)
    width = 2.0 * distance * math.tan(half_v) * aspect  # at the centre's depth
    shift = 0.5 * panel * width
    return position + shift * right, center + shift * right


def project(points: np.ndarray, position, look_at, *, fov: float = DEFAULT_FOV,
            aspect: float = DEFAULT_ASPECT) -> np.ndarray:
    """Normalised screen coordinates (x right, y down, 0..1; behind: nan) of
    world points seen from a camera at ``position`` looking at ``look_at``,
    +z up (for tests of :func:`framing`)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    fwd = np.asarray(look_at, dtype=float) - np.asarray(position, dtype=float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    rel = pts - np.asarray(position, dtype=float)
    depth = rel @ fwd
    t = math.tan(0.5 * fov)
    x = (rel @ right) / (depth * t * aspect)
    y = (rel @ up) / (depth * t)
    out = np.column_stack((0.5 + 0.5 * x, 0.5 - 0.5 * y))
    out[depth <= 0] = np.nan
    return out
