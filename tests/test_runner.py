"""`taskspec run`: what it writes, how it fails, and that it is deterministic."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from taskspec.cli import main
from taskspec.solver.spec.taskfile import dumps, load_task

ROOT = Path(__file__).resolve().parent.parent
GEOMETRIC = ROOT / "saved_tasks" / "seam_following_geometric.json"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["run", str(GEOMETRIC), "--out", str(out), "--duration", "2.0"]) == 0
    return out


def test_log_arrays_and_shapes(run_dir):
    log = np.load(run_dir / "log.npz")
    T = 2000
    assert log["t"].shape == (T,)
    np.testing.assert_allclose(np.diff(log["t"]), 0.001)
    assert log["q"].shape == (T, 7)  # fingers locked: 7 joints left
    assert log["qdot"].shape == (T, 7)
    for name, k in (("contact_a", 1), ("contact_b", 1), ("perpendicular", 2), ("along_seam", 2)):
        assert log[f"{name}/z"].shape == (T, k)
        assert log[f"{name}/z_d"].shape == (T, k)
    assert log["solver/time_us"].shape == (T,)
    assert log["solver/status"].shape == (T,)
    assert np.all(log["solver/time_us"] > 0)


def test_log_is_consistent_with_integration(run_dir):
    """Row n+1's q is row n's q integrated with row n's qdot over dt."""
    import pinocchio as pin

    from taskspec.solver.compile.task import compile_task

    task = compile_task(load_task(GEOMETRIC))
    log = np.load(run_dir / "log.npz")
    for n in (0, 500, 1998):
        q_next = pin.integrate(task.model, log["q"][n], log["qdot"][n] * 0.001)
        np.testing.assert_allclose(q_next, log["q"][n + 1], atol=1e-12)


def test_summary_contents(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["ticks"] == 2000
    c = s["constraints"]["contact_a"]
    log = np.load(run_dir / "log.npz")
    err = np.abs(log["contact_a/z"] - log["contact_a/z_d"])
    assert c["final_abs_error"][0] == pytest.approx(err[-1, 0])
    assert c["max_abs_error"][0] == pytest.approx(err.max())
    assert s["solver"]["tick_us_median"] > 0
    assert s["solver"]["tick_us_p99"] >= s["solver"]["tick_us_median"]
    assert s["solver"]["non_optimal_ticks"] == 0
    # the factor is the simulated time over the wall time (a speed: the bench's to judge, not a test's)
    assert s["realtime_factor"] == pytest.approx(s["duration_s"] / s["wall_s"], rel=1e-6)


def test_csv_matches_npz(run_dir):
    with open(run_dir / "log.csv") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header[0] == "t"
    assert "contact_a/z[z]" in header and "perpendicular/z_d[beta]" in header
    assert len(rows) == 2001
    log = np.load(run_dir / "log.npz")
    j = header.index("along_seam/z[x]")
    assert float(rows[1500][j]) == pytest.approx(log["along_seam/z"][1499, 0], rel=1e-8)


def test_plots_written(run_dir):
    for name in ("contact_a", "perpendicular", "along_seam"):
        data = (run_dir / f"{name}.png").read_bytes()
        assert data[:4] == b"\x89PNG"


def test_headless_runs_are_identical(tmp_path):
    for d in ("a", "b"):
        assert main(["run", str(GEOMETRIC), "--out", str(tmp_path / d), "--duration", "0.5", "--no-plots"]) == 0
    a, b = np.load(tmp_path / "a" / "log.npz"), np.load(tmp_path / "b" / "log.npz")
    for key in a.files:
        if key != "solver/time_us":
            assert np.array_equal(a[key], b[key]), key


def test_bad_file_exits_2_with_the_path(tmp_path, capsys):
    data = json.loads(GEOMETRIC.read_text())
    data["constraints"][3]["target"]["period"] = 0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "constraints[3].target.period" in err
    assert not (tmp_path / "o").exists()


def test_unknown_frame_exits_2(tmp_path, capsys):
    data = json.loads(GEOMETRIC.read_text())
    data["objects"][2]["parent"] = "panda/no_such_link"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["run", str(bad)]) == 2
    assert "objects[2].parent" in capsys.readouterr().err


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.json")]) == 2
    assert "nope.json" in capsys.readouterr().err


def test_quiet_when_not_a_tty(tmp_path, capsys):
    assert main(["run", str(GEOMETRIC), "--out", str(tmp_path), "--duration", "0.2", "--no-plots"]) == 0
    captured = capsys.readouterr()
    assert "it/s" not in captured.err and "tick/s" not in captured.err
    assert "outputs in" in captured.out


def test_round_trip_of_the_shipped_file():
    assert dumps(load_task(GEOMETRIC)) == GEOMETRIC.read_text()
