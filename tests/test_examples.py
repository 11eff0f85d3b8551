"""The examples run, exit 0 and print the figures that prove their claims;
the chart of examples/02_custom_chart.py passes a finite-difference check of
its J_Z (tests/test_charts.py collects CHARTS before any example registers)."""

from __future__ import annotations

import importlib.util
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from taskspec.solver import api
from taskspec.solver.api import TaskError, TaskSpec, parse_task
from taskspec.solver.compile.charts import get_chart
from taskspec.solver.inspect import wrap_angle
from taskspec.solver.spec.registry import CHARTS, SENSORS

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("[0-9][0-9]_*.py"))

NUMBER = r"([-+0-9.eE]+|nan|inf)"
KEY_FIGURES = {
    # example stem -> (regex with one number, check on it)
    "00_run_a_task": [(rf"worst final \|error\|: {NUMBER}", lambda x: x < 1e-4),
                      (rf"real-time factor: {NUMBER}", lambda x: math.isfinite(x) and x > 0)],
    "01_build_a_task_in_code": [(rf"final max \|error\| of over_the_middle: {NUMBER}", lambda x: x < 1e-4),
                                (rf"final force: {NUMBER} N true", lambda x: abs(x - 10.0) < 0.3)],
    "02_custom_chart": [(rf"J_Z vs central finite differences: max abs error {NUMBER}", lambda x: x <= 1e-6),
                        (rf"final max \|error\|: {NUMBER}", lambda x: x < 1e-5)],
    "03_custom_law": [(rf"max \|measured rate - v_d\| while cruising: {NUMBER} m/s", lambda x: x < 1e-6)],
    "04_external_loop": [(rf"final max \|error\|: {NUMBER} m", lambda x: x < 1e-3),
                         (rf"deadline misses: {NUMBER} of 4000 ticks", lambda x: 0 <= x <= 4000),
                         (rf"tick jitter \(start - due\): p50 {NUMBER} us", lambda x: math.isfinite(x))],
    "05_custom_sensor": [(rf"final \|estimate - truth\|: {NUMBER} mm", lambda x: x < 1.0),
                         (rf"readings: {NUMBER} of 4000 ticks", lambda x: x == 4000)],
}


def test_every_example_is_covered():
    assert EXAMPLES, "no examples found"
    assert {p.stem for p in EXAMPLES} >= set(KEY_FIGURES)


@pytest.mark.slow  # each is a process of its own that imports everything and runs for seconds
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(path: Path, tmp_path: Path):
    args = [sys.executable, str(path)]
    if path.stem == "00_run_a_task":
        args += ["--duration", "3", "--out", str(tmp_path / "out")]
    if path.stem == "04_external_loop":
        args += ["--seconds", "4"]  # shortened; on a loaded machine ticks start late, which it reports
    # Run from elsewhere: the examples find the repo from __file__.
    proc = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, f"{path.name} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    for pattern, ok in KEY_FIGURES.get(path.stem, []):
        m = re.search(pattern, proc.stdout)
        assert m, f"{path.name} printed no '{pattern}':\n{proc.stdout}"
        assert ok(float(m.group(1))), f"{path.name}: {m.group(0)}"
    if path.stem == "00_run_a_task":
        assert {"log.npz", "log.csv", "summary.json"} <= {p.name for p in (tmp_path / "out").iterdir()}
    if path.stem == "01_build_a_task_in_code":
        assert "load_task(save_task(spec)) == spec: True" in proc.stdout
        assert "outcome: success" in proc.stdout and "phases: approach -> press -> done" in proc.stdout


# --------------------------------------------------------------------------- the sensor kind of example 05


@pytest.fixture
def axis_laser():
    """Import example 05 (registering its sensor kind; its run is under main()) and unregister it after."""
    spec = importlib.util.spec_from_file_location("example_05_custom_sensor", ROOT / "examples" / "05_custom_sensor.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # as an import does: pydantic resolves the module's annotations there
    spec.loader.exec_module(module)
    try:
        yield module
    finally:
        SENSORS.remove("axis_laser")
        del sys.modules[spec.name]


def test_the_example_sensor_kind_passes_the_measurement_jacobian_test(axis_laser):
    """The finite-difference test of every sensor kind (tests/test_sensors.py) picks the new kind up."""
    from test_sensors import measurement_fd_errors

    assert "axis_laser" in SENSORS and "axis_laser" in str(TaskSpec.model_json_schema())
    for nested in (False, True):
        worst = measurement_fd_errors("panda", nested, kinds=["axis_laser", "distance"])
        assert set(worst) == {"axis_laser", "distance"} and max(worst.values()) <= 1e-6, worst


def test_an_unregistered_kind_is_refused_with_the_known_ones():
    d = {"format": 1, "sensors": [{"name": "s", "kind": "axis_laser", "sigma": 0.1}]}
    with pytest.raises(TaskError) as e:
        parse_task(d)
    assert "sensors[0]: 'kind' must be one of force, distance, pose (got 'axis_laser')" in str(e.value) or \
        "(got 'axis_laser')" in str(e.value), str(e.value)


# --------------------------------------------------------------------------- the chart of example 02


@pytest.fixture
def tilt_chart():
    """Import example 02 (registering its chart) and unregister it afterwards."""
    saved = dict(CHARTS)
    spec = importlib.util.spec_from_file_location("example_02_custom_chart", ROOT / "examples" / "02_custom_chart.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    try:
        yield get_chart("tilt")
    finally:
        CHARTS.clear()
        CHARTS.update(saved)


def _random_rotation(rng) -> np.ndarray:
    w, x, y, z = rng.normal(size=4)
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def chart_fd_error(chart: api.Chart, *, seed: int = 0, samples: int = 20, h: float = 1e-6) -> float:
    """Max |J_Z - J_fd| of every coordinate of ``chart`` over random poses of
    two moving features: the chart's pair plan against central differences of
    its values, each feature moved by one of its 6 world-frame twist components
    at a time (x = (v1, w1, v2, w2), J_v1 = [I 0 0 0], ...). Singular samples
    are skipped, but must stay finite."""
    rng = np.random.default_rng(seed)
    k = len(chart.coords)
    ang = np.array([c in chart.angular for c in chart.coords])
    I, O = np.eye(3), np.zeros((3, 3))
    Jv = [np.hstack([I, O, O, O]), np.hstack([O, O, I, O])]
    Jw = [np.hstack([O, I, O, O]), np.hstack([O, O, O, I])]

    def values(R, p):
        R1t = R[0].T
        return chart.values(R1t @ (p[1] - p[0]), R1t @ R[1])

    worst, checked = 0.0, 0
    for _ in range(samples):
        R = [_random_rotation(rng), _random_rotation(rng)]
        p = [rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.5, 0.5, 3)]
        plan = chart.plan(0, 1, list(range(k)), list(range(k)), world1=False, world2=False, R=R, p=p)
        z, J = np.zeros(k), np.zeros((k, 12))
        singular = plan.evaluate(R, p, Jv, Jw, z, J)
        assert np.all(np.isfinite(z)) and np.all(np.isfinite(J))
        np.testing.assert_allclose(z, values(R, p), atol=1e-12)
        if singular:
            continue
        J_fd = np.zeros_like(J)
        for i in range(12):
            f, lin, j = i // 6, i % 6 < 3, i % 3  # feature, linear or angular, axis
            e = np.zeros(3)
            e[j] = h
            moved = []
            for s in (1.0, -1.0):
                Rs, ps = list(R), list(p)
                if lin:
                    ps[f] = p[f] + s * e
                else:
                    Rs[f] = pin.exp3(s * e) @ R[f]
                moved.append(values(Rs, ps))
            dz = moved[0] - moved[1]
            dz[ang] = wrap_angle(dz[ang])
            J_fd[:, i] = dz / (2 * h)
        worst = max(worst, float(np.abs(J - J_fd).max()))
        checked += 1
    assert checked >= samples // 2, f"only {checked} of {samples} samples were away from singular points"
    return worst


@pytest.mark.parametrize("name", ["pose", "tilt"])
def test_chart_jacobian_matches_finite_differences(name, tilt_chart):
    """'pose' checks the checker on a built-in chart; 'tilt' is example 02's."""
    chart = get_chart(name)
    assert chart.coords and set(chart.angular) <= set(chart.coords)
    assert chart_fd_error(chart) <= 1e-6


def test_tilt_chart_values_and_singular_point(tilt_chart):
    tilt = math.radians(30.0)
    R = pin.exp3(np.array([0.0, tilt, 0.0]))  # z axis leant towards +x
    z, Dp, Dw, singular = tilt_chart.local(np.zeros(3), R)
    np.testing.assert_allclose(z, [tilt, 0.0], atol=1e-12)
    assert not singular and Dp.shape == Dw.shape == (2, 3) and not Dp.any()
    z, Dp, Dw, singular = tilt_chart.local(np.zeros(3), np.eye(3))
    assert singular and np.all(np.isfinite(Dw)) and z[0] == 0.0
