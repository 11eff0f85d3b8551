"""Feature frames and the constraint Jacobian J_Z (paper II, eqs. 3-6).

Kinematics is evaluated once per tick with ``pin.computeJointJacobians``;
every robot-attached feature is an OP frame of the compiled model, whose
placement and LOCAL_WORLD_ALIGNED Jacobian (velocity of the frame's origin and
angular velocity, world axes; zero columns outside the support of its joint,
which is what makes features on intermediate links, paper II.D, work) come
from one Pinocchio call each.

The rows of every constraint are then filled by its chart
(:mod:`taskspec.solver.compile.charts`), grouped by feature pair and chart so that
constraints on the same (f1, f2) (e.g. a distance and two angles) share one
evaluation.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..compile.compliance import ModalRows

from ..compile.charts import PairPlan
from ..compile.task import CompiledTask
from .distances import CollisionDistances
from . import native_stage


class Kinematics:
    """Per-tick kinematic quantities of every feature and constraint.

    After :meth:`update`: ``R[i], p[i]`` world pose of feature i,
    ``Jv[i], Jw[i]`` (3 x nv) linear velocity of its origin and angular
    velocity (zero for world-fixed features); ``z`` (n_rows) constrained
    coordinates; ``J`` (n_rows x nv) the stacked J_Z; ``singular`` True if
    some row is at a singular point of its chart.

    Robot-attached features cost two Pinocchio calls each
    (``updateFramePlacement``, ``getFrameJacobian``) after one
    ``computeJointJacobians``."""

    def __init__(self, task: CompiledTask):
        self.task = task
        self.model = task.model
        self._data = task.model.createData()
        nv = task.model.nv
        self.z = np.zeros(task.n_rows)
        self.J = np.zeros((task.n_rows, nv))
        self.singular = False
        zero = np.zeros((3, nv))
        self.R = [f.R_off.copy() for f in task.features]
        self.p = [f.p_off.copy() for f in task.features]
        self.Jv = [zero for _ in task.features]
        self.Jw = [zero for _ in task.features]
        self._robot = [(i, f.frame_id) for i, f in enumerate(task.features) if f.frame_id is not None]
        self.modal = ModalRows(task)
        """the geometric rows on a compliant contact's free coordinates: the real tool's (:mod:`..compile.compliance`)"""
        self._com = [(i, f.com_root, f.p_off.copy()) for i, f in enumerate(task.features) if f.com_root is not None]
        groups: dict[tuple[int, int, str], tuple[object, list[int], list[int]]] = {}
        for c in task.constraints:
            if c.f1 < 0:  # a collision constraint: its rows are the collision distances' (below)
                continue
            chart, coords, rows = groups.setdefault((c.f1, c.f2, c.chart.name), (c.chart, [], []))
            coords.extend(int(s) for s in c.sel)
            rows.extend(range(c.rows.start, c.rows.stop))
        world = [f.frame_id is None and f.com_root is None for f in task.features]
        self.plans: list[PairPlan] = [
            chart.plan(f1, f2, coords, rows, world1=world[f1], world2=world[f2], R=self.R, p=self.p)
            for (f1, f2, _), (chart, coords, rows) in groups.items()
        ]
        self._partial = self.plans
        self.collision = CollisionDistances(task.model, task.collision, task.n_rows) \
            if task.collision is not None else None
        """the rows of the collision constraints (None: the task has none)"""
        self._native, why = native_stage.build(task, self.plans, self.z, self.J)
        self.path = "native" if self._native is not None else "python"
        """which path computes this stage: 'native' (the compiled extension) or 'python'"""
        self.why_python = why
        """why the stage runs in Python ('' on the native path)"""
        self.python_plans = self.plans
        """the pair plans evaluated in Python (on the native path: those of charts without a compiled twin)"""
        self._stale = False
        """the native path ran since Pinocchio's Data was last brought up to date (see :attr:`data`)"""
        if self._native is not None:
            nat = self._native
            for k, i in enumerate(nat.robot):  # persistent views, overwritten by every update
                self.R[i], self.p[i], self.Jv[i], self.Jw[i] = nat.R[k], nat.p[k], nat.Jv[k], nat.Jw[k]
            self.python_plans = [pl for pl, nid in zip(self.plans, nat.plan_ids) if nid is None]
            self._q = np.zeros(task.model.nq)
        self._python_partial = self.python_plans

    def describe(self) -> dict:
        """Which path computes this stage, for a run's summary: ``path`` ('native' or 'python'),
        ``why_python`` (why not native, '' if it is) and ``python_charts`` (the charts whose rows run
        in Python on the native path: no compiled twin)."""
        charts = sorted({pl.chart.name for pl in self.python_plans}) if self._native is not None else []
        return {"path": self.path, "why_python": self.why_python, "python_charts": charts}

    @property
    def data(self):
        """Pinocchio's Data at the configuration of the last update: joint placements (oMi), joint
        Jacobians (J), the placements of the feature frames and the centres of mass of the
        centre-of-mass features' subtrees (com). On the native path the compiled stage
        keeps its own Data; this one is brought up to date when asked for (sensing, the world, the
        collision rows), so a task that never asks pays nothing."""
        if self._stale:
            self._stale = False
            model, data = self.model, self._data
            pin.computeJointJacobians(model, data, self._q)
            for _, fid in self._robot:
                pin.updateFramePlacement(model, data, fid)
            for _, root, _ in self._com:  # data.com[root], as the Python path leaves it
                pin.jacobianSubtreeCenterOfMass(model, data, root)
        return self._data

    def update(self, q: np.ndarray) -> None:
        """Every feature pose and Jacobian, then every chart's rows, at q."""
        self._update(q, self.plans)

    def update_partial(self, q: np.ndarray) -> None:
        """:meth:`update`, without the rows of deferred plans (:meth:`defer`):
        the estimators stage evaluates those once it has placed their features."""
        self._update(q, self._partial)

    def defer(self, features) -> None:
        """Leave the plans on these features out of :meth:`update_partial`."""
        fs = set(features)
        self._partial = [pl for pl in self.plans if pl.f1 not in fs and pl.f2 not in fs]
        if self._native is not None:
            keep = [pl.f1 not in fs and pl.f2 not in fs for pl in self.plans]
            self._native.ext.set_partial([nid for nid, k in zip(self._native.plan_ids, keep) if k and nid is not None])
            self._python_partial = [pl for pl, nid, k in zip(self.plans, self._native.plan_ids, keep)
                                    if k and nid is None]

    def _update(self, q: np.ndarray, plans: list[PairPlan]) -> None:
        if self._native is not None:
            self._update_native(q, plans is not self.plans)
            return
        model, data = self.model, self._data
        pin.computeJointJacobians(model, data, q)
        lwa = pin.LOCAL_WORLD_ALIGNED
        R, p, Jv, Jw = self.R, self.p, self.Jv, self.Jw
        placement, jacobian = pin.updateFramePlacement, pin.getFrameJacobian  # looked up once, not per feature
        for i, fid in self._robot:
            M = placement(model, data, fid)
            R[i] = M.rotation
            p[i] = M.translation
            J6 = jacobian(model, data, fid, lwa)
            Jv[i] = J6[:3]
            Jw[i] = J6[3:]
        for i, root, p_off in self._com:  # centre-of-mass features (after computeJointJacobians)
            Jv[i] = pin.jacobianSubtreeCenterOfMass(model, data, root)
            p[i] = data.com[root] + p_off
        z, J = self.z, self.J
        singular = False
        for plan in plans:
            if plan.evaluate(R, p, Jv, Jw, z, J):
                singular = True
        self.singular = singular
        if self.collision is not None:
            self.collision.update(data, z, J)
        if self.modal:
            self.modal.apply(z, J, R, p)

    def _update_native(self, q: np.ndarray, partial: bool) -> None:
        """:meth:`_update` on the compiled path: one native call, then the Python-only plans."""
        singular = self._native.ext.update(q, partial)
        np.copyto(self._q, q)
        self._stale = True
        R, p, Jv, Jw, z, J = self.R, self.p, self.Jv, self.Jw, self.z, self.J
        for plan in (self._python_partial if partial else self.python_plans):
            if plan.evaluate(R, p, Jv, Jw, z, J):
                singular = True
        self.singular = singular
        if self.collision is not None:
            self.collision.update(self.data, z, J)
        if self.modal:
            self.modal.apply(z, J, R, p)

    def move_feature(self, i: int, R: np.ndarray, p: np.ndarray) -> None:
        """Place world-fixed feature i at (R, p) [world] from the next
        :meth:`update` on (an object whose pose is being estimated)."""
        if self.task.features[i].frame_id is not None:
            raise ValueError(f"feature '{self.task.features[i].name}' is on a robot: move its frame in the model")
        self.R[i] = np.array(R, dtype=float)
        self.p[i] = np.array(p, dtype=float)
        if self._native is not None:
            self._native.ext.set_world(i, self.R[i], self.p[i])
        for plan in self.plans:
            if plan.f1 == i or plan.f2 == i:
                plan.refresh(self.R, self.p)

    def place_features(self, poses: dict[int, tuple[np.ndarray, np.ndarray]]) -> bool:
        """Place world-fixed features at new world poses (R, p) (on-line
        estimation: model (+) estimate) and re-evaluate the rows of every pair
        plan that uses one of them, with the Jacobians of the last
        :meth:`update`. Returns True if a re-evaluated row is singular."""
        R, p = self.R, self.p
        moved = set()
        for i, (Ri, pi) in poses.items():
            if R[i] is not Ri or p[i] is not pi:  # the same arrays as last time: nothing moved
                R[i], p[i] = Ri, pi
                moved.add(i)
                if self._native is not None:
                    self._native.ext.set_world(i, Ri, pi)
        singular = False
        for plan in self.plans:
            if plan.f1 in poses or plan.f2 in poses:
                if plan.f1 in moved or plan.f2 in moved:
                    plan.refresh(R, p)
                if plan.evaluate(R, p, self.Jv, self.Jw, self.z, self.J):
                    singular = True
        if self.modal and any(c.f1 in poses or c.f2 in poses for c, _ in self.modal.items):
            self.modal.apply(self.z, self.J, R, p)  # the free rows were evaluated again: the real tool's again
        return singular

    def relative_coordinates(self, c_index: int) -> np.ndarray:
        """All coordinates of constraint ``c_index``'s chart (not only the
        constrained ones), at the last :meth:`update`: for display and checks."""
        c = self.task.constraints[c_index]
        R1t = self.R[c.f1].T
        return c.chart.values(R1t @ (self.p[c.f2] - self.p[c.f1]), R1t @ self.R[c.f2])


def relative_coordinates(task: CompiledTask, kin: Kinematics, c_index: int) -> np.ndarray:
    """All coordinates of one constraint's chart at the last update of ``kin``."""
    return kin.relative_coordinates(c_index)


__all__ = ["Kinematics", "relative_coordinates"]
