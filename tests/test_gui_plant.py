"""The GUI's plant chooser and what it draws of the plant (issue 17), without a browser: the
settings panel's plant dropdown edits the task's ``plant`` (saved, undone like any edit), the
simulation is rebuilt on the chosen plant, and the scene draws the plant's real state, its
contact points and contact forces. A plant that cannot run the task is refused with the reason
and the old simulation runs on. Every wait is on state (ticks), never on the clock."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from taskspec.app.scene_contacts import CONTACT_SCALE
from taskspec.solver import load_task
from taskspec.solver.inspect import frame_placements, kinds

ROOT = Path(__file__).resolve().parent.parent
LIBRARY = ROOT / "saved_tasks"
MAX_TICKS = 6000
"""ticks a test steps at most while it waits for a contact"""


def choose_plant(app, name: str) -> None:
    """What picking ``name`` in the dropdown does (viser sets the handle's value, which runs on_update)."""
    app.ui.settings.plant.value = name


def step_until_contact(app, min_force: float = 0.1) -> list:
    """Tick until the plant reports a contact pushing with at least ``min_force`` N (its contacts)."""
    st = app.state
    for _ in range(MAX_TICKS):
        assert st.step() is not None, st.message.text if st.message else "a tick failed"
        contacts = st.sim.plant.contact_points()
        if any(np.linalg.norm(c.force) >= min_force for c in contacts):
            return contacts
    pytest.fail(f"no contact of {min_force} N within {MAX_TICKS} ticks (t = {st.sim.t:.3f} s)")


def test_the_chooser_lists_the_registered_plants_default_first(make_app):
    app = make_app(LIBRARY / "seam_following.json")
    options = tuple(app.ui.settings.plant.options)
    assert set(options) == set(kinds("plant")) and options[0] == "kinematic" and "mujoco" in options
    assert app.ui.settings.plant.value == "kinematic" and app.state.sim.plant.name == "kinematic"


def test_mujoco_rebuilds_the_simulation_and_the_scene_draws_its_contacts_and_real_state(make_app):
    app = make_app(LIBRARY / "seam_following.json")
    st, marks = app.state, app.scene.contacts
    for _ in range(20):
        app.step_once()
    old_sim = st.sim
    assert old_sim.plant.name == "kinematic" and st.spec.plant is None and not st.dirty
    assert not any(h.visible for h in marks.nodes())  # the kinematic plant reports no contacts

    choose_plant(app, "mujoco")
    assert st.sim is not old_sim and st.sim.plant.name == "mujoco"
    assert st.spec.plant is not None and st.spec.plant.type == "mujoco" and st.dirty
    assert st.sim.t == 0.0 and st.last is None  # a new plant starts the run again
    assert "plant: mujoco" in st.message.text and not st.message.error

    contacts = step_until_contact(app)
    app.step_once()  # one displayed frame (the scene pushes every pose exactly)
    contacts = st.sim.plant.contact_points()
    assert contacts and marks.shown == len(contacts)
    shown = [h for h in marks.points if h.visible]
    assert len(shown) == len(contacts)
    for h, c in zip(shown, contacts):
        assert np.allclose(h.position, c.position, atol=1e-6)
    assert marks.arrows is not None and marks.arrows.visible
    segments = np.asarray(marks.arrows.points)
    assert segments.shape == (len(contacts), 2, 3)
    for (a, b), c in zip(segments, contacts):
        assert np.allclose(a, c.position, atol=1e-6)
        assert np.allclose(b - a, np.asarray(c.force) * CONTACT_SCALE, atol=1e-5)

    # the robot drawn is where MuJoCo has it: the plant's own state
    q_real = st.sim.plant.state()[0]
    assert np.array_equal(st.sim.q, q_real)
    placed = frame_placements(st.task, q_real, [piece.frame for piece, _ in app.scene.robot_nodes])
    for piece, h in app.scene.robot_nodes:
        M = placed[piece.frame] * piece.offset
        assert np.allclose(h.position, M.translation, atol=1e-6)


def test_the_plant_is_saved_reopened_and_undone_like_any_edit(make_app):
    app = make_app(LIBRARY / "seam_following.json")
    st, marks = app.state, app.scene.contacts
    choose_plant(app, "mujoco")
    path = st.save("seam_on_mujoco.json")
    assert path is not None and load_task(path).plant.type == "mujoco"
    assert st.open(path.name)
    assert st.sim.plant.name == "mujoco" and app.ui.settings.plant.value == "mujoco" and not st.dirty

    step_until_contact(app)
    app.step_once()
    assert marks.shown > 0 and marks.arrows.visible

    choose_plant(app, "kinematic")
    assert st.sim.plant.name == "kinematic" and st.spec.plant is None and st.dirty
    app.step_once()
    assert marks.shown == 0 and not any(h.visible for h in marks.nodes())  # no contacts: nothing drawn

    assert st.undo()
    assert st.sim.plant.name == "mujoco" and st.spec.plant.type == "mujoco" and not st.dirty
    assert app.ui.settings.plant.value == "mujoco"
    assert st.redo()
    assert st.sim.plant.name == "kinematic" and app.ui.settings.plant.value == "kinematic"


def test_a_plant_that_cannot_run_the_task_is_refused_and_the_run_goes_on(make_app):
    """planar_unfold's robot has no collision geometry: MuJoCo cannot realise it."""
    app = make_app(LIBRARY / "planar_unfold.json")
    st = app.state
    for _ in range(10):
        app.step_once()
    sim, spec, revision, undo, t = st.sim, st.spec, st.revision, len(st.undo_stack), st.sim.t

    choose_plant(app, "mujoco")
    assert st.sim is sim and sim.plant.name == "kinematic" and st.sim.t == t
    assert st.spec == spec and st.spec.plant is None and not st.dirty
    assert st.revision == revision and len(st.undo_stack) == undo
    assert app.ui.settings.plant.value == "kinematic"  # the chooser is reverted
    msg = st.message_for(app.ui)
    robot = spec.robots[0].name
    assert msg is not None and msg.error and "mujoco" in msg.text and "collision" in msg.text
    assert f"'{robot}'" in msg.text and "kinematic" in msg.text
    app.ui.sim.show_message()
    assert "collision" in app.ui.sim.message.content  # the simulation tab's message line says it
    assert any("collision" in note for note in app.ui.binder.errors().values())  # and the note below the field

    app.step_once()  # the old simulation runs on
    assert st.sim is sim and st.sim.t > t and st.last is not None
