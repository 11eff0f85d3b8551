"""The GUI of sensing and estimation (issue 8), without a browser: the
Sensing tab's panels (sensors, uncertainties, estimators, the simulated
truth) and ``measured_by`` edit the task through AppState.edit and refuse
bad values with the schema's message; the scene draws the real objects as
ghosts at their true pose, the 3-sigma ellipsoids of the estimates and the
distance sensors' rays; the status of an estimator that is not ok is said;
the plots show estimate, truth and a +-3 sigma band. And objects on objects
and on a robot's centre of mass are drawn where the core puts them.

Each check compares with what the core computes (object_poses, the
filter's covariance, the sensor's noise-free range, feature_poses) or
with a figure worked out here from the task file."""

from __future__ import annotations

import html
import math
import time
from pathlib import Path

from typing import Literal

import numpy as np
import pinocchio as pin
import pytest
from pydantic import Field

from conftest import press
from taskspec.app import TaskspecApp
from taskspec.app.panels.constraints import MEASURED_BY_MODEL
from taskspec.app.panels.estimate_plots import BAND_FILL
from taskspec.app.scene import object_chain, object_path
from taskspec.app.scene_sensing import ESTIMATED_OPACITY, HIT_COLOR, MIN_RADIUS, MISS_COLOR, STEP
from taskspec.solver import api, register_estimator, register_process_model, register_sensor
from taskspec.solver.inspect import feature_poses, kinds, object_poses, pose_to_se3, sensor_rays
from taskspec.solver import model as S
from taskspec.solver import model as SS
from taskspec.solver.spec.registry import ESTIMATORS, PROCESS_MODELS, SENSORS  # to unregister the tests' kinds

ROOT = Path(__file__).resolve().parent.parent
LIBRARY = ROOT / "saved_tasks"






def message(app) -> str:
    return app.ui.sim.message.content


def refused(app, what: str, text: str) -> None:
    """The field ``what`` shows a refusal note with ``text`` (the schema's message)."""
    note = html.unescape(app.ui.binder.errors().get(what, ""))
    assert text in note, (what, note, message(app))


def own(sp, kind: str, field: str):
    """The widget of a field of a sensor kind's own (generated from the kind's model)."""
    return sp.kind_fields[kind].handles[field]


def settle(app) -> None:
    """Typed fields revert REVERT_DELAY after a refused keystroke: let that time pass."""
    app.ui.binder.tick(time.monotonic() + 10.0)


def run(app, ticks: int) -> None:
    """``ticks`` control ticks, then one view update (the scene, the panels, the plots; the status
    parts as the view loop's tick does)."""
    for _ in range(ticks - 1):
        app.state.step()
    app.step_once()
    app.ui.sensing.update()


def world_pose(app, node: str) -> pin.SE3:
    """Compose the scene-node chain of ``node`` as viser does: every ancestor's local pose."""
    handles = app.server.scene._handle_from_node_name
    parts = node.split("/")
    M = pin.SE3.Identity()
    for i in range(2, len(parts) + 1):
        h = handles.get("/".join(parts[:i]))
        if h is None:
            continue
        w, x, y, z = (float(v) for v in h.wxyz)
        M = M * pin.SE3(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix(), np.asarray(h.position, float))
    return M


def node_of(handle) -> str:
    return handle.name


# ---------------------------------------------------------------------- panels


def test_sensor_panel_edits_every_kind_and_refuses_bad_values(make_app):
    app = make_app(LIBRARY / "contour_following_laser.json")
    st, sp = app.state, app.ui.sensing.sensors
    sp.choose("laser")
    assert sp.kind_.value == "distance" and own(sp, "distance", "feature").visible
    assert not own(sp, "pose", "f1").visible and not own(sp, "force", "filter_time_constant").visible
    sp.sigma.value = "0.001"
    assert st.spec.sensors[0].sigma == 0.001
    sp.sigma.value = "0"
    refused(app, "sensor sigma", "sensors[0].sigma: must be > 0")
    assert st.spec.sensors[0].sigma == 0.001
    settle(app)
    assert sp.sigma.value == "0.001"  # reverted
    sp.rate.value = "300"
    refused(app, "sensor rate", "sensors[0].rate: 300 Hz does not divide the control rate 1000 Hz")
    sp.rate.value = "100"
    assert st.spec.sensors[0].rate == 100.0
    sp.rate.value = ""
    assert st.spec.sensors[0].rate is None  # every tick
    sp.delay.value = 3
    sp.seed.value = 7
    assert (st.spec.sensors[0].delay, st.spec.sensors[0].seed) == (3, 7)
    sp.delay.value = -1
    refused(app, "sensor delay", "sensors[0].delay")
    settle(app)
    assert sp.delay.value == 3 and st.spec.sensors[0].delay == 3
    own(sp, "distance", "max_range").value = 0.4
    assert st.spec.sensors[0].max_range == 0.4
    own(sp, "distance", "min_range").value = 0.5
    refused(app, "sensor min_range", "max_range (0.4) must be > min_range (0.5)")
    assert st.spec.sensors[0].min_range == 0.0
    own(sp, "distance", "targets").value = "barrel"
    assert st.spec.sensors[0].targets == ["barrel"]
    own(sp, "distance", "targets").value = "barrel, drum"
    refused(app, "sensor targets", "sensors[0].targets[1]: 'drum' is not an object")
    assert st.spec.sensors[0].targets == ["barrel"]
    own(sp, "distance", "feature").value = "axis"
    assert st.spec.sensors[0].feature == "axis"
    own(sp, "distance", "feature").value = "beam"

    # a pose sensor: f1, f2, its coordinates with the sigma list carried along
    sp.new_kind.value = "pose"
    press(sp.add)
    assert sp.selected == "pose" and st.spec.sensors[1].kind == "pose"
    assert own(sp, "pose", "f1").visible and own(sp, "pose", "coords").visible
    assert not own(sp, "distance", "feature").visible
    own(sp, "pose", "f1").value, own(sp, "pose", "f2").value = "beam", "axis"
    assert (st.spec.sensors[1].f1, st.spec.sensors[1].f2) == ("beam", "axis")
    own(sp, "pose", "f2").value = "beam"  # f1's feature: the two swap
    assert (st.spec.sensors[1].f1, st.spec.sensors[1].f2) == ("axis", "beam")
    own(sp, "pose", "f1").value = "no_such_feature"
    refused(app, "sensor f1", "sensors[1].f1: 'no_such_feature' is not a feature")
    assert own(sp, "pose", "f1").value == "axis"  # a dropdown reverts at once
    sp.sigma.value = "0.001, 0.002, 0.003"
    coords = sp.kind_fields["pose"].boxes["coords"]  # a checkbox per coordinate of the pose chart
    coords["y"].value = False
    assert st.spec.sensors[1].coords == ["x", "z"] and st.spec.sensors[1].sigma == [0.001, 0.003]
    coords["gamma"].value = True
    assert st.spec.sensors[1].coords == ["x", "z", "gamma"] and st.spec.sensors[1].sigma == [0.001, 0.003, 0.001]
    # another kind under the same name keeps the noise, rate, delay and seed
    sp.seed.value = 5
    sp.kind_.value = "distance"
    s = st.spec.sensors[1]
    assert (s.kind, s.name, s.seed, s.sigma, s.feature) == ("distance", "pose", 5, 0.001, "axis")
    # a force sensor without force constraints is refused, with the schema's reason
    sp.kind_.value = "force"
    refused(app, "sensor kind", "a force sensor needs force constraints")
    assert sp.kind_.value == "distance" and st.spec.sensors[1].kind == "distance"
    press(sp.remove)
    assert [s.name for s in st.spec.sensors] == ["laser"]

    # rename: the estimator and the constraint measured by it follow; remove while used: refused
    sp.choose("laser")
    sp.new_name.value = "lidar"
    press(sp.rename)
    assert st.spec.sensors[0].name == "lidar" and st.spec.estimators[0].sensors == ["lidar"]
    assert next(c for c in st.spec.constraints if c.name == "standoff").measured_by == "lidar"
    before = st.spec
    press(sp.remove)
    assert st.spec == before and "'lidar' is not a sensor" in message(app)
    # and undo walks every step back
    while st.undo_stack:
        st.undo()
    assert st.spec == api.load_task(LIBRARY / "contour_following_laser.json")


def test_force_sensor_filter_and_sigma_per_row(make_app):
    app = make_app(LIBRARY / "seam_following_uncertain.json")
    st, sp = app.state, app.ui.sensing.sensors
    sp.choose("ft")
    flt = own(sp, "force", "filter_time_constant")
    assert flt.visible and not own(sp, "distance", "feature").visible and not own(sp, "pose", "coords").visible
    flt.value = 0.005
    assert st.spec.sensors[0].filter_time_constant == 0.005
    flt.value = -1.0
    refused(app, "sensor filter_time_constant", "sensors[0].filter_time_constant")
    assert st.spec.sensors[0].filter_time_constant == 0.005
    sp.sigma.value = "0.1, 0.2"  # one per force row: the seam has two
    assert st.spec.sensors[0].sigma == [0.1, 0.2]
    sp.sigma.value = "0.1, 0.2, 0.3"
    refused(app, "sensor sigma", "sensors[0].sigma: has 3 entries for 2 force rows")


def test_uncertainty_panel_edits_coordinates_prior_and_process(make_app):
    app = make_app(LIBRARY / "contour_following_laser.json")
    st, up = app.state, app.ui.sensing.uncertainties
    up.choose("barrel_geometry")
    assert up.object.value == "barrel" and [x for x, h in up.coords.items() if h.value] == ["x", "y", "radius"]
    assert not up.rate_sigma.visible
    up.coords["radius"].value = False
    u = st.spec.uncertainties[0]
    assert u.coords == ["x", "y"] and u.sigma == [0.03, 0.03] and u.process_noise == [0.0001, 0.0001]
    up.coords["z"].value = True
    u = st.spec.uncertainties[0]
    assert u.coords == ["x", "y", "z"] and u.sigma == [0.03, 0.03, 0.03]
    up.sigma.value = "0.02, 0.03, 0.04"
    up.mean.value = "0.001"
    u = st.spec.uncertainties[0]
    assert u.sigma == [0.02, 0.03, 0.04] and u.mean == 0.001
    up.sigma.value = "0.02, 0"
    refused(app, "uncertainty sigma", "uncertainties[0].sigma: must be > 0")
    up.sigma.value = "0.02, 0.03"
    refused(app, "uncertainty sigma", "uncertainties[0].sigma: has 2 entries for 3 coordinates")
    assert st.spec.uncertainties[0].sigma == [0.02, 0.03, 0.04]
    settle(app)
    assert up.sigma.value == "0.02, 0.03, 0.04"
    up.process_noise.value = "-0.1"
    refused(app, "uncertainty process_noise", "uncertainties[0].process_noise: must be >= 0")
    up.model.value = "constant_velocity"
    assert st.spec.uncertainties[0].model == "constant_velocity" and up.rate_sigma.visible and up.rate_mean.visible
    up.rate_sigma.value = "0.05"
    up.rate_mean.value = "0.01, 0, 0"
    u = st.spec.uncertainties[0]
    assert u.rate_sigma == 0.05 and u.rate_mean == [0.01, 0.0, 0.0]
    up.coords["radius"].value = True  # a radius does not move
    refused(app, "uncertainty coordinate radius", "uncertainties[0].model: a radius does not move")
    assert up.coords["radius"].value is False  # reverted at once
    up.object.value = "laser"
    refused(app, "uncertainty object", "'laser' is carried by a robot")
    assert up.object.value == "barrel"
    # add: on a world object that has none yet (there is none left: the barrel has one, refused as such)
    press(up.add)
    assert "already has uncertainties[0]" in message(app)
    # rename follows into the estimator
    up.new_name.value = "barrel_pose"
    press(up.rename)
    assert st.spec.estimators[0].uncertainties == ["barrel_pose"]


def test_estimator_panel_edits_and_status(make_app):
    app = make_app(LIBRARY / "contour_following_laser.json")
    st, ep = app.state, app.ui.sensing.estimators
    ep.choose("barrel_ekf")
    assert ep.u_boxes["barrel_geometry"].value is True and ep.s_boxes["laser"].value is True
    ep.feedforward.value = False
    ep.rate.value = "100"
    ep.force_gate.value = "2"
    ep.innovation_gate.value = "9"
    ep.max_sigma_factor.value = 50.0
    e = st.spec.estimators[0]
    assert (e.feedforward, e.rate, e.force_gate, e.innovation_gate, e.max_sigma_factor) == \
        (False, 100.0, 2.0, 9.0, 50.0)
    ep.rate.value = "300"
    refused(app, "estimator rate", "estimators[0].rate: 300 Hz does not divide the control rate 1000 Hz")
    ep.max_sigma_factor.value = 1.0
    refused(app, "estimator max_sigma_factor", "estimators[0].max_sigma_factor")
    assert st.spec.estimators[0].max_sigma_factor == 50.0
    ep.s_boxes["laser"].value = False  # an estimator fuses at least one sensor
    refused(app, "estimator sensors laser", "estimators[0].sensors")
    assert ep.s_boxes["laser"].value is True and st.spec.estimators[0].sensors == ["laser"]
    # the status: ok says nothing in the status area; disabled is said there and in the panel
    run(app, 5)
    assert app.ui.sensing_status.lines == [] and not app.ui.sensing_status.markdown.visible
    assert "status: **ok**" in ep.status.content
    ep.enabled.value = False
    run(app, 5)
    assert app.ui.sensing_status.markdown.visible
    assert "estimator **barrel_ekf** disabled" in app.ui.sensing_status.markdown.content
    assert "status: **disabled**" in ep.status.content
    # a new sensor gets its checkbox; fusing it is one click, and so is leaving it out again
    sp = app.ui.sensing.sensors
    sp.new_kind.value = "distance"
    press(sp.add)
    assert set(ep.s_boxes) == {"laser", "distance"}
    ep.choose("barrel_ekf")
    ep.s_boxes["distance"].value = True
    assert st.spec.estimators[0].sensors == ["laser", "distance"]
    ep.s_boxes["laser"].value = False
    assert st.spec.estimators[0].sensors == ["distance"]


def test_a_diverged_estimator_is_said_under_the_status_line(make_app):
    """The seam's filter gets no update before contact: its sigmas grow with the process noise, and with a
    divergence bound of 1.001 priors it is declared diverged within a few ticks - and held."""
    app = make_app(LIBRARY / "seam_following_uncertain.json")
    st = app.state
    ep, up = app.ui.sensing.estimators, app.ui.sensing.uncertainties
    ep.choose("seam_ekf")
    ep.max_sigma_factor.value = 1.001
    up.choose("seam_pose")
    up.process_noise.value = "0.01"
    run(app, 50)
    text = app.ui.sensing_status.markdown.content
    assert app.ui.sensing_status.markdown.visible and "⚠ estimator **seam_ekf** diverged" in text, text
    assert "held until Reset" in text and "status: **diverged**" in ep.status.content
    held = st.last.sensing.chi.copy()
    run(app, 20)
    assert np.array_equal(st.last.sensing.chi, held)  # the estimate is held
    st.reset()
    app.ui.sensing.update()
    assert not app.ui.sensing_status.markdown.visible  # reset: ok again


def test_truth_panel_edits_offset_motion_and_real_shape(make_app):
    app = make_app(LIBRARY / "moving_object_tracking.json")
    st, tp = app.state, app.ui.sensing.truth
    tp.choose("box")
    assert tp.has.value is True and tp.motion.value == "constant_velocity" and tp.cv["xyz"].visible
    assert tuple(tp.cv["xyz"].value) == (0.0, 0.05, 0.0)
    tp.offset.xyz.value = (0.02, -0.01, 0.0)
    tp.offset.rpy.value = (0.0, 0.0, 10.0)
    off = st.spec.objects[0].truth.offset
    assert off.xyz == (0.02, -0.01, 0.0) and off.rpy[2] == pytest.approx(math.radians(10.0))
    tp.cv["xyz"].value = (0.0, 0.04, 0.0)
    tp.cv["jitter_xyz"].value = (0.0, 0.0, 0.001)
    tp.cv["seed"].value = 9
    m = st.spec.objects[0].truth.motion
    assert (m.xyz, m.jitter_xyz, m.seed) == ((0.0, 0.04, 0.0), (0.0, 0.0, 0.001), 9)
    tp.cv["jitter_xyz"].value = (0.0, -1.0, 0.0)
    refused(app, "truth motion jitter_xyz", "objects[0].truth.motion.jitter_xyz")
    tp.motion.value = "sine"
    assert st.spec.objects[0].truth.motion.type == "sine" and tp.sine["period"].visible and not tp.cv["xyz"].visible
    tp.sine["period"].value = 0.0
    refused(app, "truth sine period", "objects[0].truth.motion.period: Input should be greater than 0")
    tp.sine["period"].value = 4.0
    tp.sine["xyz"].value = (0.01, 0.0, 0.0)
    tp.sine["rpy"].value = (0.0, 0.0, 0.1)
    tp.sine["phase"].value = 0.5
    m = st.spec.objects[0].truth.motion
    assert (m.period, m.xyz, m.rpy, m.phase) == (4.0, (0.01, 0.0, 0.0), (0.0, 0.0, 0.1), 0.5)
    tp.real_shape.value = "differs"
    box = next(o for o in st.spec.objects if o.name == "box")
    assert box.truth.shape == box.shape and tp.size3.visible
    tp.size3.value = (0.2, 0.1, 0.05)
    assert st.spec.objects[0].truth.shape.size == (0.2, 0.1, 0.05)
    tp.motion.value = "none"
    assert st.spec.objects[0].truth.motion is None
    # an object without a modelled shape has no real shape to differ from
    tp.choose("gripper")
    assert tp.has.value is False and not tp.offset_folder.visible
    tp.has.value = True
    assert next(o for o in st.spec.objects if o.name == "gripper").truth is not None
    tp.real_shape.value = "differs"
    assert "truth.shape: object 'gripper' has no modelled shape" in message(app)
    tp.has.value = False
    assert next(o for o in st.spec.objects if o.name == "gripper").truth is None
    tp.choose("box")
    tp.has.value = False
    assert st.spec.objects[0].truth is None
    st.undo()
    assert st.spec.objects[0].truth.shape.size == (0.2, 0.1, 0.05)


def test_measured_by_is_a_dropdown_of_the_sensors(make_app):
    app = make_app(LIBRARY / "contour_following_laser.json")
    st, cp = app.state, app.ui.constraints
    cp.choose("standoff")
    assert cp.measured_by.value == "laser" and tuple(cp.measured_by.options) == (MEASURED_BY_MODEL, "laser")
    cp.measured_by.value = MEASURED_BY_MODEL
    assert st.spec.constraints[3].measured_by is None
    cp.measured_by.value = "laser"
    assert st.spec.constraints[3].measured_by == "laser"
    cp.choose("aim")  # two coordinates: a range is one value
    assert cp.measured_by.value == MEASURED_BY_MODEL
    cp.measured_by.value = "laser"
    refused(app, "constraint measured_by", "constraints[0].measured_by: a distance sensor gives one value")
    assert cp.measured_by.value == MEASURED_BY_MODEL and st.spec.constraints[0].measured_by is None


class OffsetLaserSpec(S.DistanceSensorSpec):
    """A range sensor with a calibrated offset: a sensor kind that only the tests below register."""

    kind: Literal["offset_laser"]
    offset: float = Field(0.0, description="[m] added to the range")
    calibration: list[float] = Field(default_factory=list, description="[m] a table no widget type knows")


class OffsetLaser(kinds("sensor")["distance"]):
    kind = "offset_laser"
    spec = OffsetLaserSpec


class Drift(type(kinds("process_model")["constant_velocity"])):
    name = "drift_test"
    description = "a process model that only the tests below register"


class SlowFilter(kinds("estimator")["ekf"]):
    """A filter that only the tests below register."""

    name = "slow_test"


@pytest.fixture
def registered():
    """``registered(register, member)``: a kind registered for one test, unregistered after it."""
    added = []

    def register(how, member):
        how(member)
        added.append(member)

    yield register
    for registry, member in ((SENSORS, OffsetLaser), (PROCESS_MODELS, Drift), (ESTIMATORS, SlowFilter)):
        if member in added:
            registry.remove(getattr(member, "kind", getattr(member, "name", None)))


def test_every_field_of_the_sensing_models_has_a_widget(make_app, registered):
    """Every field of every registered sensor kind has a widget, and of the other sensing models; a kind
    registered after the tab was built gets its widgets at the next refresh, and they edit the task."""
    app = make_app(LIBRARY / "contour_following_laser.json")
    st, sp, up, ep, tp = (app.state, app.ui.sensing.sensors, app.ui.sensing.uncertainties,
                          app.ui.sensing.estimators, app.ui.sensing.truth)
    assert "offset_laser" not in sp.kind_fields
    registered(register_sensor, OffsetLaser)
    app.ui.refresh_all()
    assert tuple(sp.new_kind.options) == tuple(sp.kind_.options) == tuple(kinds("sensor"))
    shared = {"name": sp.rename, "kind": sp.kind_, "sigma": sp.sigma, "rate": sp.rate, "delay": sp.delay,
              "seed": sp.seed}
    assert set(kinds("sensor")) >= {"force", "distance", "pose", "offset_laser"}
    for kind, sensor in kinds("sensor").items():
        fields = {**shared, **sp.kind_fields[kind].handles}
        assert set(sensor.spec.model_fields) == set(fields), f"{kind}: fields without a widget"
        assert all(v is not None for v in fields.values())
    # the new kind's fields: a number for its offset, a JSON text field for the table
    sp.new_kind.value = "offset_laser"
    press(sp.add)
    s = st.spec.sensors[-1]
    assert (s.kind, s.feature, s.offset) == ("offset_laser", st.spec.features[0].name, 0.0)
    assert own(sp, "offset_laser", "offset").visible and not own(sp, "distance", "feature").visible
    own(sp, "offset_laser", "offset").value = 0.25
    own(sp, "offset_laser", "calibration").value = "[0.001, 0.002]"
    own(sp, "offset_laser", "feature").value = "axis"
    s = st.spec.sensors[-1]
    assert (s.offset, s.calibration, s.feature) == (0.25, [0.001, 0.002], "axis")
    # unregistered (its sensor removed first): its widgets go at the next refresh
    press(sp.remove)
    gone = list(sp.kind_fields["offset_laser"].handles.values())
    SENSORS.remove("offset_laser")
    app.ui.refresh_all()
    assert "offset_laser" not in sp.kind_fields and "offset_laser" not in sp.kind_.options
    assert all(h._impl.removed for h in gone)
    registered(register_sensor, OffsetLaser)  # (the fixture removes it again)

    widgets = {
        SS.UncertaintySpec: {"name": up.rename, "object": up.object, "coords": up.coords, "sigma": up.sigma,
                             "mean": up.mean, "model": up.model, "process_noise": up.process_noise,
                             "rate_sigma": up.rate_sigma, "rate_mean": up.rate_mean, **up.extra},
        SS.EstimatorSpec: {"name": ep.rename, "algorithm": ep.algorithm, "uncertainties": ep.u_boxes,
                           "sensors": ep.s_boxes, "feedforward": ep.feedforward, "enabled": ep.enabled,
                           "rate": ep.rate, "force_gate": ep.force_gate, "innovation_gate": ep.innovation_gate,
                           "max_sigma_factor": ep.max_sigma_factor, "iterations": ep.iterations, **ep.extra},
        SS.TruthSpec: {"offset": tp.offset, "motion": tp.motion, "shape": tp.real_shape},
        SS.ConstantVelocityMotion: {"type": tp.motion, **tp.cv},
        SS.SineMotion: {"type": tp.motion, **tp.sine},
    }
    for model, fields in widgets.items():
        assert set(model.model_fields) == set(fields), f"{model.__name__}: fields without a widget"
        assert all(v is not None for v in fields.values())
    assert len(up.extra) + len(ep.extra) <= 2  # a field the model gains gets a JSON editor; at most a few
    assert "measured_by" in app.ui.constraints.extra and app.ui.constraints.extra["measured_by"] is \
        app.ui.constraints.measured_by
    # and the truth's shape fields cover every shape
    for shape, fields in ((S.Box, [tp.size3]), (S.Plane, [tp.size2]), (S.Cylinder, [tp.radius, tp.length]),
                          (S.Sphere, [tp.radius]), (S.Mesh, [tp.mesh_file, tp.mesh_scale])):
        assert len(fields) == len(shape.model_fields) - 1, shape.__name__  # all but 'type'


def test_process_models_and_estimator_algorithms_are_the_registries(make_app, registered):
    """The dropdowns list the registered process models and algorithms, one registered later too;
    whether the rate prior applies is the process model's ``has_rate``, not its name."""
    app = make_app(LIBRARY / "contour_following_laser.json")
    st, up, ep = app.state, app.ui.sensing.uncertainties, app.ui.sensing.estimators
    registered(register_process_model, Drift)
    registered(register_estimator, SlowFilter)
    app.ui.refresh_all()
    assert tuple(up.model.options) == tuple(kinds("process_model")) and "drift_test" in up.model.options
    assert tuple(ep.algorithm.options) == tuple(kinds("estimator")) and "slow_test" in ep.algorithm.options
    up.choose("barrel_geometry")
    up.coords["radius"].value = False  # a radius does not move: drift_test refuses it, as constant_velocity does
    assert not up.rate_sigma.visible
    up.model.value = "drift_test"
    assert st.spec.uncertainties[0].model == "drift_test" and up.rate_sigma.visible and up.rate_mean.visible
    up.model.value = "random_walk"
    assert not up.rate_sigma.visible and not up.rate_mean.visible
    ep.choose("barrel_ekf")
    assert ep.algorithm.value == "ekf"
    ep.algorithm.value = "slow_test"
    assert st.spec.estimators[0].algorithm == "slow_test"
    assert type(st.sim.sensing.estimators[0].filter) is SlowFilter  # the running simulation uses it


# ---------------------------------------------------------------------- scene


def test_ghost_at_the_true_pose_and_the_model_at_the_estimate(make_app):
    app = make_app(LIBRARY / "contour_following_laser.json")
    st, ss = app.state, app.scene.sensing
    spec = st.spec
    barrel = spec.objects[0]
    assert set(ss.ghosts) == {"barrel"}
    run(app, 400)
    truth = object_poses(st.sim, "truth")["barrel"]
    M = world_pose(app, node_of(ss.ghosts["barrel"]))
    assert np.allclose(M.translation, truth.p, atol=STEP) and np.allclose(M.rotation, truth.R, atol=2 * STEP)
    # the truth of the file: the model pose displaced by the offset in the barrel's own frame, radius 17 cm
    model = pose_to_se3(barrel.pose)
    assert np.allclose(truth.p, model.translation + model.rotation @ np.array(barrel.truth.offset.xyz))
    assert ss.ghost_shapes["barrel"].radius == pytest.approx(0.17)
    # the barrel the controller sees is drawn at model (+) estimate, its radius the estimated one
    est = object_poses(st.sim, "estimate")["barrel"]
    assert np.linalg.norm(est.p - model.translation) > 0.005  # the estimate has moved away from the model
    for h in app.scene.object_nodes["barrel"]:
        M = world_pose(app, node_of(h))
        assert np.allclose(M.translation, est.p, atol=STEP) and np.allclose(M.rotation, est.R, atol=2 * STEP)
    assert app.scene.shape_nodes["barrel"].radius == pytest.approx(est.radius, abs=STEP)
    # the feature frame on it is where the core puts the feature (the constraint lines end there)
    axis = next(i for i, f in enumerate(spec.features) if f.name == "axis")
    M = world_pose(app, node_of(app.scene.feature_nodes["axis"]))
    assert np.allclose(M.translation, st.last.feature_p[axis], atol=2 * STEP)
    # its gizmo stays at the modelled pose: a drag edits the model
    app.ui.objects.choose("barrel")
    g = app.ui.tab_scene.object_gizmos["barrel"]
    assert np.allclose(world_pose(app, node_of(g)).translation, model.translation)
    # the View toggle hides the ghosts in this tab
    app.ui.view.toggles["ghosts"].value = False
    assert app.ui.tab_scene.roots["ghosts"].visible is False
    app.ui.view.toggles["ghosts"].value = True
    assert app.ui.tab_scene.roots["ghosts"].visible is True


def test_ghost_of_a_moving_object_and_of_objects_on_a_displaced_one(make_app):
    app = make_app(LIBRARY / "moving_object_tracking.json")
    st, ss = app.state, app.scene.sensing
    run(app, 10)
    y0 = world_pose(app, node_of(ss.ghosts["box"])).translation[1]
    run(app, round(1.0 / st.spec.control.dt))  # 1 s on a 5 cm/s conveyor (its speed jitters a little)
    M = world_pose(app, node_of(ss.ghosts["box"]))
    truth = object_poses(st.sim, "truth")["box"]
    assert np.allclose(M.translation, truth.p, atol=STEP)
    assert M.translation[1] - y0 == pytest.approx(0.05, abs=0.005)

    # the seam's planes hang from the seam: their ghosts follow the seam's real pose
    app.ui.task.template.value = "seam_following_uncertain.json"
    press(app.ui.task.new)
    assert set(ss.ghosts) == {"seam", "plane_a", "plane_b"}
    run(app, 5)
    truth = object_poses(st.sim, "truth")
    for n in ("seam", "plane_a", "plane_b"):
        M = world_pose(app, node_of(ss.ghosts[n]))
        assert np.allclose(M.translation, truth[n].p, atol=STEP) and np.allclose(M.rotation, truth[n].R, atol=2 * STEP)
    seam = st.spec.objects[0]
    plane_a = next(o for o in st.spec.objects if o.name == "plane_a")
    real = pose_to_se3(seam.pose) * pose_to_se3(seam.truth.offset) * pose_to_se3(plane_a.pose)
    assert np.allclose(truth["plane_a"].p, real.translation, atol=1e-9)


def test_ellipsoid_radii_are_three_sigma_of_the_filter_covariance(make_app):
    app = make_app(LIBRARY / "contour_following_laser.json")
    st, ss = app.state, app.scene.sensing
    h = ss.ellipsoids["barrel_geometry"]
    assert h.visible  # the prior's ellipsoid before the first tick
    assert sorted(h.scale) == pytest.approx(sorted([MIN_RADIUS, 0.09, 0.09]))  # 3 x 3 cm, z not estimated
    run(app, 1500)
    est = st.sim.sensing.estimators[0]
    u = est.uncertainties[0]
    idx = [int(u.state_pos[k]) for k, c in enumerate(u.coords) if c in ("x", "y")]
    P = est.P[np.ix_(idx, idx)]
    radii = 3.0 * np.sqrt(np.linalg.eigvalsh(P))
    assert radii.min() < 0.03  # the direction the beam sees has converged well below the prior's 9 cm
    assert sorted(h.scale)[1:] == pytest.approx(sorted(radii), abs=STEP)
    # as a world ellipsoid: R diag(r^2) R^T is 9 Sigma of the barrel origin's position (x, y of the barrel's
    # own frame are world -z and y: the flat direction is world x, the barrel's axis)
    w, x, y, z = h.wxyz
    R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    barrel = pose_to_se3(st.spec.objects[0].pose).rotation
    S = barrel[:, :2]
    assert np.allclose(R @ np.diag(np.square(h.scale)) @ R.T, 9.0 * S @ P @ S.T, atol=3 * STEP * 0.01 + MIN_RADIUS ** 2)
    assert abs(R[:, int(np.argmin(h.scale))] @ np.array([1.0, 0.0, 0.0])) == pytest.approx(1.0, abs=1e-6)
    est_pose = object_poses(st.sim, "estimate")["barrel"]
    assert np.allclose(h.position, est_pose.p, atol=STEP)
    # its size in words, over everything (inside the barrel it is hidden), and the barrel see-through
    label = ss.ellipsoid_labels["barrel_geometry"]
    big, small = sorted(radii, reverse=True)
    assert label.visible and label.text == f"barrel_geometry 3σ: {1000 * big:.2g} × {1000 * small:.2g} mm"
    assert np.allclose(label.position, est_pose.p, atol=STEP)
    assert app.scene.shape_nodes["barrel"].opacity == ESTIMATED_OPACITY
    app.ui.view.toggles["ellipsoids"].value = False
    assert app.ui.tab_scene.roots["ellipsoids"].visible is False


def test_ray_ends_at_the_hit_point_or_at_max_range(make_app):
    app = make_app(LIBRARY / "contour_following_laser.json")
    st, ss = app.state, app.scene.sensing
    ray = ss.rays["laser"]
    assert ray.visible is False  # no beam before the first tick
    run(app, 300)
    (origin, end), = np.asarray(ray.points)
    o_core, e_core, hit = sensor_rays(st.sim)["laser"]
    assert hit and np.allclose(end, e_core, atol=STEP) and np.allclose(origin, o_core, atol=STEP)
    assert tuple(np.asarray(ray.colors).reshape(-1, 3)[0]) == HIT_COLOR
    # independently: the range is the sensor's noise-free reading, the hit point on the real barrel (r = 17 cm)
    lay = st.sim.sensing.layout.sensor("laser")
    y_true = float(st.last.sensing.y_true[lay.slice][0])
    assert np.linalg.norm(e_core - o_core) == pytest.approx(y_true, abs=1e-9)
    real = object_poses(st.sim, "truth")["barrel"]
    rel = real.R.T @ (e_core - real.p)
    assert math.hypot(rel[0], rel[1]) == pytest.approx(0.17, abs=1e-6)
    beam = next(i for i, f in enumerate(st.spec.features) if f.name == "beam")
    assert np.allclose((end - origin) / np.linalg.norm(end - origin), st.last.feature_R[beam][:, 2], atol=1e-4)
    # a max range shorter than the stand-off: no return, the beam drawn to max range in grey
    sp = app.ui.sensing.sensors
    sp.choose("laser")
    own(sp, "distance", "max_range").value = 0.01
    run(app, 10)  # the laser samples at 200 Hz: every 5th tick
    (origin, end), = np.asarray(ray.points)
    o_core, e_core, hit = sensor_rays(st.sim)["laser"]
    assert not hit and ray.visible
    assert np.linalg.norm(end - origin) == pytest.approx(0.01, abs=2 * STEP)
    assert np.allclose((end - origin) / np.linalg.norm(end - origin), st.last.feature_R[beam][:, 2], atol=1e-3)
    assert tuple(np.asarray(ray.colors).reshape(-1, 3)[0]) == MISS_COLOR
    app.ui.view.toggles["rays"].value = False
    assert app.ui.tab_scene.roots["rays"].visible is False


def test_plots_show_estimate_truth_and_a_three_sigma_band(make_app):
    app = make_app(LIBRARY / "contour_following_laser.json")
    st = app.state
    ep = app.ui.plots.estimates
    assert ep.select.value == "barrel_geometry" and ep.select.visible
    run(app, 600)
    assert [p.title for p in ep.plots] == [f"barrel_geometry.{c}: estimate, truth, ±3σ [mm]"
                                          for c in ("x", "y", "radius")]
    logs = st.history.sensing.arrays(st.history.window())
    est, sig, tru = (logs[f"U/barrel_geometry/{k}"] for k in ("estimate", "sigma", "truth"))
    assert len(est) > 10
    for i, p in enumerate(ep.plots):
        t, e, truth, hi, lo = p.data
        keep = np.isfinite(e)  # (each push is padded to one length with samples without a value)
        t, e, truth, hi, lo = t[keep], e[keep], truth[keep], hi[keep], lo[keep]
        assert len(t) == len(est) and len(p.series) == 5
        assert np.allclose(e, 1000 * est[:, i]) and np.allclose(truth, 1000 * tru[:, i])
        assert np.allclose(hi, 1000 * (est[:, i] + 3 * sig[:, i]))
        assert np.allclose(lo, 1000 * (est[:, i] - 3 * sig[:, i]))
        (band,) = p.bands  # uPlot fills between the +3 sigma and -3 sigma series
        assert tuple(band["series"]) == (3, 4) and band["fill"] == BAND_FILL
    # the file's truth: the barrel 12 mm along its x, -16 mm along y, 2 cm bigger
    truths = [p.data[2][np.isfinite(p.data[2])] for p in ep.plots[:2]]
    assert np.allclose(truths[0], 12.0) and np.allclose(truths[1], -16.0)
    assert np.allclose(ep.plots[2].data[2][np.isfinite(ep.plots[2].data[2])], 20.0)
    # the band starts at the prior's +-90 mm and narrows where the beam looks
    first = [int(np.argmax(np.isfinite(p.data[3]))) for p in ep.plots]  # (past the padding)
    widths = [(p.data[3][k] - p.data[4][k], p.data[3][-1] - p.data[4][-1]) for p, k in zip(ep.plots, first)]
    assert all(w0 == pytest.approx(180.0, rel=0.05) for w0, _ in widths)
    assert min(w1 for _, w1 in widths) < 0.5 * 180.0
    # a task without uncertainties has no such plots
    app.ui.task.template.value = "seam_following_geometric.json"
    press(app.ui.task.new)
    app.step_once()
    assert ep.plots == [] and not ep.select.visible


# ---------------------------------------------------------------------- objects on objects and on the CoM


NESTED = {
    "format": 1, "name": "nested",
    "robots": [{"name": "panda", "source": "example-robot-data:panda",
                "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"]}],
    "objects": [
        {"name": "table", "pose": {"xyz": [0.4, 0.1, 0.05], "rpy": [0.0, 0.0, 0.3]},
         "shape": {"type": "box", "size": [0.2, 0.2, 0.02]}},
        {"name": "plate", "parent": "table", "pose": {"xyz": [0.05, -0.02, 0.03], "rpy": [0.1, 0.2, 0.0]}},
        {"name": "cup", "parent": "plate", "pose": {"xyz": [0.01, 0.02, 0.04], "rpy": [0.0, 0.0, 0.5]},
         "shape": {"type": "cylinder", "radius": 0.02, "length": 0.05}},
        {"name": "com", "parent": "panda/@com", "pose": {"xyz": [0.02, 0.0, -0.1], "rpy": [0.3, 0.0, 0.0]}},
        {"name": "com_marker", "parent": "com", "pose": {"xyz": [0.0, 0.05, 0.0], "rpy": [0.0, 0.0, 0.2]},
         "shape": {"type": "sphere", "radius": 0.01}},
        {"name": "hand", "parent": "panda/panda_hand", "pose": {"xyz": [0.0, 0.0, 0.1]}},
        {"name": "tip", "parent": "hand", "pose": {"xyz": [0.01, 0.0, 0.02], "rpy": [0.0, 0.4, 0.0]}},
    ],
    "features": [{"name": f"f_{n}", "object": n, "pose": {"xyz": [0.005, 0.0, 0.01], "rpy": [0.1, 0.0, 0.0]}}
                 for n in ("table", "plate", "cup", "com", "com_marker", "hand", "tip")],
    "constraints": [{"name": "reach", "f1": "f_cup", "f2": "f_tip", "coords": ["x", "y", "z"],
                     "target": {"type": "constant", "value": [0.0, 0.0, 0.1]}}],
}


def test_objects_on_objects_and_on_the_com_are_drawn_where_the_core_puts_them(make_app, tmp_path):
    import json

    path = tmp_path / "nested.json"
    path.write_text(json.dumps(NESTED))
    app = make_app(path)
    st, sc = app.state, app.scene
    spec = st.spec
    assert object_chain(spec, "cup") == ["world", "table", "plate", "cup"]
    assert object_chain(spec, "com_marker") == ["panda/@com", "com", "com_marker"]

    def check():
        core = feature_poses(st.task, st.sim.q)
        for i, f in enumerate(spec.features):
            M = world_pose(app, node_of(sc.feature_nodes[f.name]))
            R, p = core[i]
            assert np.allclose(M.translation, p, atol=1e-9), f.name
            assert np.allclose(M.rotation, R, atol=1e-9), f.name
        # the shapes hang from their object's node: at the object's pose (the feature's pose less its offset)
        for name in ("cup", "com_marker"):
            i = next(k for k, f in enumerate(spec.features) if f.object == name)
            R, p = core[i]
            obj = pin.SE3(R, p) * pose_to_se3(spec.features[i].pose).inverse()
            M = world_pose(app, node_of(sc.shape_nodes[name]))
            assert np.allclose(M.translation, obj.translation, atol=1e-9), name

    check()
    run(app, 200)  # the arm moves: the hand, its tip and the centre of mass with it
    assert np.linalg.norm(st.sim.q - st.task.q0) > 1e-3
    check()
    # the gizmos hang from the parent's node, at the file's local pose
    app.ui.objects.choose("cup")
    g = app.ui.tab_scene.object_gizmos["cup"]
    assert node_of(g).startswith(object_path("/task/all", ["world", "table", "plate"]) + "/")
    assert np.allclose(g.position, spec.objects[2].pose.xyz)
    cup_feature = next(i for i, f in enumerate(spec.features) if f.object == "cup")
    core = feature_poses(st.task, st.sim.q)
    assert np.allclose((world_pose(app, node_of(g)) * pose_to_se3(spec.features[cup_feature].pose)).translation,
                       core[cup_feature][1], atol=1e-9)
