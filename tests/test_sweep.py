"""Sweeps (``taskspec sweep``): the distributions, the determinism of every run's draws, the
priors, the engines giving one table, resume after a kill, a case file reproducing its row, and
bad input refused before anything is created.

The runs are ``peg_in_hole`` (a 10 s task, ~1 s to run); most tests cut its duration to 1-2 s
(``control.duration`` is a quantity like any other) to keep the suite quick.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from taskspec.cli.main import main
from taskspec.solver import load_task, simulate
from taskspec.solver.sweep import DistError, SweepError, load_sweeps, make_sweep, parse_dist, run_sweep

ROOT = Path(__file__).resolve().parent.parent
PEG = ROOT / "saved_tasks" / "templates" / "peg_in_hole.json"
SEAM_U = ROOT / "saved_tasks" / "seam_following_uncertain.json"
TASKSPEC = Path(sys.executable).with_name("taskspec")
SHORT = ("control.duration", "1.0")
"""[s] the peg's runs cut to its approach phase: enough to tell tables apart, cheap to run"""


def table(out: Path) -> list[dict]:
    """runs.csv without the columns that measure time (the rest must not depend on engine or timing)."""
    with open(out / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_s")
    return rows


def wait_for(cond, timeout: float, what: str, poll: float = 0.1):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        v = cond()
        if v:
            return v
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


# --------------------------------------------------------------------------- distributions and draws


def test_distributions_parse_and_draw_within_their_support():
    rng = np.random.default_rng(0)
    u = parse_dist("uniform(-0.01, 0.02)")
    x = np.array([u.draw(rng, {}) for _ in range(2000)])
    assert x.min() >= -0.01 and x.max() < 0.02 and abs(x.mean() - 0.005) < 0.001
    n = parse_dist("normal(1, 0.5)")
    y = np.array([n.draw(rng, {}) for _ in range(4000)])
    assert abs(y.mean() - 1) < 0.03 and abs(y.std() - 0.5) < 0.03
    t = np.array([n.draw(rng, {}, bounds=(0.9, 1.2)) for _ in range(500)])  # truncated, not clipped
    assert t.min() >= 0.9 and t.max() <= 1.2 and np.mean(t == 0.9) == 0
    assert parse_dist("choice(kinematic, mujoco)").args == ("kinematic", "mujoco")
    assert parse_dist("grid(true, false)").grid_values() == [True, False]
    assert parse_dist("linspace(0.01, 0.02, 3)").grid_values() == [0.01, 0.015, 0.02]
    assert parse_dist("0.5").kind == "fixed"
    ref = parse_dist("normal(0, sigma)", {"sigma"})
    assert ref.refs == ["sigma"] and ref.draw(np.random.default_rng(1), {"sigma": 0.0}) == 0.0


@pytest.mark.parametrize("text, why", [
    ("normal(0, -1)", "sigma must be >= 0"), ("uniform(2, 1)", "lower end 2 > upper end 1"),
    ("gauss(0, 1)", "unknown distribution 'gauss'"), ("uniform(1)", "takes 2 arguments"),
    ("linspace(0, 1, 2.5)", "n must be an integer"), ("choice()", "at least one value"),
    ("normal(0, 1", "not a distribution"), ("uniform(0, nan)", "not a finite number")])
def test_bad_distributions_say_why(text, why):
    with pytest.raises(DistError, match=why):
        parse_dist(text)


def test_every_run_is_a_pure_function_of_its_index_and_the_seed():
    """Two sweeps built separately draw the same values for every index; another seed draws others; the same
    repetition of two grid cells shares its draws (common random numbers)."""
    vary = [("sigma", "grid(0.001, 0.003)"), ("offset_x", "normal(0, sigma)"), ("force", "uniform(3, 8)")]
    a, b = (make_sweep(PEG, vary, runs=5, seed=11) for _ in range(2))
    c = make_sweep(PEG, vary, runs=5, seed=12)
    assert a.total == 10
    for i in range(a.total):
        assert a.draws(i)[0] == b.draws(i)[0]
    assert a.draws(0)[0] != c.draws(0)[0]
    for rep in range(5):  # cell 0 (sigma 1 mm) and cell 1 (3 mm): the same normal, scaled
        v0, v1 = a.draws(rep)[0], a.draws(5 + rep)[0]
        assert v1["offset_x"] == pytest.approx(3 * v0["offset_x"], rel=1e-12) and v0["force"] == v1["force"]
    assert len({a.draws(i)[0]["force"] for i in range(5)}) == 5


def test_truths_are_drawn_from_the_tasks_own_priors():
    """seam_following_uncertain's seam: over 400 runs' tasks the truth offsets have the prior's mean and sigma
    per coordinate (y, z, pitch, yaw), scaled by prior_scale; the sensor is reseeded each run."""
    sw = make_sweep(SEAM_U, [("prior_scale", "2")], runs=400, seed=3, check=False)
    prior = load_task(SEAM_U).uncertainties[0]
    offsets, seeds = [], set()
    for i in range(sw.total):
        _, spec = sw.spec(i)
        o = spec.objects[0].truth.offset
        offsets.append([o.xyz[1], o.xyz[2], o.rpy[1], o.rpy[2]])
        assert o.xyz[0] == 0.0 and o.rpy[0] == 0.0  # coordinates without a prior keep the file's truth
        seeds.add(spec.sensors[0].seed)
    x = np.array(offsets)
    sigma = 2 * np.array(prior.sigma)
    assert np.all(np.abs(x.mean(axis=0)) < 3 * sigma / np.sqrt(len(x)) + 1e-12)
    assert np.allclose(x.std(axis=0), sigma, rtol=0.12)
    assert len(seeds) == 400
    fixed = make_sweep(SEAM_U, [], runs=3, truth="file", noise="fixed", check=False)
    assert fixed.spec(2)[1].objects[0].truth == load_task(SEAM_U).objects[0].truth
    assert fixed.spec(2)[1].sensors[0].seed == load_task(SEAM_U).sensors[0].seed


def test_paths_into_the_task_set_what_they_name():
    sw = make_sweep(SEAM_U, [("estimators.seam_ekf.enabled", "grid(true, false)"), ("sensors.ft.sigma", "0.3"),
                             ("truth.seam.x", "0.004"), ("objects.plane_a.friction", "uniform(0.1, 0.6)")],
                    runs=2, check=False)
    assert sw.cells == 2
    on, off = sw.spec(0)[1], sw.spec(2)[1]
    assert on.estimators[0].enabled and not off.estimators[0].enabled
    assert on.sensors[0].sigma == 0.3 and on.objects[0].truth.offset.xyz[0] == 0.004
    assert 0.1 <= next(o for o in on.objects if o.name == "plane_a").friction <= 0.6


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("args, why", [
    (["--vary", "offst_x=uniform(0,0.01)"], "--vary offst_x: unknown quantity 'offst_x'.*did you mean 'offset_x'"),
    (["--vary", "force=uniform(1,10)"], "--vary force: uniform\\(1, 10\\): 1 is outside force's limits"),
    (["--vary", "offset_x=normal(0,0.02)"], "lies outside offset_x's limits"),
    (["--vary", "offset_x=normal(0,-0.001)"], "sigma must be >= 0"),
    (["--vary", "sensors.ft.sigma=0.1"], "the task has no sensors"),
    (["--vary", "control.dt=uniform(0,0.01)"], "control.dt: Input should be greater than or equal to"),
    (["--vary", "prior_scale=2"], "the task has no uncertainties"),
    (["--kpi", "peak_force.surfac"], "unknown KPI 'peak_force.surfac'; did you mean 'peak_force.surface'"),
    (["--runs", "0"], "--runs: must be an integer from 1"),
    (["--engine", "ray", "--address", "127.0.0.1:1"], "cannot reach the Ray cluster at 127.0.0.1:1"),
])
def test_bad_input_names_the_problem_and_creates_nothing(tmp_path, capsys, args, why):
    import re

    out = tmp_path / "sweep"
    base = ["sweep", str(PEG), "--out", str(out), "--runs", "2"]
    assert main(base + args) == 2
    err = capsys.readouterr().err
    assert re.search(why, err), err
    assert not out.exists()


def test_an_unwritable_or_occupied_folder_is_refused(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["sweep", str(PEG), "--runs", "1", "--out", str(f / "sub")]) == 2
    assert "is a file" in capsys.readouterr().err
    assert main(["sweep", str(PEG), "--runs", "1", "--out", "/proc/taskspec_sweep"]) == 2  # a read-only file system
    assert "cannot write into '/proc'" in capsys.readouterr().err
    full = tmp_path / "full"
    full.mkdir()
    (full / "mine.txt").write_text("keep")
    assert main(["sweep", str(PEG), "--runs", "1", "--out", str(full)]) == 2
    assert "not empty and holds no sweep" in capsys.readouterr().err
    assert (full / "mine.txt").read_text() == "keep"


def test_a_sweep_file_is_checked_with_json_paths(tmp_path):
    bad = {"format": 1, "sweeps": [{"name": "a", "task": str(PEG), "runs": 0},
                                   {"name": "b", "task": str(PEG), "runs": 2, "vary": {"offset_x": "normal(0, -1)"}},
                                   {"name": "c", "task": str(PEG), "runs": 2, "colour": "red"}]}
    p = tmp_path / "study.json"
    p.write_text(json.dumps(bad))
    with pytest.raises(SweepError) as e:
        load_sweeps(p)
    text = str(e.value)
    assert "sweeps[0].runs: Input should be greater than or equal to 1" in text
    assert "sweeps[2].colour: Extra inputs are not permitted" in text
    bad["sweeps"] = bad["sweeps"][1:2]
    p.write_text(json.dumps(bad))
    with pytest.raises(SweepError, match=r"sweeps\[0\].vary.offset_x: normal\(0, -1\): sigma must be >= 0"):
        load_sweeps(p)


# --------------------------------------------------------------------------- engines, resume, cases


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A short sweep run uninterrupted on 2 local workers: the table every other way must reproduce."""
    out = tmp_path_factory.mktemp("ref") / "sweep"
    sw = make_sweep(PEG, [SHORT, ("offset_x", "uniform(-0.02, 0.02)"), ("force", "grid(4, 8)")], runs=3, seed=5)
    r = run_sweep(sw, out, workers=2, progress=False, report=False)
    assert r.complete and r.done == 6
    return out


def test_one_table_on_every_engine_and_worker_count(reference, tmp_path):
    """Local with 1 and 2 workers and Ray (a local runtime, 2 actors) write the same table, row by row."""
    ref = table(reference)
    assert [int(r["run"]) for r in ref] == list(range(6)) and len({r["offset_x"] for r in ref}) == 3  # (cells share draws)
    sw = make_sweep(PEG, [SHORT, ("offset_x", "uniform(-0.02, 0.02)"), ("force", "grid(4, 8)")], runs=3, seed=5)
    run_sweep(sw, tmp_path / "one", workers=1, progress=False, report=False)
    assert table(tmp_path / "one") == ref
    run_sweep(sw, tmp_path / "ray", engine="ray", workers=2, progress=False, report=False)
    assert table(tmp_path / "ray") == ref


def test_parquet_holds_the_csv_table(reference):
    pq = pytest.importorskip("pyarrow.parquet")
    t = pq.read_table(reference / "runs.parquet").to_pylist()
    rows = table(reference)
    assert len(t) == len(rows)
    for a, b in zip(t, rows):
        assert a["run"] == int(b["run"]) and a["offset_x"] == float(b["offset_x"])
        assert a["max_error.height"] == float(b["max_error.height"]) and a["success"] == (b["success"] == "True")


def _sweep_cmd(out: Path) -> list[str]:
    return [str(TASKSPEC), "sweep", str(PEG), "--out", str(out), "--runs", "3", "--seed", "5",
            "--vary", "control.duration=1.0", "--vary", "offset_x=uniform(-0.02, 0.02)", "--vary", "force=grid(4, 8)",
            "--workers", "1", "--quiet"]


def test_resume_after_ctrl_c_and_after_a_kill_gives_the_uninterrupted_table(reference, tmp_path):
    """Ctrl-C stops the sweep with exit 130 and the runs done in the table; a kill -9 of the sweep and its
    workers loses only the run in flight; --resume runs only what is missing, and the final table is the
    uninterrupted one."""
    out = tmp_path / "sweep"
    done = lambda: len(list((out / "runs").glob("r*.json"))) if (out / "runs").is_dir() else 0  # noqa: E731

    p = subprocess.Popen(_sweep_cmd(out), stderr=subprocess.PIPE, text=True, start_new_session=True)
    wait_for(lambda: done() >= 1, 120, "the first run file")
    os.kill(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    n1 = done()
    assert 1 <= n1 < 6 and f"{n1} of 6 runs done" in err
    assert len(table(out)) == n1  # the table of what was done, written on the way out

    p = subprocess.Popen(_sweep_cmd(out) + ["--resume"], stderr=subprocess.PIPE, text=True, start_new_session=True)
    wait_for(lambda: done() >= n1 + 1, 120, "a run file after resuming")
    os.killpg(p.pid, signal.SIGKILL)  # the sweep and its worker, mid-run
    p.communicate(timeout=60)
    n2 = done()
    assert n1 < n2 <= 6
    mtimes = {f.name: f.stat().st_mtime_ns for f in (out / "runs").glob("r*.json")}

    r = subprocess.run(_sweep_cmd(out) + ["--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert table(out) == table(reference)
    assert all((out / "runs" / n).stat().st_mtime_ns == t for n, t in mtimes.items())  # nothing computed twice
    assert not list((out / "runs").glob(".*.tmp"))


def test_resuming_a_different_sweep_is_refused(reference, capsys):
    args = ["sweep", str(PEG), "--out", str(reference), "--runs", "3", "--seed", "6", "--resume",
            "--vary", "control.duration=1.0", "--vary", "offset_x=uniform(-0.02, 0.02)", "--vary", "force=grid(4, 8)"]
    assert main(args) == 2
    assert "holds a different sweep (it differs in seed)" in capsys.readouterr().err
    assert main(args[:-7] + ["--seed", "5"]) == 2  # without --resume: not overwritten
    assert "holds a sweep already (6 of 6 runs done)" in capsys.readouterr().err


def test_a_failed_runs_case_file_reproduces_its_row(tmp_path):
    """A hole 25 mm off is outside the 15 mm spiral: the search fails (error phase 'search_failed'); 4 mm off it
    is found and the peg inserted. The failed run's case file, run by `taskspec run`, gives the row's outcome
    and KPIs exactly."""
    out = tmp_path / "sweep"
    sw = make_sweep(PEG, [("offset_x", "grid(0.004, 0.025)")], runs=1, seed=2)
    r = run_sweep(sw, out, workers=2, progress=False)
    assert r.done == 2 and r.successes == 1
    with open(out / "runs.csv", newline="") as f:
        ok, failed = list(csv.DictReader(f))
    assert ok["success"] == "True" and ok["final_phase"] == "inserted" and 0 < float(ok["time_to_success"]) < 10
    assert failed["success"] == "False" and failed["error_phase"] == "search_failed" and failed["exit_code"] == "3"
    assert failed["case"] == "cases/run_0000001.json"
    case = out / failed["case"]
    run_out = tmp_path / "rerun"
    res = subprocess.run([str(TASKSPEC), "run", str(case), "--out", str(run_out), "--no-plots",
                          "--quiet"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 3, res.stderr
    s = json.loads((run_out / "summary.json").read_text())
    assert s["outcome"] == "failure" and s["ticks"] == int(failed["ticks"])
    assert s["constraints"]["surface"]["max_force"][0] == float(failed["peak_force.surface"])
    assert max(s["constraints"]["lateral"]["max_abs_error"]) == float(failed["max_error.lateral"])
    log = simulate(load_task(case))  # and in-process: the same q, tick by tick
    ref = np.load(run_out / "log.npz")
    assert np.array_equal(log["q"], ref["q"])
    html = (out / "report.html").read_text()
    assert "1/2" in html and "cases/run_0000001.json" in html


def test_requirements_turn_a_finished_run_into_a_failure_with_the_reason():
    """The peg at its defaults is inserted (the task's verdict) but its height error peaks at ~0.1 m (the
    approach from above): a requirement of 1 mm fails it and says by how much; one of 1 m passes."""
    from taskspec.solver.sweep.worker import Worker

    strict = Worker(make_sweep(PEG, [], runs=1, require=["max_error.height <= 0.001"])).run(0)
    assert strict["task_success"] is True and strict["success"] is False
    assert strict["unmet"].startswith("max_error.height = 0.10") and "not <= 0.001" in strict["unmet"]
    assert strict["message"].startswith("requirement not met")
    loose = Worker(make_sweep(PEG, [], runs=1, require=["max_error.height < 1"])).run(0)
    assert loose["success"] is True and loose["unmet"] is None
    with pytest.raises(SweepError, match="--require: 'height < 1' .*unknown KPI|--require: unknown KPI 'height'"):
        make_sweep(PEG, [SHORT], runs=1, require=["height < 1"])
    with pytest.raises(SweepError, match="is not a requirement"):
        make_sweep(PEG, [SHORT], runs=1, require=["max_error.height ~ 1"])


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "saved_tasks" / "sweeps").glob("*.json")))
def test_every_shipped_study_loads_and_builds_its_first_run(name):
    sweeps = load_sweeps(ROOT / "saved_tasks" / "sweeps" / name)
    for s in sweeps:
        assert s.total >= 2 and s.quantities
        values, spec = s.spec(s.total - 1)  # the last cell too
        assert set(values) == {q.name for q in s.quantities}


def test_sigterm_stops_a_sweep_as_ctrl_c_does_with_exit_143(tmp_path):
    out = tmp_path / "sweep"
    p = subprocess.Popen(_sweep_cmd(out), stderr=subprocess.PIPE, text=True, start_new_session=True)
    wait_for(lambda: (out / "runs").is_dir() and any((out / "runs").glob("r*.json")), 120, "the first run file")
    os.kill(p.pid, signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143, err
    done = len(list((out / "runs").glob("r*.json")))
    assert len(table(out)) == done and f"{done} of 6 runs done" in err
