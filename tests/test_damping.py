"""Contact damping, issue 19 (paper IV, remark (iii)): a force constraint's
contact is F = sign (k z + c zdot), with c [N s/m] in the model
(``force.damping``, the law's feedback) and in the truth
(``simulation.contacts.<name>.damping``, default the model's).

* c = 0, written or not, is today's behaviour bit for bit (the seam's log).
* The truth: F_true = max(0, k pen + c pen') in contact, 0 out of it.
* On impact, measured on the seam's establish phase
  (saved_tasks/seam_following.json, acceleration mode, both runs arriving at
  the seam's 1 cm/s approach speed): without damping the second-order force
  loop (K_PF, K_DF = 2 sqrt(K_PF)) must absorb the impact's force rate k v and
  overshoots 10 N by half; with c = 50 N s/m the constraint is expressed
  through the damping (remark (iii)), a first-order force loop, and does not
  overshoot.
* In velocity mode the law compensates the damping of the last period's rate:
  the seam runs as without damping.
* Bad damping values are refused with their JSON path.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from taskspec.solver.api import validate
from taskspec.solver.compile.task import compile_task
from taskspec.solver.run.runner import simulate
from taskspec.solver.sensing.contact import Contacts
from taskspec.solver.spec.errors import TaskError
from taskspec.solver.spec.taskfile import parse_task

SEAM = Path(__file__).resolve().parent.parent / "saved_tasks" / "seam_following.json"
CONTACTS = ("contact_a", "contact_b")


def seam(damping: float | None = None, *, mode: str = "velocity", approach_gain: float | None = None) -> dict:
    """The seam task, with force.damping on both contacts (None: not written) and, if given, the
    contacts' K_PF in the approach phase."""
    d = json.loads(SEAM.read_text())
    d["control"]["mode"] = mode
    for c in d["constraints"]:
        if c["name"] in CONTACTS and damping is not None:
            c["force"]["damping"] = damping
    if approach_gain is not None:
        (approach,) = [p for p in d["phases"] if p["name"] == "approach"]
        for name in CONTACTS:
            approach["overrides"][name]["gain"] = approach_gain
    return d


def run(d: dict, duration: float):
    log = simulate(parse_task(d), duration=duration, progress=False).arrays
    names = [p["name"] for p in d["phases"]]
    return log, names


def test_zero_damping_is_the_pure_stiffness_bit_for_bit():
    plain, _ = run(seam(), 2.0)
    zero, _ = run(seam(0.0), 2.0)
    assert plain.keys() == zero.keys()
    for k in plain:
        if k != "solver/time_us":
            np.testing.assert_array_equal(plain[k], zero[k], err_msg=k)
    assert plain["contact_a/F"].max() > 1.0  # it reached the contact


def test_the_true_contact_force_has_the_damping():
    d = seam(50.0)
    d["simulation"] = {"contacts": {"contact_b": {"damping": 20.0, "stiffness": 5000.0}}}
    task = compile_task(parse_task(d))
    contacts = Contacts(task)
    assert contacts.damped
    rows = contacts.rows
    z, zdot = np.zeros(task.n_rows), np.zeros(task.n_rows)
    # sign -1: pushing is z < 0. a: 1 mm in, moving in at 1 cm/s; b: 1 mm in, moving out at 1 cm/s
    z[rows], zdot[rows] = [-1e-3, -1e-3], [-0.01, 0.01]
    np.testing.assert_allclose(contacts.force(z, zdot=zdot), [1e4 * 1e-3 + 50.0 * 0.01, 5000.0 * 1e-3 - 20.0 * 0.01])
    zdot[rows] = [0.5, 0.5]  # leaving fast: the surface does not pull
    np.testing.assert_array_equal(contacts.force(z, zdot=zdot), [0.0, 0.0])
    z[rows], zdot[rows] = [1e-3, 1e-3], [-0.01, -0.01]  # out of contact, approaching: no force yet
    np.testing.assert_array_equal(contacts.force(z, zdot=zdot), [0.0, 0.0])


def _impact(log, names):
    """(max F over the establish phase [N], the approach speed at the end of the approach [m/s])
    of each contact."""
    est = log["phase"] == names.index("establish")
    last = np.nonzero(log["phase"] == names.index("approach"))[0][-1]
    out = []
    for c in CONTACTS:
        z = log[f"{c}/z"][:, 0]
        out.append((float(log[f"{c}/F_true"][est, 0].max()), float(-(z[last] - z[last - 1]) / 1e-3)))
    return out


def test_damping_takes_the_overshoot_out_of_the_impact():
    """Acceleration mode, both arriving at ~1 cm/s: without damping (approach K_PF = 400, so that
    its terminal speed K_PF F_d / (k K_DF) is 1 cm/s) the establish phase peaks at 15.2 N; with
    c = 50 N s/m (its approach speed K_PF F_d / k = 1 cm/s at the seam's own gains) at 10.0 N."""
    undamped = _impact(*run(seam(mode="acceleration", approach_gain=400.0), 6.0))
    damped = _impact(*run(seam(50.0, mode="acceleration"), 6.0))
    print(f"\nmax F_true in establish: without damping {[round(f, 3) for f, _ in undamped]} N, "
          f"with c = 50 N s/m {[round(f, 3) for f, _ in damped]} N; impact speeds "
          f"{[round(v, 4) for _, v in undamped]} / {[round(v, 4) for _, v in damped]} m/s")
    for (f0, v0), (f1, v1) in zip(undamped, damped):
        assert v0 == pytest.approx(0.01, rel=0.2) and v1 == pytest.approx(0.01, rel=0.2)
        assert f0 > 14.0  # 40 % over 10 N
        assert f1 < 10.05  # no overshoot to speak of
        assert f1 - 10.0 < 0.05 * (f0 - 10.0)


def test_in_velocity_mode_the_law_compensates_the_damping():
    """c = 50 N s/m in the model and the truth: the seam's establish phase is as without damping
    (no overshoot, the same transitions within a few ticks)."""
    plain, names = run(seam(), 5.0)
    damped, _ = run(seam(50.0), 5.0)
    for log in (plain, damped):
        est = log["phase"] == names.index("establish")
        assert est.any() and log["contact_a/F_true"][est, 0].max() < 10.01
    for k in ("establish", "follow"):
        i = names.index(k)
        assert abs(int(np.argmax(plain["phase"] == i)) - int(np.argmax(damped["phase"] == i))) <= 30


@pytest.mark.parametrize(("edit", "path", "message"), [
    (lambda d: d["constraints"][0]["force"].update(damping=-1.0), "constraints[0].force.damping", "between 0 and"),
    (lambda d: d["constraints"][0]["force"].update(damping=[1.0, 2.0]), "constraints[0].force.damping",
     "2 entries for 1 coordinates"),
    (lambda d: d["constraints"][0].update(relation="<=", force={"stiffness": 1e4, "damping": 5.0}),
     "constraints[0].force.damping", "for an equality"),
    (lambda d: d.update(simulation={"contacts": {"contact_a": {"damping": -2.0}}}),
     "simulation.contacts.contact_a.damping", "greater than or equal to 0"),
])
def test_bad_damping_is_refused_with_its_path(edit, path, message):
    d = seam()
    edit(d)
    issues = validate(d)
    assert any(i.path == path and message in i.message for i in issues), issues


def test_the_mujoco_plant_refuses_a_damped_contact():
    """Its surfaces are springs with their own damping ratio (plant.surface_damping): a contact
    damping there is refused, with the path where it was written, not ignored."""
    pytest.importorskip("mujoco")
    with pytest.raises(TaskError, match=r"constraints\[0\]\.force\.damping.*kinematic plant only"):
        simulate(parse_task(seam(50.0)), duration=0.01, progress=False, plant="mujoco")
    d = seam()
    d["simulation"] = {"contacts": {"contact_b": {"damping": 20.0}}}
    with pytest.raises(TaskError, match=r"simulation\.contacts\.contact_b\.damping"):
        simulate(parse_task(d), duration=0.01, progress=False, plant="mujoco")
