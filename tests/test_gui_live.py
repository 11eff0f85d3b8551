"""The live table tells a row that measures nothing from one at error 0
(issue "Reliability 3"): a ``measured_by`` row before its sensor's first
reading says "no reading", and a row the running phase does not activate
says "inactive in <phase>", as the run's summary does."""

from __future__ import annotations

from taskspec.app.panels.constraints import live_rows

from conftest import ROOT


def test_a_measured_row_before_its_first_reading_says_no_reading(make_app):
    app = make_app(ROOT / "saved_tasks" / "contour_following_laser.json")
    st = app.state
    rec = st.step()  # tick 0: the laser (2 ticks of delay) has delivered nothing yet
    assert rec.unread is not None and rec.unread.any()
    rows = live_rows(st.task, rec)
    unread = [r for r in rows if r[3] == "no reading"]
    assert unread and all(r[0].startswith("standoff.") and r[1] == "–" for r in unread), rows
    for _ in range(200):
        rec = st.step()
    assert not rec.unread.any()
    assert not any(r[3] == "no reading" for r in live_rows(st.task, rec))  # readings came: numbers


def test_a_row_its_phase_does_not_activate_says_inactive(make_app):
    app = make_app(ROOT / "saved_tasks" / "templates" / "surface_polishing.json")  # approach: no 'press' yet
    st = app.state
    rec = st.step()
    phase = st.spec.phases[rec.phase]
    assert phase.constraints is not None
    rows = live_rows(st.task, rec)
    off = [c.name for c in st.spec.constraints if c.name not in phase.constraints]
    assert off, "the first phase activates every constraint: the test would see nothing"
    for name in off:
        mine = [r for r in rows if r[0].startswith(f"{name}.")]
        assert mine and all(r[3] == f"inactive in {phase.name}" for r in mine), mine
    on = [r for r in rows if r[0].split(".")[0] in phase.constraints]
    assert on and all(r[3] != f"inactive in {phase.name}" for r in on)


def test_a_force_constraints_damping_is_edited_in_its_panel(make_app):
    app = make_app()
    panel = app.ui.constraints
    panel.choose("contact_a")
    panel.damping.value = "25"
    c = next(c for c in app.state.spec.constraints if c.name == "contact_a")
    assert c.force.damping == 25.0
    panel.damping.value = "-1"  # refused with the schema's reason, the task unchanged
    c = next(c for c in app.state.spec.constraints if c.name == "contact_a")
    assert c.force.damping == 25.0 and "damping" in " ".join(app.ui.binder.errors().values())
