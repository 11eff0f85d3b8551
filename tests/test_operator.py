"""The operator's view (issue "The GUI as a CAD-based task environment"):
a template's parameter form, Start / Stop, the phase in words, the outcome
banner and the key figures; nothing of the formalism (no constraint,
Jacobian or chart) and no edit but the template's parameters."""

from __future__ import annotations

import time

import pytest

from taskspec.app.operator import OperatorSession

EXPERT_WORDS = ("jacobian", "J_Z", "chart", "priority", "constraint", "feature")


@pytest.fixture
def operator_app(make_app):
    """The shared factory (conftest), every tab the operator's; the simulation loop runs unless start=False."""
    return lambda file, start=True: make_app(file, start=start, operator=True)


def _labels(gui) -> list[str]:
    """Every label, markdown and button text the session's GUI holds (viser's handles, read by the test)."""
    out = []
    for h in list(gui._gui_input_handle_from_uuid.values()):
        out.append(str(getattr(h, "label", "") or ""))
    return out


def test_a_template_gets_its_parameter_form_and_no_expert_panel(operator_app):
    app = operator_app("peg_in_hole", start=False)
    ui = app.ui
    assert isinstance(ui, OperatorSession) and app.operator_template == "peg_in_hole.json"
    assert ui.form is not None and ui.form.fields, "the template's parameters"
    assert not ui.form.template.visible and not ui.form.description.visible  # no other template, no author text
    labels = _labels(app.server.gui)
    assert "Start" in labels and "Stop" in labels and "Apply" in labels
    for word in EXPERT_WORDS:
        assert not any(word.lower() in lab.lower() for lab in labels), (word, labels)
    for what in ("gizmos", "frames", "labels", "lines"):
        assert ui.tab_scene.visible[what] is False
    ui.pick("object", "plate")  # a click in the scene selects nothing and edits nothing
    assert ui.tab_scene.selection is None


def test_apply_builds_the_task_with_the_parameters(operator_app):
    app = operator_app("peg_in_hole", start=False)
    form = app.ui.form
    name = next(p.name for p in form.params if p.type not in ("choice", "boolean"))
    p = next(p for p in form.params if p.name == name)
    new = p.max if p.max is not None and p.max != p.default else p.default
    form.fields[name].value = float(new)
    form._changed(p, form.fields[name])
    assert form.do_build()
    assert app.state.spec is not None and "peg" in app.state.spec.name.lower()


def test_start_runs_the_template_to_its_success_banner_in_words(operator_app):
    app = operator_app("peg_in_hole")
    ui = app.ui
    app.state.set_speed(50.0)
    ui.start()
    deadline = time.monotonic() + 300.0
    seen_phases = set()
    while app.state.sim.finished is None and time.monotonic() < deadline:
        ui.update()
        if "Now: **" in ui.phase.content:
            seen_phases.add(ui.phase.content.split("**")[1])
        time.sleep(0.05)
    ui.update()
    assert app.state.sim.finished is not None, "the peg never finished"
    assert app.state.sim.finished[0] == "success", app.state.sim.finished
    assert ui.banner.visible and "Done" in ui.banner.content
    assert len(seen_phases) >= 2, seen_phases  # the phases were told in words as they came
    assert " N" in ui.figures.content  # the contact force, as a large number
    assert ui.start_button.disabled is False and ui.stop_button.disabled is True  # paused at the end


def test_a_plain_task_runs_without_a_form(operator_app):
    from conftest import ROOT

    app = operator_app(ROOT / "saved_tasks" / "seam_following.json", start=False)
    assert app.ui.form is None and app.operator_template is None
    assert "seam_following" in app.ui.title.content


def test_the_editor_and_the_operator_view_toggle_in_one_tab(make_app):
    """The toggle in the page (issue 20): the editor's 'Operator view' turns the tab into the operator's view
    of the same task (no editing widget: no constraint, chart or Jacobian), its 'Expert view' back into the
    editor; the task and the simulation are the same throughout. A page served as the operator's alone
    (taskspec gui --operator) has no way to the editor."""
    from taskspec.app.operator import OperatorSession
    from taskspec.app.session import Session

    from conftest import press

    from pathlib import Path

    peg = Path(__file__).resolve().parent.parent / "saved_tasks" / "templates" / "peg_in_hole.json"
    app = make_app(peg)
    spec = app.state.spec
    editor = app.ui
    assert isinstance(editor, Session)
    press(editor.task.operator_view)
    op = app.ui
    assert isinstance(op, OperatorSession) and op is not editor and editor.closed
    assert op.form is not None and op.expert is not None  # a library template: its form
    labels = _labels(app.server.gui)
    assert "Start" in labels and "Stop" in labels and "Expert view" in labels
    for word in EXPERT_WORDS:
        assert not any(word.lower() in lab.lower() for lab in labels), (word, labels)
    press(op.start_button)
    assert app.state.playing
    press(op.stop_button)
    press(op.expert)
    back = app.ui
    assert isinstance(back, Session) and back is not editor and op.closed
    assert app.state.spec == spec and {"kind", "chart"} <= set(_labels(app.server.gui))

    solo = make_app(peg, operator=True)
    assert solo.ui.expert is None and "Expert view" not in _labels(solo.server.gui)

