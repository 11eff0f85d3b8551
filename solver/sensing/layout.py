"""Where sensing and estimation go in a tick's record and in the log.

Flat per-tick vectors, sliced per item (spec order):

- ``chi`` / ``chi_sigma`` / ``chi_truth`` (every uncertainty's coordinates):
  ``U/<name>/estimate``, ``U/<name>/sigma``, ``U/<name>/truth`` [m, rad];
- ``rate`` / ``rate_sigma`` / ``rate_truth`` (constant-velocity ones):
  ``U/<name>/rate``, ``U/<name>/rate_sigma``, ``U/<name>/rate_truth`` [m/s, rad/s];
- ``y`` / ``y_true`` (every sensor's readings): ``S/<name>/y`` (the sample
  delivered this tick, NaN when none) and ``S/<name>/y_true`` (the
  noise-free reading of the real world at every tick, NaN: no return);
- per estimator: ``E/<name>/status`` (:class:`EstimatorStatus`),
  ``E/<name>/nees`` (normalised estimation error squared against the
  truth, after each update; NaN on ticks without one), ``E/<name>/nis`` (normalised innovation squared of the update, NaN
  when none), ``E/<name>/rows`` (readings fused this tick);
- per constraint C, when some object has a truth: ``C/z_true``, its
  coordinates in the real world.

The layout depends on the task file only, so a recorder can be made
without a simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..spec.task import TaskSpec


@dataclass
class Item:
    name: str
    labels: list[str]
    slice: slice
    kind: str = ""
    rate_slice: slice | None = None


@dataclass
class SensingLayout:
    uncertainties: list[Item] = field(default_factory=list)
    sensors: list[Item] = field(default_factory=list)
    estimators: list[Item] = field(default_factory=list)
    n_chi: int = 0
    n_rate: int = 0
    n_y: int = 0
    n_est: int = 0
    truth: bool = False

    def uncertainty(self, name: str) -> Item:
        return next(u for u in self.uncertainties if u.name == name)

    def sensor(self, name: str) -> Item:
        return next(s for s in self.sensors if s.name == name)


def has_sensing(spec: TaskSpec) -> bool:
    """True if the task has anything for the sensing and estimation stages."""
    return bool(spec.sensors or spec.uncertainties or spec.estimators
                or any(o.truth is not None for o in spec.objects)
                or any(c.measured_by for c in spec.constraints))


def sensing_layout(spec: TaskSpec) -> SensingLayout | None:
    if not has_sensing(spec):
        return None
    out = SensingLayout(truth=any(o.truth is not None for o in spec.objects))
    for u in spec.uncertainties:
        k = len(u.coords)
        rs = None
        if u.has_rate:
            rs = slice(out.n_rate, out.n_rate + k)
            out.n_rate += k
        out.uncertainties.append(Item(u.name, list(u.coords), slice(out.n_chi, out.n_chi + k), u.model, rs))
        out.n_chi += k
    for s in spec.sensors:
        labels = s.readings(spec)
        out.sensors.append(Item(s.name, labels, slice(out.n_y, out.n_y + len(labels)), s.kind))
        out.n_y += len(labels)
    for i, e in enumerate(spec.estimators):
        out.estimators.append(Item(e.name, list(e.uncertainties), slice(i, i + 1), e.algorithm))
    out.n_est = len(spec.estimators)
    return out


class SensingRecord:
    """The per-tick sensing buffers (views: valid until the next step).
    ``rays``: per distance sensor (origin, end, hit) of the real beam;
    ``est_rays`` the same in the estimated world."""

    def __init__(self, layout: SensingLayout, n_rows: int):
        self.layout = layout
        nan = np.nan
        self.chi = np.zeros(layout.n_chi)
        self.chi_sigma = np.zeros(layout.n_chi)
        self.chi_truth = np.zeros(layout.n_chi)
        self.rate = np.zeros(layout.n_rate)
        self.rate_sigma = np.zeros(layout.n_rate)
        self.rate_truth = np.zeros(layout.n_rate)
        self.y = np.full(layout.n_y, nan)
        self.y_true = np.full(layout.n_y, nan)
        self.status = np.zeros(layout.n_est, dtype=np.int8)
        self.nees = np.full(layout.n_est, nan)
        self.nis = np.full(layout.n_est, nan)
        self.rows = np.zeros(layout.n_est, dtype=np.int16)
        self.z_true = np.zeros(n_rows) if layout.truth else None
        self.rays: dict[str, tuple[np.ndarray, np.ndarray, bool]] = {}
        self.est_rays: dict[str, tuple[np.ndarray, np.ndarray, bool]] = {}
        self.zdot_u: np.ndarray | None = None


__all__ = ["Item", "SensingLayout", "SensingRecord", "has_sensing", "sensing_layout"]
