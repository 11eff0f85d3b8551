"""The page of a replay: one finished run (or two, compared) instead of a
live simulation.

- a timeline: a tick slider, Play / Pause at a chosen speed (of simulated
  time per second of wall time), and the phase strip (one button per stay
  in a phase; a click jumps to its first tick);
- the scene: the run's robots at the tick's q (their URDF meshes), the
  feature frames; a second run's robots as a translucent ghost;
- the plots of the chosen constraint over the whole run, z and z_d (and F,
  F_d for a force constraint), the second run's dashed, with the tick as a
  cursor (a marked point on each curve);
- the tick's key figures: each constraint's error, each force.

The page shows what the log holds, nothing is simulated: the robot's pose at
a tick is the core's frame placements at the log's q (tested). Every tab
sees the same replay.
"""

from __future__ import annotations

import io
import threading
import time

import numpy as np
import pinocchio as pin
import trimesh

from taskspec.solver.inspect import feature_poses, frame_placements

from ..convert import display_scales, node_name, se3_wxyz
from ..geometry import robot_geometry
from ..panels.plots import COLORS, MIN_SPAN, axes_for
from .run import Run

SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "5", "10")
FRAME_HZ = 30.0
"""[1/s] scene updates while playing"""
MAX_POINTS = 2000
"""samples per plotted series (a long run is thinned evenly, the cursor's tick kept)"""
GHOST = (200, 120, 255)
GHOST_OPACITY = 0.35


class ReplayViewer:
    """The replay of ``runs`` (one, or two compared) on ``server``; ``title``: its widgets in a folder of that
    name (a sweep's page, where the replay of one run replaces another's: :meth:`close`)."""

    def __init__(self, server, runs: list[Run], *, title: str | None = None):
        if not runs:
            raise ValueError("a replay needs a run")
        self.server = server
        self.title = title
        self.root = None
        """the folder holding the widgets (with a title)"""
        self.runs = runs[:2]
        self.main = self.runs[0]
        self.tick = 0
        self.playing = False
        self.speed = 1.0
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self.robot_nodes: list[list[tuple[object, str, pin.SE3]]] = []
        """per run: (node, its link frame, offset in the frame) of every robot mesh"""
        self.feature_nodes: dict[str, object] = {}
        self._build_scene()
        self._build_gui()
        self.show(0)
        self._thread = threading.Thread(target=self._play_loop, name="taskspec-replay", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ scene

    def _build_scene(self) -> None:
        scene = self.server.scene
        scene.set_up_direction("+z")
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        self._grid = scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, shadow_opacity=0.0)
        for i, run in enumerate(self.runs):
            nodes = []
            for piece in robot_geometry(run.task):
                name = f"/replay/run{i}/{node_name(piece.name)}"
                if i == 0:
                    h = scene.add_glb(name, glb_data=piece.glb, cast_shadow=False, receive_shadow=False)
                else:
                    v, f = _vertices_faces(piece.glb)
                    if not len(f):
                        continue
                    h = scene.add_mesh_simple(name, v, f, color=GHOST, opacity=GHOST_OPACITY, cast_shadow=False,
                                              receive_shadow=False)
                nodes.append((h, piece.frame, piece.offset))
            self.robot_nodes.append(nodes)
        self._frames = [[frame for _, frame, _ in nodes] for nodes in self.robot_nodes]
        for f in self.main.spec.features:
            self.feature_nodes[f.name] = scene.add_frame(f"/replay/features/{node_name(f.name)}", axes_length=0.05,
                                                         axes_radius=0.002, origin_radius=0.004)

    def _place(self, k: int) -> None:
        for i, run in enumerate(self.runs):
            q = run.q[min(k if i == 0 else run.tick_at(self.main.t[k]), run.ticks - 1)]
            placed = frame_placements(run.task, q, self._frames[i])
            for h, frame, offset in self.robot_nodes[i]:
                M = placed[frame] * offset
                h.wxyz, h.position = se3_wxyz(M), tuple(float(x) for x in M.translation)
        # the features at the log's q (the model's objects: a replay shows no estimate or truth)
        for h, (R, p) in zip(self.feature_nodes.values(), feature_poses(self.main.task, self.main.q[k])):
            h.wxyz, h.position = se3_wxyz(pin.SE3(R, p)), tuple(float(x) for x in p)

    # ------------------------------------------------------------------ gui

    def _build_gui(self) -> None:
        if self.title is None:
            return self._widgets()
        self.root = self.server.gui.add_folder(self.title, expand_by_default=True)
        with self.root:
            self._widgets()

    def _widgets(self) -> None:
        gui = self.server.gui
        run = self.main
        lines = [f"**replay** · {r.label()}" + (" · *ghost*" if i else "") for i, r in enumerate(self.runs)]
        self.header = gui.add_markdown("  \n".join(lines))
        self.slider = gui.add_slider("tick", 0, run.ticks - 1, 1, 0)
        self.slider.on_update(lambda _: self.show(int(self.slider.value), from_slider=True))
        self.time = gui.add_markdown(self._time_text(0))
        self.play_button = gui.add_button("Play")
        self.pause_button = gui.add_button("Pause")
        self.play_button.on_click(lambda _: self.set_playing(True))
        self.pause_button.on_click(lambda _: self.set_playing(False))
        self.speed_select = gui.add_dropdown("speed", SPEEDS, initial_value="1",
                                             hint="seconds of the run per second")
        self.speed_select.on_update(lambda _: self.set_speed(float(self.speed_select.value)))
        self.visit_labels = [f"{v.phase} {run.t[v.first]:.2f}-{run.t[v.last]:.2f} s" for v in run.visits]
        self.phases = None
        if run.visits:
            self.phases = gui.add_button_group("phases", self.visit_labels)
            self.phases.on_click(lambda e: self.jump_to_visit(self.visit_labels.index(e.target.value)))
        names = [c.name for c in run.task.constraints] or ["—"]
        self.select = gui.add_dropdown("plot constraint", names)
        self.select.on_update(lambda _: self._remake_plots())
        self.figures = gui.add_markdown("")
        self.folder = gui.add_folder("plots", expand_by_default=True)
        self.z_plot = self.f_plot = None
        self._remake_plots()

    def _time_text(self, k: int) -> str:
        run = self.main
        phase = next((v.phase for v in run.visits if v.first <= k <= v.last), None)
        return f"t = {run.t[k]:.3f} s · tick {k} of {run.ticks - 1}" + (f" · phase **{phase}**" if phase else "")

    # ------------------------------------------------------------------ plots

    def _thinned(self) -> np.ndarray:
        T = self.main.ticks
        stride = -(-T // MAX_POINTS)
        return np.arange(0, T, stride)

    def _remake_plots(self) -> None:
        for p in (self.z_plot, self.f_plot):
            if p is not None:
                p.remove()
        self.z_plot = self.f_plot = None
        c = self._constraint()
        if c is None:
            return
        self._idx = self._thinned()
        t = self.main.t[self._idx]
        z = self._series(c, "z")
        with self.folder:
            self.z_plot = self.server.gui.add_uplot(
                (t, *z), self._labels(c.coords, c.name), title=f"{c.name}: z, z_d [mm, deg]", aspect=1.6,
                scales={"x": {"time": False}, "y": {"auto": False, "range": _range(z)}}, axes=axes_for(_range(z)))
            if c.force_slice is not None and f"{c.name}/F" in self.main.arrays:
                F = self._series(c, "F")
                self.f_plot = self.server.gui.add_uplot(
                    (t, *F), self._labels(c.coords, c.name, " F"), title=f"{c.name}: F, F_d [N]", aspect=1.6,
                    scales={"x": {"time": False}, "y": {"auto": False, "range": _range(F)}},
                    axes=axes_for(_range(F)))
        self._cursor_k = None
        self._show_cursor(self.tick)

    def _constraint(self):
        try:
            return self.main.task.constraint(self.select.value)
        except KeyError:
            return None

    def _series(self, c, which: str) -> list[np.ndarray]:
        """Per coordinate: value and desired of the main run (and of the ghost's, at the main run's times),
        then one cursor series per curve, in mm / deg / N."""
        idx = self._idx
        unit = display_scales(c) if which == "z" else np.ones(len(c.coords))
        out = []
        for i in range(len(c.coords)):
            for r_i, run in enumerate(self.runs):
                a, b = run.arrays.get(f"{c.name}/{which}"), run.arrays.get(f"{c.name}/{which}_d")
                if a is None or b is None or a.shape[1:] != (len(c.coords),):  # (the ghost's task lacks it)
                    out += [np.full(len(idx), np.nan)] * 2
                    continue
                if r_i == 0:
                    out += [a[idx, i] * unit[i], b[idx, i] * unit[i]]
                else:
                    t = self.main.t[idx]
                    out += [np.interp(t, run.t, a[:, i]) * unit[i], np.interp(t, run.t, b[:, i]) * unit[i]]
        self._n_curves = len(out)
        return out + [np.full(len(idx), np.nan) for _ in range(len(out))]

    def _labels(self, coords, name: str, suffix: str = "") -> tuple:
        s = [{"label": "t [s]"}]
        for i, x in enumerate(coords):
            color = COLORS[i % len(COLORS)]
            for r_i, _ in enumerate(self.runs):
                tag = "" if r_i == 0 else " (ghost)"
                # the main run solid (its desired value dashed), the ghost's thinner and dotted
                s.append({"label": f"{x}{suffix}{tag}", "stroke": color, "width": 1.5 if r_i == 0 else 1.0,
                          **({"dash": [2, 3]} if r_i else {})})
                s.append({"label": f"{x}_d{tag}", "stroke": color, "width": 1.0, "dash": [6, 4] if r_i == 0 else [2, 6]})
        n = len(s) - 1
        for j in range(n):
            s.append({"label": "now" if j == 0 else "", "stroke": "rgba(0,0,0,0)",
                      "points": {"show": True, "size": 7, "fill": s[1 + j]["stroke"], "stroke": "#000"}})
        return tuple(s)

    def _show_cursor(self, k: int) -> None:
        """Mark tick k on every curve: the cursor series hold one value, at the plotted sample nearest k."""
        idx = getattr(self, "_idx", None)
        if idx is None:
            return
        j = int(np.clip(np.searchsorted(idx, k), 0, len(idx) - 1))
        if j and abs(idx[j - 1] - k) < abs(idx[j] - k):
            j -= 1
        if j == self._cursor_k:
            return
        self._cursor_k = j
        for plot in (self.z_plot, self.f_plot):
            if plot is None:
                continue
            data = list(plot.data)
            n = self._n_curves
            for m in range(n):
                cur = np.full(len(idx), np.nan)
                cur[j] = data[1 + m][j]
                data[1 + n + m] = cur
            plot.data = tuple(data)

    # ------------------------------------------------------------------ time

    def show(self, k: int, *, from_slider: bool = False) -> None:
        """Everything at tick k of the main run."""
        with self._lock:
            k = int(np.clip(k, 0, self.main.ticks - 1))
            self.tick = k
            if not from_slider and int(self.slider.value) != k:
                self.slider.value = k
            self._place(k)
            self.time.content = self._time_text(k)
            self.figures.content = self._figures(k)
            self._show_cursor(k)

    def _figures(self, k: int) -> str:
        a = self.main.arrays
        rows = ["| | now |", "|:--|--:|"]
        for c in self.main.task.constraints:
            if c.force_slice is not None and f"{c.name}/F" in a:
                F = a[f"{c.name}/F"][k]
                rows.append(f"| {c.name} F [N] | {', '.join(f'{v:.2f}' for v in F)} |")
            e = a.get(f"{c.name}/error")
            if e is not None and c.force_slice is None:
                unit = display_scales(c)
                rows.append(f"| {c.name} error [mm, deg] | {', '.join(f'{v:+.3f}' for v in e[k] * unit)} |")
        return "\n".join(rows)

    def jump_to_visit(self, i: int) -> None:
        self.set_playing(False)
        self.show(self.main.visits[i].first)

    def set_playing(self, playing: bool) -> None:
        with self._lock:
            if playing and self.tick >= self.main.ticks - 1:
                self.show(0)  # Play at the end starts again
            self.playing = playing
            self._clock = (time.monotonic(), self.main.t[self.tick])

    def set_speed(self, speed: float) -> None:
        with self._lock:
            self.speed = max(1e-3, float(speed))
            self._clock = (time.monotonic(), self.main.t[self.tick])

    def _play_loop(self) -> None:
        while not self._stop.wait(1.0 / FRAME_HZ):
            with self._lock:
                if not self.playing:
                    continue
                w0, t0 = self._clock
                k = self.main.tick_at(t0 + (time.monotonic() - w0) * self.speed)
                if k != self.tick:
                    self.show(k)
                if k >= self.main.ticks - 1:
                    self.playing = False

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def close(self) -> None:
        """Stop, and take this replay's widgets and scene nodes off the page (another replay follows)."""
        self.stop()
        with self._lock:
            if self.root is not None:
                self.root.remove()
            for nodes in self.robot_nodes:
                for h, _, _ in nodes:
                    h.remove()
            for h in self.feature_nodes.values():
                h.remove()
            self._grid.remove()


def _range(series: list[np.ndarray]) -> tuple[float, float]:
    vals = np.concatenate([s[np.isfinite(s)] for s in series]) if series else np.zeros(1)
    lo, hi = (float(vals.min()), float(vals.max())) if len(vals) else (-0.5, 0.5)
    if hi - lo < MIN_SPAN:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.5 * MIN_SPAN, mid + 0.5 * MIN_SPAN
    pad = 0.05 * (hi - lo)
    return lo - pad, hi + pad


def _vertices_faces(glb: bytes) -> tuple[np.ndarray, np.ndarray]:
    """One mesh of a GLB's geometry (in its own frame), for a ghost drawn in one colour."""
    scene = trimesh.load(io.BytesIO(glb), file_type="glb", force="scene")
    mesh = scene.to_geometry() if hasattr(scene, "to_geometry") else scene.dump(concatenate=True)
    return np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32)


__all__ = ["ReplayViewer"]
