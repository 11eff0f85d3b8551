"""Control modes (paper IV): what the QP's unknowns x are, their bounds, the
rows every level must respect, the command, and how the simulated robot
integrates it.

- ``velocity`` (IV.A, eqs. 13-15): x = qdot, tracked exactly by the robot.
- ``acceleration`` (IV.B, eqs. 16-20): x = qddot, integrated twice.
- ``torque`` (IV.C, eqs. 21-23): x = qddot with torque limits as hard rows,
  tau = M qddot + h, simulated by forward dynamics.

A mode is one file: subclass :class:`Mode`, :func:`register_mode`, and
``control.mode`` can name it. Compile, controller, simulation and runner ask
the mode; none of them branches on its name.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ...spec.errors import Issue
from ...compile.gains import default_kd
from ...compile.robots import build_system
from ...spec.registry import CHARTS, MODES

if TYPE_CHECKING:
    from ...compile.task import CompiledTask
    from ..hierarchy import HardRows
    from ..kinematics import Kinematics
    from ...spec.task import TaskSpec


class Mode:
    """One control mode, built for one compiled task.

    ``order`` is 1 when the QP solves for joint velocities (laws use the
    first-order feedback ``ydot_d + K_P (y_d - y)``), 2 when it solves for
    joint accelerations (``yddot_d + K_D (ydot_d - ydot) + K_P (y_d - y) - Jdot qdot``)."""

    name: ClassVar[str]
    order: ClassVar[int]
    logs: ClassVar[tuple[str, ...]] = ()
    """extra per-tick joint arrays this mode records ('qddot', 'tau')"""

    def __init__(self, task: CompiledTask):
        self.task = task

    # ---------------------------------------------------------------- compile-time checks

    @classmethod
    def check_gains(cls, spec: TaskSpec) -> list[Issue]:
        """Gain / dt combinations that make the discrete loop unstable, and
        targets the control period cannot represent. A mode adds its own
        gain rules to ``super().check_gains(spec)``."""
        return timing_issues(spec)

    @classmethod
    def check_system(cls, spec: TaskSpec) -> list[Issue]:
        """Robots this mode cannot drive, and targets no robot can reach. A
        mode adds its own to ``super().check_system(spec)``."""
        return free_joint_issues(spec) + target_range_issues(spec)

    # ---------------------------------------------------------------- per tick

    def sense(self, kin: Kinematics, q: np.ndarray, qdot: np.ndarray) -> None:
        """After the kinematics at q: whatever else the laws need (zdot, drift)."""

    zdot: np.ndarray | None = None
    """J_Z qdot per row (second order), else None"""
    drift: np.ndarray | None = None
    """Jdot_Z qdot per row (second order), else None"""

    def bounds(self, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds lb <= x <= ub."""
        raise NotImplementedError

    def compiled_bounds(self) -> tuple | None:
        """What the compiled tick needs to compute :meth:`bounds` itself, or None: Python gives them to
        each compiled call (see :meth:`VelocityMode.compiled_bounds`)."""
        return None

    def hard_rows(self, q: np.ndarray, qdot: np.ndarray) -> HardRows | None:
        """Rows l <= C x <= u that every level must satisfy."""
        return None

    def stop(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """The safe command when the controller fails: stand still, or brake."""
        return np.zeros(self.task.nv)

    def torque(self, x: np.ndarray) -> np.ndarray | None:
        """The joint torques that realise command x (after :meth:`hard_rows` at this tick), if any."""
        return None

    def integrate(self, q: np.ndarray, qdot: np.ndarray, x: np.ndarray,
                  tau: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """(q next, qdot next, the qdot to log at this tick, the qddot to log or None)."""
        raise NotImplementedError




def register_mode(cls: type[Mode]) -> type[Mode]:
    """Make a control mode available to task files by its ``name`` (usable as a class decorator):
    ``control.mode`` can name it. Registering a name again replaces it."""
    MODES.add(cls.name, cls)
    return cls


def get_mode(name: str) -> type[Mode]:
    """The registered control mode ``name`` (KeyError naming the known ones)."""
    return MODES.lookup(name)




# --------------------------------------------------------------------------- checks shared by the modes


def gain_settings(spec: TaskSpec):
    """(JSON path of the gain, constraint, K_P, K_D or None) for every
    constraint, and for every phase override that changes a gain."""
    by_name = {c.name: c for c in spec.constraints}
    for i, c in enumerate(spec.constraints):
        yield f"constraints[{i}].gain", c, c.gain, c.gain_d
    for j, ph in enumerate(getattr(spec, "phases", None) or []):
        for name, ov in (getattr(ph, "overrides", None) or {}).items():
            c = by_name.get(name)
            if c is None or (getattr(ov, "gain", None) is None and getattr(ov, "gain_d", None) is None):
                continue
            kp = ov.gain if ov.gain is not None else c.gain
            kd = ov.gain_d if ov.gain_d is not None else (c.gain_d if ov.gain is None else None)
            yield f"phases[{j}].overrides.{name}.gain", c, kp, kd


def first_order_issue(path: str, k: float, dt: float, limit: float, why: str) -> Issue | None:
    """The first-order loop e <- (1 - K dt) e: refuse K dt >= limit (1: it
    overshoots, 2: it diverges)."""
    if k * dt >= limit:
        return Issue(path, f"K dt = {k:g} * {dt:g} = {k * dt:.3g} >= {limit:g}: {why}; lower the gain or control.dt")
    return None


def second_order_issue(path: str, kp: float, kd: float | None, dt: float) -> Issue | None:
    """The second-order loop (semi-implicit Euler) is well damped and stable
    for K_D dt < 1 and K_P dt^2 < 0.25."""
    kd = default_kd(kp, kd)
    if kd * dt >= 1.0 or kp * dt * dt >= 0.25:
        return Issue(path, f"K_D dt = {kd * dt:.3g}, K_P dt^2 = {kp * dt * dt:.3g}: too stiff for control.dt "
                           "(need K_D dt < 1 and K_P dt^2 < 0.25); lower the gains or control.dt")
    return None


def _profiles(spec: TaskSpec):
    """(JSON path, constraint, relation key, profile) of every target profile,
    phase overrides included."""
    by_name = {c.name: c for c in spec.constraints}
    for i, c in enumerate(spec.constraints):
        for key in ("target", "lower", "upper"):
            prof = getattr(c, key)
            if prof is not None:
                yield f"constraints[{i}].{key}", c, key, prof
    for j, ph in enumerate(getattr(spec, "phases", None) or []):
        for name, ov in (getattr(ph, "overrides", None) or {}).items():
            c = by_name.get(name)
            for key in ("target", "lower", "upper"):
                prof = getattr(ov, key, None)
                if c is not None and prof is not None:
                    yield f"phases[{j}].overrides.{name}.{key}", c, key, prof


def timing_issues(spec: TaskSpec) -> list[Issue]:
    """A sine needs at least two ticks per period (shorter is not representable at control.dt)."""
    dt = spec.control.dt
    out = []
    for path, _, _, prof in _profiles(spec):
        if prof.type == "sine" and prof.period < 2 * dt:
            out.append(Issue(f"{path}.period", f"{prof.period:g} s is shorter than 2 control periods "
                                               f"(2 dt = {2 * dt:g} s): a sine that fast cannot be represented"))
    return out


def _profile_range(prof, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Per coordinate, the smallest and largest value a profile takes."""
    def vec(v):
        a = np.asarray(v, dtype=float)
        return np.full(k, float(a)) if a.ndim == 0 else a

    if prof.type == "constant":
        v = vec(prof.value)
        return v, v
    if prof.type == "ramp":
        a, b = vec(prof.start), vec(prof.end)
        return np.minimum(a, b), np.maximum(a, b)
    if prof.type == "sine":
        off, amp = vec(prof.offset), np.abs(vec(prof.amplitude))
        return off - amp, off + amp
    vals = np.stack([vec(v) for v in prof.values])
    return vals.min(axis=0), vals.max(axis=0)


OPEN_RANGES: dict[tuple[str, str], tuple[float, float]] = {
    ("pose", "beta"): (-math.pi / 2, math.pi / 2),
    ("spherical", "elevation"): (-math.pi / 2, math.pi / 2),
}
"""(chart, coordinate) -> the open interval its values lie in (a chart may
also declare ``ranges = {coordinate: (lo, hi)}``): beyond is unreachable, the
ends are the chart's singularity (ZYX Euler beta = +-pi/2)."""

ALTERNATIVES: dict[tuple[str, str], str] = {
    ("pose", "beta"): "; for an orientation at or through beta = +-pi/2 use chart 'rotation' (rx ry rz, the "
                      "rotation vector of R1^T R2) or 'pose6' (x y z rx ry rz), which have no singularity there",
}
"""(chart, coordinate) -> what the refusal of a target beyond OPEN_RANGES adds: the chart to use instead"""


def target_range_issues(spec: TaskSpec) -> list[Issue]:
    """Geometric targets outside the range of their coordinate (beta beyond +-pi/2)."""

    out = []
    for path, c, key, prof in _profiles(spec):
        if c.kind != "geometric" or c.chart not in CHARTS:
            continue
        ranges = dict(getattr(CHARTS[c.chart], "ranges", None) or {})
        k = len(c.coords)
        try:
            lo, hi = _profile_range(prof, k)
        except (ValueError, TypeError):  # lengths that do not match: check_references reports them
            continue
        if len(lo) != k:
            continue
        for j, x in enumerate(c.coords):
            rng = ranges.get(x, OPEN_RANGES.get((c.chart, x)))
            if rng is None:
                continue
            a, b = rng
            if key == "target" and c.relation == "=":
                bad = lo[j] <= a or hi[j] >= b
            elif (key == "target" and c.relation == ">=") or key == "lower":
                bad = hi[j] >= b
            else:  # "<=" target, or upper
                bad = lo[j] <= a
            if bad:
                alt = ALTERNATIVES.get((c.chart, x), "")
                out.append(Issue(path, f"{x} reaches {lo[j] if lo[j] <= a else hi[j]:.4g} rad, outside the open "
                                       f"range ({a:.4g}, {b:.4g}) of chart '{c.chart}' (its ends are the "
                                       f"chart's singularity): unreachable{alt}"))
    return out


def free_joint_issues(spec: TaskSpec) -> list[Issue]:
    """Something must move: a task with constraints needs a robot, and robots need a joint that is not locked."""
    if not spec.robots:
        if any(c.enabled for c in spec.constraints):
            return [Issue("robots", "the task has constraints but no robot: nothing can move to meet them")]
        return []
    if build_system(spec.robots).model.nv == 0:
        locked = [f"robots[{i}].locked_joints" for i, r in enumerate(spec.robots) if r.locked_joints]
        where = f" (see {', '.join(locked)})" if locked else ""
        return [Issue("robots", f"no joint is free to move: every joint of every robot is locked{where}")]
    return []


__all__ = ["MODES", "Mode", "default_kd", "first_order_issue", "free_joint_issues", "gain_settings", "get_mode",
           "register_mode", "second_order_issue", "target_range_issues", "timing_issues"]
