"""Reliability of `taskspec run` and its outputs (issue 21): exit codes that
tell failure, signals and full disks that never fake a result, no stale file
taken for this run's, bounded summaries, truthful errors per constraint
("no reading", "never active"), plot names that cannot collide, writers
that stay under the loader's limit, `analyze --at` in range, `frames`.

Every reproduction of the issue is a test here. The signal tests run
`taskspec run` as a process and wait on its state (the first progress line,
the process's end), never on a fixed time."""

from __future__ import annotations

import copy
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, panda, task_dict
from taskspec.cli import main
from taskspec.solver import api
from taskspec.solver.inspect import compile_task
from taskspec.solver.run import outputs, plots as plots_mod, runner
from taskspec.solver.run.signals import SignalGuard
from taskspec.solver.run.summary import MAX_LISTED

GEOMETRIC = ROOT / "saved_tasks" / "seam_following_geometric.json"
SEAM = ROOT / "saved_tasks" / "seam_following.json"
LASER = ROOT / "saved_tasks" / "contour_following_laser.json"
MISMATCH = ROOT / "saved_tasks" / "seam_following_mismatch.json"
TASKSPEC = Path(sys.executable).with_name("taskspec")
DT = 0.002


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return code, cap.out, cap.err


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def write(tmp_path: Path, data: dict, name: str = "task.json") -> Path:
    f = tmp_path / name
    f.write_text(json.dumps(data))
    return f


def seam_timing_out(after: float = 0.05) -> dict:
    """The shipped seam with its approach time-out brought forward: it ends in its error phase."""
    d = json.loads(SEAM.read_text())
    [tr] = [t for t in d["transitions"] if t.get("name") == "no contact within 20 s"]
    tr["when"]["after"] = after
    return d


def reach(phases, transitions, duration=0.5) -> dict:
    """The hand's height and x, y held; phases as given."""
    return task_dict(
        robots=[panda()], objects=[{"name": "table"}, {"name": "tool", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "w", "object": "table"}, {"name": "ee", "object": "tool"}],
        constraints=[
            {"name": "height", "f1": "w", "f2": "ee", "coords": ["z"], "target": {"type": "constant", "value": 0.45}},
            {"name": "xy", "f1": "w", "f2": "ee", "coords": ["x", "y"],
             "target": {"type": "constant", "value": [0.3, 0.0]}},
        ],
        control={"dt": DT, "duration": duration}, phases=copy.deepcopy(phases), transitions=copy.deepcopy(transitions))


# --------------------------------------------------------------------------- exit codes and the outcome line


def test_success_exits_0_with_the_outcome_line(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "run", GEOMETRIC, "--duration", 0.02, "--out", tmp_path, "--no-plots")
    s = summary(tmp_path)
    assert code == 0 and s["outcome"] == "ok" and s["exit_code"] == 0 and s["complete"] is True
    assert s["outcome_line"] == "ok: 20 ticks (0.02 s simulated)" and s["outcome_line"] in out


def test_an_error_phase_exits_3_naming_the_phase_and_its_message(tmp_path, capsys):
    """The issue: a phased run that ended in its error phase exited 0 and printed nothing."""
    code, _, err = run_cli(capsys, "run", write(tmp_path, seam_timing_out()), "--out", tmp_path / "o", "--no-plots")
    s = summary(tmp_path / "o")
    assert code == 3 and s["outcome"] == "failure" and s["exit_code"] == 3
    assert s["phases"]["outcome"] == "failure"
    assert "failure: the run ended in error phase 'no_contact'" in err and "no contact within 20 s" in err, err
    assert s["outcome_line"] in err and "no_contact" in s["reason"]


def test_the_seam_approach_time_out_says_what_happened():
    """The shipped seam said "contact lost while following the seam" when the approach timed out."""
    for spec in (api.load_task(SEAM), api.instantiate(ROOT / "saved_tasks" / "templates" / "seam_following.json")):
        phases = {p.name: p for p in spec.phases}
        [timeout] = [t for t in spec.transitions if t.name == "no contact within 20 s"]
        assert timeout.from_ == "approach" and phases[timeout.to].error
        assert "following" not in phases[timeout.to].message and "no contact" in phases[timeout.to].message
        assert phases["lost_contact"].message == "contact lost while following the seam"


def test_a_final_phase_exits_0_and_says_which(tmp_path, capsys):
    d = reach([{"name": "hold", "initial": True}, {"name": "done", "final": True, "message": "held"}],
              [{"from": "hold", "to": "done", "when": {"type": "time", "after": 0.1}}])
    code, out, _ = run_cli(capsys, "run", write(tmp_path, d), "--out", tmp_path / "o", "--no-plots")
    s = summary(tmp_path / "o")
    assert code == 0 and s["outcome"] == "ok"
    assert "ok: the run ended in final phase 'done' at t = 0.102 s" in out and "held" in s["outcome_line"]


def test_a_phased_run_cut_short_exits_0_and_says_it_reached_no_final_phase(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "run", SEAM, "--duration", 0.02, "--out", tmp_path, "--no-plots")
    s = summary(tmp_path)
    assert code == 0 and s["outcome"] == "ok" and s["phases"]["outcome"] == "incomplete"
    assert "in phase 'approach', before any final or error phase" in out


def test_bad_input_exits_2(tmp_path, capsys):
    d = json.loads(GEOMETRIC.read_text())
    d["constraints"][3]["target"]["period"] = 0
    code, _, err = run_cli(capsys, "run", write(tmp_path, d), "--out", tmp_path / "o")
    assert code == 2 and "constraints[3].target.period" in err


# --------------------------------------------------------------------------- signals, as a process


def _start(out: Path, *extra) -> subprocess.Popen:
    return subprocess.Popen([str(TASKSPEC), "run", str(GEOMETRIC), "--duration", "120", "--out", str(out),
                             "--progress", "lines", *map(str, extra)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def _wait_for_progress(proc: subprocess.Popen) -> str:
    """Read stderr until the first progress line (ticks are being done), or the process ends."""
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if line.startswith("progress:"):
            return "".join(seen)
    raise AssertionError(f"the run ended before any progress line: {''.join(seen)}")


def _stale_outputs(out: Path) -> None:
    """What a previous run would have left: an 'ok' summary that lists a plot, its log and the plot."""
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({"task": "old", "outcome": "ok", "files": ["old_plot.png", "log.csv"]}))
    (out / "old_plot.png").write_bytes(b"\x89PNG old")
    (out / "log.csv").write_text("t\n0\n")
    (out / "notes.txt").write_text("the user's own file")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_writes_the_log_so_far_and_says_interrupted(tmp_path, sig, code):
    """SIGTERM and SIGHUP killed a run with no output at all, and the previous run's 'ok' summary stayed."""
    out = tmp_path / "o"
    _stale_outputs(out)
    proc = _start(out, "--no-plots")
    try:
        _wait_for_progress(proc)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == code, stderr
    s = summary(out)
    name = signal.Signals(sig).name
    assert s["outcome"] == "interrupted" and s["signal"] == name and s["exit_code"] == code
    assert f"interrupted: interrupted by {name}" in stderr and s["outcome_line"] in stderr
    log = np.load(out / "log.npz")
    assert s["ticks"] == len(log["t"]) >= 6000 > 0 and all(np.isfinite(log[k]).all() for k in log.files)
    assert (out / "log.csv").read_text().count("\n") == s["ticks"] + 1
    assert sorted(p.name for p in out.iterdir()) == ["log.csv", "log.npz", "notes.txt", "summary.json", "task.json"]
    assert "Traceback" not in stderr


def test_ctrl_c_once_the_first_plot_stands_never_leaves_ok_as_a_process(tmp_path):
    """The issue's reproduction as a process: SIGINT as soon as the first PNG is in the folder. The exit
    code and the summary agree whichever way the race goes (plots done first: 0 and ok)."""
    out = tmp_path / "o"
    proc = subprocess.Popen([str(TASKSPEC), "run", str(GEOMETRIC), "--duration", "3", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        while proc.poll() is None and not list(out.glob("*.png")):
            time.sleep(0.01)  # polling the folder's state, not a fixed wait
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    s = summary(out)
    assert "Traceback" not in stderr
    assert (proc.returncode, s["outcome"], s["exit_code"]) in ((130, "interrupted", 130), (0, "ok", 0)), stderr
    if proc.returncode == 130:
        assert s["outcome_of_run"] == "ok" and s["complete"] is False and s["signal"] == "SIGINT"
        assert all((out / f).exists() for f in s["files"]) and not any((out / f).exists() for f in s["not_written"])
    assert not list(out.glob(".*"))


def test_a_signal_during_the_plots_does_not_leave_ok(tmp_path, capsys, monkeypatch):
    """Ctrl-C while the plots were drawn exited 130 but left "outcome": "ok"."""
    original = plots_mod.save_figure
    saved = []

    def save_then_ctrl_c(fig, path):
        saved.append(original(fig, path))
        if len(saved) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # handled by taskspec run's guard: raised in the plots
        return saved[-1]

    monkeypatch.setattr(plots_mod, "save_figure", save_then_ctrl_c)
    code, _, err = run_cli(capsys, "run", GEOMETRIC, "--duration", 0.05, "--out", tmp_path)
    s = summary(tmp_path)
    assert code == 130 and s["outcome"] == "interrupted" and s["signal"] == "SIGINT" and s["exit_code"] == 130
    assert s["outcome_of_run"] == "ok" and "while writing the outputs" in s["reason"]
    assert s["complete"] is False and s["files"] == sorted(["log.npz", "task.json", "log.csv"] + [p.name for p in saved])
    assert set(s["not_written"]) and not set(s["not_written"]) & set(s["files"])
    assert not list(tmp_path.glob(".*"))  # no temporary file left
    assert "interrupted" in err


def test_a_second_signal_while_the_log_is_written_loses_nothing(tmp_path, capsys, monkeypatch):
    """A second Ctrl-C within 0.2 s of the first lost the whole log."""
    from taskspec.solver.run.simulation import Simulation

    step = Simulation.step

    def sigterm_at_tick_100(self):
        if self.n == 100:
            os.kill(os.getpid(), signal.SIGTERM)
        return step(self)

    real_npz = outputs.npz_arrays

    def second_signal_inside_the_write(log):
        os.kill(os.getpid(), signal.SIGINT)  # arrives while log.npz is being written
        return real_npz(log)

    monkeypatch.setattr(Simulation, "step", sigterm_at_tick_100)
    monkeypatch.setattr(outputs, "npz_arrays", second_signal_inside_the_write)
    code, _, err = run_cli(capsys, "run", GEOMETRIC, "--duration", 1.0, "--out", tmp_path, "--no-plots")
    s = summary(tmp_path)
    assert code == 143 and s["signal"] == "SIGTERM" and s["outcome"] == "interrupted"
    assert len(np.load(tmp_path / "log.npz")["t"]) == s["ticks"] == 100
    assert "SIGINT" in s["interrupted_again"] and s["files"] == ["log.npz", "task.json"] and s["not_written"] == ["log.csv"]
    assert "interrupted by SIGTERM at tick 100" in err


def test_the_guard_holds_a_signal_and_then_lets_it_through():
    with SignalGuard(notice=False) as guard:
        guard.hold()
        os.kill(os.getpid(), signal.SIGTERM)
        assert guard.received == [signal.SIGTERM]  # held: nothing raised
        guard.release()
        with pytest.raises(KeyboardInterrupt) as e:
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0)  # a bytecode boundary for the handler
        assert e.value.signum == signal.SIGHUP and guard.holding  # raised once, then holding by itself
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


# --------------------------------------------------------------------------- stale outputs and full disks


def test_a_new_run_moves_the_previous_outputs_out_of_the_way(tmp_path, capsys):
    out = tmp_path / "o"
    _stale_outputs(out)
    (out / "summary.json").write_text(json.dumps({"files": ["../outside.png", "/etc/hosts", ".hidden.png", 7]}))
    (tmp_path / "outside.png").write_text("not the run's")
    code, _, _ = run_cli(capsys, "run", GEOMETRIC, "--duration", 0.02, "--out", out, "--no-plots")
    assert code == 0
    # old_plot.png is no longer listed by the summary there: not taskspec's to remove
    assert sorted(p.name for p in out.iterdir()) == ["log.csv", "log.npz", "notes.txt", "old_plot.png", "summary.json",
                                                     "task.json"]
    assert (tmp_path / "outside.png").exists() and (out / "notes.txt").read_text() == "the user's own file"
    assert Path("/etc/hosts").exists()


def _full_disk_at(monkeypatch, target: str):
    def no_space(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(outputs, target, no_space)


def test_a_full_disk_before_any_summary_leaves_the_previous_outputs_whole(tmp_path, capsys, monkeypatch):
    out = tmp_path / "o"
    assert main(["run", str(GEOMETRIC), "--duration", "0.02", "--out", str(out), "--no-plots"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    _full_disk_at(monkeypatch, "npz_arrays")
    code, _, err = run_cli(capsys, "run", GEOMETRIC, "--duration", 0.03, "--out", out, "--no-plots")
    assert code == 2 and "No space left on device" in err and "previous run's outputs are left as they were" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_full_disk_later_leaves_a_partial_set_marked_so(tmp_path, capsys, monkeypatch):
    """A disk that filled during a re-run mixed the new summary with the previous log.csv."""
    out = tmp_path / "o"
    assert main(["run", str(GEOMETRIC), "--duration", "0.02", "--out", str(out), "--no-plots"]) == 0
    _full_disk_at(monkeypatch, "write_csv")
    code, _, err = run_cli(capsys, "run", GEOMETRIC, "--duration", 0.03, "--out", out, "--no-plots")
    s = summary(out)
    assert code == 2 and "No space left on device" in err and "partial" in err
    assert s["complete"] is False and "No space left on device" in s["write_error"] and s["ticks"] == 30
    assert s["files"] == ["log.npz", "task.json"] and s["not_written"] == ["log.csv"]
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "summary.json", "task.json"]  # no old log.csv


# --------------------------------------------------------------------------- bounded work


def test_a_transition_every_tick_keeps_the_summary_small(tmp_path):
    """A transition every tick for 60 s wrote a 15 MB summary.json."""
    d = reach([{"name": "a", "initial": True}, {"name": "b"}],
              [{"from": "a", "to": "b", "when": {"type": "time", "after": 0.0}},
               {"from": "b", "to": "a", "when": {"type": "time", "after": 0.0}}], duration=3.0)
    log = runner.simulate(api.parse_task(d), progress=False)
    n = len(log.events)
    assert n > 1000
    s = outputs.write_outputs(log, tmp_path, plots=False)
    ph = s["phases"]
    assert len(ph["events"]) == MAX_LISTED and ph["events_total"] == n and ph["events_left_out"] == n - MAX_LISTED
    assert ph["events"][-1] == log.events[-1] and len(ph["visited"]) == MAX_LISTED
    assert ph["time_in_phase"]["a"]["visits"] + ph["time_in_phase"]["b"]["visits"] == ph["visited_total"]
    assert (tmp_path / "summary.json").stat().st_size < 200_000


@pytest.mark.parametrize("at", ["1e300", "-1", "nan", "inf", "3.5"])
def test_analyze_refuses_a_time_outside_the_run(capsys, at):
    """`taskspec analyze --at 1e300` hung."""
    code, _, err = run_cli(capsys, "analyze", ROOT / "saved_tasks" / "redundant_height.json", "--at", at)
    assert code == 2 and "--at" in err and "[0, " in err


def test_analyze_at_a_time_inside_the_run(capsys):
    code, out, _ = run_cli(capsys, "analyze", ROOT / "saved_tasks" / "redundant_height.json", "--at", "0.01")
    assert code == 0 and "at t = 0.010 s" in out


def test_instantiate_refuses_to_write_a_file_the_loader_would_refuse(tmp_path, capsys, monkeypatch):
    from taskspec.cli import templates as cli_templates

    tpl = ROOT / "saved_tasks" / "templates" / "seam_following.json"
    size = len(api.dumps(api.instantiate(tpl)).encode())
    monkeypatch.setattr(cli_templates, "MAX_FILE_BYTES", size - 1)
    code, out, err = run_cli(capsys, "instantiate", tpl, "-o", tmp_path / "x.json")
    assert code == 2 and "the loader would refuse it" in err and not (tmp_path / "x.json").exists()
    code, out, err = run_cli(capsys, "instantiate", tpl)
    assert code == 2 and out == ""
    monkeypatch.setattr(cli_templates, "MAX_FILE_BYTES", size)
    assert run_cli(capsys, "instantiate", tpl, "-o", tmp_path / "x.json")[0] == 0
    assert api.load_task(tmp_path / "x.json").name == "seam_following"


# --------------------------------------------------------------------------- truthful errors per constraint


def test_a_measured_constraint_without_a_reading_is_no_reading_not_error_0(tmp_path, capsys):
    """A measured_by constraint whose sensor never delivers was reported as error 0."""
    d = json.loads(LASER.read_text())
    d["sensors"][0]["max_range"] = 0.1  # the barrel is farther: the laser never returns
    code, out, _ = run_cli(capsys, "run", write(tmp_path, d), "--duration", 0.1, "--out", tmp_path / "o", "--no-plots")
    c = summary(tmp_path / "o")["constraints"]["standoff"]
    assert code == 0
    assert c["status"] == "no reading" and c["final_abs_error"] == [None] and c["max_abs_error"] == [None]
    assert c["reading_ticks"] == 0 and c["measured_by"] == "laser"
    assert "standoff                 no reading" in out
    log = np.load(tmp_path / "o" / "log.npz")
    assert log["standoff/no_reading"].all() and log["standoff/no_reading"].shape == (100, 1)


def test_a_measured_constraint_counts_only_ticks_with_a_reading(tmp_path, capsys):
    d = json.loads(LASER.read_text())
    log = runner.simulate(api.parse_task(d), duration=0.1, progress=False)
    c = outputs.write_outputs(log, tmp_path, plots=False)["constraints"]["standoff"]
    read = ~log.unread[:, log.task.constraint("standoff").rows][:, 0]
    assert c["status"] == "ok" and c["reading_ticks"] == int(read.sum()) and 0 < read.sum() < len(read)
    err = np.abs(log["standoff/error"][:, 0])
    assert c["max_abs_error"][0] == pytest.approx(err[read].max())


def test_a_constraint_no_phase_activates_is_never_active(tmp_path, capsys):
    d = reach([{"name": "only", "initial": True, "constraints": ["height"]}], [], duration=0.05)
    code, out, _ = run_cli(capsys, "run", write(tmp_path, d), "--out", tmp_path / "o", "--no-plots")
    s = summary(tmp_path / "o")["constraints"]
    assert code == 0 and s["xy"]["status"] == "never active" and s["xy"]["max_abs_error"] == [None, None]
    assert s["xy"]["active_ticks"] == 0 and s["height"]["status"] == "ok" and s["height"]["active_ticks"] == 25
    assert "xy                       never active" in out


# --------------------------------------------------------------------------- plot names


def test_plot_names_cannot_collide(tmp_path, capsys):
    """A constraint named `forces` had its plot overwritten by the contact-forces figure."""
    text = MISMATCH.read_text().replace('"contact_a', '"forces').replace('"along_seam_b', '"-Forces')
    f = tmp_path / "t.json"
    f.write_text(text)
    code, _, _ = run_cli(capsys, "run", f, "--duration", 0.02, "--out", tmp_path / "o")
    s = summary(tmp_path / "o")
    assert code == 0
    assert s["plots"]["forces.png"] == "contact forces"
    assert s["plots"]["constraint_forces.png"] == "constraint forces"
    assert s["plots"]["constraint_-Forces.png"] == "constraint -Forces"
    assert len(s["plots"]) == len(set(n.lower() for n in s["plots"])) == 5
    for name in s["plots"]:
        assert (tmp_path / "o" / name).read_bytes()[:4] == b"\x89PNG" and name in s["files"]


def test_plot_names_of_an_estimator_and_a_constraint_of_its_name():
    d = json.loads((ROOT / "saved_tasks" / "seam_following_uncertain.json").read_text())
    est = d["estimators"][0]["name"]
    text = json.dumps(d).replace('"contact_a"', f'"estimator_{est}"')
    names = plots_mod.plot_names(compile_task(api.parse_task(text)))
    assert names.estimators[est] == f"estimator_{est}.png"
    assert names.constraints[f"estimator_{est}"] == f"constraint_estimator_{est}.png"


# --------------------------------------------------------------------------- taskspec frames


def test_frames_lists_joints_with_limits_and_frames(capsys):
    code, out, _ = run_cli(capsys, "frames", "panda")
    assert code == 0
    assert "panda_joint4" in out and "-3.072" in out and "-0.0698" in out and "effort 87" in out
    assert "panda_hand_tcp" in out and "end effector panda_hand_tcp" in out


def test_frames_as_json_and_an_unknown_robot(capsys):
    code, out, _ = run_cli(capsys, "frames", "example-robot-data:ur5", "--json")
    d = json.loads(out)
    assert code == 0 and [j["name"] for j in d["joints"]][:2] == ["shoulder_pan_joint", "shoulder_lift_joint"]
    assert any(f["name"] == "tool0" for f in d["frames"])
    code, _, err = run_cli(capsys, "frames", "pandaa")
    assert code == 2 and "panda" in err


@pytest.mark.slow
def test_instantiate_refuses_a_real_template_that_expands_past_the_limit(tmp_path, capsys):
    """A 9.5 MiB template whose description expands to 16.2 MiB: refused, nothing written."""
    d = json.loads((ROOT / "saved_tasks" / "templates" / "seam_following.json").read_text())
    d["description"] = "{=pi:.15f}" * 1_000_000
    tpl = write(tmp_path, d, "big.json")
    code, out, err = run_cli(capsys, "instantiate", tpl, "-o", tmp_path / "out.json")
    assert code == 2 and "MiB" in err and not (tmp_path / "out.json").exists()
