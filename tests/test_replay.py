"""Replay of finished runs (issue "The GUI as a CAD-based task
environment", replay and comparison): a run folder loads back with its task,
or is refused with a sentence that says why; the page's robot at the
slider's tick is the log's q at that tick; the phase strip jumps to a
phase's first tick; Play advances at the chosen speed; a second run is a
ghost whose curves share the plots."""

from __future__ import annotations

import json
import time

import numpy as np
import pinocchio as pin
import pytest

from taskspec.app.replay.run import ReplayError, load_run
from taskspec.app.replay.viewer import ReplayViewer
from taskspec.cli.main import main

from conftest import ROOT, free_port

SEAM = ROOT / "saved_tasks" / "seam_following.json"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The phased seam for 8 s (approach, establish and into follow) on two control modes."""
    base = tmp_path_factory.mktemp("runs")
    a, b = base / "velocity", base / "acceleration"
    assert main(["run", str(SEAM), "--duration", "8", "--out", str(a), "--no-plots"]) == 0
    d = json.loads(SEAM.read_text())
    d["control"]["mode"] = "acceleration"
    variant = base / "seam_acc.json"
    variant.write_text(json.dumps(d))
    assert main(["run", str(variant), "--duration", "8", "--out", str(b), "--no-plots"]) == 0
    return a, b


@pytest.fixture
def viewer(runs):
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    made = []

    def make(*folders):
        v = ReplayViewer(server, [load_run(f) for f in folders])
        made.append(v)
        return v

    yield make
    for v in made:
        v.stop()
    server.stop()


def test_a_run_loads_with_its_task_and_its_phases(runs):
    run = load_run(runs[0])
    assert run.ticks == 8000 and run.q.shape == (8000, run.task.model.nq)
    assert [v.phase for v in run.visits][:2] == ["approach", "establish"]
    assert run.visits[0].first == 0 and run.visits[1].first == run.visits[0].last + 1
    assert run.visits[-1].last == run.ticks - 1


def test_the_robot_at_the_sliders_tick_is_the_logs_q(viewer, runs):
    v = viewer(runs[0])
    run = v.main
    model, data = run.task.model, run.task.model.createData()
    for k in (0, 1234, run.ticks - 1):
        v.slider.value = k  # what a user's drag sets (the server's handler runs as on an update)
        v.show(int(v.slider.value), from_slider=True)
        pin.framesForwardKinematics(model, data, run.q[k])
        assert v.robot_nodes[0], "no robot meshes"
        for h, frame, offset in v.robot_nodes[0]:
            M = data.oMf[model.getFrameId(frame)] * offset
            assert np.allclose(h.position, M.translation, atol=1e-9)
        assert f"tick {k} " in v.time.content


def test_the_phase_strip_jumps_to_a_phases_first_tick(viewer, runs):
    v = viewer(runs[0])
    establish = next(i for i, x in enumerate(v.main.visits) if x.phase == "establish")
    v.jump_to_visit(establish)
    assert v.tick == v.main.visits[establish].first and int(v.slider.value) == v.tick
    assert "phase **establish**" in v.time.content


def test_play_advances_at_the_chosen_speed_and_stops_at_the_end(viewer, runs):
    v = viewer(runs[0])
    v.set_speed(10.0)
    v.show(v.main.ticks - 2000)  # 2 s before the end: 0.2 s of wall time at speed 10
    v.set_playing(True)
    deadline = time.monotonic() + 60.0
    while v.playing and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not v.playing and v.tick == v.main.ticks - 1


def test_two_runs_a_ghost_and_both_curves_in_the_plots(viewer, runs):
    v = viewer(*runs)
    assert len(v.robot_nodes) == 2 and v.robot_nodes[1], "the second run's ghost"
    v.select.value = "contact_a"
    v._remake_plots()
    x, *ys = v.z_plot.data
    n = v._n_curves
    assert n == 4  # z and z_d of each run
    main_z, ghost_z = ys[0], ys[2]
    assert not np.allclose(main_z, ghost_z)  # two modes, two curves
    v.show(3000)
    cursor = v.z_plot.data[1 + n:]
    marked = [np.flatnonzero(np.isfinite(c)) for c in cursor]
    assert all(len(m) == 1 for m in marked) and abs(x[marked[0][0]] - v.main.t[3000]) < 0.01


@pytest.mark.parametrize("spoil, says", [
    ("no folder", "is not a folder"),
    ("no log", "no log.npz"),
    ("no task.json", "older taskspec"),
    ("task edited", "changed after the run"),
    ("another task", "does not belong to this task"),
])
def test_a_folder_that_is_not_a_replayable_run_says_why(runs, tmp_path, spoil, says):
    import shutil

    folder = tmp_path / "run"
    shutil.copytree(runs[0], folder)
    if spoil == "no folder":
        folder = tmp_path / "missing"
    elif spoil == "no log":
        (folder / "log.npz").unlink()
    elif spoil == "no task.json":
        (folder / "task.json").unlink()
    elif spoil == "task edited":
        (folder / "task.json").write_text((folder / "task.json").read_text().replace('"seam_following"', '"x"'))
    else:  # the log of one task beside another task (the planar arm) and its summary
        other = tmp_path / "other"
        assert main(["run", str(ROOT / "saved_tasks" / "planar_unfold.json"), "--duration", "0.1", "--out",
                     str(other), "--no-plots"]) == 0
        shutil.copy(other / "task.json", folder / "task.json")
        s = json.loads((folder / "summary.json").read_text())
        s["task_sha256"] = json.loads((other / "summary.json").read_text())["task_sha256"]
        (folder / "summary.json").write_text(json.dumps(s))
    with pytest.raises(ReplayError, match=says):
        load_run(folder)


def test_the_command_refuses_a_folder_that_is_not_a_run_with_exit_2(tmp_path, capsys):
    assert main(["gui", "--replay", str(tmp_path)]) == 2
    assert "no log.npz" in capsys.readouterr().err
