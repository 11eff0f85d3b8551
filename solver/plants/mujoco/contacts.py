"""What MuJoCo's contacts say: the force of every force row (the normal force
between its probe and its surface, what a tactile sensor at the contact
reads), the wrench a force/torque sensor at a robot frame feels (every
contact force on the robot's bodies below that frame, about its origin, in
its axes), and the contact points and forces for viewers.

MuJoCo's contact frame has its first axis along the normal from geom1 to
geom2, and ``mj_contactForce`` gives the force geom1 exerts on geom2 in that
frame (normal first); the force on geom1 is its opposite.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .model import MujocoSystem


@dataclass
class ContactPoint:
    """One active contact: where [m, world], the force on the robot-side geom [N, world], the two geoms' names."""

    position: np.ndarray
    force: np.ndarray
    geoms: tuple[str, str]


class ContactReader:
    """Reads the contacts of one MuJoCo model after a step (see the module docstring)."""

    def __init__(self, system: MujocoSystem):
        self.system = system
        m = system.model
        self._f6 = np.zeros(6)
        self._probe_row = {int(g): k for k, g in enumerate(system.probe_geoms)}
        self.n_force = max(system.n_force, max((s.row for s in system.surfaces), default=-1) + 1)
        self._mounts = system.mounts
        self._robot_body = set(int(b) for b in system.robot_bodies[1:])
        self._m = m
        self._below: dict[int, set[int]] = {}
        rows = system.surfaces
        self._pair_row = {}
        """(geom1, geom2) -> force row, both orders, for every probe and its own surface's geoms"""
        for surface_geom, k in system.surface_geoms.items():
            for probe_geom, kp in self._probe_row.items():
                if kp == k:
                    self._pair_row[(probe_geom, int(surface_geom))] = rows[k].row
                    self._pair_row[(int(surface_geom), probe_geom)] = rows[k].row
        self._elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        """elliptic cones: a contact's normal force is its first efc_force (what mj_contactForce copies)"""

    def _force(self, data, i: int) -> np.ndarray:
        mujoco.mj_contactForce(self._m, data, i, self._f6)
        return self._f6

    def row_forces(self, data: mujoco.MjData) -> np.ndarray:
        """[N] per force row: the normal force between its probe and its surface (0 out of contact)."""
        F = np.zeros(self.n_force)
        n = data.ncon
        if not n:
            return F
        if self._mounts:  # the compliant contacts' wrench rows (:mod:`.mounts`)
            self._mounts.forces(data, F)
        pair_row = self._pair_row
        con = data.contact  # the geom ids as one list: no MjContact struct per contact (the hot loop)
        if self._elliptic:  # mj_contactForce copies efc_force[efc_address] (nothing for an excluded contact)
            efc, adr = data.efc_force, con.efc_address.tolist()
            for i, pair in enumerate(con.geom.tolist()):
                r = pair_row.get(tuple(pair))
                if r is not None and adr[i] >= 0:
                    F[r] += efc[adr[i]]
            return F
        for i, pair in enumerate(con.geom.tolist()):  # MuJoCo may order a pair's geoms either way
            r = pair_row.get(tuple(pair))
            if r is not None:
                F[r] += self._force(data, i)[0]
        return F

    def wrench(self, data: mujoco.MjData, body: int, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(force [N], torque [N m]) on the robot's bodies at or below MuJoCo body ``body``, from every contact,
        about the point p [world] and in the axes R (a frame's world pose)."""
        m = self._m
        below = self._subtree(body)
        f_sum, t_sum = np.zeros(3), np.zeros(3)
        for i in range(data.ncon):
            c = data.contact[i]
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            on2, on1 = b2 in below, b1 in below
            if on1 == on2:
                continue
            frame = np.asarray(c.frame).reshape(3, 3)
            f = frame.T @ self._force(data, i)[:3]
            if on1:
                f = -f
            f_sum += f
            t_sum += np.cross(np.asarray(c.pos) - p, f)
        return R.T @ f_sum, R.T @ t_sum

    def _subtree(self, body: int) -> set[int]:
        """``body`` and every body below it (bodies come after their parents in MuJoCo's order), once per body."""
        out = self._below.get(body)
        if out is None:
            m = self._m
            out = {body}
            for b in range(body + 1, m.nbody):
                if int(m.body_parentid[b]) in out:
                    out.add(b)
            self._below[body] = out
        return out

    def points(self, data: mujoco.MjData) -> list[ContactPoint]:
        """Every active contact, with the force on its robot-side geom (a probe or a robot body; else geom2's)."""
        m = self._m
        out = []
        for i in range(data.ncon):
            c = data.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            f = np.asarray(c.frame).reshape(3, 3).T @ self._force(data, i)[:3]
            robot1 = g1 in self._probe_row or int(m.geom_bodyid[g1]) in self._robot_body
            if robot1:
                f = -f
            name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"  # noqa: E731
            out.append(ContactPoint(np.array(c.pos, dtype=float), f, (name(g1), name(g2))))
        return out


__all__ = ["ContactPoint", "ContactReader"]
