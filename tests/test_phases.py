"""Task phases and monitors (solver/phases.py, solver/spec_phases.py): the
file format, references checked with JSON paths, the state machine in
closed loop (which phase commands which tick, continuity of the targets
across a transition, profiles on phase time, final and error phases), and
the phased seam task of the library."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from conftest import panda, task_dict
from taskspec.solver import api
from taskspec.solver.inspect import SAVED_TASKS, summarize

DT = 0.002
OBJECTS = [{"name": "table"}, {"name": "tool", "parent": "panda/panda_hand_tcp"}]
FEATURES = [{"name": "w", "object": "table"}, {"name": "ee", "object": "tool"}]


def reach_task(phases, transitions, *, duration=4.0, z0=0.45) -> dict:
    """The hand's height z (world) and its x, y held; phases change z's target."""
    phases, transitions = copy.deepcopy(phases), copy.deepcopy(transitions)
    return task_dict(
        robots=[panda()], objects=OBJECTS, features=FEATURES,
        constraints=[
            {"name": "height", "f1": "w", "f2": "ee", "coords": ["z"], "target": {"type": "constant", "value": z0}},
            {"name": "xy", "f1": "w", "f2": "ee", "coords": ["x", "y"],
             "target": {"type": "constant", "value": [0.3, 0.0]}},
        ],
        control={"dt": DT, "duration": duration}, phases=phases, transitions=transitions)


LOWER = {"height": {"target": {"type": "ramp", "start": 0.45, "end": 0.3, "duration": 1.0}}}
TWO_PHASES = [
    {"name": "settle", "initial": True},
    {"name": "lower", "overrides": LOWER},
    {"name": "done", "final": True, "message": "lowered"},
]
SETTLED = {"type": "error_below", "constraint": "height", "tolerance": 1e-3, "dwell": 0.2}


def run(d, duration=None):
    spec = api.parse_task(d)
    return spec, api.simulate(spec, duration=duration, progress=False)


def test_phased_file_round_trips_and_keeps_from():
    d = reach_task(TWO_PHASES, [{"from": "settle", "to": "lower", "when": SETTLED},
                                {"from": "lower", "to": "done", "when": {"type": "time", "after": 1.5}}])
    spec = api.parse_task(d)
    text = api.dumps(spec)
    assert '"from": "settle"' in text and "from_" not in text
    assert api.dumps(api.parse_task(text)) == text


@pytest.mark.parametrize(("mutate", "path", "words"), [
    (lambda d: d["phases"][1]["overrides"].__setitem__("nope", {"gain": 1.0}), "phases[1].overrides.nope",
     "not a constraint"),
    (lambda d: d["transitions"][0].__setitem__("to", "nowhere"), "transitions[0].to", "not a phase"),
    (lambda d: d["transitions"][0]["when"].__setitem__("constraint", "hight"), "transitions[0].when.constraint",
     "not a constraint"),
    (lambda d: d["transitions"][1].__setitem__("when", {"type": "threshold", "signal": "height/F", "above": 1}),
     "transitions[1].when.signal", "not a force constraint"),
    (lambda d: d["transitions"][1].__setitem__("when", {"type": "threshold", "signal": "height/q", "above": 1}),
     "transitions[1].when.signal", "unknown quantity"),
    (lambda d: d["phases"].append({"name": "settle"}), "phases[3].name", "duplicate"),
    (lambda d: d["phases"][1]["overrides"]["height"]["target"].__setitem__("start", [0.1, 0.2]),
     "phases[1].overrides.height.target.start", "entries for 1 coordinates"),
    (lambda d: d["phases"][2].__setitem__("error", True), "phases[2]", "final or error"),
])
def test_bad_phases_are_refused_with_their_json_path(mutate, path, words):
    d = reach_task(TWO_PHASES, [{"from": "settle", "to": "lower", "when": SETTLED},
                                {"from": "lower", "to": "done", "when": {"type": "time", "after": 1.5}}])
    mutate(d)
    with pytest.raises(api.TaskError) as e:
        api.parse_task(d)
    assert any(i.path == path and words in i.message for i in e.value.issues), e.value.issues


def test_transitions_fire_on_their_monitors_and_profiles_run_on_phase_time():
    d = reach_task(TWO_PHASES, [{"from": "settle", "to": "lower", "when": SETTLED},
                                {"from": "lower", "to": "done", "when": {"type": "time", "after": 1.5}}])
    spec, log = run(d)
    ph, t = log["phase"], log["t"]
    err = np.abs(log["height/error"][:, 0])
    # 'settle' until the height error stayed below 1 mm for 0.2 s, then 'lower' from the next tick
    first_low = int(np.argmax(ph == 1))
    above = np.nonzero(err[:first_low] >= 1e-3)[0]
    start = int(above[-1]) + 1 if len(above) else 0  # the error is below 1 mm from this tick on
    # it fired at the end of the tick 0.2 s later, and 'lower' commands from the next tick
    assert (first_low - start) * DT == pytest.approx(0.2 + DT, abs=0.5 * DT)
    assert log.events[0]["from"] == "settle" and log.events[0]["to"] == "lower"
    assert log.events[0]["tick"] == first_low
    # the ramp of 'lower' starts at the phase's entry: 1 s later the target is 0.3
    t_entry = t[first_low]
    z_d = log["height/z_d"][:, 0]
    i_end = first_low + int(round(1.0 / DT))
    assert z_d[i_end] == pytest.approx(0.3, abs=1e-9)
    assert z_d[first_low + int(round(0.5 / DT))] < 0.45 - 0.05
    # the final phase ends the run 1.5 s after entering 'lower' (that tick is the last); the summary says so
    assert t[-1] == pytest.approx(t_entry + 1.5, abs=0.5 * DT)
    summary = summarize(log)
    assert summary["phases"]["outcome"] == "success" and summary["phases"]["message"] == "lowered"
    assert [v["phase"] for v in summary["phases"]["visited"]] == ["settle", "lower"]
    assert summary["phases"]["visited"][1]["duration_s"] == pytest.approx(1.5, abs=2 * DT)
    # and the robot did lower its hand
    assert log["height/z"][-1, 0] == pytest.approx(0.3, abs=2e-3)


def test_targets_are_continuous_across_a_transition_unless_asked_to_jump():
    """A target that would step (0.45 -> 0.35) blends from the previous desired
    value over the phase's blend time; with jump it steps."""
    for jump in (False, True):
        phases = [{"name": "a", "initial": True},
                  {"name": "b", "blend": 0.5, "overrides": {"height": {"target": {"type": "constant", "value": 0.35},
                                                                       "jump": jump}}}]
        d = reach_task(phases, [{"from": "a", "to": "b", "when": {"type": "time", "after": 0.5}}], duration=2.0)
        _, log = run(d)
        z_d = log["height/z_d"][:, 0]
        steps = np.abs(np.diff(z_d))
        i = int(np.argmax(log["phase"] == 1))
        if jump:
            assert steps[i - 1] == pytest.approx(0.1, abs=1e-9)
        else:
            assert steps.max() <= 0.1 * DT / 0.5 + 1e-12  # linear blend: 0.1 m over 0.5 s
            assert z_d[i + int(round(0.5 / DT))] == pytest.approx(0.35, abs=1e-12)
        assert log["height/z"][-1, 0] == pytest.approx(0.35, abs=1e-3)


def test_a_constraint_that_becomes_active_starts_where_the_robot_is():
    phases = [{"name": "free", "initial": True, "constraints": ["xy"]},
              {"name": "hold", "constraints": ["xy", "height"],
               "overrides": {"height": {"target": {"type": "constant", "value": 0.3}}}, "blend": 1.0}]
    d = reach_task(phases, [{"from": "free", "to": "hold", "when": {"type": "time", "after": 0.4}}], duration=2.5)
    _, log = run(d)
    i = int(np.argmax(log["phase"] == 1))
    z, z_d = log["height/z"][:, 0], log["height/z_d"][:, 0]
    assert z_d[i] == pytest.approx(z[i], abs=1e-3 * 0.15 + 1e-9)  # starts at the measured height
    assert np.abs(np.diff(z_d[i:])).max() <= (abs(z[i] - 0.3) / 1.0) * DT + 1e-9
    assert z[-1] == pytest.approx(0.3, abs=1e-3)


def test_an_error_phase_ends_the_run_in_failure_with_its_reason():
    phases = [{"name": "wait", "initial": True}, {"name": "timeout", "error": True, "message": "never settled"}]
    impossible = {"type": "error_below", "constraint": "height", "tolerance": 1e-12, "dwell": 10.0}
    d = reach_task(phases, [{"from": "wait", "to": "timeout", "when": {"type": "time", "after": 0.3}},
                            {"from": "wait", "to": "wait", "when": impossible}], duration=3.0)
    _, log = run(d)
    assert len(log["t"]) == int(round(0.3 / DT)) + 1  # ticks 0 .. 0.3 s: the monitor fired after the last
    s = summarize(log)["phases"]
    assert s["outcome"] == "failure" and s["message"] == "never settled"


def test_any_and_all_combine_monitors_and_star_leaves_every_phase():
    phases = [{"name": "a", "initial": True}, {"name": "b"}, {"name": "stop", "final": True}]
    d = reach_task(phases, [
        {"from": "a", "to": "b", "when": {"type": "any", "of": [{"type": "time", "after": 5.0},
                                                               {"type": "time", "after": 0.2}]}},
        {"from": "*", "to": "stop", "when": {"type": "all", "of": [{"type": "time", "after": 0.1},
                                                                  {"type": "threshold", "signal": "xy/z",
                                                                   "index": 0, "above": 0.0}]}},
    ], duration=2.0)
    _, log = run(d)
    # 'a' leaves for 'stop' at 0.1 s (its first matching transition in file order is a -> b at 0.2 s, later)
    assert [e["to"] for e in log.events] == ["stop"]
    assert len(log["t"]) == int(round(0.1 / DT)) + 1


def test_phases_of_a_task_without_phases_change_nothing():
    spec = api.load_task("saved_tasks/laser_cutting.json")
    sim = api.Simulation(spec)
    assert sim.phases is None and "phases" not in sim.stages


@pytest.mark.slow
def test_the_phased_seam_reproduces_fig_4(tmp_path):
    """saved_tasks/seam_following.json in phases (approach in free space until
    the contact is felt, establish 10 N, follow the seam): 10 +- 0.2 N
    settled, no peak above 12 N, and the run ends in its final phase."""
    spec = api.load_task("saved_tasks/seam_following.json")
    if not spec.phases:
        pytest.skip("seam_following.json is not written in phases yet")
    summary = api.run_task(spec, tmp_path, progress=False, plots=False)
    log = np.load(tmp_path / "log.npz")
    names = [p.name for p in spec.phases]
    follow = log["phase"] == names.index("follow")
    for c in ("contact_a", "contact_b"):
        F = log[f"{c}/F_true"][:, 0]
        assert F.max() <= 12.0
        assert np.all(np.abs(F[follow] - 10.0) <= 0.2)
    assert summary["phases"]["outcome"] == "success"
    assert [v["phase"] for v in summary["phases"]["visited"]] == ["approach", "establish", "follow"]


def test_schema_lists_the_monitors():
    schema = json.dumps(api.TaskSpec.model_json_schema())
    for tag in ("error_below", "threshold", "time", '"all"', '"any"'):
        assert tag in schema


# --------------------------------------------------------------------------- monitors on sensing signals

def laser_in_phases(monitor: dict) -> dict:
    """The laser contour task: 'trace' until the monitor fires, then 'done' (final)."""
    d = json.loads((SAVED_TASKS.parent / "saved_tasks" / "contour_following_laser.json").read_text())
    d["phases"] = [{"name": "trace", "initial": True}, {"name": "done", "final": True, "message": "fired"}]
    d["transitions"] = [{"from": "trace", "to": "done", "name": "the monitor", "when": monitor}]
    d["control"]["duration"] = 4.0
    return d


def test_a_monitor_on_an_estimates_sigma_fires_on_the_first_tick_it_is_below():
    """'U/<uncertainty>/sigma' below a value: the run ends at the first tick whose
    logged standard deviation (of the coordinate picked by index) is below it."""
    spec, log = run(laser_in_phases({"type": "threshold", "signal": "U/barrel_geometry/sigma", "index": 2,
                                     "below": 0.01}))
    sd = log["U/barrel_geometry/sigma"][:, 2]  # the radius: prior 3 cm, the laser narrows it
    assert sd[0] == pytest.approx(0.03, rel=1e-6) and (sd < 0.01).any()
    first = int(np.argmax(sd < 0.01))
    assert first > 0 and len(sd) == first + 1  # the run ended there
    assert log.events[-1]["monitor"] == "the monitor" and log.events[-1]["tick"] == first + 1
    assert summarize(log)["phases"]["outcome"] == "success"


def test_a_monitor_on_a_sensor_reading_sees_the_held_sample():
    """'S/<sensor>/y': the latest sample (held between samples at the sensor's
    rate); it fires on the first tick a sample above the value arrives."""
    spec, log = run(laser_in_phases({"type": "threshold", "signal": "S/laser/y", "above": 0.0505}))
    y = log["S/laser/y"][:, 0]  # NaN on ticks without a sample
    first = int(np.flatnonzero(np.nan_to_num(y, nan=-1.0) > 0.0505)[0])
    assert log.events[-1]["tick"] == first + 1


@pytest.mark.parametrize(("signal", "words"), [
    ("S/camera/y", "'camera' is not a sensor (known: laser)"),
    ("S/laser/range", "unknown sensor quantity 'range'; known: y"),
    ("U/barrel/sigma", "'barrel' is not an uncertainty (known: barrel_geometry)"),
    ("U/barrel_geometry/rate", "'barrel_geometry' has no rate: its process model does not estimate one"),
])
def test_sensing_signals_of_a_monitor_are_checked_with_their_path(signal, words):
    d = laser_in_phases({"type": "threshold", "signal": signal, "below": 1.0})
    with pytest.raises(api.TaskError) as exc:
        api.parse_task(d)
    assert [str(i) for i in exc.value.issues] == [f"transitions[0].when.signal: {words}"]


def test_plots_shade_every_phase_visit_in_its_phase_colour():
    """The runner's plots: one shaded span per visit on every panel, from the
    tick the phase starts to the tick it ends, coloured by phase, named on top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from taskspec.solver.run.runner import phase_spans, shade_phases
    d = reach_task(TWO_PHASES, [{"from": "settle", "to": "lower", "when": SETTLED},
                                {"from": "lower", "to": "done", "when": {"type": "time", "after": 1.5}}])
    spec, log = run(d)
    spans = phase_spans(log)
    first_low = int(np.argmax(log["phase"] == 1))
    assert [(n, i) for _, _, n, i in spans] == [("settle", 0), ("lower", 1)]
    assert spans[0][0] == 0.0 and spans[0][1] == pytest.approx(log["t"][first_low], abs=1e-9)
    assert spans[1][1] == pytest.approx(log["t"][-1] + DT, abs=1e-9)
    fig, axes = plt.subplots(2, 1, squeeze=False)
    shade_phases(axes, spans)
    for ax in axes[:, 0]:
        colours = [p.get_facecolor()[:3] for p in ax.patches]
        assert len(ax.patches) == 2 and colours[0] != colours[1]
    assert [t.get_text() for t in axes[0, 0].texts] == ["settle", "lower"]
    plt.close(fig)
    _, plain = run(reach_task([], []), duration=0.1)  # no phases: nothing shaded
    assert phase_spans(plain) == []
