"""A sweep's folder as a table of runs (issue 20, "when the sweeps issue has landed"): ``taskspec gui
--replay SWEEP_DIR`` lists every run with its verdict, and a picked run is replayed: simulated again
from its case file, or built from sweep.json (run i is a pure function of the sweep and i), its log
the one the sweep's run gave. A task file changed since the sweep is refused for the rebuilt runs, not
for those kept as case files."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from taskspec.app.replay.run import ReplayError
from taskspec.app.replay.sweep import SweepBrowser
from taskspec.app.server import run_replay
from taskspec.solver import load_task, simulate
from taskspec.solver.sweep import SweepError, make_sweep, open_sweep, run_sweep

from conftest import free_port

ROOT = Path(__file__).resolve().parent.parent
PEG = ROOT / "saved_tasks" / "templates" / "peg_in_hole.json"


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """Two sweeps of the peg (its approach, 1 s): one keeping every run as a case file, one keeping none (the
    table's runs must then be built from sweep.json). The template is a copy, so a test may change it."""
    base = tmp_path_factory.mktemp("sweeps")
    task = base / "peg.json"
    shutil.copy(PEG, task)
    vary = [("offset_x", "grid(0.004, 0.025)"), ("control.duration", "1.0")]
    kept = make_sweep(task, vary, runs=2, seed=5, worst_count=5)
    run_sweep(kept, base / "kept", workers=1, progress=False)
    none = make_sweep(task, vary, runs=2, seed=5, max_cases=0, worst_count=0)
    run_sweep(none, base / "none", workers=1, progress=False)
    return base, task, none


@pytest.fixture
def server():
    import viser

    s = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield s
    s.stop()


def wait_for(cond, what: str, timeout: float = 300.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def test_the_table_lists_every_run_with_its_verdict(sweeps, server):
    base, _, _ = sweeps
    b = SweepBrowser(server, base / "kept")
    try:
        rows = open_sweep(base / "kept").rows
        assert [r["run"] for r in rows] == ["0", "1", "2", "3"] and all(r["case"] for r in rows)
        table = b.table_markdown().splitlines()
        assert table[0].startswith("| run | success | outcome | phase | offset_x")
        for r, line in zip(rows, table[2:]):
            cells = [c.strip() for c in line.strip("|").split("|")]
            assert cells[0] == r["run"] and cells[1] == ("yes" if r["success"] == "True" else "no")
            assert float(cells[4]) == float(r["offset_x"])
        assert b.picker.options == tuple(b.label(r) for r in rows)
    finally:
        b.stop()


@pytest.mark.parametrize("which", ["kept", "none"])
def test_a_picked_run_replays_the_sweeps_own_run(sweeps, server, which):
    """From the case file ('kept') or built from sweep.json ('none'): the replayed q is the run's, tick by tick."""
    base, _, sweep = sweeps
    b = SweepBrowser(server, base / which)
    try:
        b.picker.value = b.label(b.sweep.row(3))  # the page's pick: the run is simulated in a thread
        wait_for(lambda: b.shown == 3, "run 3's replay")
        ref = simulate(load_task(base / "kept" / "cases" / "run_0000003.json") if which == "kept" else sweep.spec(3)[1])
        assert np.array_equal(b.viewer.main.q, ref["q"])
        assert b.viewer.main.spec.objects == ref.task.spec.objects  # the drawn hole is where the run's was
        first = b.viewer
        b.replay(2)  # another run replaces it: one replay on the page
        assert b.shown == 2 and b.viewer is not first and first._stop.is_set()
        assert float(b.sweep.row(2)["offset_x"]) == pytest.approx(0.025)
    finally:
        b.stop()


def test_a_changed_task_file_keeps_only_the_case_files_replayable(server, tmp_path):
    task = tmp_path / "peg.json"
    shutil.copy(PEG, task)
    vary = [("offset_x", "grid(0.004, 0.025)"), ("control.duration", "0.2")]
    run_sweep(make_sweep(task, vary, runs=1, seed=1, max_cases=0, worst_count=0), tmp_path / "none", workers=1,
              progress=False)
    run_sweep(make_sweep(task, vary, runs=1, seed=1, worst_count=5), tmp_path / "kept", workers=1, progress=False)
    task.write_text(task.read_text().replace('"default": 15,', '"default": 16,', 1))
    b = SweepBrowser(server, tmp_path / "none")
    try:
        with pytest.raises(SweepError, match="changed after the sweep"):
            b.replay(1)
    finally:
        b.stop()
    b = SweepBrowser(server, tmp_path / "kept")  # its runs are case files: replayable whatever the task file
    try:
        assert b.replay(1).main.ticks == int(b.sweep.row(1)["ticks"]) > 0
    finally:
        b.stop()


def test_a_sweep_folder_is_replayed_alone_and_a_bad_one_said(sweeps, tmp_path):
    base, _, _ = sweeps
    with pytest.raises(ReplayError, match="alone"):
        run_replay([str(base / "kept"), str(base / "none")], port=free_port())
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "sweep.json").write_text("{}")
    (bad / "runs.csv").write_text("x,y\n1,2\n")
    with pytest.raises(ReplayError, match="not a readable sweep"):
        run_replay([str(bad)], port=free_port())


def test_open_run_in_the_editors_page_serves_the_replay_beside_it(tmp_path, make_app):
    """'Open run…' in the Task tab: the run's replay on a page of its own (the same token, a port of its own),
    the link in the tab; a folder that is not a run is refused with the reason and nothing is served; a
    second run replaces the first; the editor's stop stops it."""
    import urllib.request

    from taskspec.app.replay.viewer import ReplayViewer
    from taskspec.solver import run_task

    run = tmp_path / "run"
    d = load_task(ROOT / "saved_tasks" / "planar_unfold.json")
    run_task(d, run, duration=0.2, plots=False, progress=False)
    app = make_app()
    s = app.ui
    assert s.open_run(str(tmp_path / "nowhere")) is None
    said = app.state.board.message_for(s)
    assert said.error and "not opened" in said.text and "not a folder" in said.text
    assert app.runs.served is None and s.task.run_link.content == ""
    url = s.open_run(str(run))
    assert url is not None and "?token=" in url
    viewer = app.runs.served
    ticks = len(np.load(run / "log.npz")["t"])
    assert isinstance(viewer, ReplayViewer) and viewer.main.ticks == ticks > 0 and url in s.task.run_link.content
    with urllib.request.urlopen(url, timeout=30) as r:  # the page is served, to a request with the token
        assert r.status == 200
    s.open_run(str(run))  # again: the previous replay's server stops, a new one serves
    assert app.runs.served is not viewer and viewer._stop.is_set()
    port = int(s.task.run_link.content.split("127.0.0.1:")[1].split("/")[0])
    app.stop()
    assert app.runs.served is None
    with pytest.raises(OSError):  # nothing serves the replay's port any more
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5)
