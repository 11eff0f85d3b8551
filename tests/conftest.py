"""Shared helpers of the core tests: small task dicts and seeded random
configurations. Kept small on purpose; tests build their own scenes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent

PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


def panda(name: str = "panda", **extra) -> dict:
    """A Panda with its two finger joints locked (7 DOF)."""
    return {"name": name, "source": "example-robot-data:panda", "locked_joints": list(PANDA_FINGERS), **extra}


def task_dict(*, robots=None, objects=(), features=(), constraints=(), **sections) -> dict:
    """A format-1 task as a plain dict (what a JSON file holds)."""
    d = {"format": 1, "name": "test", "robots": list(robots if robots is not None else [panda()]),
         "objects": list(objects), "features": list(features), "constraints": list(constraints)}
    d.update(sections)
    return d


def random_configuration(model, rng: np.random.Generator, *, margin: float = 0.05) -> np.ndarray:
    """A configuration drawn with ``rng`` inside the joint limits (shrunk by
    ``margin`` of each range): revolute/prismatic joints uniform in their
    limits (or [-pi, pi] if unlimited), continuous joints (nq=2, nv=1) a
    uniform angle, free-flyers a position in [-1, 1]^3 and a uniform
    rotation."""
    q = np.zeros(model.nq)
    for j in model.joints[1:]:
        iq, nq, nv = j.idx_q, j.nq, j.nv
        if nq == 1 and nv == 1:
            lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            if not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo > 4 * np.pi or hi <= lo:
                lo, hi = -np.pi, np.pi
            pad = margin * (hi - lo)
            q[iq] = rng.uniform(lo + pad, hi - pad)
        elif nq == 2 and nv == 1:
            a = rng.uniform(-np.pi, np.pi)
            q[iq : iq + 2] = np.cos(a), np.sin(a)
        elif nq == 4 and nv == 3:  # planar: x, y, cos theta, sin theta
            a = rng.uniform(-np.pi, np.pi)
            q[iq : iq + 2] = rng.uniform(-1, 1, 2)
            q[iq + 2 : iq + 4] = np.cos(a), np.sin(a)
        elif nq == 7 and nv == 6:
            quat = rng.normal(size=4)
            q[iq : iq + 3] = rng.uniform(-1, 1, 3)
            q[iq + 3 : iq + 7] = quat / np.linalg.norm(quat)
        else:  # pragma: no cover - no such joint in the robots tested
            raise NotImplementedError(j.shortname())
    return q



def fd_jacobian(task, kin, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """J_Z by central finite differences of z along every tangent direction of q
    (``pin.integrate``), angle rows' differences wrapped to (-pi, pi]. Leaves
    ``kin`` updated at q again, so ``kin.J`` and ``kin.z`` are those at q."""
    import pinocchio as pin

    model = task.model
    ang = np.zeros(task.n_rows, dtype=bool)
    for c in task.constraints:
        ang[c.rows] = c.angular
    J = np.zeros((task.n_rows, model.nv))
    for i in range(model.nv):
        e = np.zeros(model.nv)
        e[i] = h
        kin.update(pin.integrate(model, q, e))
        zp = kin.z.copy()
        kin.update(pin.integrate(model, q, -e))
        dz = zp - kin.z
        dz[ang] = (dz[ang] + np.pi) % (2 * np.pi) - np.pi
        J[:, i] = dz / (2 * h)
    kin.update(q)
    return J


# --------------------------------------------------------------------------- GUI tests (GUI-free: no browser)

TIMED_SEAM = ROOT / "tests" / "data" / "seam_following_timed.json"
"""the force seam as a time-scheduled task: what the panels of the older GUI tests drive"""


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def press(button) -> None:
    """What a click does: viser sets the button's value, which runs on_click."""
    button.value = True


@pytest.fixture
def make_app(tmp_path):
    """make(file=TIMED_SEAM, *, start=False) -> a TaskspecApp on a real viser
    server (its own port), one session attached to the server's GUI; every
    app and server made is stopped after the test."""
    import viser

    from taskspec.app import TaskspecApp

    made = []

    def make(file=TIMED_SEAM, *, start=False, **kw):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
        app = TaskspecApp(server, file, tmp_path / "tasks", start=start, **kw)
        app.attach()
        made.append((app, server))
        return app

    yield make
    for app, server in made:
        app.stop()
        server.stop()
