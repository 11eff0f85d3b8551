"""The paper's seam-following experiment (Sec. VI, Fig. 4), checked from the
runner's log on disk: force constraints through stiffness converge to 10 N,
stay there while b moves along the seam, never overshoot to 12 N, and keep
the tool perpendicular; the same with a mismatched world (k_real = 1.5 k,
planes 3 mm off, sensor noise 0.2 N)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from taskspec.solver.run.runner import run_task
from taskspec.solver.spec.taskfile import load_task

pytestmark = pytest.mark.slow  # the seam of the paper's Fig. 4 for 10-20 s of simulated time


ROOT = Path(__file__).resolve().parent.parent
TASKS = ROOT / "saved_tasks"


def _run(name: str, out: Path):
    summary = run_task(load_task(TASKS / f"{name}.json"), out, progress=False)
    log = dict(np.load(out / "log.npz"))
    log["_out"] = out
    return log, summary


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    return _run("seam_following", tmp_path_factory.mktemp("seam"))


@pytest.fixture(scope="module")
def mismatch(tmp_path_factory):
    return _run("seam_following_mismatch", tmp_path_factory.mktemp("seam_mm"))


def _window(log, a, b):
    t = log["t"]
    return (t >= a) & (t <= b)


def _phase(log, summary, name):
    names = [v["phase"] for v in summary["phases"]["visited"]]
    assert name in names
    spec = load_task(TASKS / "seam_following.json")
    return log["phase"] == [p.name for p in spec.phases].index(name)


def test_timeline_of_the_paper(nominal):
    """The paper's timeline as phases: free space until both contacts feel
    0.5 N, establish 10 N until it held for 2 s, follow the seam for 30 s,
    then done (success)."""
    log, summary = nominal
    t = log["t"]
    ph = summary["phases"]
    assert [v["phase"] for v in ph["visited"]] == ["approach", "establish", "follow"]
    assert ph["outcome"] == "success"
    approach, follow = _phase(log, summary, "approach"), _phase(log, summary, "follow")
    for c in ("contact_a", "contact_b"):
        assert np.all(log[f"{c}/F_d"][:, 0] == 10.0)
        # free space at the start: the tool starts 1-2 cm away
        z0 = log[f"{c}/z"][0, 0]
        assert 0.01 <= z0 <= 0.02
        # the approach ends when the contacts are felt (> 0.5 N), not before
        F = log[f"{c}/F"][:, 0]
        last = np.nonzero(approach)[0][-1]
        assert F[last] > 0.5 and np.all(F[: last - 50] < 0.5)
    # b follows a sine along the seam for 30 s in 'follow': period 10 s, amplitude 2 cm
    xd = log["along_seam_b/z_d"][:, 0]
    assert xd[follow].max() - xd[follow].min() == pytest.approx(0.04, abs=1e-4)
    assert np.ptp(xd[~follow]) == 0.0
    assert follow.sum() * 0.001 == pytest.approx(30.0, abs=0.002)
    assert t[-1] == pytest.approx(t[np.nonzero(follow)[0][0]] + 30.0, abs=0.002)


def test_forces_converge_and_hold_noise_free(nominal):
    log, summary = nominal
    follow = _phase(log, summary, "follow")
    for c in ("contact_a", "contact_b"):
        F = log[f"{c}/F_true"][:, 0]
        assert np.all(np.abs(F[follow] - 10.0) <= 0.2), (c, F[follow].min(), F[follow].max())
        assert F.max() < 12.0
        # no overshoot on contact (first-order force loop, K_PF = 10/s)
        assert F.max() < 10.05


def test_tool_stays_perpendicular(nominal):
    log, summary = nominal
    e = log["perpendicular/error"][~_phase(log, summary, "approach")]
    assert np.abs(e).max() < 1e-3


def test_b_tracks_the_seam_motion(nominal):
    log, summary = nominal
    e = log["along_seam_b/error"][_phase(log, summary, "follow"), 0]
    assert np.abs(e).max() < 1e-3


def test_contact_is_unilateral_and_follows_stiffness(nominal):
    """F_true = k max(0, -z): zero in free space, k * penetration in contact."""
    log, _ = nominal
    z = log["contact_a/z"][:, 0]
    F = log["contact_a/F_true"][:, 0]
    assert np.all(F[z > 0] == 0.0)
    inside = z < 0
    assert inside.any()
    np.testing.assert_allclose(F[inside], -1e4 * z[inside], rtol=1e-12)


def test_approach_speed_is_clamped(nominal):
    """max_rate = 1 cm/s bounds the approach in phase 'approach'; the tool
    never moves towards a plane faster than that."""
    log, summary = nominal
    z = log["contact_a/z"][:, 0]
    speed = -np.diff(z) / 0.001
    approach = _phase(log, summary, "approach")[:-1]
    assert speed[approach].max() <= 0.01 + 1e-9
    assert speed[approach].max() > 0.009  # it did approach at that speed


def test_summary_reports_speed_and_errors(nominal):
    _, summary = nominal
    assert summary["realtime_factor"] > 0
    assert summary["solver"]["non_optimal_ticks"] == 0
    assert set(summary["constraints"]) == {"contact_a", "contact_b", "perpendicular", "along_seam_b"}
    assert summary["constraints"]["contact_a"]["final_abs_force_error"][0] < 0.05


def test_mismatched_world_noise_stiffness_offset(mismatch):
    log, summary = mismatch
    for c in ("contact_a", "contact_b"):
        F = log[f"{c}/F_true"][:, 0]
        assert abs(F[_window(log, 45, 50)].mean() - 10.0) <= 0.2
        move = F[_window(log, 50, 80)]
        assert np.all(np.abs(move - 10.0) <= 1.0), (c, move.min(), move.max())
        # the sensor is noisy, the truth is not: they differ by ~sigma
        Fm = log[f"{c}/F"][:, 0]
        m = _window(log, 20, 80)
        assert 0.1 < np.std(Fm[m] - F[m]) < 0.3
        # the real plane is 3 mm closer: contact (F_true > 0) starts at z = 3 mm
        z = log[f"{c}/z"][:, 0]
        assert np.all(F[z > 0.003 + 1e-12] == 0.0)


def test_noise_is_seeded(tmp_path):
    """Two runs of the noisy task give bit-identical logs."""
    spec = load_task(TASKS / "seam_following_mismatch.json")
    a = run_task(spec, tmp_path / "a", duration=11.0, progress=False, plots=False)
    b = run_task(spec, tmp_path / "b", duration=11.0, progress=False, plots=False)
    la, lb = np.load(tmp_path / "a" / "log.npz"), np.load(tmp_path / "b" / "log.npz")
    for key in ("q", "contact_a/F", "contact_b/F"):
        assert np.array_equal(la[key], lb[key])
    assert a["constraints"]["contact_a"]["final_force"] == b["constraints"]["contact_a"]["final_force"]


def test_fig4_plot_and_summary_on_disk(nominal):
    log, summary = nominal
    out = log["_out"]
    png = (out / "forces.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["constraints"]["contact_b"]["kind"] == "force"
    assert on_disk["constraints"]["contact_b"]["max_force"][0] == pytest.approx(log["contact_b/F_true"].max())
