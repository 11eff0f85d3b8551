"""Sensing tab, the estimators: the algorithm (a dropdown of the core's
registry, ``kinds("estimator")``), the uncertainties it estimates and the
sensors it fuses, its gates and bounds; and what an estimator's status
says, in its panel and under the simulation's status line when it is not
ok (rejected, diverged, failed, disabled: whatever the core reports), so a
filter that stopped estimating is seen without opening the Sensing tab.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import EstimatorStatus, kinds
from taskspec.solver.model import EstimatorSpec

from .. import edits
from ..binding import set_markdown, set_options
from ..convert import parse_optional_number
from .common import NONE, ItemPanel
from .fields import opt_text, same_parsed, summary


def algorithms() -> tuple[str, ...]:
    """Every registered estimator algorithm."""
    return tuple(kinds("estimator"))


def _algorithms_hint() -> str:
    return "; ".join(f"{n}: {summary(f.__doc__, n)}" for n, f in kinds("estimator").items())


def rename_estimator(d: dict, old: str, new: str) -> None:
    edits.find(d["estimators"], old)["name"] = new


# ---------------------------------------------------------------------- the panel


class EstimatorsPanel(ItemPanel):
    """An estimator: its algorithm, its uncertainties and sensors (checkboxes
    rebuilt when the task's uncertainties or sensors change), feedforward,
    enabled, update rate, force gate, innovation gate, divergence bound,
    iterations; and its status now."""

    kind = "estimator"
    key = "estimators"

    def __init__(self, gui, state, binder, refresh_all, *, status: Callable[[str], str] | None = None):
        super().__init__(gui, state, binder, refresh_all)
        self.status_of = status
        self.add = gui.add_button("Add estimator", hint="the default algorithm over the first uncertainty and sensor "
                                                        "no estimator has yet")
        self.add_rename_remove(rename_estimator, lambda d, n: edits.remove(d["estimators"], n))
        self.status = gui.add_markdown("")
        gui.add_divider()
        b, item, put = binder, self.item, self.put
        self.algorithm = b.bind(gui.add_dropdown("algorithm", algorithms(), hint=_algorithms_hint()),
                                "estimator algorithm", lambda s: item(s).algorithm, put("algorithm"))

        self.u_folder = gui.add_folder("uncertainties it estimates")
        self.s_folder = gui.add_folder("sensors it fuses")
        self.u_boxes: dict[str, object] = {}
        self.s_boxes: dict[str, object] = {}
        self._names: dict[str, tuple] = {"uncertainties": (), "sensors": ()}
        self.feedforward = b.bind(gui.add_checkbox("feedforward -J_u chi_u_hat'", True,
                                                   hint="constant-velocity uncertainties: add the estimated motion "
                                                        "to the constraints on them"),
                                  "estimator feedforward", lambda s: item(s).feedforward, put("feedforward", bool))
        self.enabled = b.bind(gui.add_checkbox("enabled", True, hint="off: the objects stay at the prior mean"),
                              "estimator enabled", lambda s: item(s).enabled, put("enabled", bool))
        opt, same = parse_optional_number, same_parsed(parse_optional_number)
        self.rate = b.bind(gui.add_text("update rate [Hz]", "", hint="a divisor of the control rate; empty: every "
                                                                     "tick (the prediction always runs every tick)"),
                           "estimator rate", lambda s: opt_text(item(s).rate), put("rate", opt), same=same)
        self.force_gate = b.bind(gui.add_text("force gate [N]", "", hint="force readings below are not in contact; "
                                                                         "empty: 5 sigma of the force sensor"),
                                 "estimator force_gate", lambda s: opt_text(item(s).force_gate),
                                 put("force_gate", opt), same=same)
        self.innovation_gate = b.bind(gui.add_text("innovation gate", "", hint="reject a sample whose normalised "
                                                                               "innovation squared exceeds this; "
                                                                               "empty: keep all"),
                                      "estimator innovation_gate", lambda s: opt_text(item(s).innovation_gate),
                                      put("innovation_gate", opt), same=same)
        self.max_sigma_factor = b.bind(gui.add_number("divergence bound [prior sigmas]", 1000.0, step=1e-3,
                                                      hint="diverged when a sigma exceeds this many prior sigmas"),
                                       "estimator max_sigma_factor", lambda s: item(s).max_sigma_factor,
                                       put("max_sigma_factor", float))
        info = EstimatorSpec.model_fields["iterations"]
        self.iterations = b.bind(gui.add_number("iterations", int(info.default), step=1, hint=info.description),
                                 "estimator iterations", lambda s: item(s).iterations, put("iterations", int))
        self.add_extra_fields({"name", "algorithm", "uncertainties", "sensors", "feedforward", "enabled", "rate",
                               "force_gate", "innovation_gate", "max_sigma_factor", "iterations"})

        def do_add(_):
            spec = state.spec
            used_u = {n for e in spec.estimators for n in e.uncertainties}
            used_s = {n for e in spec.estimators for n in e.sensors}
            us = [u.name for u in spec.uncertainties if u.name not in used_u][:1]
            ss = [s.name for s in spec.sensors if s.name not in used_s][:1]
            algorithm = EstimatorSpec.model_fields["algorithm"].default
            name = edits.unique_name([e.name for e in spec.estimators], algorithm)
            new = {"name": name, "uncertainties": us, "sensors": ss}
            if binder.edit(f"add estimator {name}", lambda d: d["estimators"].append(new)):
                self.choose(name)

        self.add.on_click(do_add)

    def _rebuild(self, which: str, names: list[str]) -> None:
        """One checkbox per uncertainty (or sensor) of the task: rebuilt only when their names change."""
        if tuple(names) == self._names[which]:
            return
        self._names[which] = tuple(names)
        boxes = self.u_boxes if which == "uncertainties" else self.s_boxes
        folder = self.u_folder if which == "uncertainties" else self.s_folder
        old = list(boxes.values())
        self.binder.unbind(old)
        for h in old:
            h.remove()
        boxes.clear()
        item, edict = self.item, self.item_dict
        with folder:
            for n in names:
                boxes[n] = self.binder.bind(
                    self.gui.add_checkbox(n, False), f"estimator {which} {n}",
                    lambda s, n=n: n in getattr(item(s), which),
                    lambda d, v, n=n: edict(d).__setitem__(
                        which, edits.toggle(edict(d)[which], n, v,
                                            names + [x for x in edict(d)[which] if x not in names])))

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        self._rebuild("uncertainties", [u.name for u in spec.uncertainties])
        self._rebuild("sensors", [s.name for s in spec.sensors])
        set_options(self.algorithm, algorithms())
        has = self.selected != NONE
        for h in (self.algorithm, self.feedforward, self.enabled, self.rename, self.remove, *self.u_boxes.values(),
                  *self.s_boxes.values()):
            h.disabled = not has
        self.update_status()

    def update_status(self) -> None:
        text = self.status_of(self.selected) if (self.status_of is not None and self.selected != NONE) else ""
        set_markdown(self.status, text)


# ---------------------------------------------------------------------- the status


STATUS_TEXT = {
    "rejected": "update rejected (innovation covariance not positive definite or ill-conditioned, or a non-finite "
                "prediction): the estimate is held at its prediction",
    "diverged": "diverged (non-finite, or a sigma beyond its bound): the estimate is held until Reset",
    "error": "failed (an exception inside the estimator): the estimate is held until Reset",
    "disabled": "disabled: the uncertain objects stay at the prior mean",
}
RECENT = 100
"""history samples (1 s at the GUI's 10 ms) in which a passing rejection is still reported"""


def estimator_statuses(state) -> list[tuple[str, EstimatorStatus, int, int]]:
    """(estimator, its status now, not-ok samples among the last RECENT of the history, samples) per
    estimator; [] for a task without estimators (call under the state lock)."""
    sim = state.sim
    system = sim.sensing
    if system is None or not system.estimators:
        return []
    hist = state.history
    recent = None
    if hist.sensing.active and hist.count:
        idx = hist.window()[-RECENT:]
        recent = hist.sensing.arrays(idx)
    out = []
    for e in system.estimators:
        now = EstimatorStatus(int(e.status))
        bad = n = 0
        if recent is not None:
            s = recent.get(f"E/{e.name}/status")
            if s is not None:
                n = len(s)
                bad = int(np.count_nonzero((s != int(EstimatorStatus.OK)) & (s != int(EstimatorStatus.DISABLED))))
        out.append((e.name, now, bad, n))
    return out


def status_line(name: str, status: EstimatorStatus, bad: int, n: int) -> str:
    """What a tab says about one estimator ('' when it is fine)."""
    label = status.label
    if status == EstimatorStatus.OK:
        if not bad:
            return ""
        return f"⚠ estimator **{name}**: updates rejected in {bad} of the last {n} samples (the estimate was held)"
    text = STATUS_TEXT.get(label, label)
    mark = "ℹ" if status == EstimatorStatus.DISABLED else "⚠"
    return f"{mark} estimator **{name}** {label}: {text}"


class SensingStatus:
    """The estimators' status under the simulation's status line: shown
    only when one is not ok (rejected, diverged, failed, disabled: whatever
    the core reports), so a filter that stopped estimating is seen without
    opening the Sensing tab."""

    def __init__(self, gui, state):
        self.state = state
        self.markdown = gui.add_markdown("", visible=False)
        self.lines: list[str] = []

    def describe(self, name: str) -> str:
        with self.state.lock:
            for n, status, bad, count in estimator_statuses(self.state):
                if n == name:
                    return f"status: **{status.label}**" + (f" · {status_line(n, status, bad, count)}"
                                                             if status_line(n, status, bad, count) else "")
        return ""

    def update(self) -> None:
        with self.state.lock:
            lines = [status_line(*s) for s in estimator_statuses(self.state)]
        self.lines = [ln for ln in lines if ln]
        set_markdown(self.markdown, "  \n".join(self.lines))
        self.markdown.visible = bool(self.lines)
