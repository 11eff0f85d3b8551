"""The sensing part of a :class:`~taskspec.solver.run.recorder.Recorder`: one
row per sampled tick of every vector of the tick's
:class:`~.layout.SensingRecord`, and the log keys of :mod:`.layout`
(``U/..``, ``S/..``, ``E/..``, ``C/z_true``)."""

from __future__ import annotations

import numpy as np

from ..compile.task import CompiledTask
from ..sensing.layout import SensingRecord, sensing_layout

_VECTORS = ("chi", "chi_sigma", "chi_truth", "rate", "rate_sigma", "rate_truth", "y", "y_true", "status", "nees",
            "nis", "rows")


class SensingLog:
    def __init__(self, task: CompiledTask, capacity: int):
        self.task = task
        self.layout = sensing_layout(task.spec)
        self.active = self.layout is not None
        if not self.active:
            return
        proto = SensingRecord(self.layout, task.n_rows)
        self.buffers = {k: np.zeros((capacity, len(getattr(proto, k))), dtype=getattr(proto, k).dtype)
                        for k in _VECTORS}
        self._stored = [(k, v) for k, v in self.buffers.items() if v.shape[1]]  # empty vectors cost a call each
        self.z_true = np.zeros((capacity, task.n_rows)) if proto.z_true is not None else None

    def store(self, i: int, rec: SensingRecord) -> None:
        for k, buf in self._stored:
            buf[i] = getattr(rec, k)
        if self.z_true is not None:
            self.z_true[i] = rec.z_true

    def arrays(self, w: np.ndarray) -> dict[str, np.ndarray]:
        lay, b = self.layout, {k: v[w] for k, v in self.buffers.items()}
        out: dict[str, np.ndarray] = {}
        for u in lay.uncertainties:
            out[f"U/{u.name}/estimate"] = b["chi"][:, u.slice]
            out[f"U/{u.name}/sigma"] = b["chi_sigma"][:, u.slice]
            out[f"U/{u.name}/truth"] = b["chi_truth"][:, u.slice]
            if u.rate_slice is not None:
                out[f"U/{u.name}/rate"] = b["rate"][:, u.rate_slice]
                out[f"U/{u.name}/rate_sigma"] = b["rate_sigma"][:, u.rate_slice]
                out[f"U/{u.name}/rate_truth"] = b["rate_truth"][:, u.rate_slice]
        for s in lay.sensors:
            out[f"S/{s.name}/y"] = b["y"][:, s.slice]
            out[f"S/{s.name}/y_true"] = b["y_true"][:, s.slice]
        for e in lay.estimators:
            i = e.slice.start
            out[f"E/{e.name}/status"] = b["status"][:, i]
            out[f"E/{e.name}/nees"] = b["nees"][:, i]
            out[f"E/{e.name}/nis"] = b["nis"][:, i]
            out[f"E/{e.name}/rows"] = b["rows"][:, i]
        if self.z_true is not None:
            zt = self.z_true[w]
            for c in self.task.constraints:
                out[f"{c.name}/z_true"] = zt[:, c.rows]
        return out


__all__ = ["SensingLog"]
