"""Sensors (issue 8): ray casting on every shape, seeded noise, rate and
delay, no return, and the measurement Jacobians dh/dchi of every sensor kind
(force, distance, pose) against central finite differences of the
measurement function, on several robots (7-DOF Panda, UR5, Kinova with
continuous joints) at seeded random configurations and random estimates,
for an uncertain object carrying another (nested) and for one alone."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from conftest import panda, random_configuration, task_dict
from taskspec.solver.compile.task import compile_task
from taskspec.solver.run.runner import simulate
from taskspec.solver.sensing.noise import SeededNoise
from taskspec.solver.sensing.raycast import BoxShape, CylinderShape, MeshShape, PlaneShape, SphereShape, cast_world
from taskspec.solver.run.simulation import Simulation
from taskspec.solver.spec.registry import SENSORS
from taskspec.solver.spec.taskfile import parse_task

FD_STEP = 1e-6
FD_TOL = 1e-6

ROBOTS = {
    "panda": (panda("r"), "r/panda_hand_tcp"),
    "ur5": ({"name": "r", "source": "example-robot-data:ur5"}, "r/tool0"),
    "kinova": ({"name": "r", "source": "example-robot-data:kinova"}, "r/j2s6s200_end_effector"),
}


# --------------------------------------------------------------------------- ray casting


def _unit(v):
    return v / np.linalg.norm(v)


def test_box_plane_sphere_cylinder_hits():
    o, u = np.array([-1.0, 0.1, 0.05]), np.array([1.0, 0.0, 0.0])
    t, n, radial = BoxShape(np.array([0.4, 0.4, 0.4])).intersect(o, u)
    assert t == pytest.approx(0.8) and np.allclose(n, [-1, 0, 0]) and radial == 0.0
    # from inside: where it leaves
    t, n, _ = BoxShape(np.array([0.4, 0.4, 0.4])).intersect(np.zeros(3), u)
    assert t == pytest.approx(0.2) and np.allclose(n, [1, 0, 0])
    t, n, _ = PlaneShape().intersect(np.array([0.3, 0.2, 0.5]), _unit(np.array([0.0, 1.0, -1.0])))
    assert t == pytest.approx(0.5 * math.sqrt(2)) and np.allclose(n, [0, 0, 1])
    assert PlaneShape().intersect(np.array([0, 0, 0.5]), np.array([0, 0, 1.0]))[0] == math.inf
    t, n, radial = SphereShape(0.5).intersect(np.array([0.0, 0.0, 2.0]), np.array([0, 0, -1.0]))
    assert t == pytest.approx(1.5) and np.allclose(n, [0, 0, 1]) and radial == 1.0
    cyl = CylinderShape(0.2, 1.0)
    t, n, radial = cyl.intersect(np.array([1.0, 0.0, 0.3]), np.array([-1.0, 0, 0]))
    assert t == pytest.approx(0.8) and np.allclose(n, [1, 0, 0]) and radial == 1.0
    t, n, radial = cyl.intersect(np.array([0.1, 0.0, 2.0]), np.array([0, 0, -1.0]))  # the cap
    assert t == pytest.approx(1.5) and np.allclose(n, [0, 0, 1]) and radial == 0.0
    assert cyl.intersect(np.array([1.0, 0.0, 0.6]), np.array([-1.0, 0, 0]))[0] == math.inf  # above the cap
    assert cyl.intersect(np.array([1.0, 0.5, 0.0]), np.array([-1.0, 0, 0]))[0] == math.inf  # beside


@pytest.mark.parametrize("make", ["box", "sphere"])
def test_mesh_matches_the_analytic_shape(make):
    """Moller-Trumbore on a triangulated box / icosphere agrees with the analytic
    cast on random rays (the sphere to its faceting)."""
    rng = np.random.default_rng(1)
    if make == "box":
        mesh, exact, tol = trimesh.creation.box(extents=(0.3, 0.2, 0.4)), BoxShape(np.array([0.3, 0.2, 0.4])), 1e-9
    else:
        mesh, exact, tol = trimesh.creation.icosphere(subdivisions=4, radius=0.25), SphereShape(0.25), 2e-3
    shape = MeshShape(np.asarray(mesh.triangles), np.asarray(mesh.face_normals))
    hits = 0
    for _ in range(200):
        o = rng.uniform(-1, 1, 3)
        o *= 0.8 / np.linalg.norm(o) + 0.3 * rng.random()
        u = _unit(-o + rng.normal(scale=0.15, size=3))
        ta, na, _ = exact.intersect(o, u)
        tm, nm, _ = shape.intersect(o, u)
        if ta == math.inf or tm == math.inf:
            continue  # grazing rays may miss one and hit the other at a facet
        hits += 1
        assert tm == pytest.approx(ta, abs=tol)
        if make == "box":
            assert np.allclose(nm, na)
    assert hits > 100


def test_cast_world_transforms_the_ray():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    p = np.array([1.0, 2.0, 0.0])
    t, n, _ = cast_world(BoxShape(np.array([0.2, 0.4, 0.2])), R, p, np.array([0.0, 2.0, 0.0]), np.array([1.0, 0, 0]))
    assert t == pytest.approx(0.8) and np.allclose(n, [-1, 0, 0])  # the box's y (0.4) lies along world x


# --------------------------------------------------------------------------- noise, rate, delay, no return


def test_noise_is_a_pure_function_of_seed_name_and_tick():
    a, b = SeededNoise(3, "cam", np.array([0.1, 0.2])), SeededNoise(3, "cam", np.array([0.1, 0.2]))
    late = a.at(10_000).copy()
    assert np.array_equal(b.at(10_000), late)
    assert np.array_equal(a.at(5), b.at(5)) and np.array_equal(a.at(10_000), late)  # any order
    assert not np.array_equal(SeededNoise(3, "other", np.array([0.1, 0.2])).at(5), a.at(5))
    assert not np.array_equal(SeededNoise(4, "cam", np.array([0.1, 0.2])).at(5), a.at(5))
    big = SeededNoise(0, "x", np.array([2.0])).at
    assert np.std([big(n)[0] for n in range(20000)]) == pytest.approx(2.0, rel=0.03)


def _laser_task(rate=100.0, delay=3, **sensor):
    return task_dict(
        objects=[{"name": "slab", "pose": {"xyz": [0.4, 0.0, 0.1]}, "shape": {"type": "box", "size": [0.4, 0.4, 0.02]}},
                 {"name": "tool", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "top", "object": "slab", "pose": {"xyz": [0, 0, 0.01]}},
                  {"name": "beam", "object": "tool"}],
        constraints=[{"name": "hold", "f1": "top", "f2": "beam", "coords": ["x", "y", "z"],
                      "target": {"type": "constant", "value": [0.0, 0.0, 0.2]}}],
        sensors=[{"name": "laser", "kind": "distance", "feature": "beam", "sigma": 0.001, "rate": rate,
                  "delay": delay, "seed": 5, **sensor}],
        control={"duration": 0.5})


def test_rate_delay_and_noise_of_a_distance_sensor():
    """100 Hz at 1 kHz with 3 ticks delay: a reading at ticks n = 3 (mod 10),
    equal to the noise-free range of tick n - 3 plus that tick's noise."""
    log = simulate(parse_task(_laser_task()), progress=False)
    y, y_true = log["S/laser/y"][:, 0], log["S/laser/y_true"][:, 0]
    n = np.arange(len(y))
    delivered = ~np.isnan(y)
    assert np.array_equal(np.nonzero(delivered)[0], n[(n >= 3) & ((n - 3) % 10 == 0)])
    noise = SeededNoise(5, "laser", np.array([0.001]))
    for k in np.nonzero(delivered)[0]:
        assert y[k] == pytest.approx(y_true[k - 3] + noise.at(k - 3)[0], abs=1e-12)
    assert np.all(np.isfinite(y_true))  # the beam sees the slab at every tick
    assert abs(np.median(y_true[-50:]) - 0.2) < 0.01  # the TCP holds 20 cm above it, beam down


def test_no_return_outside_the_range():
    log = simulate(parse_task(_laser_task(rate=None, delay=0, max_range=0.1)), progress=False)
    assert np.isnan(log["S/laser/y_true"][-10:]).all() and np.isnan(log["S/laser/y"][-10:]).all()
    log = simulate(parse_task(_laser_task(rate=None, delay=0, min_range=0.5)), progress=False)
    assert np.isnan(log["S/laser/y"][-10:]).all()


def test_force_sensor_kind_noise_rate_and_hold():
    """The force sensor as a sensor kind: noise sigma, ZOH between samples at its rate."""
    import json

    from conftest import ROOT

    d = json.loads((ROOT / "saved_tasks" / "seam_following.json").read_text())
    d["sensors"] = [{"name": "ft", "kind": "force", "sigma": 0.2, "rate": 250.0, "seed": 7}]
    d["control"]["duration"] = 14.0
    log = simulate(parse_task(d), progress=False)
    F, Ft = log["contact_a/F"][:, 0], log["contact_a/F_true"][:, 0]
    t = log["t"]
    m = np.arange(len(t)) >= 12000
    held = F[m].reshape(-1, 4)  # samples at n = 0 (mod 4), held for 4 ticks
    assert np.all(held == held[:, :1])
    assert np.std((F - Ft)[m][::4]) == pytest.approx(0.2, rel=0.15)
    assert abs(np.mean(Ft[t > 13]) - 10.0) < 0.2  # the force loop still holds 10 N on the held readings
    y = log["S/ft/y"]
    assert np.isnan(y[1::4]).all() and np.isfinite(y[::4]).all()


# --------------------------------------------------------------------------- measurement Jacobians


def _jacobian_task(robot: str, nested: bool, kinds=None) -> dict:
    """The scene of the measurement-Jacobian test: an uncertain room (a sphere around everything)
    carrying a plate (uncertain too, when ``nested``), a tool on the robot with the features
    ``beam`` and ``lens``, a marker on the plate, force rows on the tool's tip; one sensor of each
    registered kind (``SensorModel.example``), all fused by one estimator."""
    rspec, ee = ROBOTS[robot]
    objects = [
        {"name": "room", "pose": {"xyz": [0.3, 0.1, 0.4], "rpy": [0.2, -0.1, 0.4]},
         "shape": {"type": "sphere", "radius": 2.5}},
        {"name": "plate", "parent": "room", "pose": {"xyz": [0.2, -0.1, -0.2], "rpy": [0.3, 0.1, -0.5]},
         "shape": {"type": "cylinder", "radius": 0.15, "length": 0.3}},
        {"name": "tool", "parent": ee, "pose": {"xyz": [0.01, 0.02, 0.05], "rpy": [0.1, 0.2, 0.3]}},
    ]
    features = [
        {"name": "surface", "object": "plate", "pose": {"xyz": [0.05, 0.0, 0.15], "rpy": [0.4, 0.0, 0.2]}},
        {"name": "marker", "object": "plate", "pose": {"xyz": [-0.03, 0.04, 0.1], "rpy": [0.0, 0.3, 0.1]}},
        {"name": "tip", "object": "tool"},
        {"name": "lens", "object": "tool", "pose": {"xyz": [0.03, 0.0, 0.0], "rpy": [0.0, 0.1, 0.0]}},
        {"name": "beam", "object": "tool", "pose": {"rpy": [0.5, -0.4, 0.0]}},
    ]
    uncertainties = [{"name": "room_pose", "object": "room",
                      "coords": ["x", "y", "z", "roll", "pitch", "yaw", "radius"], "sigma": 0.1}]
    if nested:
        uncertainties.append({"name": "plate_pose", "object": "plate",
                              "coords": ["x", "y", "z", "roll", "pitch", "yaw", "radius"], "sigma": 0.05})
    kinds = sorted(SENSORS) if kinds is None else kinds
    sensors = [SENSORS[k].example(f"s_{k}") for k in kinds]
    return task_dict(
        robots=[rspec], objects=objects, features=features,
        constraints=[
            {"name": "press", "f1": "surface", "f2": "tip", "coords": ["z", "x"], "kind": "force",
             "target": {"type": "constant", "value": 1.0}, "force": {"stiffness": [3000.0, 500.0]}},
            {"name": "look", "f1": "lens", "f2": "marker", "coords": ["alpha", "beta"],
             "target": {"type": "constant", "value": 0.0}},
        ],
        sensors=sensors,
        uncertainties=uncertainties,
        estimators=[{"name": "ekf", "uncertainties": [u["name"] for u in uncertainties],
                     "sensors": [s["name"] for s in sensors]}])


def _fd_check(sim, e, x, sensors):
    """max |H - FD| / max(1, |H|) per sensor at estimate x."""
    shapes = sim.sensing.model_shapes
    out = {}
    for s in sensors:
        h, H = s.predict(e.view(x, sim.kin, shapes))
        fd = np.zeros_like(H)
        for k in range(e.n_chi):
            dx = np.zeros(e.n_state)
            dx[e.chi_state[k]] = FD_STEP
            hp, _ = s.predict(e.view(x + dx, sim.kin, shapes))
            hm, _ = s.predict(e.view(x - dx, sim.kin, shapes))
            d = hp - hm
            if s.any_angular:
                d = np.where(s.angular, (d + np.pi) % (2 * np.pi) - np.pi, d)
            fd[:, k] = d / (2 * FD_STEP)
        ok = np.isfinite(h)
        if ok.any():
            scale = max(1.0, float(np.abs(H[ok]).max()))
            out[s.kind] = float(np.abs(H[ok] - fd[ok]).max()) / scale
    return out


def measurement_fd_errors(robot: str, nested: bool, kinds=None, seed: int = 8) -> dict[str, float]:
    """kind -> the largest |H - FD| / max(1, |H|) of its sensor over random configurations and
    estimates of the scene of :func:`_jacobian_task` (every registered kind, or ``kinds``)."""
    spec = parse_task(_jacobian_task(robot, nested, kinds))
    task = compile_task(spec)
    sim = Simulation(task)
    e = sim.sensing.estimators[0]
    assert (e.world.blocks is None) == nested  # the batched placement for one object, the general tree otherwise
    rng = np.random.default_rng(seed)
    worst = {}
    for _ in range(5):
        q = random_configuration(task.model, rng)
        sim.kin.update(q)
        x = e.filter.x0 + rng.normal(scale=0.05, size=e.n_state)
        for kind, err in _fd_check(sim, e, x, e.sensors).items():
            worst[kind] = max(worst.get(kind, 0.0), err)
    return worst


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("nested", [False, True], ids=["one object", "nested objects"])
def test_measurement_jacobians_against_finite_differences(robot, nested):
    """dh/dchi of a sensor of every registered kind against central finite differences."""
    worst = measurement_fd_errors(robot, nested)
    assert set(worst) == set(SENSORS), worst  # every kind was checked (a kind without a usable reading fails)
    assert max(worst.values()) <= FD_TOL, worst


@pytest.mark.parametrize("robot", ["panda", "kinova"])
def test_feature_twists_against_finite_differences(robot):
    """Jv, Jw of every carried feature per chi column (the twist closure) against
    finite differences of its pose; and the batched placement equals the tree's."""
    task = compile_task(parse_task(_jacobian_task(robot, nested=False)))
    sim = Simulation(task)
    e = sim.sensing.estimators[0]
    rng = np.random.default_rng(2)
    x = e.filter.x0 + rng.normal(scale=0.1, size=e.n_state)
    g = e.geometry(x)
    blocks, e.world.blocks = e.world.blocks, None  # the general path, for comparison
    e.world.forget()
    g_tree = e.geometry(x)
    e.world.blocks = blocks
    e.world.forget()
    for f in e.features:
        R, p = g.disp.features[f]
        Rt, pt = g_tree.disp.features[f]
        assert np.allclose(R, Rt, atol=1e-13) and np.allclose(p, pt, atol=1e-13)
        assert np.allclose(g.Jv[f], g_tree.Jv[f], atol=1e-13) and np.allclose(g.Jw[f], g_tree.Jw[f], atol=1e-13)
        for k in range(e.n_chi):
            dx = np.zeros(e.n_state)
            dx[e.chi_state[k]] = FD_STEP
            e.world.forget()
            Rp, pp = e.geometry(x + dx).disp.features[f]
            e.world.forget()
            Rm, pm = e.geometry(x - dx).disp.features[f]
            v = (pp - pm) / (2 * FD_STEP)
            W = (Rp - Rm) / (2 * FD_STEP) @ R.T  # skew(w)
            w = np.array([W[2, 1], W[0, 2], W[1, 0]])
            assert np.abs(v - g.Jv[f][:, k]).max() <= FD_TOL
            assert np.abs(w - g.Jw[f][:, k]).max() <= FD_TOL


def test_a_laser_on_a_mesh_target_and_its_jacobian():
    """A wedge mesh (assets/meshes/wedge.obj) under a downward beam: the range to
    its slanted face, and dh/dchi of the mesh's pose against finite differences."""
    d = _laser_task(rate=None, delay=0)
    d["objects"][0] = {"name": "slab", "pose": {"xyz": [0.35, 0.0, 0.05]},
                       "shape": {"type": "mesh", "file": "assets/meshes/wedge.obj"}}
    d["features"][0]["pose"] = {"xyz": [0.0, 0.0, 0.15]}
    d["constraints"][0]["target"]["value"] = [0.03, 0.0, 0.1]  # over the slope, 10 cm above the ridge
    d["constraints"].append({"name": "down", "f1": "top", "f2": "beam", "coords": ["beta", "gamma"],
                             "target": {"type": "constant", "value": [0.0, math.pi]}})  # the beam straight down
    d["control"]["duration"] = 1.5
    d["uncertainties"] = [{"name": "wedge", "object": "slab", "coords": ["x", "y", "z", "roll", "pitch", "yaw"],
                           "sigma": 0.01}]
    d["estimators"] = [{"name": "ekf", "uncertainties": ["wedge"], "sensors": ["laser"], "enabled": False}]
    log = simulate(parse_task(d), progress=False)
    r = log["S/laser/y_true"][-1, 0]
    # the face through the ridge (0, 0.15) and the edge (0.1, 0): z = 0.15 - 1.5 x above the slab's origin
    assert r == pytest.approx(0.1 + 1.5 * 0.03, abs=2e-3)
    sim = Simulation(parse_task(d))
    for _ in range(int(0.5 / sim.task.dt)):
        sim.step()
    e = sim.sensing.estimators[0]
    x = e.filter.x0 + np.random.default_rng(3).normal(scale=0.002, size=e.n_state)
    assert _fd_check(sim, e, x, e.sensors)["distance"] <= FD_TOL


def test_a_laser_on_the_centre_of_mass_reads_the_range_from_the_com_feature():
    """An object on '<robot>/@com' in a task with sensing (a truth on the slab):
    the real world places it at the CoM the core uses (Pinocchio's subtree CoM,
    world axes), so the beam from it, pointing down, reads the CoM's height
    above the real slab top, at every tick; and the ray ends at max_range when
    the surface is beyond it."""
    d = _laser_task(rate=None, delay=0, sigma=1e-6)
    d["objects"][0]["truth"] = {"offset": {"xyz": [0.0, 0.0, 0.01]}}  # the real slab 1 cm higher
    d["objects"][0]["shape"]["size"] = [1.2, 1.2, 0.02]  # and wide enough to be under the CoM
    d["objects"].append({"name": "belly", "parent": "panda/@com", "pose": {"rpy": [math.pi, 0.0, 0.0]}})
    d["features"].append({"name": "down", "object": "belly"})
    d["sensors"][0]["feature"] = "down"
    d["control"]["duration"] = 0.2
    task = compile_task(parse_task(d))
    sim = Simulation(task)
    for _ in range(50):
        rec = sim.step()
        com = sim.kin.data.com[1]  # the Panda's root joint: its subtree is the whole arm
        i = [f.name for f in task.features].index("down")
        assert np.allclose(sim.kin.p[i], com, atol=1e-12)
        top = 0.1 + 0.01 + 0.01  # slab centre, half its thickness, the truth's offset
        assert sim.sensing.held[0][0] == pytest.approx(com[2] - top, abs=1e-5)
    d["sensors"][0]["max_range"] = 0.05  # the CoM is higher than that above the slab
    sim = Simulation(compile_task(parse_task(d)))
    sim.step()
    o, end, hit = sim.sensing.record.rays["laser"]
    assert not hit and np.linalg.norm(end - o) == pytest.approx(0.05)
