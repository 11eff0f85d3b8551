"""Charts (solver/charts): the coordinates z of f2's pose in f1 and their J_Z.

* J_Z of EVERY registered chart (the list is taken at collection time, so a
  chart registered by a module imported before collection is tested too)
  against central finite differences through ``pin.integrate``, one tangent
  direction at a time, angle differences wrapped, on a Panda, a UR5, a
  Panda + UR5 model (f1 on one robot, f2 on the other) and a free-flyer Talos
  (nq != nv); constraints on all of the chart's coordinates between an
  end-effector feature and a world feature (both ways round) and between two
  links. Max abs error <= 1e-6; configurations near the chart's singular set
  are skipped (rejection sampling), the tolerance is not loosened.
* The values of the distance, cylindrical and spherical charts against the
  relative position computed here from the world feature poses.
* Singular points: z and J finite, ``kin.singular`` set, the coordinates
  that stay regular there still exact, and no flag when only those are
  constrained.
* One closed-loop run per new chart: the error converges and the robot is
  really where the coordinates say.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from conftest import fd_jacobian, panda, random_configuration, task_dict
from taskspec.solver.compile.charts import CHARTS, SINGULAR_EPS, PairPlan
from taskspec.solver.compile.task import compile_task
from taskspec.solver.spec.errors import TaskError
from taskspec.solver.control.kinematics import Kinematics
from taskspec.solver.run.runner import simulate
from taskspec.solver.spec.taskfile import parse_task

FD_STEP = 1e-6
FD_TOL = 1e-6
N_CONFIGS = 5
SINGULAR_MARGIN = 0.02
"""[m or rad] distance to a chart's singular set below which a random
configuration is not used for the finite-difference check. The brief asks
for >= 1e-3; central differences have a truncation error ~ h^2 / (3 rho^3)
for an angle about an axis at distance rho (3e-4 at rho = 1e-3), so 1e-3 is
not enough to keep the check meaningful at 1e-6 with h = 1e-6."""

CHART_NAMES = sorted(CHARTS)
NEW_CHARTS = ["cylindrical", "distance", "spherical"]


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def rel_position(kin: Kinematics, f1: int, f2: int) -> np.ndarray:
    """d = R1^T (p2 - p1) from the world feature poses."""
    return kin.R[f1].T @ (kin.p[f2] - kin.p[f1])


def distance_to_singular(chart, d: np.ndarray, R: np.ndarray) -> float:
    """How far the relative pose (d, R) is from the chart's singular set
    ([m] for the position charts, [rad] for the pose chart's beta); a chart
    this file does not know relies on its singular flag alone."""
    rho, r = math.hypot(d[0], d[1]), float(np.linalg.norm(d))
    if chart.name == "pose":
        return math.pi / 2 - abs(chart.values(d, R)[4])
    if chart.name == "distance":
        return min(r, rho)
    if chart.name in ("cylindrical", "spherical"):
        return rho
    if chart.name in ("rotation", "pose6"):  # the branch cut of log at an angle of pi (z jumps there)
        return math.pi - float(np.linalg.norm(chart.values(d, R)[-3:]))
    return math.inf


# --------------------------------------------------------------------------- scenes


def _pose(rng, scale=0.15) -> dict:
    return {"xyz": [float(v) for v in rng.uniform(-scale, scale, 3)],
            "rpy": [float(v) for v in rng.uniform(-math.pi, math.pi, 3)]}


def scene(chart: str, robots, parents: dict, features: dict, pairs, *, seed: int) -> dict:
    """Objects {name: parent} and features {name: object} at seeded random
    poses; one constraint on ALL of the chart's coordinates per (f1, f2)."""
    rng = np.random.default_rng(seed)
    coords = list(CHARTS[chart].coords)
    return task_dict(
        robots=robots,
        objects=[{"name": o, "parent": p, "pose": _pose(rng)} for o, p in parents.items()],
        features=[{"name": f, "object": o, "pose": _pose(rng)} for f, o in features.items()],
        constraints=[{"name": f"c{i}", "f1": f1, "f2": f2, "chart": chart, "coords": coords,
                      "target": {"type": "constant", "value": 0.0}} for i, (f1, f2) in enumerate(pairs)],
    )


def erd(name: str, **extra) -> dict:
    return {"name": name, "source": f"example-robot-data:{name}", **extra}


def single_arm(chart, robot, ee, mid, *, seed):
    r = robot["name"]
    return scene(chart, [robot], {"table": "world", "tool": f"{r}/{ee}", "elbow": f"{r}/{mid}"},
                 {"w": "table", "ee": "tool", "mid": "elbow"},
                 [("w", "ee"), ("ee", "w"), ("mid", "ee")], seed=seed)


SCENES = {
    "panda": lambda c: single_arm(c, panda(), "panda_hand_tcp", "panda_link4", seed=1),
    "ur5": lambda c: single_arm(c, erd("ur5"), "tool0", "forearm_link", seed=2),
    "panda+ur5": lambda c: scene(
        c,
        [panda(base_pose={"xyz": [0.0, 0.3, 0.0], "rpy": [0.0, 0.0, 0.4]}),
         erd("ur5", base_pose={"xyz": [0.9, -0.2, 0.1], "rpy": [0.1, -0.2, 2.8]})],
        {"table": "world", "tool_a": "panda/panda_hand_tcp", "elbow_a": "panda/panda_link4", "tool_b": "ur5/tool0"},
        {"w": "table", "a": "tool_a", "a_mid": "elbow_a", "b": "tool_b"},
        [("a", "b"), ("b", "a"), ("a_mid", "b"), ("w", "b")],
        seed=3,
    ),
    "talos": lambda c: scene(
        c,
        [erd("talos", base="free-flyer", base_pose={"xyz": [0.1, 0.0, 1.0], "rpy": [0.0, 0.0, 0.3]})],
        {"table": "world", "lhand": "talos/arm_left_7_link", "rhand": "talos/arm_right_7_link",
         "foot": "talos/left_sole_link"},
        {"w": "table", "lh": "lhand", "rh": "rhand", "sole": "foot"},
        [("w", "lh"), ("lh", "w"), ("lh", "rh"), ("sole", "lh")],
        seed=4,
    ),
}


def compiled(d: dict):
    task = compile_task(parse_task(d))
    return task, Kinematics(task)


def angular_rows(task) -> np.ndarray:
    ang = np.zeros(task.n_rows, dtype=bool)
    for c in task.constraints:
        ang[c.rows] = c.angular
    return ang


def regular_configurations(task, kin, seed, n=N_CONFIGS):
    """Seeded random configurations at least SINGULAR_MARGIN from every
    constraint's singular set and not flagged singular."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(500):
        q = random_configuration(task.model, rng)
        kin.update(q)
        if kin.singular:
            continue
        margins = [distance_to_singular(c.chart, rel_position(kin, c.f1, c.f2), kin.R[c.f1].T @ kin.R[c.f2])
                   for c in task.constraints]
        if min(margins) >= SINGULAR_MARGIN:
            out.append(q)
            if len(out) == n:
                return out
    raise AssertionError("could not draw configurations away from the chart's singular set")


WORST: dict[str, float] = {}
"""chart -> worst |J_Z - J_fd| over every scene (printed with -s)"""


# --------------------------------------------------------------------------- J_Z vs finite differences


@pytest.mark.parametrize("scene_name", list(SCENES))
@pytest.mark.parametrize("chart", CHART_NAMES)
def test_jz_matches_finite_differences(chart, scene_name):
    task, kin = compiled(SCENES[scene_name](chart))
    assert task.model.nq != task.model.nv or scene_name != "talos"
    worst = 0.0
    for k, q in enumerate(regular_configurations(task, kin, seed=100 + list(SCENES).index(scene_name))):
        kin.update(q)
        J = kin.J.copy()
        assert np.all(np.isfinite(J)) and np.all(np.isfinite(kin.z))
        J_fd = fd_jacobian(task, kin, q)
        err = np.abs(J - J_fd)
        worst = max(worst, float(err.max()))
        if err.max() > FD_TOL:
            r, col = np.unravel_index(np.argmax(err), err.shape)
            con = task.constraints[task.row_constraint[r]]
            coord = con.coords[r - con.rows.start]
            raise AssertionError(f"{chart} on {scene_name}, config {k}: row {r} ({con.name} {coord}),"
                                 f" column {col}: J_Z {J[r, col]:.9g} vs FD {J_fd[r, col]:.9g}")
        for c in task.constraints:  # every constraint's rows have teeth
            assert np.abs(J[c.rows]).max() > 1e-2, c.name
    WORST[chart] = max(WORST.get(chart, 0.0), worst)
    print(f"\n{chart} on {scene_name}: worst |J_Z - J_fd| = {worst:.3g} (chart so far {WORST[chart]:.3g})")


@pytest.mark.parametrize("chart", NEW_CHARTS)
def test_fast_plan_matches_generic_pair_plan(chart):
    """The charts' own pair plan gives what the base PairPlan computes from
    ``local`` (same z, same J_Z, same flag), for every subset order."""
    task, kin = compiled(SCENES["panda+ur5"](chart))
    rng = np.random.default_rng(5)
    for _ in range(4):
        kin.update(random_configuration(task.model, rng))
        world = [f.frame_id is None for f in task.features]
        for c in task.constraints:
            for sel in ([0, 1, 2], [2, 0], [1]):
                rows = list(range(len(sel)))
                z1, J1 = np.zeros(len(sel)), np.zeros((len(sel), task.nv))
                z2, J2 = z1.copy(), J1.copy()
                kw = dict(world1=world[c.f1], world2=world[c.f2], R=kin.R, p=kin.p)
                s1 = c.chart.plan(c.f1, c.f2, sel, rows, **kw).evaluate(kin.R, kin.p, kin.Jv, kin.Jw, z1, J1)
                s2 = PairPlan(c.chart, c.f1, c.f2, sel, rows, world[c.f1], world[c.f2]).evaluate(
                    kin.R, kin.p, kin.Jv, kin.Jw, z2, J2)
                np.testing.assert_allclose(z1, z2, rtol=0, atol=1e-14)
                np.testing.assert_allclose(J1, J2, rtol=0, atol=1e-12)
                assert s1 == s2


# --------------------------------------------------------------------------- values


@pytest.mark.parametrize("chart", NEW_CHARTS)
def test_values_match_relative_position(chart):
    d_task = SCENES["panda+ur5"](chart)
    task, kin = compiled(d_task)
    rng = np.random.default_rng(6)
    for _ in range(6):
        kin.update(random_configuration(task.model, rng))
        for c in task.constraints:
            dx, dy, dz = rel_position(kin, c.f1, c.f2)
            z = kin.z[c.rows]
            assert z.shape == (3,) and c.coords == list(CHARTS[chart].coords)
            if chart == "distance":
                point, line, plane = z
                np.testing.assert_allclose([point, line, plane],
                                           [math.sqrt(dx * dx + dy * dy + dz * dz), math.sqrt(dx * dx + dy * dy), dz],
                                           rtol=0, atol=1e-12)
            elif chart == "cylindrical":
                r, theta, zz = z
                assert r >= 0 and -math.pi <= theta <= math.pi
                np.testing.assert_allclose([r * math.cos(theta), r * math.sin(theta), zz], [dx, dy, dz],
                                           rtol=0, atol=1e-12)
            else:
                r, az, el = z
                assert r >= 0 and -math.pi <= az <= math.pi and -math.pi / 2 <= el <= math.pi / 2
                np.testing.assert_allclose(
                    [r * math.cos(el) * math.cos(az), r * math.cos(el) * math.sin(az), r * math.sin(el)],
                    [dx, dy, dz], rtol=0, atol=1e-12)
            # relative_coordinates (display) shows the same values
            np.testing.assert_allclose(kin.relative_coordinates(task.constraints.index(c)), z, atol=1e-14)


@pytest.mark.parametrize("chart", NEW_CHARTS)
def test_chart_metadata(chart):
    ch = CHARTS[chart]
    assert set(ch.descriptions) == set(ch.coords)
    for coord, text in ch.descriptions.items():
        assert text.startswith(f"{coord}: ") and "\n" not in text
        assert f"[{ch.unit(coord)}]" in text
    assert {c for c in ch.coords if ch.unit(c) == "rad"} == set(ch.angular)
    assert ch.__module__ and type(ch).__module__.endswith(chart)
    assert "[m]" in __import__(type(ch).__module__, fromlist=["_"]).__doc__


def test_task_file_coordinates_are_checked_against_the_chart():
    d = task_dict(objects=[{"name": "table"}, {"name": "hand", "parent": "panda/panda_hand_tcp"}],
                  features=[{"name": "w", "object": "table"}, {"name": "ee", "object": "hand"}],
                  constraints=[{"name": "c", "f1": "w", "f2": "ee", "chart": "cylindrical", "coords": ["r", "x"],
                                "target": {"type": "constant", "value": [0.2, 0.0]}}])
    with pytest.raises(TaskError, match="no coordinate 'x'"):
        parse_task(d)
    d["constraints"][0]["coords"] = ["r", "theta"]
    parse_task(d)


# --------------------------------------------------------------------------- singular points

REGULAR_AT = {  # coordinates still differentiable at each singular placement
    ("distance", "axis"): ["point", "plane"], ("distance", "origin"): ["plane"],
    ("cylindrical", "axis"): ["z"], ("cylindrical", "origin"): ["z"],
    ("spherical", "axis"): ["r"], ("spherical", "origin"): [],
}


def hand_scene(chart: str, coords, target=0.0, **extra) -> dict:
    return task_dict(
        objects=[{"name": "table"}, {"name": "hand", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "w", "object": "table"},
                  {"name": "ee", "object": "hand", "pose": {"xyz": [0.0, 0.02, 0.03]}}],
        constraints=[{"name": "c", "f1": "w", "f2": "ee", "chart": chart, "coords": list(coords),
                      "target": {"type": "constant", "value": target}, **extra}],
    )


def place_world_feature(kin, task, where: str, seed: int):
    """Move the world feature w so that ee's origin is on w's z axis 0.3 m
    above ('axis'), below ('axis_below') or at its origin ('origin')."""
    rng = np.random.default_rng(seed)
    quat = rng.normal(size=4)
    R1 = pin.Quaternion(*(quat / np.linalg.norm(quat))).toRotationMatrix()
    p2 = kin.p[task.feature_index["ee"]]
    offset = {"axis": 0.3, "axis_below": -0.3, "origin": 0.0}[where]
    kin.move_feature(task.feature_index["w"], R1, p2 - offset * R1[:, 2])


@pytest.mark.parametrize("where", ["axis", "axis_below", "origin"])
@pytest.mark.parametrize("chart", NEW_CHARTS)
def test_singular_points_are_flagged_and_finite(chart, where):
    coords = CHARTS[chart].coords
    task, kin = compiled(hand_scene(chart, coords))
    rng = np.random.default_rng(9)
    for k in range(3):
        q = random_configuration(task.model, rng)
        kin.update(q)
        place_world_feature(kin, task, where, seed=k)
        kin.update(q)
        assert float(np.hypot(*rel_position(kin, task.feature_index["w"], task.feature_index["ee"])[:2])) < SINGULAR_EPS
        assert kin.singular
        assert np.all(np.isfinite(kin.z)) and np.all(np.isfinite(kin.J))
        z = dict(zip(coords, kin.z))
        if chart == "spherical" and where != "origin":
            pole = math.pi / 2 if where == "axis" else -math.pi / 2
            assert z["elevation"] == pytest.approx(pole, abs=1e-12)
        if chart in ("cylindrical", "distance"):
            assert z["r" if chart == "cylindrical" else "line"] < SINGULAR_EPS
        if where == "origin":
            assert z["r" if chart != "distance" else "point"] < SINGULAR_EPS
        # the coordinates that stay differentiable there are still exact
        J = kin.J.copy()
        J_fd = fd_jacobian(task, kin, q)
        for name in REGULAR_AT[(chart, where.replace("_below", ""))]:
            i = coords.index(name)
            np.testing.assert_allclose(J[i], J_fd[i], rtol=0, atol=FD_TOL, err_msg=f"{chart}.{name} at {where}")


@pytest.mark.parametrize(("chart", "where"), [k for k, v in REGULAR_AT.items() if v])
def test_only_constrained_coordinates_raise_the_flag(chart, where):
    regular = REGULAR_AT[(chart, where)]
    task, kin = compiled(hand_scene(chart, regular))
    q = task.q0
    kin.update(q)
    place_world_feature(kin, task, where, seed=3)
    kin.update(q)
    assert not kin.singular
    np.testing.assert_allclose(kin.J, fd_jacobian(task, kin, q), rtol=0, atol=FD_TOL)


@pytest.mark.parametrize("chart", NEW_CHARTS)
def test_singular_on_one_body_at_every_configuration(chart):
    """f2 0.1 m along f1's z axis, both on one link: on the axis at every q."""
    d = task_dict(objects=[{"name": "hand", "parent": "panda/panda_hand_tcp",
                            "pose": {"xyz": [0.01, 0.0, 0.02], "rpy": [0.3, -0.2, 0.1]}}],
                  features=[{"name": "a", "object": "hand"},
                            {"name": "b", "object": "hand", "pose": {"xyz": [0, 0, 0.1]}}],
                  constraints=[{"name": "c", "f1": "a", "f2": "b", "chart": chart, "coords": list(CHARTS[chart].coords),
                                "target": {"type": "constant", "value": 0.0}}])
    task, kin = compiled(d)
    rng = np.random.default_rng(10)
    for _ in range(3):
        kin.update(random_configuration(task.model, rng))
        assert kin.singular
        assert np.all(np.isfinite(kin.z)) and np.all(np.isfinite(kin.J))
        np.testing.assert_allclose(kin.J, 0.0, atol=1e-9)  # rigidly attached: nothing moves


@pytest.mark.parametrize("robot_side", [False, True])
def test_pose_chart_at_beta_half_pi(robot_side):
    """Pose chart at beta = pi/2: flagged, finite."""
    coords = list(CHARTS["pose"].coords)
    if robot_side:  # two features on one link, f2 pitched by 90 deg
        d = task_dict(objects=[{"name": "hand", "parent": "panda/panda_hand_tcp"}],
                      features=[{"name": "a", "object": "hand"},
                                {"name": "b", "object": "hand",
                                 "pose": {"xyz": [0.0, 0.0, 0.1], "rpy": [0, math.pi / 2, 0]}}],
                      constraints=[{"name": "c", "f1": "a", "f2": "b", "coords": coords,
                                    "target": {"type": "constant", "value": 0.0}}])
    else:  # world feature rotated so that R1^T R2 = Ry(pi/2)
        d = hand_scene("pose", coords)
    task, kin = compiled(d)
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = random_configuration(task.model, rng)
        kin.update(q)
        if not robot_side:
            w, ee = task.feature_index["w"], task.feature_index["ee"]
            R2, p2 = kin.R[ee], kin.p[ee]
            kin.move_feature(w, R2 @ pin.rpy.rpyToMatrix(0.0, math.pi / 2, 0.0).T, p2 - np.array([0.1, 0.2, 0.3]))
            kin.update(q)
        assert kin.z[4] == pytest.approx(math.pi / 2, abs=1e-7)
        assert kin.singular
        assert np.all(np.isfinite(kin.z)) and np.all(np.isfinite(kin.J))


# --------------------------------------------------------------------------- closed loop


def world_point(name, xyz, rpy=(0.0, 0.0, 0.0)):
    return {"name": name, "pose": {"xyz": list(xyz), "rpy": list(rpy)}}


def closed_loop(constraints, objects, duration):
    d = task_dict(objects=[*objects, {"name": "hand", "parent": "panda/panda_hand_tcp"}],
                  features=[*({"name": o["name"] + "_f", "object": o["name"]} for o in objects),
                            {"name": "ee", "object": "hand"}],
                  constraints=constraints)
    spec = parse_task(d)
    log = simulate(spec, duration=duration, progress=False)
    task, kin = compiled(d)
    kin.update(log.arrays["q"][-1])
    return log, task, kin


def test_closed_loop_distance():
    """Hand held at 0.3 m from a world point and 0.1 m above its x-y plane."""
    c = {"name": "c", "f1": "ball_f", "f2": "ee", "chart": "distance", "coords": ["point", "plane"],
         "target": {"type": "constant", "value": [0.3, 0.1]}}
    log, task, kin = closed_loop([c], [world_point("ball", [0.45, 0.1, 0.3], [0.2, -0.1, 0.5])], 2.5)
    assert np.abs(log.arrays["c/error"][-1]).max() < 1e-4
    assert np.abs(log.arrays["c/error"][0]).max() > 1e-2  # it had to move
    d = rel_position(kin, task.feature_index["ball_f"], task.feature_index["ee"])
    assert np.linalg.norm(d) == pytest.approx(0.3, abs=1e-4)
    assert d[2] == pytest.approx(0.1, abs=1e-4)
    assert not log.arrays["solver/flags"][-1] & 2


def test_closed_loop_cylindrical_theta_ramp_across_pi():
    """r = 0.2 about a world z axis, z = 0.45, theta ramps from 2.9 to 4.1
    rad (through +-pi: the error must wrap)."""
    c = {"name": "c", "f1": "axis_f", "f2": "ee", "chart": "cylindrical", "coords": ["r", "theta", "z"],
         "target": {"type": "ramp", "start": [0.2, 2.9, 0.45], "end": [0.2, 4.1, 0.45], "t0": 0.3, "duration": 1.7}}
    log, task, kin = closed_loop([c], [world_point("axis", [0.45, 0.05, 0.0])], 3.0)
    err = log.arrays["c/error"]
    assert np.abs(err[-1]).max() < 1e-4
    assert np.abs(wrap(err[:, 1])).max() < math.pi  # errors are wrapped
    d = rel_position(kin, task.feature_index["axis_f"], task.feature_index["ee"])
    np.testing.assert_allclose(d, [0.2 * math.cos(4.1), 0.2 * math.sin(4.1), 0.45], atol=1e-4)
    # theta really went through pi: the hand passed the -x side of the axis
    z = log.arrays["c/z"]
    assert np.any(np.abs(np.abs(z[:, 1]) - math.pi) < 0.05)


def test_closed_loop_spherical():
    c = {"name": "c", "f1": "centre_f", "f2": "ee", "chart": "spherical", "coords": ["r", "azimuth", "elevation"],
         "target": {"type": "ramp", "start": [0.2, 0.8, 0.6], "end": [0.25, 0.3, 0.4], "duration": 1.5}}
    log, task, kin = closed_loop([c], [world_point("centre", [0.2, -0.1, 0.35], [0.0, 0.0, 0.3])], 2.5)
    assert np.abs(log.arrays["c/error"][-1]).max() < 1e-4
    d = rel_position(kin, task.feature_index["centre_f"], task.feature_index["ee"])
    r, az, el = 0.25, 0.3, 0.4
    np.testing.assert_allclose(d, [r * math.cos(el) * math.cos(az), r * math.cos(el) * math.sin(az), r * math.sin(el)],
                               atol=1e-4)
