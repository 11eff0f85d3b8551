"""The world an estimator believes in: the model displaced by its estimate
x of the uncertainty coordinates (IJRR 2007, Sec. 3), with the twist
closure of chi: per feature of the uncertain objects, the velocity of its
origin and its angular velocity per unit rate of each chi column (world
axes), from which measurement Jacobians are built as J_Z is from joint rates
(:class:`~..sensing.view.View`).

A function of x only, cached on x's bytes. When no uncertain object carries
another (the usual case) each object with what hangs on it is one rigid block
(:mod:`.placement`), evaluated without the general tree walk.
"""

from __future__ import annotations

import numpy as np

from ..sensing.base import per_reading
from ..sensing.frames import as_index, cross_columns, displacement_twist
from ..sensing.scene import Displaced, SceneGeometry
from ..sensing.view import Twist, View
from ..spec.registry import PROCESS_MODELS
from ..spec.sensing import ANGULAR_COORDS, POSE_COORDS
from .placement import RigidBlock


class _Geometry:
    """The estimated world at one estimate: displaced poses, per-feature chi
    twists (Jv, Jw: one 3 x n_chi array per feature), object twists, shapes."""

    __slots__ = ("disp", "Jv", "Jw", "twists", "shapes")

    def __init__(self, disp, Jv, Jw, twists, shapes):
        self.disp, self.Jv, self.Jw, self.twists, self.shapes = disp, Jv, Jw, twists, shapes


class _LazyTwist(Twist):
    """A Twist whose (V, W) over all pose coordinates are assembled when first read."""

    __slots__ = ("_blk", "_V", "_W")

    def __init__(self, blk, cols, V, W, pB):
        self._blk, self._V, self._W = blk, V, W
        self.cols, self.pB = cols, pB

    def __getattr__(self, name):  # V, W on first use
        if name in ("V", "W"):
            V, W = self._blk.twist(self._V, self._W)
            object.__setattr__(self, "V", V)
            object.__setattr__(self, "W", W)
            return V if name == "V" else W
        raise AttributeError(name)


class CompiledUncertainty:
    def __init__(self, spec, index: int, task, scene: SceneGeometry, col0: int, state0: int):
        self.spec, self.name, self.index = spec, spec.name, index
        self.object = scene.index[spec.object]
        self.coords = list(spec.coords)
        k = self.k = len(self.coords)
        self.pose_idx = [POSE_COORDS.index(c) for c in self.coords if c in POSE_COORDS]
        self.pose_cols = np.array([col0 + i for i, c in enumerate(self.coords) if c in POSE_COORDS], dtype=int)
        self.pose_idx_ix = as_index(self.pose_idx)
        self.pose_cols_ix = as_index(self.pose_cols)
        self.radius_col = col0 + self.coords.index("radius") if "radius" in self.coords else None
        self.cols = slice(col0, col0 + k)
        self.angular = np.array([c in ANGULAR_COORDS for c in self.coords])
        self.process = PROCESS_MODELS.lookup(spec.model)
        self.cv = self.process.has_rate
        self.state_pos = np.arange(state0, state0 + k)
        self.pose_state = as_index([state0 + i for i, c in enumerate(self.coords) if c in POSE_COORDS])
        self.state_rate = np.arange(state0 + k, state0 + 2 * k) if self.cv else None
        self.n_state = self.process.state_size(k)
        self.mean = per_reading(spec.mean, k)
        self.sigma = per_reading(spec.sigma, k)
        self.rate_mean = per_reading(spec.rate_mean, k)
        self.rate_sigma = per_reading(spec.rate_sigma, k)
        self.q = per_reading(spec.process_noise, k)
        shape = scene.objects[self.object].shape
        self.model_radius = getattr(shape, "radius", None)


class EstimatedWorld:
    """The objects one estimator moves (its uncertainties' objects and all below them), displaced by x."""

    def __init__(self, uncertainties: list[CompiledUncertainty], task, scene: SceneGeometry):
        self.uncertainties, self.scene = uncertainties, scene
        self.n_chi = sum(u.k for u in uncertainties)
        self.by_object = {u.object: u for u in uncertainties}
        self.objects, self.features = scene.below(self.by_object)
        self.carriers = {j: [a for a in scene.ancestors(j) if a in self.by_object] for j in self.objects}
        """object -> its displaced ancestors (itself included): whose twists move it"""
        self.blocks = None
        """one rigid block per uncertain object (None: some uncertain object carries another)"""
        if all(self.carriers[u.object] == [u.object] for u in uncertainties):
            self.blocks = []
            for u in uncertainties:
                objs, feats = scene.below([u.object])
                self.blocks.append(RigidBlock(scene, u.object, u.pose_idx, u.pose_cols, self.n_chi, objs, feats))
        self._zeros = [np.zeros((3, self.n_chi))] * len(task.features)
        self.radius_columns = {u.object: u.radius_col for u in uncertainties if u.radius_col is not None}
        self._key: bytes | None = None
        self._geom = None

    def forget(self) -> None:
        """Drop the cached geometry (the estimate or the path it is computed on changed)."""
        self._key = None

    def geometry(self, x: np.ndarray) -> _Geometry:
        """The world displaced by the estimate x: poses, chi twists, shapes
        (cached: a function of x only)."""
        key = x.tobytes()
        if key == self._key:
            return self._geom
        if self.blocks is not None:
            g = self._block_geometry(x)
            self._key, self._geom = key, g
            return g
        deltas, twists = {}, {}
        for u in self.uncertainties:
            chi6 = np.zeros(6)
            chi6[u.pose_idx] = x[u.pose_state]
            deltas[u.object] = chi6
        disp = self.scene.displaced(deltas, self.objects, self.features)
        for u in self.uncertainties:
            if len(u.pose_idx):
                V, W = displacement_twist(disp.A[u.object][0], deltas[u.object], u.pose_idx)
                twists[u.object] = Twist(as_index(u.pose_cols), V, W, disp.B[u.object][1])
        Jv = list(self._zeros)
        Jw = list(self._zeros)
        for f in self.features:
            v = np.zeros((3, self.n_chi))
            w = np.zeros((3, self.n_chi))
            pf = disp.features[f][1]
            for a in self.carriers[self.scene.feature_object[f]]:
                tw = twists.get(a)
                if tw is not None:
                    v[:, tw.cols] += tw.V + cross_columns(tw.W, pf - tw.pB)
                    w[:, tw.cols] += tw.W
            Jv[f], Jw[f] = v, w
        self._key, self._geom = key, _Geometry(disp, Jv, Jw, twists, self._shapes(x))
        return self._geom

    def _shapes(self, x: np.ndarray) -> dict:
        shapes = {}
        for u in self.uncertainties:
            if u.radius_col is not None:
                r = u.model_radius + float(x[u.state_pos[u.coords.index("radius")]])
                shapes[u.object] = self.scene.objects[u.object].shape.with_radius(max(r, 1e-9))
        return shapes

    def _block_geometry(self, x: np.ndarray) -> _Geometry:
        """:meth:`geometry` when no uncertain object carries another (one rigid block each)."""
        objs, feats, A, B, twists = {}, {}, {}, {}, {}
        Jv, Jw = list(self._zeros), list(self._zeros)
        for blk, u in zip(self.blocks, self.uncertainties):
            chi6 = np.zeros(6)
            chi6[u.pose_idx_ix] = x[u.pose_state]
            o, f, (RB, pB), V, W, jv, jw = blk.evaluate(chi6)
            if len(self.blocks) == 1:
                objs = o
            else:
                objs.update(o.items())
            feats.update(f)
            A[u.object], B[u.object] = (blk.RA, blk.pA), (RB, pB)
            twists[u.object] = _LazyTwist(blk, u.pose_cols_ix, V, W, pB)
            for k, v in jv.items():
                Jv[k], Jw[k] = v, jw
        return _Geometry(Displaced(objs, feats, A, B), Jv, Jw, twists, self._shapes(x))

    def view(self, x: np.ndarray, kin, shapes_base: list) -> View:
        """The estimated world at x: the tick's robot poses, this estimator's objects displaced."""
        g = self.geometry(x)
        R, p = list(kin.R), list(kin.p)
        for f, (Rf, pf) in g.disp.features.items():
            R[f], p[f] = Rf, pf
        sh = shapes_base
        if g.shapes:
            sh = list(shapes_base)
            for j, shape in g.shapes.items():
                sh[j] = shape
        view = View(self.scene, R, p, g.disp, sh, kin.data)
        view.n_cols, view.Jv, view.Jw, view.twists = self.n_chi, g.Jv, g.Jw, g.twists
        view.carriers, view.radius_column = self.carriers, self.radius_columns
        return view



__all__ = ["CompiledUncertainty", "EstimatedWorld"]
