"""The parameterised task library of issue 11 (saved_tasks/templates/): peg_in_hole,
surface_polishing, spray_painting, hand_grasp, cooperating_robots, mobile_manipulation,
humanoid_reach.

Each template is instantiated with its defaults and with one other parameter
set, run headless (``api.simulate``), and checked against what its
description claims, from the log: the true contact forces (``C/F_true``),
the errors and coordinates of the constraints, the phase of every tick and
the outcome in ``summarize(log)["phases"]``. The robot system of each
template (Panda, Allegro hand, Panda + UR5 on the world and with the UR5
mounted on a Panda link, TIAGo on a planar base, Talos on a free-flyer with
its centre of mass as a feature) has its constraint Jacobian J_Z checked against
central finite differences at seeded random configurations, as in
tests/test_charts.py: one tangent direction at a time through
``pin.integrate``, angle differences wrapped, configurations near a
constrained coordinate's singular set skipped, max abs error <= 1e-6.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from conftest import fd_jacobian, ROOT
from conftest import random_configuration as _random_configuration
from taskspec.solver import api
from taskspec.solver.inspect import Kinematics, compile_task, summarize
from taskspec.solver.spec.templates import load_template, template_description, template_parameters

pytestmark = pytest.mark.slow  # every template at two parameter sets for its claimed duration


TEMPLATES = ROOT / "saved_tasks" / "templates"
LIBRARY = ["peg_in_hole", "surface_polishing", "spray_painting", "hand_grasp", "cooperating_robots",
           "mobile_manipulation", "humanoid_reach"]


def instance(name: str, values: dict | None = None) -> api.TaskSpec:
    return api.instantiate(TEMPLATES / f"{name}.json", values or {})


def run(spec: api.TaskSpec, duration: float | None = None):
    return api.simulate(spec, duration=duration, progress=False)


def phase_mask(spec, log, name: str) -> np.ndarray:
    return log["phase"] == [p.name for p in spec.phases].index(name)


def visited(log) -> list[str]:
    return [v["phase"] for v in summarize(log)["phases"]["visited"]]


def speed(xy: np.ndarray, dt: float) -> np.ndarray:
    return np.linalg.norm(np.diff(xy, axis=0), axis=1) / dt


# --------------------------------------------------------------------------- every template


@pytest.mark.parametrize("name", LIBRARY)
def test_template_is_documented_and_its_parameters_complete(name):
    data = load_template(TEMPLATES / f"{name}.json")
    assert data["name"] == name
    assert len(template_description(data)) > 300
    for p in template_parameters(data):
        assert p.description, p.name
        if p.type in ("number", "integer"):
            assert p.min is not None and p.max is not None and p.min <= p.default <= p.max, p.name
            assert p.type == "integer" or p.unit, p.name
    spec = instance(name)
    assert "{=" not in spec.description and compile_task(spec).n_rows > 0


# --------------------------------------------------------------------------- J_Z vs finite differences

FD_STEP = 1e-6
FD_TOL = 1e-6
N_CONFIGS = 3
SINGULAR_MARGIN = 0.02
"""[m or rad] as in tests/test_charts.py: configurations closer than this to
the singular set of a constrained coordinate are not used"""

SYSTEMS = {
    "peg_in_hole (panda)": ("peg_in_hole", {}),
    "surface_polishing (panda)": ("surface_polishing", {}),
    "spray_painting (panda)": ("spray_painting", {}),
    "hand_grasp (allegro_hand)": ("hand_grasp", {}),
    "cooperating_robots (panda + ur5 on the world)": ("cooperating_robots", {}),
    "cooperating_robots (ur5 on panda_link1)": ("cooperating_robots", {"mounting": "panda_shoulder"}),
    "mobile_manipulation (tiago, planar base)": ("mobile_manipulation", {}),
    "humanoid_reach (talos, free-flyer, centre of mass)": ("humanoid_reach", {}),
}


def random_configuration(model, rng):
    """conftest's sampler, and a planar base (nq 4, nv 3) anywhere in [-2, 2]^2 at any yaw."""
    planar = [j for j in model.joints[1:] if j.nq == 4 and j.nv == 3]
    if not planar:
        return _random_configuration(model, rng)
    lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    q = np.zeros(model.nq)
    for j in model.joints[1:]:
        iq = j.idx_q
        if j.nq == 4 and j.nv == 3:
            a = rng.uniform(-np.pi, np.pi)
            q[iq:iq + 4] = [*rng.uniform(-2, 2, 2), math.cos(a), math.sin(a)]
        elif j.nq == 1:
            pad = 0.05 * (hi[iq] - lo[iq])
            q[iq] = rng.uniform(lo[iq] + pad, hi[iq] - pad)
        else:  # pragma: no cover - no such joint in these robots
            raise NotImplementedError(j.shortname())
    return q


def singular_margin(c, d: np.ndarray, R: np.ndarray) -> float:
    """Distance of the relative pose (d = f2's origin in f1, R = R1^T R2) from
    the singular set of the constraint's constrained coordinates."""
    rho, r = math.hypot(d[0], d[1]), float(np.linalg.norm(d))
    coords = set(c.coords)
    if c.chart.name == "pose":
        if coords & {"alpha", "beta", "gamma"}:
            return math.pi / 2 - abs(math.asin(max(-1.0, min(1.0, -R[2, 0]))))
        return math.inf
    if c.chart.name == "cylindrical":
        return rho if coords & {"r", "theta"} else math.inf
    if c.chart.name == "spherical":
        return min(r if "r" in coords else math.inf, rho if coords & {"azimuth", "elevation"} else math.inf)
    if c.chart.name == "distance":
        return min(r if "point" in coords else math.inf, rho if "line" in coords else math.inf)
    return math.inf


@pytest.mark.parametrize("system", list(SYSTEMS))
def test_jz_of_the_template_robot_systems_matches_finite_differences(system):
    name, values = SYSTEMS[system]
    task = compile_task(instance(name, values))
    kin = Kinematics(task)
    rng = np.random.default_rng(list(SYSTEMS).index(system) + 11)
    checked, worst = 0, 0.0
    for _ in range(500):
        q = random_configuration(task.model, rng)
        kin.update(q)
        if kin.singular or min(
                singular_margin(c, kin.R[c.f1].T @ (kin.p[c.f2] - kin.p[c.f1]), kin.R[c.f1].T @ kin.R[c.f2])
                for c in task.constraints) < SINGULAR_MARGIN:
            continue
        J = kin.J.copy()
        assert np.all(np.isfinite(J)) and np.all(np.isfinite(kin.z))
        err = np.abs(J - fd_jacobian(task, kin, q))
        worst = max(worst, float(err.max()))
        r, col = np.unravel_index(np.argmax(err), err.shape)
        con = task.constraints[task.row_constraint[r]]
        assert err.max() <= FD_TOL, f"{system}: row {r} ({con.name} {con.coords[r - con.rows.start]}), column {col}"
        for c in task.constraints:  # every constraint's rows depend on the joints
            assert np.abs(J[c.rows]).max() > 1e-3, c.name
        checked += 1
        if checked == N_CONFIGS:
            break
    assert checked == N_CONFIGS, "could not draw configurations away from the charts' singular sets"
    print(f"\n{system}: {task.n_rows} rows x {task.nv} joints, worst |J_Z - J_fd| = {worst:.2g}")


# --------------------------------------------------------------------------- peg_in_hole

PEG_OTHER = {"offset_x": -0.010, "offset_y": 0.008, "force": 8, "force_limit": 20, "depth": 0.02,
             "search_radius": 0.018}


@pytest.mark.parametrize("values", [{}, PEG_OTHER], ids=["defaults", "other"])
def test_peg_in_hole_approaches_searches_and_inserts_in_phases(values):
    """approach 2 cm above the nominal hole; contact at <= 2 cm/s until the force
    is felt; a spiral at constant force until the peg drops into the real
    opening in the plate (detected from the tip's height alone); insertion at
    1 cm/s to the bottom, done when the depth is reached; the force never above
    the limit."""
    spec = instance("peg_in_hole", values)
    p = {x.name: x.default for x in template_parameters(load_template(TEMPLATES / "peg_in_hole.json"))} | values
    force, limit, depth, k = p["force"], p["force_limit"], p["depth"], 1e4
    assert f"{1000 * p['offset_x']:g} mm, {1000 * p['offset_y']:g} mm away" in spec.description
    log = run(spec)
    dt = spec.control.dt
    s = summarize(log)["phases"]
    assert s["outcome"] == "success" and s["message"] == f"peg inserted to {1000 * depth:g} mm"
    assert visited(log) == ["approach", "contact", "search", "insert"]
    ph = {n: phase_mask(spec, log, n) for n in ("approach", "contact", "search", "insert")}
    first = {n: int(np.argmax(m)) for n, m in ph.items()}

    # approach: above the nominal hole, in free space, axis aligned
    i = first["contact"]
    assert log["height/z"][i - 1, 0] == pytest.approx(0.02, abs=5e-4)
    assert np.abs(log["lateral/z"][i - 1]).max() < 5e-4
    assert np.abs(log["upright/error"][i:]).max() < 1e-4  # axis along the hole axis from then on
    # contact: down the axis at no more than 2 cm/s, until the force is felt
    F_plate = log["surface/F_true"][:, 0]
    assert F_plate[: first["contact"]].max() == 0.0
    v = -np.diff(log["surface/z"][:, 0]) / dt
    free = ph["contact"][1:] & (F_plate[1:] == 0.0)
    assert v[free].max() <= 0.02 + 1e-6 and np.median(v[free]) == pytest.approx(0.02, rel=1e-3)
    assert F_plate[first["search"] - 1] >= 0.9 * force
    # search: a spiral in the plate's plane at constant force, within the search radius
    sr = ph["search"]
    # the plate pushes back exactly where the tip is not over its opening (2 mm about the real axis)
    over = np.hypot(log["centre/z"][:, 0], log["centre/z"][:, 1]) < 2e-3
    assert np.array_equal(F_plate[sr] == 0.0, over[sr])
    held = sr & ~over
    assert np.abs(F_plate[held] - force).max() < 0.01 * force
    assert np.abs(log["lateral/error"][sr]).max() < 1e-4
    radius = np.linalg.norm(log["lateral/z"][sr], axis=1)
    assert radius.max() <= p["search_radius"] + 1e-4
    assert radius[-1] == pytest.approx(math.hypot(p["offset_x"], p["offset_y"]), abs=2.9e-3)
    # it ended over the real hole: the peg fell (the force law pushing into no surface) and the drop,
    # 0.5 mm below the deepest the force presses into the plate, was seen within 30 ms
    last = first["insert"] - 1
    fell = np.flatnonzero(sr & over)
    assert over[last] and fell[0] > np.flatnonzero(sr)[0] and np.all(np.diff(fell) == 1) and fell[-1] == last
    assert (last - fell[0] + 1) * dt <= 0.03
    assert log["surface/z"][last, 0] < -force / k - 5e-4 < log["surface/z"][last - 1, 0]
    # insert: centred on the real axis, down at 1 cm/s, to the bottom with the force, done at the depth
    ins = ph["insert"]
    z_bottom = log["insert/z"][:, 0]
    vi = -np.diff(z_bottom) / dt
    moving = ins[1:] & ins[:-1]  # ticks inside the phase (the first step is the drop's, at 2 cm/s)
    assert np.median(vi[moving]) == pytest.approx(0.01, rel=1e-3) and vi[moving].max() <= 0.01 + 1e-6
    assert np.abs(log["centre/z"][-1]).max() < 1e-5
    assert z_bottom[-1] < 2e-4  # the tip at the depth, pressed F / k into the bottom:
    assert depth - z_bottom[-1] == pytest.approx(depth + force / k, abs=2e-5)  # its depth below the entry
    F_bottom = log["insert/F_true"][:, 0]
    assert F_bottom[~ins].max() == 0.0 and F_bottom[-1] == pytest.approx(force, rel=0.05)
    # the limit: no force the task controls ever above it
    assert F_plate[ph["contact"] | sr].max() <= limit and F_bottom.max() <= limit
    dur = {ph_["phase"]: ph_["duration_s"] for ph_ in s["visited"]}
    assert dur["insert"] == pytest.approx(depth / 0.01 + 0.2, abs=0.35)
    print(f"\npeg_in_hole {values or 'defaults'}: phases {dur}, search force {F_plate[sr].min():.4f}.."
          f"{F_plate[sr].max():.4f} N, seated at {F_bottom[-1]:.3f} N")


def test_peg_in_hole_search_times_out_into_its_error_phase():
    """A hole 20 mm off, a search radius of 8 mm: the spiral ends, the run ends in
    'search_failed' with the reason."""
    spec = instance("peg_in_hole", {"offset_x": 0.02, "offset_y": 0.0, "search_radius": 0.008})
    log = run(spec)
    s = summarize(log)["phases"]
    assert s["outcome"] == "failure" and s["message"] == "no hole within 8 mm of the nominal position"
    assert visited(log) == ["approach", "contact", "search"]
    assert s["visited"][-1]["duration_s"] == pytest.approx(7.7, abs=2 * spec.control.dt)
    assert log.events[-1]["to"] == "search_failed"
    assert log["insert/F_true"].max() == 0.0


def test_peg_in_hole_a_hole_at_the_nominal_place_is_fallen_into_without_a_search():
    """The real hole 1 mm from the nominal one: the peg comes down on the
    opening, no surface pushes back, and the drop takes it from contact straight
    to insert (no spiral)."""
    spec = instance("peg_in_hole", {"offset_x": 0.001, "offset_y": 0.0})
    log = run(spec)
    assert summarize(log)["phases"]["outcome"] == "success"
    assert visited(log) == ["approach", "contact", "insert"]
    assert log["surface/F_true"].max() == 0.0
    assert [e["monitor"] for e in log.events][1] == "peg dropped into the hole"


def test_peg_in_hole_overload_ends_in_failure():
    spec = instance("peg_in_hole", {"force": 12, "force_limit": 8})
    log = run(spec)
    s = summarize(log)["phases"]
    assert s["outcome"] == "failure" and s["message"] == "force above 8 N"
    assert visited(log) == ["approach", "contact"]
    assert log["surface/F_true"][-1, 0] == pytest.approx(8.0, abs=0.5)


# --------------------------------------------------------------------------- surface_polishing

DRUM_R = 0.12
POLISH_OTHER = {"pattern": "spiral", "force": 20, "size": 0.03, "speed": 0.08}


@pytest.mark.parametrize("values", [{}, POLISH_OTHER], ids=["defaults", "other"])
def test_surface_polishing_holds_the_normal_force_over_the_pattern(values):
    """On the drum: the force constant, the tool axis normal to the surface, the
    pattern traced on the surface at constant speed."""
    spec = instance("surface_polishing", values)
    p = {"pattern": "raster", "force": 10, "size": 0.04, "speed": 0.05} | values
    assert f"a {p['pattern']} {200 * p['size']:g} cm across" in spec.description
    log = run(spec)
    dt, t = spec.control.dt, log["t"]
    s = summarize(log)["phases"]
    assert s["outcome"] == "success" and visited(log) == ["approach", "contact", "polish"]
    pol = phase_mask(spec, log, "polish")
    F = log["press/F_true"][:, 0]
    assert np.abs(F[pol] - p["force"]).max() < 0.01 * p["force"]
    assert F.max() < 1.01 * p["force"]
    app = phase_mask(spec, log, "approach")
    assert F[app].max() == 0.0  # it starts in free space, and ends the approach 1 cm above the top of the drum
    assert log["press/z"][np.nonzero(app)[0][-1], 0] == pytest.approx(DRUM_R + 0.01, abs=5e-4)
    assert np.abs(log["trace/z"][np.nonzero(app)[0][-1]]).max() < 1e-3
    # the pattern, on the surface: arc length R theta and the axial z
    uv = np.column_stack([DRUM_R * log["trace/z"][:, 0], log["trace/z"][:, 1]])
    assert np.abs(log["trace/error"][pol, 0]).max() * DRUM_R < 2 * p["speed"] * dt
    assert np.abs(log["trace/error"][pol, 1]).max() < 2 * p["speed"] * dt
    if p["pattern"] == "raster":
        np.testing.assert_allclose(np.ptp(uv[pol], axis=0), 2 * p["size"], atol=5e-4)
    else:
        assert np.linalg.norm(uv[pol], axis=1).max() == pytest.approx(p["size"], abs=5e-4)
    t_in = t - t[np.argmax(pol)]  # phase time: the pattern's waypoints run on it
    t_pattern = spec.phases[2].overrides["trace"].target.times[-1]
    sp = speed(uv, dt)[pol[1:] & (t_in[1:] > 0.02) & (t_in[1:] < t_pattern)]
    assert np.median(sp) == pytest.approx(p["speed"], rel=2e-3)
    inner = np.percentile(sp, [5, 95])
    assert inner[0] > 0.97 * p["speed"] and inner[1] < 1.03 * p["speed"]
    # the tool axis is normal to the drum (radial) wherever the pad is
    task = compile_task(spec)
    kin = Kinematics(task)
    fi = task.feature_index
    axis_w = pin.rpy.rpyToMatrix(-math.pi / 2, -math.pi / 2, 0.0)[:, 2]
    centre = np.array([0.40, 0.0, 0.20])
    worst = 0.0
    for k in np.nonzero(pol)[0][::20]:
        kin.update(log["q"][k])
        tool = kin.p[fi["pad"]] - kin.p[fi["tool_back"]]
        radial = kin.p[fi["pad"]] - centre
        radial -= radial.dot(axis_w) * axis_w
        cosang = -tool.dot(radial) / (np.linalg.norm(tool) * np.linalg.norm(radial))
        worst = max(worst, math.acos(min(1.0, cosang)))
    assert worst < 2e-3
    print(f"\nsurface_polishing {values or 'defaults'}: F {F[pol].min():.4f}..{F[pol].max():.4f} N, speed p5/p95 "
          f"{inner[0]:.4f}/{inner[1]:.4f} m/s, tool off the normal <= {worst:.2g} rad")


# --------------------------------------------------------------------------- spray_painting

SPRAY_OTHER = {"standoff": 0.15, "width": 0.15, "spacing": 0.03, "passes": 3, "speed": 0.08}


@pytest.mark.parametrize("values", [{}, SPRAY_OTHER], ids=["defaults", "other"])
def test_spray_painting_raster_at_constant_standoff_and_speed(values):
    """Stand-off and beam normal held, the raster's passes where and as long as
    asked, the spot at constant speed, the rotation about the beam free."""
    spec = instance("spray_painting", values)
    p = {"standoff": 0.2, "width": 0.24, "spacing": 0.05, "passes": 4, "speed": 0.15} | values
    n, w, sp_d = p["passes"], p["width"], p["speed"]
    assert f"a raster of {n} passes" in spec.description
    task = compile_task(spec)
    assert task.n_rows == 5 and "alpha" not in spec.constraints[2].coords  # alpha, about the beam, free
    log = run(spec)
    dt, t = spec.control.dt, log["t"]
    t_end = 2.0 + (n * w + (n - 1) * p["spacing"]) / sp_d
    assert t[-1] == pytest.approx(t_end + 1.0, abs=dt)
    on = t >= 2.0
    assert np.abs(log["standoff/error"][on]).max() < 5e-5
    assert log["standoff/z"][-1, 0] == pytest.approx(-p["standoff"], abs=1e-6)
    assert np.abs(log["beam_normal/error"][on]).max() < 1e-4
    assert np.abs(log["raster/error"][on]).max() < 1.5 * sp_d * dt
    xy = log["raster/z"]
    # each pass: y at its level, x over the whole width
    for i in range(n):
        t0 = 2.0 + i * (w + p["spacing"]) / sp_d
        m = (t > t0 + 0.15) & (t < t0 + w / sp_d - 0.05)  # after the corner's one-tick error has decayed
        y = i * p["spacing"] - (n - 1) * p["spacing"] / 2
        assert np.abs(xy[m, 1] - y).max() < 1e-4, i
        seg = (t >= t0) & (t <= t0 + w / sp_d)
        assert np.ptp(xy[seg, 0]) == pytest.approx(w, abs=1e-3)
    assert np.ptp(xy[on, 1]) == pytest.approx((n - 1) * p["spacing"], abs=1e-3)
    # constant speed along the path (the corners excepted: one tick)
    sp = speed(xy, dt)
    moving = (t[1:] > 2.05) & (t[1:] < t_end - 0.05)
    assert np.median(sp[moving]) == pytest.approx(sp_d, rel=1e-3)
    inner = np.percentile(sp[moving], [2, 98])
    assert inner[0] > 0.98 * sp_d and inner[1] < 1.02 * sp_d
    print(f"\nspray_painting {values or 'defaults'}: stand-off error <= {np.abs(log['standoff/error'][on]).max():.2g} m,"
          f" speed p2/p98 {inner[0]:.4f}/{inner[1]:.4f} m/s")


# --------------------------------------------------------------------------- hand_grasp

FINGERS = ("index", "middle", "ring", "thumb")


@pytest.mark.parametrize("values", [{}, {"radius": 0.03, "force": 4}], ids=["defaults", "other"])
def test_hand_grasp_holds_the_force_at_every_fingertip(values):
    """Each fingertip starts off the ball, closes at up to 5 cm/s and holds the
    grasp force through the pad stiffness, without overshoot."""
    spec = instance("hand_grasp", values)
    p = {"radius": 0.04, "force": 2} | values
    assert f"radius {100 * p['radius']:g} cm" in spec.description
    log = run(spec)
    dt, t = spec.control.dt, log["t"]
    contact_r, k = p["radius"] + 0.012, 2000.0
    settled = []
    for f in FINGERS:
        F, r = log[f"grip_{f}/F_true"][:, 0], log[f"grip_{f}/z"][:, 0]
        assert F[0] == 0.0 and r[0] > contact_r + 0.005, f
        assert np.max(-np.diff(r)) / dt <= 0.05 * (1 + 1e-3), f  # (the chart is nonlinear within a tick)
        assert F.max() <= p["force"] * (1 + 1e-6), f
        assert F[-1] == pytest.approx(p["force"], rel=1e-3), f
        assert r[-1] == pytest.approx(contact_r - p["force"] / k, abs=1e-6), f
        settled.append(float(t[np.argmax(np.abs(F - p["force"]) < 0.01 * p["force"])]))
    assert max(settled) < 2.5
    assert np.all(log["solver/status"] == 0)
    print(f"\nhand_grasp {values or 'defaults'}: fingertips at {p['force']} N +-1% from t = "
          + ", ".join(f"{f} {s:.2f} s" for f, s in zip(FINGERS, settled)))


# --------------------------------------------------------------------------- cooperating_robots

COOP_OTHER = {"mounting": "panda_shoulder", "path": "circle", "object_size": 0.36, "path_size": 0.06,
              "path_period": 3}


@pytest.mark.parametrize("values", [{}, COOP_OTHER], ids=["defaults", "other"])
def test_cooperating_robots_hold_the_bar_while_carrying_it(values):
    """Priority 0 holds the grips' relative pose exactly while priority 1 carries
    the bar along its path; both robots move (and, mounted on panda_link1, the
    UR5's base moves with the Panda's first joint)."""
    spec = instance("cooperating_robots", values)
    p = {"mounting": "world", "path": "lift", "object_size": 0.3, "path_size": 0.08, "path_period": 4} | values
    assert f"mounting is {p['mounting']}" in spec.description
    log = run(spec)
    t = log["t"]
    held = t >= 1.0
    hold_target = [p["object_size"], 0, 0, 0, 0, 0]
    np.testing.assert_allclose(log["hold/z"][held], np.tile(hold_target, (held.sum(), 1)), atol=1e-5)
    carry = log["carry/z"][held]
    assert np.abs(log["carry/error"][t >= 1.2]).max() < 1e-3
    assert np.abs(log["carry_orientation/error"][held]).max() < 1e-4
    if p["path"] == "lift":
        assert np.ptp(carry[:, 2]) == pytest.approx(2 * p["path_size"], abs=2e-3)
        assert np.ptp(carry[:, :2], axis=0).max() < 1e-3
    else:
        np.testing.assert_allclose(np.ptp(carry[:, :2], axis=0), 2 * p["path_size"], atol=2e-3)
        assert np.ptp(carry[:, 2]) < 1e-3
    q = log["q"]
    assert np.ptp(q[:, :7], axis=0).max() > 0.05 and np.ptp(q[:, 7:], axis=0).max() > 0.05
    if p["mounting"] == "panda_shoulder":
        task = compile_task(spec)
        data = task.model.createData()
        fid = task.model.getFrameId("ur5/base_link")
        base = []
        for k in range(0, len(t), 50):
            pin.framesForwardKinematics(task.model, data, q[k])
            base.append(data.oMf[fid].translation.copy())
        base = np.array(base)
        assert np.ptp(q[:, 0]) > 0.05  # the Panda's first joint turns ...
        assert np.ptp(base[:, 1]) > 0.02  # ... and carries the UR5's base round with it
        np.testing.assert_allclose(np.linalg.norm(base[:, :2], axis=1), 0.9, atol=1e-9)
    print(f"\ncooperating_robots {values or 'defaults'}: hold error <= {np.abs(log['hold/error'][held]).max():.2g},"
          f" carry error <= {np.abs(log['carry/error'][t >= 1.2]).max():.2g}")


def test_cooperating_robots_on_the_panda_base_is_the_world_mounting():
    """Mounted on panda_link0 (at the world origin) the UR5 is where it stands on
    the world: the same run, tick for tick."""
    a = run(instance("cooperating_robots", {"mounting": "world"}), duration=1.5)
    b = run(instance("cooperating_robots", {"mounting": "panda_base"}), duration=1.5)
    np.testing.assert_allclose(a["q"], b["q"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a["hold/z"], b["hold/z"], rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- mobile_manipulation


@pytest.mark.parametrize("values", [{}, {"target_x": 2.8, "target_y": -0.8, "target_z": 1.05}], ids=["defaults", "other"])
def test_mobile_manipulation_drives_the_base_to_a_target_beyond_the_arm(values):
    """TIAGo's planar base and arm in one QP: a target farther from the shoulder
    than the arm is long is reached, the head camera pointing at it."""
    spec = instance("mobile_manipulation", values)
    p = {"target_x": 2.0, "target_y": 0.3, "target_z": 0.8} | values
    goal = np.array([p["target_x"], p["target_y"], p["target_z"]])
    task = compile_task(spec)
    assert task.model.joints[1].shortname() == "JointModelPlanar"
    data = task.model.createData()
    pin.framesForwardKinematics(task.model, data, task.q0)
    chain = [data.oMf[task.model.getFrameId(f"tiago/{n}")].translation.copy()
             for n in [f"arm_{i}_link" for i in range(1, 8)] + ["arm_tool_link"]]
    arm_length = sum(np.linalg.norm(b - a) for a, b in zip(chain, chain[1:]))  # an upper bound of its reach
    beyond = np.linalg.norm(goal - chain[0]) - arm_length
    assert beyond > 0.2
    log = run(spec)
    t, q = log["t"], log["q"]
    assert np.abs(log["reach/error"][-1]).max() < 1e-3
    gaze, ahead = log["gaze/z"], log["in_front/z"][:, 0]
    off_axis = np.arctan2(np.hypot(gaze[:, 0], gaze[:, 1]), ahead)
    assert ahead.min() >= 0.2 - 1e-6 and off_axis[t >= 2.0].max() < 5e-3
    drove = np.linalg.norm(q[-1, :2] - q[0, :2])
    assert drove > beyond  # the base covered what the arm cannot
    arm = [task.model.joints[task.model.getJointId(f"tiago/arm_{i}_joint")].idx_q for i in range(1, 8)]
    head = [task.model.joints[task.model.getJointId(f"tiago/head_{i}_joint")].idx_q for i in (1, 2)]
    assert np.ptp(q[:, arm], axis=0).max() > 0.05 and np.ptp(q[:, head], axis=0).max() > 0.05
    assert np.all(log["solver/status"] == 0)
    print(f"\nmobile_manipulation {values or 'defaults'}: target {beyond:.2f} m beyond the arm, base drove {drove:.2f} m,"
          f" reach error {np.abs(log['reach/error'][-1]).max():.1g} m, camera off-axis <= {off_axis[t >= 2].max():.1g} rad")


# --------------------------------------------------------------------------- humanoid_reach


@pytest.mark.parametrize("values", [{}, {"target_x": 0.8, "target_y": -0.2, "target_z": 0.9, "margin": 0.04}],
                         ids=["defaults", "other"])
def test_humanoid_reach_keeps_the_centre_of_mass_over_the_feet(values):
    """Talos: soles held, the CoM inside the support polygon (for the far target
    on its edge: the inequality active), the right hand on the target, the
    left hand holding its pose."""
    spec = instance("humanoid_reach", values)
    p = {"target_x": 0.45, "target_y": -0.3, "target_z": 0.95, "margin": 0.03} | values
    balance = next(c for c in spec.constraints if c.name == "balance")
    lo, hi = np.array(balance.lower.value), np.array(balance.upper.value)
    np.testing.assert_allclose(hi - lo, [0.2209 - 2 * p["margin"], 0.3044 - 2 * p["margin"]], atol=1e-9)
    assert spec.posture.priority is None  # the posture is a level below every constraint
    log = run(spec)
    t, q = log["t"], log["q"]
    com = log["balance/z"]
    assert np.all(com >= lo - 1e-6) and np.all(com <= hi + 1e-6)
    task = compile_task(spec)  # the feature is the robot's centre of mass
    for k in (0, len(t) // 2, len(t) - 1):
        c = pin.centerOfMass(task.model, task.model.createData(), q[k])
        np.testing.assert_allclose(com[k], c[:2], atol=1e-9)
    assert np.abs(log["left_foot/error"]).max() < 5e-5 and np.abs(log["right_foot/error"]).max() < 5e-5
    assert np.abs(log["left_hand_pose/error"][t >= 3.0]).max() < 1e-4
    assert np.abs(log["left_hand_pose/error"]).max() < 5e-3
    assert np.abs(log["reach/error"][-1]).max() < 1e-3
    on_edge = np.abs(com[:, 0] - hi[0]) < 1e-4
    if values:  # the far target: the CoM rides on the front edge for the rest of the run
        assert on_edge[t >= 2.5].all()
    else:
        assert com[:, 0].max() < hi[0] - 0.02 and not on_edge.any()
    print(f"\nhumanoid_reach {values or 'defaults'}: CoM x max {com[:, 0].max():.4f} (edge {hi[0]:.4f}), feet error <= "
          f"{max(np.abs(log['left_foot/error']).max(), np.abs(log['right_foot/error']).max()):.1g}, reach error "
          f"{np.abs(log['reach/error'][-1]).max():.1g} m")
