"""The Phases tab and New from template, without a browser (issue 11, GUI
part): a real viser server, its handles driven directly as a browser would
(values assigned, buttons pressed), on the shipped seam_following.json,
which is written in phases (approach -> establish -> follow -> done; error
phase lost_contact), and on the parametric templates.

What is checked: the current phase and the timeline strip follow the run
(block widths proportional to the time in each phase, the HTML rebuilt only
when it changed); jump to phase switches the live simulation (active
constraints, targets, the event, and it keeps stepping); phases, transitions
and monitors are edited through the task edit path (validated, refused with
the schema's reason by the field and reverted, undoable); the template form
is generated from the parameters and builds the task, refusing bad values
with Parameter.check's message and leaving the task alone."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import press
from taskspec.app import TaskspecApp
from taskspec.app.panels import phases as phases_module
from taskspec.app.panels.fields import SIDES, field_shape
from taskspec.app.panels.monitors import is_combinator, monitor_models
from taskspec.app.panels.phases import Visit, phase_visits
from taskspec.solver.api import instantiate as instantiate_file, load_template, template_parameters

ROOT = Path(__file__).resolve().parent.parent
SEAM = ROOT / "saved_tasks" / "seam_following.json"
TEMPLATES = ROOT / "saved_tasks" / "templates"
WIDTH = re.compile(r"flex:0 0 ([\d.]+)%")



@pytest.fixture
def make_app(make_app):
    """The shared factory (conftest), with the phased seam as the default task."""
    return lambda file=SEAM, **kw: make_app(file, **kw)



def run_until(app, done, limit: float = 20.0) -> None:
    """Step the simulation (no view updates: fast) until ``done()`` or ``limit`` s of sim time."""
    st = app.state
    while not done() and st.sim.t < limit:
        st.step()
    assert done(), f"not reached by t = {st.sim.t:.3f} s"


def errors(app) -> dict[str, str]:
    return app.ui.binder.errors()


def select(dropdown, prefix: str) -> None:
    """Choose the option that starts with ``prefix`` (transition and condition labels)."""
    dropdown.value = next(o for o in dropdown.options if o.startswith(prefix))


# ---------------------------------------------------------------------- status and timeline


def test_phase_visits_from_events():
    events = [{"tick": 10, "t": 1.0, "from": "a", "to": "b", "monitor": "m"},
              {"tick": 30, "t": 3.0, "from": "b", "to": "c", "monitor": "m"}]
    assert phase_visits(events, "c", 4.0, None) == [Visit("a", 0.0, 1.0), Visit("b", 1.0, 3.0),
                                                     Visit("c", 3.0, 4.0, current=True)]
    ended = events + [{"tick": 40, "t": 4.0, "from": "c", "to": "done", "monitor": "m"}]
    visits = phase_visits(ended, "c", 4.5, ("success", "ok"))
    assert visits[-1] == Visit("done", 4.0, 4.0, end="final") and visits[-2] == Visit("c", 3.0, 4.0)
    assert phase_visits([], "a", 2.0, None) == [Visit("a", 0.0, 2.0, current=True)]


def test_current_phase_and_timeline_follow_the_run(make_app, monkeypatch):
    app = make_app()
    ui, st = app.ui, app.state
    built = []
    real = phases_module.timeline_html
    monkeypatch.setattr(phases_module, "timeline_html", lambda *a: built.append(1) or real(*a))

    run_until(app, lambda: len(st.sim.events) >= 1)  # contact felt at both planes: approach -> establish
    t_switch = st.sim.events[0]["t"]
    assert st.sim.events[0]["from"] == "approach" and st.sim.events[0]["to"] == "establish"
    for _ in range(300):
        st.step()
    ui.phases.update()
    html = ui.phases.timeline.content
    widths = [float(w) for w in WIDTH.findall(html)]
    assert len(widths) == 2 and "approach" in html and "▶ establish" in html  # the current one is marked
    assert widths[0] == pytest.approx(100 * t_switch / st.sim.t, abs=0.5)
    assert widths[1] == pytest.approx(100 * (st.sim.t - t_switch) / st.sim.t, abs=0.5)
    assert "phase **establish**" in ui.phases.status.content
    assert "approach → establish" in ui.phases.events.content
    ui.phase_line.update()
    assert ui.phase_line.line.visible and "phase **establish**" in ui.phase_line.line.content

    n = len(built)
    ui.phases.update()
    ui.phases.update()
    assert len(built) == n  # nothing changed: the HTML is not rebuilt
    for _ in range(1500):
        st.step()
    ui.phases.update()
    assert len(built) == n + 1  # the current block grew
    widths = [float(w) for w in WIDTH.findall(ui.phases.timeline.content)]
    assert widths[1] == pytest.approx(100 * (st.sim.t - t_switch) / st.sim.t, abs=0.5) and widths[1] > 50

    press_reset = ui.sim.actions["Reset"]
    press_reset()
    assert WIDTH.findall(ui.phases.timeline.content) == ["100"] and "approach" in ui.phases.timeline.content


def test_a_task_without_phases_says_so_and_hides_the_phase_line(make_app):
    app = make_app(ROOT / "tests" / "data" / "seam_following_timed.json")
    app.ui.phases.update()
    app.ui.phase_line.update()
    assert "no phases" in app.ui.phases.status.content and app.ui.phases.timeline.content == ""
    assert not app.ui.phase_line.line.visible and app.ui.phases.jump.disabled


# ---------------------------------------------------------------------- jump to phase


def test_jump_to_phase_switches_the_live_simulation(make_app):
    app = make_app()
    ui, st = app.ui, app.state
    ed = ui.phases.phases
    # follow without the perpendicularity constraint: the jump must bring this set in
    ed.choose("follow")
    ed.all_active.value = False
    ed.active["perpendicular"].value = False
    follow = next(p for p in st.spec.phases if p.name == "follow")
    assert follow.constraints == ["contact_a", "contact_b", "along_seam_b"]

    st.set_playing(True)
    for _ in range(200):
        st.step()
    active = [c.name for c in st.sim.qp.task.constraints]
    assert "perpendicular" in active and st.sim.phases.phase == "approach"
    assert next(c for c in st.sim.qp.task.constraints if c.name == "contact_a").max_rate == 0.01

    ui.phases.jump_to.value = "follow"
    press(ui.phases.jump)
    t_jump = st.sim.t
    assert st.sim.events[-1] == {"tick": 200, "t": pytest.approx(t_jump), "from": "approach", "to": "follow",
                                 "monitor": "user jump"}
    assert st.playing  # a jump is not a pause
    assert [c.name for c in st.sim.qp.task.constraints] == ["contact_a", "contact_b", "along_seam_b"]
    assert next(c for c in st.sim.qp.task.constraints if c.name == "contact_a").max_rate == math.inf
    assert "jumped from phase 'approach' to 'follow'" in ui.sim.message.content
    assert "▶ follow" in ui.phases.timeline.content  # shown at once, also when paused

    rows = st.task.constraint("along_seam_b").rows
    for _ in range(800):  # past the 0.5 s blend: the phase's own sine, on phase time
        rec = st.step()
    assert rec is not None and rec.n == 999 and rec.phase == 2
    tau = rec.t - t_jump
    assert rec.z_d[rows][0] == pytest.approx(0.007 + 0.02 * math.sin(2 * math.pi * tau / 10.0), abs=1e-9)
    assert np.all(np.isfinite(st.sim.q))


def test_jump_into_an_error_phase_ends_the_run_and_back_out_resumes(make_app):
    app = make_app()
    st, ui = app.state, app.ui
    for _ in range(50):
        st.step()
    st.set_playing(True)
    ui.phases.jump_to.value = "lost_contact"
    press(ui.phases.jump)
    assert st.sim.finished == ("failure", "contact lost while following the seam")
    assert not st.playing and "failure" in ui.sim.message.content
    ui.phases.update()
    assert "✗" in ui.phases.timeline.content and "run ended" in ui.phases.status.content
    ui.phases.jump_to.value = "establish"
    press(ui.phases.jump)
    assert st.sim.finished is None and st.sim.phases.phase == "establish"
    assert not st.jump_to_phase("nowhere") and "no phase 'nowhere'" in st.message.text


def test_reaching_a_final_phase_pauses_where_the_runner_stops(make_app):
    app = make_app()
    st, ui = app.state, app.ui
    tr = ui.phases.transitions
    select(tr.select, "4: follow → done")
    tr.monitor.fields["time"].handles["after"].value = 0.05
    assert st.spec.transitions[3].when.after == 0.05
    st.jump_to_phase("follow")
    st.set_playing(True)
    run_until(app, lambda: st.sim.finished is not None, limit=1.0)
    assert st.sim.finished[0] == "success" and not st.playing
    assert "run ended in phase 'done'" in ui.sim.message.content
    ui.phases.update()
    assert "done ✓" in ui.phases.timeline.content


def test_an_edit_while_running_keeps_the_phase_and_its_history(make_app):
    app = make_app()
    st, ui = app.state, app.ui
    run_until(app, lambda: len(st.sim.events) >= 1)
    events = list(st.sim.events)
    t = st.sim.t
    ui.phases.phases.choose("establish")
    ui.phases.phases.description.value = "settle 10 N"
    assert st.spec.phases[1].description == "settle 10 N"
    assert st.sim.phases.phase == "establish" and st.sim.events == events and st.sim.t == t
    ui.phases.phases.new_name.value = "settle"  # renamed: still the phase it is in
    press(ui.phases.phases.rename)
    assert st.sim.phases.phase == "settle" and st.sim.events == events


# ---------------------------------------------------------------------- phase editor


def test_add_rename_remove_phases_keep_transitions_consistent(make_app):
    app = make_app()
    st, ed = app.state, app.ui.phases.phases
    press(ed.add)
    assert [p.name for p in st.spec.phases][-1] == "phase" and ed.selected == "phase"
    assert "phase" in app.ui.phases.jump_to.options

    ed.choose("establish")
    ed.new_name.value = "settle"
    press(ed.rename)
    assert [(t.from_, t.to) for t in st.spec.transitions][:2] == [("approach", "settle"), ("settle", "follow")]

    ed.choose("lost_contact")
    press(ed.remove)
    assert "lost_contact" not in [p.name for p in st.spec.phases]
    assert [(t.from_, t.to) for t in st.spec.transitions] == [("approach", "settle"), ("settle", "follow"),
                                                              ("follow", "done"), ("approach", "no_contact")]
    st.undo()
    assert len(st.spec.transitions) == 5 and st.spec.phases[4].name == "lost_contact"


def test_removing_every_phase_leaves_a_plain_task_and_adding_one_phases_it_again(make_app):
    app = make_app()
    st, ui = app.state, app.ui
    ed = ui.phases.phases
    for name in ("approach", "establish", "follow"):
        ed.choose(name)
        press(ed.remove)
    # without follow, the final phase 'done' would be where the run starts: refused, task unchanged
    assert "the initial phase cannot be final" in st.message.text and st.spec.phases[0].name == "follow"
    for name in ("lost_contact", "no_contact", "done", "follow"):
        ed.choose(name)
        press(ed.remove)
    assert st.spec.phases == [] and st.spec.transitions == [] and st.sim.phases is None
    assert "no phases" in ui.phases.status.content and ui.phases.jump.disabled
    press(ed.add)
    assert [p.name for p in st.spec.phases] == ["phase"] and st.sim.phases.phase == "phase"
    assert not ui.phases.jump.disabled and tuple(ui.phases.jump_to.options) == ("phase",)
    press(ui.phases.transitions.add)  # from and to the one phase: allowed, never fires (the machine skips it)
    assert len(st.spec.transitions) == 1

def test_initial_end_and_blend_fields(make_app):
    app = make_app()
    st, ed = app.state, app.ui.phases.phases
    ed.choose("establish")
    ed.initial.value = True
    assert [p.initial for p in st.spec.phases] == [False, True] + [False] * (len(st.spec.phases) - 2)
    assert st.sim.phases.phase == "approach"  # the running phase stays; Reset starts in the new initial one
    st.reset()
    assert st.sim.phases.phase == "establish"

    ed.choose("follow")
    assert not ed.message.visible
    ed.end.value = "error (failure)"
    assert st.spec.phases[2].error and not st.spec.phases[2].final and ed.message.visible
    ed.message.value = "gave up"
    assert st.spec.phases[2].message == "gave up"

    ed.choose("done")
    ed.initial.value = True  # a final phase cannot be where the run starts
    assert "the initial phase cannot be final" in errors(app)["phase initial"]
    assert ed.initial.value is False and st.spec.phases[1].initial  # reverted at once, task unchanged

    ed.blend.value = -1.0
    assert "blend" in errors(app)["phase blend"] and "greater than or equal to 0" in errors(app)["phase blend"]
    assert st.spec.phases[3].blend == 0.5
    app.ui.binder.tick(time.monotonic() + 5)
    assert ed.blend.value == 0.5


def test_active_constraints_and_overrides(make_app):
    app = make_app()
    st, ed = app.state, app.ui.phases.phases
    ed.choose("follow")
    assert ed.all_active.value and all(h.value and h.disabled for h in ed.active.values())
    assert ed.override.value == "contact_a" and ed.override_fields.handles["gain"].value == ""

    ed.override_fields.handles["gain"].value = "5"
    assert st.spec.phases[2].overrides["contact_a"].gain == 5.0
    ed.override_fields.handles["gain"].value = ""
    assert "contact_a" not in st.spec.phases[2].overrides  # an override that changes nothing is dropped

    ed.override.value = "along_seam_b"
    target = ed.override_fields.handles["target"]
    assert target.visible and not ed.override_fields.handles["lower"].visible
    assert '"type": "sine"' in target.value and '"period": 10.0' in target.value
    target.value = "0.01, 0.02"  # along_seam_b has one coordinate
    assert "has 2 entries for 1 coordinates" in errors(app)["override target"]
    assert st.spec.phases[2].overrides["along_seam_b"].target.type == "sine"
    target.value = '{"type": "ramp", "start": 0.007, "end": 0.03, "t0": 0, "duration": 5}'
    assert st.spec.phases[2].overrides["along_seam_b"].target.type == "ramp"
    target.value = "0.012"
    assert st.spec.phases[2].overrides["along_seam_b"].target.value == 0.012 and target.value == "0.012"
    ed.override_fields.handles["jump"].value = True
    assert st.spec.phases[2].overrides["along_seam_b"].jump

    ed.all_active.value = False
    assert st.spec.phases[2].constraints == ["contact_a", "contact_b", "perpendicular", "along_seam_b"]
    ed.active["along_seam_b"].value = False  # its override goes with it (undo brings both back)
    assert st.spec.phases[2].constraints == ["contact_a", "contact_b", "perpendicular"]
    assert "along_seam_b" not in st.spec.phases[2].overrides
    assert tuple(ed.override.options) == ("contact_a", "contact_b", "perpendicular")
    st.undo()
    assert st.spec.phases[2].overrides["along_seam_b"].jump


# ---------------------------------------------------------------------- transitions and monitors


def test_every_monitor_kind_of_the_schema_has_its_widgets(make_app):
    app = make_app()
    mon = app.ui.phases.transitions.monitor
    models = monitor_models()
    assert set(models) >= {"time", "error_below", "threshold", "all", "any"}
    for kind, model in models.items():
        if is_combinator(model):
            assert kind in mon.combine.options
            continue
        assert kind in mon.kind.options
        handles = mon.fields[kind].handles
        for name, info in model.model_fields.items():
            if name == "type" or field_shape(info.annotation) == "other":
                continue
            assert (name in handles) or (name in SIDES and {"side", "value"} <= set(handles)), (kind, name)


def test_edit_a_threshold_condition_of_an_all_monitor(make_app):
    app = make_app()
    st, tr = app.state, app.ui.phases.transitions
    mon = tr.monitor
    select(tr.select, "1: approach → establish")
    assert mon.combine.value == "all" and mon.condition.visible and len(mon.condition.options) == 2
    select(mon.condition, "2:")
    th = mon.fields["threshold"].handles
    assert th["signal"].value == "contact_b/F" and th["side"].value == "above" and th["value"].value == 0.5
    assert "contact_a/F" in th["signal"].options and "perpendicular/error" in th["signal"].options
    assert "perpendicular/F" not in th["signal"].options  # a geometric constraint has no force
    th["value"].value = 2.0
    assert st.spec.transitions[0].when.of[1].above == 2.0
    th["side"].value = "below"  # one edit: the value moves to the other side
    assert st.spec.transitions[0].when.of[1].below == 2.0 and st.spec.transitions[0].when.of[1].above is None
    th["dwell"].value = 0.3
    th["index"].value = "3"  # contact_b has one row
    assert "has 1 rows" in errors(app)["monitor threshold index"]
    assert st.spec.transitions[0].when.of[1].index is None and st.spec.transitions[0].when.of[1].dwell == 0.3
    th["signal"].value = "contact_a/error"
    assert st.spec.transitions[0].when.of[1].signal == "contact_a/error"
    assert st.spec.transitions[0].when.of[0].signal == "contact_a/F"  # the other condition untouched


def test_change_kind_combine_add_and_remove_conditions(make_app):
    app = make_app()
    st, tr = app.state, app.ui.phases.transitions
    mon = tr.monitor
    select(tr.select, "4: follow → done")
    assert mon.combine.value == "single condition" and not mon.condition.visible
    assert mon.fields["time"].handles["after"].value == 30.0 and mon.fields["time"].handles["after"].visible
    assert not mon.fields["threshold"].handles["signal"].visible

    mon.combine.value = "any"
    assert st.spec.transitions[3].when.type == "any" and st.spec.transitions[3].when.of[0].after == 30.0
    press(mon.add_condition)  # a copy of the selected one, then made an error monitor
    assert len(st.spec.transitions[3].when.of) == 2 and mon.condition.value.startswith("2:")
    mon.kind.value = "error_below"
    c = st.spec.transitions[3].when.of[1]
    assert c.type == "error_below" and c.constraint == "contact_a" and c.tolerance == 0.001
    eb = mon.fields["error_below"].handles
    eb["constraint"].value = "contact_b"
    eb["tolerance"].value = "0.1"
    eb["dwell"].value = 1.5
    c = st.spec.transitions[3].when.of[1]
    assert (c.constraint, c.tolerance, c.dwell) == ("contact_b", 0.1, 1.5)
    eb["tolerance"].value = "0.1, 0.2"
    assert "tolerance: has 2 entries for 1 coordinates" in errors(app)["monitor error_below tolerance"]

    select(mon.condition, "1:")
    mon.fields["time"].handles["after"].value = -1.0
    assert "greater than or equal to 0" in errors(app)["monitor time after"]
    assert st.spec.transitions[3].when.of[0].after == 30.0
    press(mon.remove_condition)
    assert [x.type for x in st.spec.transitions[3].when.of] == ["error_below"]
    press(mon.remove_condition)  # an 'any' of nothing: the schema refuses it
    assert len(st.spec.transitions[3].when.of) == 1 and "at least 1" in st.message.text
    mon.combine.value = "single condition"
    assert st.spec.transitions[3].when.type == "error_below"


def test_a_monitor_on_an_estimator_sigma_authored_in_the_panels_ends_the_run(make_app):
    """Phase a task that has none (the laser contour: a distance sensor and an estimated barrel)
    from the panels only: a scanning phase, a final one, and a threshold on the estimate's sigma."""
    app = make_app(ROOT / "saved_tasks" / "contour_following_laser.json")
    st, ui = app.state, app.ui
    ed, tr = ui.phases.phases, ui.phases.transitions
    press(ed.add)
    ed.new_name.value = "scan"
    press(ed.rename)
    press(ed.add)
    ed.end.value = "final (success)"
    ed.message.value = "barrel located"
    ed.choose("scan")
    press(tr.add)
    assert (st.spec.transitions[0].from_, st.spec.transitions[0].to) == ("scan", "phase")
    mon = tr.monitor
    mon.kind.value = "threshold"
    th = mon.fields["threshold"].handles
    assert "S/laser/y" in th["signal"].options and "U/barrel_geometry/sigma" in th["signal"].options
    th["signal"].value = "U/barrel_geometry/sigma"
    th["side"].value = "below"
    th["value"].value = 1.0  # metres: below at once, for dwell seconds
    th["dwell"].value = 0.05
    w = st.spec.transitions[0].when
    assert (w.signal, w.below, w.above, w.dwell) == ("U/barrel_geometry/sigma", 1.0, None, 0.05)
    st.set_playing(True)
    run_until(app, lambda: st.sim.finished is not None, limit=1.0)
    assert st.sim.finished == ("success", "barrel located") and not st.playing
    assert st.sim.events[-1]["to"] == "phase" and 0.05 <= st.sim.events[-1]["t"] < 0.1

def test_nested_monitors_through_the_json_field(make_app):
    app = make_app()
    st, tr = app.state, app.ui.phases.transitions
    mon = tr.monitor
    select(tr.select, "4: follow → done")
    mon.json.value = ('{"type": "any", "of": [{"type": "all", "of": [{"type": "time", "after": 1}, '
                      '{"type": "threshold", "signal": "contact_a/F", "below": 2}]}, {"type": "time", "after": 40}]}')
    w = st.spec.transitions[3].when
    assert w.type == "any" and w.of[0].type == "all" and w.of[0].of[1].below == 2.0
    assert mon.condition.options[0].startswith("1: (after 1 s) all (contact_a/F < 2)")
    assert mon.kind.value == "all" and not any(h.visible for f in mon.fields.values() for h in f.handles.values())
    mon.json.value = '{"type": "sometimes"}'
    assert "sometimes" in errors(app)["monitor JSON"] and st.spec.transitions[3].when.type == "any"
    mon.json.value = '{"type": "time"'
    assert "not valid JSON" in errors(app)["monitor JSON"]


def test_add_edit_remove_transitions(make_app):
    app = make_app()
    st, ui = app.state, app.ui
    tr = ui.phases.transitions
    ui.phases.phases.choose("establish")
    press(tr.add)
    new = st.spec.transitions[-1]
    assert (new.from_, new.to, new.when.type, new.when.after) == ("establish", "follow", "time", 1.0)
    assert tr.select.value.startswith("6: establish → follow")
    tr.to.value = "lost_contact"
    tr.from_.value = "*"
    tr.name.value = "watchdog"
    t = st.spec.transitions[-1]
    assert (t.from_, t.to, t.name) == ("*", "lost_contact", "watchdog")
    assert tr.select.value == "6: * → lost_contact · watchdog"
    tr.from_.value = "done"  # a final phase never leaves: accepted by the schema, and ignored by the machine
    press(tr.remove)
    assert len(st.spec.transitions) == 5 and tr.select.value.startswith("5:")
    st.undo()
    assert len(st.spec.transitions) == 6


# ---------------------------------------------------------------------- new from template


def test_template_form_is_generated_from_the_parameters(make_app):
    app = make_app()
    form = app.ui.template_form
    assert tuple(form.template.options) == tuple(sorted(p.name for p in TEMPLATES.glob("*.json")))
    form.template.value = "laser_cutting.json"
    params = template_parameters(load_template(TEMPLATES / "laser_cutting.json"))
    assert list(form.fields) == [p.name for p in params]
    for p in params:
        h = form.fields[p.name]
        assert p.description.rstrip(".") in h.hint and p.limits() in h.hint
        if p.type == "choice":
            assert tuple(h.options) == p.options and h.value == p.default
        else:
            assert h.label == (f"{p.name} [{p.unit}]" if p.unit else p.name)
            assert (h.min, h.max, h.value) == (p.min, p.max, p.default)
    assert form.description.content.strip() and "no description" not in form.description.content
    form.template.value = "spray_painting.json"
    assert form.fields["passes"].step == 1 and "shape" not in form.fields  # the old form is gone


def test_build_from_template_installs_a_new_unsaved_task(make_app):
    app = make_app()
    st, form = app.state, app.ui.template_form
    form.template.value = "seam_following.json"
    form.fields["force"].value = 15.0
    form.fields["follow_time"].value = 5.0
    assert "15 N" in form.description.content  # the description says the numbers of the instance
    press(form.build)
    assert st.spec == instantiate_file(TEMPLATES / "seam_following.json", {"force": 15.0, "follow_time": 5.0})
    assert st.filename is None and "new task from template seam_following.json" in app.ui.sim.message.content
    assert st.sim.phases is not None and st.sim.t == 0.0


def test_a_bad_parameter_is_refused_and_the_task_is_untouched(make_app):
    app = make_app()
    st, form = app.state, app.ui.template_form
    form.template.value = "seam_following.json"
    before, loads = st.spec, st.loads
    form.fields["force"].value = 50.0
    note = form.errors["force"]
    assert note.visible and "parameters.force: must be &lt;= 30 N (got 50 N)" in note.content
    press(form.build)  # before the revert: Build checks the fields again
    assert st.spec is before and st.loads == loads and "not built" in app.ui.sim.message.content
    form.tick(time.monotonic() + 5)
    assert form.fields["force"].value == 10.0
    form.template.value = "spray_painting.json"
    form.fields["passes"].value = 3.5
    assert "must be an integer" in form.errors["passes"].content
    press(form.build)
    assert st.spec is before


def test_build_asks_before_discarding_unsaved_changes(make_app):
    app = make_app()
    st, ui = app.state, app.ui
    ui.task.name.value = "my seam"
    assert st.dirty
    form = ui.template_form
    form.template.value = "hand_grasp.json"
    press(form.build)
    assert st.spec.name == "my seam" and "Discard" in ui.modal_buttons
    press(ui.modal_buttons["Cancel"])
    assert st.spec.name == "my seam"
    press(form.build)
    press(ui.modal_buttons["Discard"])
    assert st.spec == load_task_template("hand_grasp.json") and not st.dirty


def load_task_template(name: str):
    return instantiate_file(TEMPLATES / name)



def test_the_event_table_keeps_a_monitor_with_absolute_values_in_its_cell():
    """'|contact_a error| < 0.2': the bars are escaped, so the row keeps 3 cells."""
    from taskspec.app.panels.phases import events_markdown
    md = events_markdown([{"t": 1.5, "from": "a", "to": "b", "monitor": "(|c error| < 0.2 for 2 s) all (x)"}])
    row = md.splitlines()[2]
    cells = [c for c in re.split(r"(?<!\\)\|", row)][1:-1]
    assert len(cells) == 3 and cells[2].strip() == r"(\|c error\| < 0.2 for 2 s) all (x)"
