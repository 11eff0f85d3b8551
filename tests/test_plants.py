"""The boundary of the paper's Fig. 1: the controller on its own
(``Controller.step(t, q, qdot, readings) -> Command``) and the robot side
behind the ``Plant`` methods. A loop that has only those public pieces gives
the same ticks as the simulation's in-process path, bit for bit; a reading
the controller cannot use is refused or flagged, never silently used."""

from __future__ import annotations

import math

import numpy as np
import pytest

import taskspec.solver as ts
from taskspec.solver import Controller, Reading, ReadingError
from taskspec.solver.inspect import compile_task, make_plant, shipped_tasks
from taskspec.solver.run.simulation import Simulation

TICKS = 1500
"""per shipped task: long enough to pass the first phase switch of most, short enough for the fast tier"""

FIELDS = ("q", "qdot", "z", "z_d", "error", "F", "F_d", "qddot", "tau")


def _loop(task, ticks):
    """The public loop of the module docstring of taskspec.solver.plants.base."""
    controller, plant = Controller(task), make_plant(task, "kinematic")
    plant.reset()
    out = []
    for n in range(ticks):
        q, qdot = plant.state()
        command = controller.step(n * task.dt, q, qdot, plant.readings())
        plant.apply(command, task.dt)
        r = command.record
        out.append({k: None if getattr(r, k) is None else np.array(getattr(r, k), copy=True) for k in FIELDS}
                   | {"status": int(r.status), "flags": int(r.flags), "phase": r.phase})
    return out


def _sim(task, ticks):
    sim = Simulation(task, plant="kinematic")
    out = []
    for _ in range(ticks):
        r = sim.step()
        out.append({k: None if getattr(r, k) is None else np.array(getattr(r, k), copy=True) for k in FIELDS}
                   | {"status": int(r.status), "flags": int(r.flags), "phase": r.phase})
    return out


@pytest.mark.parametrize("path", [str(p) for p in shipped_tasks()], ids=lambda p: p.rsplit("/", 1)[-1])
def test_the_public_loop_is_the_simulation_bit_for_bit(path):
    task = compile_task(ts.load_task(path))
    ticks = min(TICKS, int(round(task.spec.control.duration / task.dt)))
    a, b = _loop(task, ticks), _sim(task, ticks)
    for n, (x, y) in enumerate(zip(a, b)):
        for k in x:
            if x[k] is None or y[k] is None:
                assert x[k] is None and y[k] is None, (n, k)
            else:
                assert np.array_equal(x[k], y[k]), f"tick {n}: {k} differs: {x[k]} vs {y[k]}"


# ---------------------------------------------------------------- readings


def _sensed_task():
    """The uncertain seam: a force sensor (per row) and the estimator behind it."""
    path = next(p for p in shipped_tasks() if p.name == "seam_following_uncertain.json")
    return compile_task(ts.load_task(path))


def _good_reading(task, controller):
    plant = make_plant(task, "kinematic")
    plant.reset()
    readings = {}
    for _ in range(50):  # until every sensor has delivered
        readings.update(plant.readings())
        q, qdot = plant.state()
        plant.apply(controller.step(plant.n * task.dt, q, qdot, plant.readings()), task.dt)
    return plant, readings


def test_an_unknown_sensor_is_refused_by_name():
    task = _sensed_task()
    c = Controller(task)
    with pytest.raises(ReadingError, match="no_such_sensor"):
        c.step(0.0, task.q0, np.zeros(task.nv), {"no_such_sensor": Reading(np.zeros(1), 0.0)})


def test_a_wrong_shape_is_refused_with_the_expected_one():
    task = _sensed_task()
    c = Controller(task)
    plant, readings = _good_reading(task, Controller(task))
    name = next(iter(readings))
    good = readings[name]
    bad = Reading(np.zeros(good.value.size + 2), 0.0)
    with pytest.raises(ReadingError, match=name):
        c.step(0.0, task.q0, np.zeros(task.nv), {name: bad})


def test_a_stamp_from_the_future_is_refused():
    task = _sensed_task()
    c = Controller(task)
    plant, readings = _good_reading(task, Controller(task))
    name = next(iter(readings))
    with pytest.raises(ReadingError, match="after the tick"):
        c.step(0.0, task.q0, np.zeros(task.nv), {name: Reading(readings[name].value, 1.0)})


def test_a_nan_reading_flags_the_tick_and_holds_the_last_one():
    task = _sensed_task()
    c = Controller(task)
    plant, readings = _good_reading(task, c)
    name = next(iter(readings))
    q, qdot = plant.state()
    t = plant.n * task.dt
    held = None if c.F_m is None else c.F_m.copy()
    cmd = c.step(t, q, qdot, {name: Reading(np.full_like(readings[name].value, math.nan), t)})
    assert cmd.record.flags & ts.Flag.READING
    assert np.all(np.isfinite(cmd.x if cmd.tau is None else cmd.tau))
    if held is not None:
        assert np.array_equal(c.F_m, held)


def test_a_missing_due_reading_flags_the_tick():
    task = _sensed_task()
    c = Controller(task)
    plant, _ = _good_reading(task, c)
    q, qdot = plant.state()
    cmd = c.step(plant.n * task.dt, q, qdot, {})
    assert cmd.record.flags & ts.Flag.READING


def test_a_wrong_state_size_is_refused():
    task = _sensed_task()
    c = Controller(task)
    with pytest.raises(ValueError, match="nq"):
        c.step(0.0, np.zeros(task.model.nq + 1), np.zeros(task.nv), {})
