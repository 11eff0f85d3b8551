"""Phases tab: where the run is in the task's state machine, and its editor.

- The current phase (also on a line under the status, in every tab), and a
  Gantt-like strip of the run so far: one coloured block per phase visited,
  its width proportional to its duration, the current one growing, built
  from the simulation's events (every transition and jump: tick, t, from,
  to, monitor). It is refreshed at the plots' rate and its HTML rebuilt only
  when what it shows changed (durations are shown to 0.1 s, or 1 s past
  10 s, widths to 0.5 %), so a paused or slow run costs nothing.
- "Jump to phase": the simulation switches into the chosen phase now, as a
  transition would, logged as an event "user jump" (for trying a phase out;
  not a task edit, so not undone).
- The editor: phases (name, initial, final / error with its message, blend,
  the active constraints, and per constraint the overrides of target, gains,
  weight, priority, rate clamp), transitions (from, to, name) and their
  monitors (:mod:`app.panels.monitors`). Every change is an edit of the task
  through :meth:`AppState.edit`: validated by the schema and the phase
  checks, refused with the reason under the field, undoable.

Renaming a phase renames it in the transitions; removing one removes the
transitions from and to it (they cannot exist without it); unticking a
constraint of a phase drops its override there (an override of an inactive
constraint is refused by the schema). Undo brings any of them back.
"""

from __future__ import annotations

import html
import typing
from collections.abc import Callable
from dataclasses import dataclass

from taskspec.solver import TaskSpec
from taskspec.solver.model import Phase

from .. import edits
from ..binding import Binder, is_syncing, set_markdown, set_options
from ..state import AppState
from .common import NONE, ItemPanel
from .fields import SchemaFields, enable, show
from .monitors import MonitorEditor
from .monitors import label_index as _index

PALETTE = ("#4263eb", "#f08c00", "#7048e8", "#0c8599", "#d6336c", "#5c940d", "#1864ab", "#e8590c")
"""block colours of ordinary phases, by their place in the task"""
FINAL_COLOR = "#2f9e44"
ERROR_COLOR = "#c92a2a"
GONE_COLOR = "#868e96"
"""a phase visited that the task no longer has (renamed or removed since)"""
MAX_BLOCKS = 60
"""the strip shows the last this many visits (older ones are summed into one grey block)"""
EVENTS_SHOWN = 8
ENDS = ("no", "final (success)", "error (failure)")


# ---------------------------------------------------------------------- the timeline


@dataclass(frozen=True)
class Visit:
    phase: str
    t0: float
    t1: float
    end: str = ""
    """'final' or 'error': the run ended there (a zero-length visit, drawn as a marker)"""
    current: bool = False


def phase_visits(events: list[dict], current: str, t_now: float, finished) -> list[Visit]:
    """The phases the run visited, in order, from its events. ``current`` is
    the active phase (the last block, growing to ``t_now``) unless the run
    ``finished`` in a final or error phase (the last event's target)."""
    out: list[Visit] = []
    t0 = 0.0
    for e in events:
        out.append(Visit(e["from"], t0, e["t"]))
        t0 = e["t"]
    if finished is not None and events:
        out.append(Visit(events[-1]["to"], t0, t0, end="error" if finished[0] == "failure" else "final"))
    else:
        out.append(Visit(current, t0, max(t0, t_now), current=True))
    return out


def _secs(t: float) -> str:
    return f"{t:.1f} s" if t < 10 else f"{t:.0f} s"


def phase_colors(spec: TaskSpec) -> dict[str, str]:
    out = {}
    for i, ph in enumerate(spec.phases):
        out[ph.name] = FINAL_COLOR if ph.final else ERROR_COLOR if ph.error else PALETTE[i % len(PALETTE)]
    return out


def timeline_blocks(visits: list[Visit], t_now: float) -> tuple:
    """What the strip shows: per block (phase, width in 0.5 % steps, duration text, end, current),
    older visits beyond MAX_BLOCKS summed into one; this is also the key that says whether to rebuild."""
    if len(visits) > MAX_BLOCKS:
        old, visits = visits[:-MAX_BLOCKS], visits[-MAX_BLOCKS:]
        visits = [Visit(f"{len(old)} earlier", old[0].t0, old[-1].t1)] + visits
    span = max(t_now, visits[-1].t1)
    out = []
    for v in visits:
        width = round(200.0 * (v.t1 - v.t0) / span) / 2.0 if span > 0 else 100.0 if v.current else 0.0
        out.append((v.phase, width, _secs(v.t1 - v.t0), v.end, v.current))
    return tuple(out), _secs(span)


def timeline_html(blocks: tuple, span: str, colors: dict[str, str]) -> str:
    """The strip as HTML: blocks side by side, labelled, a tooltip each, the time axis below."""
    cells = []
    for phase, width, dur, end, current in blocks:
        color = colors.get(phase, GONE_COLOR)
        name = html.escape(phase)
        mark = " ✓" if end == "final" else " ✗" if end == "error" else ""
        title = f"{name}: {'the run ended here' if end else dur}{' (current)' if current else ''}"
        label = f"{'▶ ' if current else ''}{name}{mark}" + ("" if end else f" · {dur}")
        size = f"flex:0 0 {width:g}%;min-width:{'14px' if end else '3px'}"
        border = "box-shadow:inset 0 0 0 2px #212529;" if current else ""
        cells.append(f"<div title='{title}' style='{size};background:{color};color:#fff;{border}"
                     "overflow:hidden;white-space:nowrap;text-overflow:ellipsis;padding:0 4px;"
                     f"line-height:26px;font-size:12px'>{label}</div>")
    return ("<div style='font-family:sans-serif'>"
            "<div style='display:flex;height:26px;border-radius:4px;overflow:hidden;background:#e9ecef'>"
            + "".join(cells) + "</div>"
            "<div style='display:flex;justify-content:space-between;color:#868e96;font-size:11px'>"
            f"<span>0 s</span><span>{span}</span></div></div>")


def events_markdown(events: list[dict]) -> str:
    if not events:
        return "*no transitions yet*"
    rows = ["| t [s] | from → to | monitor |", "| --- | --- | --- |"]
    for e in events[-EVENTS_SHOWN:]:
        cells = [f"{e['t']:.3f}", f"{e['from']} → {e['to']}", str(e["monitor"])]
        # a monitor's description has |x| (absolute values): escaped, or it splits the table's cells
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    more = len(events) - EVENTS_SHOWN
    return "\n".join(rows) + (f"\n\n*{more} earlier*" if more > 0 else "")


def phase_status(state: AppState) -> str:
    """'phase **follow** · 12.3 s in it' or how the run ended ('' for a task without phases)."""
    sim = state.sim
    m = sim.phases
    if m is None:
        return ""
    events = sim.events
    if sim.finished is not None:
        outcome, why = sim.finished
        last = events[-1] if events else {"to": "?", "t": sim.t}
        icon = "✓" if outcome == "success" else "⛔"
        return f"phase **{last['to']}** {icon} run ended at t = {last['t']:.3f} s: {outcome} ({why})"
    since = events[-1]["t"] if events else 0.0
    return f"phase **{m.phase}** · {_secs(max(0.0, sim.t - since))} in it · {len(events)} transition(s)"


class PhaseLine:
    """The current phase under the status line (hidden for a task without phases)."""

    def __init__(self, gui, state: AppState):
        self.state = state
        self.line = gui.add_markdown("", visible=False)

    def update(self) -> None:
        with self.state.lock:
            text = phase_status(self.state)
        set_markdown(self.line, text)
        show(self.line, bool(text))


# ---------------------------------------------------------------------- phase edits


def rename_phase(d: dict, old: str, new: str) -> None:
    edits.find(d["phases"], old)["name"] = new
    for t in d["transitions"]:
        for key in ("from", "to"):
            if t[key] == old:
                t[key] = new


def remove_phase(d: dict, name: str) -> None:
    """Its transitions go with it."""
    edits.remove(d["phases"], name)
    d["transitions"] = [t for t in d["transitions"] if name not in (t["from"], t["to"])]


def set_initial(d: dict, name: str, flag: bool) -> None:
    """One initial phase: making this one initial makes the others not."""
    for ph in d["phases"]:
        ph["initial"] = (ph["name"] == name) if flag else (ph["initial"] and ph["name"] != name)


def set_end(ph: dict, end: str) -> None:
    ph["final"], ph["error"] = end == ENDS[1], end == ENDS[2]


def set_active(d: dict, ph: dict, constraint: str, flag: bool) -> None:
    """Tick or untick a constraint of a phase (an explicit list from then on, in the task's order);
    unticking drops its override in this phase."""
    enabled = [c["name"] for c in d["constraints"] if c.get("enabled", True)]
    active = set(enabled if ph["constraints"] is None else ph["constraints"])
    active = active | {constraint} if flag else active - {constraint}
    ph["constraints"] = [c for c in enabled if c in active] + sorted(active - set(enabled))
    if not flag:
        ph["overrides"].pop(constraint, None)


def _override_model():
    return typing.get_args(Phase.model_fields["overrides"].annotation)[1]


def prune_override(ph: dict, constraint: str) -> None:
    """An override that changes nothing is not kept (the file stays as short as the author's)."""
    ov = ph["overrides"].get(constraint)
    if ov is not None and all(v is None or v is False for v in ov.values()):
        del ph["overrides"][constraint]


class PhaseEditor(ItemPanel):
    kind = "phase"
    key = "phases"

    def __init__(self, gui, state: AppState, binder: Binder, refresh_all: Callable[[], None]):
        super().__init__(gui, state, binder, refresh_all)
        self.add = gui.add_button("Add phase", hint="a phase with every enabled constraint active")
        self.add_rename_remove(rename_phase, remove_phase)
        b, item, pdict = binder, self.item, self.item_dict
        self.description = b.bind(gui.add_text("description", ""), "phase description",
                                  lambda s: item(s).description, lambda d, v: pdict(d).__setitem__("description", v))
        self.initial = b.bind(gui.add_checkbox("initial", False, hint="the run starts here (default: the first)"),
                              "phase initial", lambda s: item(s).initial,
                              lambda d, v: set_initial(d, self.selected, bool(v)))
        self.end = b.bind(gui.add_dropdown("ends the run", ENDS, hint="final: success; error: failure; "
                                           "either with the message below (summary.json has it)"),
                          "phase end", lambda s: ENDS[1] if item(s).final else ENDS[2] if item(s).error else ENDS[0],
                          lambda d, v: set_end(pdict(d), v))
        self.message = b.bind(gui.add_text("message", "", hint="why the run ended (final or error phase)"),
                              "phase message", lambda s: item(s).message,
                              lambda d, v: pdict(d).__setitem__("message", v))
        self.blend = b.bind(gui.add_number("blend [s]", 0.5, min=0.0, step=1e-3,
                                           hint="changed targets blend from their previous value over this time"),
                            "phase blend", lambda s: item(s).blend,
                            lambda d, v: pdict(d).__setitem__("blend", float(v)))
        self.active_folder = gui.add_folder("active constraints")
        with self.active_folder:
            self.all_active = b.bind(gui.add_checkbox("every enabled constraint", True,
                                                      hint="the default; untick to choose them"),
                                     "phase constraints", lambda s: item(s).constraints is None,
                                     lambda d, v: self._set_all(d, bool(v)))
        self.active: dict[str, object] = {}
        self._active_names: tuple | None = None
        with gui.add_folder("overrides in this phase"):
            self.override = gui.add_dropdown("constraint", (NONE,), hint="the active constraint whose override "
                                             "the fields below edit; empty fields keep the constraint's own")
            self.override.on_update(lambda _: None if is_syncing() else refresh_all())
            self.override_fields = SchemaFields(gui, b, _override_model(), "override", self._override,
                                                self._override_dict, done=self._prune, skip=(),
                                                empty="the constraint's own")
        self.add.on_click(lambda _: self._add())

    # -- access

    def _override(self, spec: TaskSpec):
        ph = self.item(spec)
        if self.override.value not in self._active(spec, ph):
            raise LookupError(self.override.value)
        return ph.overrides.get(self.override.value)

    def _override_dict(self, d: dict) -> dict:
        return self.item_dict(d)["overrides"].setdefault(self.override.value, {})

    def _prune(self, d: dict) -> None:
        prune_override(self.item_dict(d), self.override.value)

    @staticmethod
    def _active(spec: TaskSpec, ph) -> list[str]:
        enabled = [c.name for c in spec.constraints if c.enabled]
        return enabled if ph.constraints is None else list(ph.constraints)

    def _set_all(self, d: dict, flag: bool) -> None:
        ph = self.item_dict(d)
        ph["constraints"] = None if flag else [c["name"] for c in d["constraints"] if c.get("enabled", True)]

    def _add(self) -> None:
        name = edits.unique_name([p.name for p in self.state.spec.phases], "phase")
        if self.binder.edit(f"add phase {name}", lambda d: d["phases"].append({"name": name})):
            self.choose(name)

    # -- refresh

    def _rebuild_active(self, names: tuple) -> None:
        """A checkbox per enabled constraint (rebuilt when they change)."""
        if names == self._active_names:
            return
        self._active_names = names
        old = list(self.active.values())
        self.binder.unbind(old)
        for h in old:
            h.remove()
        self.active = {}
        with self.active_folder:
            for c in names:
                self.active[c] = self.binder.bind(
                    self.gui.add_checkbox(c, True, hint=f"'{c}' is active in this phase"), f"phase constraint {c}",
                    lambda s, c=c: c in self._active(s, self.item(s)),
                    lambda d, v, c=c: set_active(d, self.item_dict(d), c, bool(v)))

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        self._rebuild_active(tuple(c.name for c in spec.constraints if c.enabled))
        try:
            ph = self.item(spec)
        except LookupError:
            ph = None
        explicit = ph is not None and ph.constraints is not None
        for h in self.active.values():
            enable(h, explicit)
        active = self._active(spec, ph) if ph is not None else []
        set_options(self.override, active or [NONE],
                    self.override.value if self.override.value in active else (active or [NONE])[0])
        relation = next((c.relation for c in spec.constraints if c.name == self.override.value), "=")
        self.override_fields.refresh(spec, visible=ph is not None and bool(active),
                                     hide=("target",) if relation == "range" else ("lower", "upper"))
        show(self.message, ph is not None and (ph.final or ph.error))
        for h in (self.rename, self.remove, self.description, self.initial, self.end, self.blend, self.all_active):
            enable(h, ph is not None)


# ---------------------------------------------------------------------- transitions


def _transition_label(j: int, t) -> str:
    return f"{j + 1}: {t.from_} → {t.to}" + (f" · {t.name}" if t.name else "")


class TransitionEditor:
    """The task's transitions: a selector (by position), Add, Remove, from, to,
    name, and the monitor."""

    def __init__(self, gui, state: AppState, binder: Binder, refresh_all: Callable[[], None],
                 current_phase: Callable[[], str]):
        self.state = state
        self.index = 0
        self.select = gui.add_dropdown("transition", (NONE,), hint="the transition the fields below edit")
        self.add = gui.add_button("Add transition", hint="from the phase selected above to the next one, "
                                  "after 1 s in it (change the monitor below)")
        self.remove = gui.add_button("Remove transition", color="red")
        b = binder
        self.from_ = b.bind(gui.add_dropdown("from", ("*",), hint="'*': from any phase that does not end the run"),
                            "transition from", lambda s: self.item(s).from_,
                            lambda d, v: self.item_dict(d).__setitem__("from", v))
        self.to = b.bind(gui.add_dropdown("to", (NONE,)), "transition to", lambda s: self.item(s).to,
                         lambda d, v: self.item_dict(d).__setitem__("to", v))
        self.name = b.bind(gui.add_text("name", "", hint="what the event log calls its monitor; empty: described"),
                           "transition name", lambda s: self.item(s).name,
                           lambda d, v: self.item_dict(d).__setitem__("name", v))
        self.monitor = MonitorEditor(gui, b, self.item, self.item_dict, refresh_all,
                                     label=lambda: f"transition {self.index + 1}")

        def on_select(_):
            if not is_syncing():
                self.index = _index(self.select.value)
                self.monitor.index = 0
                refresh_all()

        def do_add(_):
            phases = [p.name for p in state.spec.phases]
            src = current_phase() if current_phase() in phases else (phases[0] if phases else "")
            nxt = phases[(phases.index(src) + 1) % len(phases)] if src in phases else ""
            new = {"from": src, "to": nxt, "when": {"type": "time", "after": 1.0}}
            if b.edit(f"add transition {src} → {nxt}", lambda d: d["transitions"].append(new)):
                self.index = len(state.spec.transitions) - 1
                refresh_all()

        def do_remove(_):
            j = self.index
            if b.edit(f"remove transition {j + 1}", lambda d: d["transitions"].pop(j)):
                self.index = max(0, j - 1)
                refresh_all()

        self.select.on_update(on_select)
        self.add.on_click(do_add)
        self.remove.on_click(do_remove)

    def item(self, spec: TaskSpec):
        if not 0 <= self.index < len(spec.transitions):
            raise LookupError(self.index)
        return spec.transitions[self.index]

    def item_dict(self, d: dict) -> dict:
        return d["transitions"][self.index]

    def refresh(self, spec: TaskSpec) -> None:
        n = len(spec.transitions)
        self.index = min(self.index, max(0, n - 1))
        labels = [_transition_label(j, t) for j, t in enumerate(spec.transitions)] or [NONE]
        set_options(self.select, labels, labels[self.index] if n else NONE)
        phases = [p.name for p in spec.phases]
        t = spec.transitions[self.index] if n else None
        keep = [] if t is None else [x for x in (t.from_, t.to) if x not in phases and x != "*"]
        set_options(self.from_, ["*", *phases, *keep])
        set_options(self.to, (phases + keep) or [NONE])
        for h in (self.from_, self.to, self.name, self.remove):
            show(h, n > 0)
        self.monitor.refresh(spec)


# ---------------------------------------------------------------------- the tab


class PhasesPanel:
    def __init__(self, gui, state: AppState, binder: Binder, refresh_all: Callable[[], None], *, origin=None):
        self.state = state
        self.origin = origin
        self.status = gui.add_markdown("")
        self.timeline = gui.add_html("")
        self.events = gui.add_markdown("")
        self.jump_to = gui.add_dropdown("jump to", (NONE,), hint="the phase Jump switches the simulation into")
        self.jump = gui.add_button("Jump to phase", hint="switch the running simulation into this phase now "
                                   "(logged as 'user jump'; not a task edit)")
        self.jump.on_click(lambda _: self.do_jump())
        with gui.add_folder("phases"):
            self.phases = PhaseEditor(gui, state, binder, refresh_all)
        with gui.add_folder("transitions and monitors"):
            self.transitions = TransitionEditor(gui, state, binder, refresh_all,
                                                current_phase=lambda: self.phases.selected)
        self._shown = None

    def do_jump(self) -> None:
        name = self.jump_to.value
        if name == NONE:
            self.state.say("this task has no phases to jump to (add one under 'phases')", error=True,
                           origin=self.origin)
            return
        self.state.jump_to_phase(name, origin=self.origin)
        self.update()

    def refresh(self, spec: TaskSpec) -> None:
        names = [p.name for p in spec.phases]
        set_options(self.jump_to, names or [NONE], self.jump_to.value if self.jump_to.value in names
                    else (names[0] if names else NONE))
        enable(self.jump, bool(names))
        self.phases.refresh(spec)
        self.transitions.refresh(spec)
        self.update()

    def update(self) -> None:
        """The status, strip and event list, if what they show changed (the plots' rate)."""
        st = self.state
        with st.lock:
            sim = st.sim
            if sim.phases is None:
                key = ("none", st.revision)
                if key != self._shown:
                    self._shown = key
                    set_markdown(self.status, "*this task has no phases: add one under 'phases' below*")
                    self.timeline.content = ""
                    set_markdown(self.events, "")
                return
            events = list(sim.events)
            visits = phase_visits(events, sim.phases.phase, sim.t, sim.finished)
            blocks, span = timeline_blocks(visits, sim.t)
            status = phase_status(st)
            colors = phase_colors(st.spec)
        key = (blocks, span, status, tuple(sorted(colors.items())), len(events))
        if key == self._shown:
            return
        self._shown = key
        set_markdown(self.status, status)
        self.timeline.content = timeline_html(blocks, span, colors)
        set_markdown(self.events, events_markdown(events))
