"""The simulated truth: where objects really are, and what they really look like.

Per object with ``truth`` (:class:`taskspec.solver.spec.sensing.TruthSpec`),
its real pose is the modelled one displaced in its own frame by
Delta(chi(t)) (:mod:`taskspec.solver.sensing.frames`), with

    chi(t) = offset                                       (constant)
           + rate * t (+ w(t))                            (motion constant_velocity)
           + amplitude * sin(2 pi t / period + phase)     (motion sine)

per coordinate x y z [m], roll pitch yaw [rad], and its real shape is
``truth.shape`` (default the modelled one). Children objects and features
move with it. w(t) is a seeded white acceleration of spectral density
q^2 integrated twice, on the tick grid t = n dt: per tick and coordinate

    (w, w')[n+1] = (w + dt w', w')[n] + L z[n],   L L^T = q^2 [[dt^3/3, dt^2/2], [dt^2/2, dt]]

(z standard normal from ``default_rng([seed, crc32(object), n // BLOCK])``),
the exact process model of a constant-velocity uncertainty. The truth is a
pure function of t; the controller never sees it (the environment stage,
the sensors and the log do).
"""

from __future__ import annotations

import math
import zlib

import numpy as np

from ..compile.task import CompiledTask
from .frames import matrix_rpy
from .raycast import RayShape, compile_shape
from ..spec.assets import task_folder
from .scene import Displaced, SceneGeometry
from ..compile.poses import pose_to_se3


class Jitter:
    """The seeded random part w(t) of a constant-velocity truth (see the module docstring)."""

    BLOCK = 4096

    def __init__(self, q: np.ndarray, dt: float, seed: int, name: str):
        self.q, self.dt = np.asarray(q, dtype=float), dt
        self.key = (int(seed) & 0xFFFFFFFFFFFFFFFF, zlib.crc32(name.encode("utf-8")))
        a = math.sqrt(dt ** 3 / 3.0)
        b = (dt * dt / 2.0) / a
        self.L = (a, b, math.sqrt(max(dt - b * b, 0.0)))
        self._blocks: list[tuple[np.ndarray, np.ndarray]] = []

    def _block(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        while len(self._blocks) <= k:
            b = len(self._blocks)
            if b:
                p0, v0 = self._blocks[-1][0][-1], self._blocks[-1][1][-1]
            else:
                p0 = v0 = np.zeros(6)
            z = np.random.default_rng([*self.key, b]).standard_normal((self.BLOCK, 2, 6))
            a, bb, c = self.L
            w1 = self.q * a * z[:, 0]
            w2 = self.q * (bb * z[:, 0] + c * z[:, 1])
            n0 = 0 if b else 1  # tick 0 is the offset itself: w(0) = 0
            w1[:n0] = 0.0
            w2[:n0] = 0.0
            v = v0 + np.cumsum(w2, axis=0)
            v_prev = np.vstack([v0[None], v[:-1]])
            p = p0 + np.cumsum(self.dt * v_prev + w1, axis=0)
            if not b:
                p[0] = 0.0
                v[0] = 0.0
            self._blocks.append((p, v))
        return self._blocks[k]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(w, w') at the tick of time t."""
        n = max(0, int(round(t / self.dt)))
        p, v = self._block(n // self.BLOCK)
        return p[n % self.BLOCK], v[n % self.BLOCK]


class ObjectTruth:
    """chi(t) and chi'(t) of one object (6 pose coordinates)."""

    def __init__(self, truth, dt: float = 1e-3, name: str = ""):
        self.offset = np.zeros(6)
        if truth.offset is not None:
            M = pose_to_se3(truth.offset)
            self.offset[:3] = M.translation
            self.offset[3:] = matrix_rpy(M.rotation)
        m = truth.motion
        self.kind = None if m is None else m.type
        self.amp = np.zeros(6) if m is None else np.array([*m.xyz, *m.rpy], dtype=float)
        self.omega = 2 * math.pi / m.period if self.kind == "sine" else 0.0
        self.phase = m.phase if self.kind == "sine" else 0.0
        self.jitter = None
        if self.kind == "constant_velocity":
            q = np.array([*m.jitter_xyz, *m.jitter_rpy], dtype=float)
            if q.any():
                self.jitter = Jitter(q, dt, m.seed, name)

    @property
    def moving(self) -> bool:
        return self.kind is not None and (bool(self.amp.any()) or self.jitter is not None)

    def chi(self, t: float) -> np.ndarray:
        if self.kind == "constant_velocity":
            if self.jitter is not None:
                return self.offset + self.amp * t + self.jitter.at(t)[0]
            return self.offset + self.amp * t
        if self.kind == "sine":
            return self.offset + self.amp * math.sin(self.omega * t + self.phase)
        return self.offset

    def rate(self, t: float) -> np.ndarray:
        if self.kind == "constant_velocity":
            if self.jitter is not None:
                return self.amp + self.jitter.at(t)[1]
            return self.amp
        if self.kind == "sine":
            return self.amp * (self.omega * math.cos(self.omega * t + self.phase))
        return np.zeros(6)


class Truth:
    """The real world of a task: per object its chi(t), its real shape, and
    the real poses of everything below a displaced object."""

    def __init__(self, task: CompiledTask, scene: SceneGeometry):
        self.scene = scene
        spec = task.spec
        self.by_object: dict[int, ObjectTruth] = {i: ObjectTruth(o.truth, task.dt, o.name)
                                                  for i, o in enumerate(spec.objects) if o.truth is not None}
        self.shapes: list[RayShape | None] = []
        for i, o in enumerate(spec.objects):
            real = o.truth.shape if o.truth is not None and o.truth.shape is not None else None
            self.shapes.append(compile_shape(real, task_folder(spec)) if real is not None else scene.objects[i].shape)
        self.objects, self.features = scene.below(self.by_object)
        self.moving = any(tr.moving for tr in self.by_object.values())
        self.on_robot = any(not scene.objects[j].world for j in self.objects)
        self._static = None if (self.moving or self.on_robot) else self._displaced(0.0, None)

    @property
    def empty(self) -> bool:
        return not self.by_object

    def chi(self, j: int, t: float) -> np.ndarray:
        tr = self.by_object.get(j)
        return tr.chi(t) if tr is not None else np.zeros(6)

    def rate(self, j: int, t: float) -> np.ndarray:
        tr = self.by_object.get(j)
        return tr.rate(t) if tr is not None else np.zeros(6)

    def _displaced(self, t: float, data) -> Displaced:
        deltas = {j: tr.chi(t) for j, tr in self.by_object.items()}
        return self.scene.displaced(deltas, self.objects, self.features, data)

    def world(self, t: float, data=None) -> Displaced:
        """Real poses at t of the objects and features that differ from the
        model (``data``: the tick's Pinocchio data, for robot-carried objects)."""
        return self._static if self._static is not None else self._displaced(t, data)


__all__ = ["ObjectTruth", "Truth"]
