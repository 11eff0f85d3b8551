"""Target profiles: values, and derivatives that match finite differences
(the feedforward of eq. 13 must be the true rate of z_d)."""

from __future__ import annotations

import numpy as np
import pytest

from taskspec.solver.compile.profiles import compile_profile
from taskspec.solver.spec.profiles import Constant, Ramp, Sine, Waypoints

PROFILES = [
    Constant(type="constant", value=[0.1, -0.2]),
    Ramp(type="ramp", start=[0.0, 1.0], end=[1.0, -1.0], t0=1.0, duration=2.0),
    Sine(type="sine", offset=[0.1, 0.0], amplitude=[0.05, 0.02], period=3.0, phase=[0.5, 0.0], t0=1.0, t1=7.0),
    Waypoints(type="waypoints", times=[0.0, 1.0, 2.5, 4.0], values=[[0, 0], [1, 2], [1, -1], [0, 0]]),
]


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.type)
def test_rate_matches_finite_difference(profile):
    cp = compile_profile(profile, 2)
    h = 1e-6
    for t in np.linspace(0.05, 7.9, 157):
        if profile.type in ("ramp", "waypoints") and min(abs(t - k) for k in (1.0, 2.5, 3.0, 4.0)) < 1e-3:
            continue  # kinks
        if profile.type == "sine" and min(abs(t - 1.0), abs(t - 7.0)) < 1e-3:
            continue
        v, vdot, vddot = cp.at(t)
        fd = (cp.at(t + h)[0] - cp.at(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(vdot, fd, atol=1e-6)
        fd2 = (cp.at(t + h)[1] - cp.at(t - h)[1]) / (2 * h)
        np.testing.assert_allclose(vddot, fd2, atol=1e-4)


def test_sine_holds_outside_its_window():
    cp = compile_profile(Sine(type="sine", offset=1.0, amplitude=0.5, period=2.0, t0=3.0, t1=4.5), 1)
    assert cp.at(0.0)[0][0] == pytest.approx(1.0)
    assert cp.at(0.0)[1][0] == 0.0
    end = cp.at(4.5)[0][0]
    assert cp.at(9.0)[0][0] == pytest.approx(end)
    assert cp.at(9.0)[1][0] == 0.0
    assert cp.at(3.5)[0][0] == pytest.approx(1.0 + 0.5 * np.sin(np.pi * 0.5))


def test_waypoints_step_and_ends():
    cp = compile_profile(Waypoints(type="waypoints", times=[0.0, 10.0, 10.0, 12.0], values=[0.0, 0.0, 10.0, 10.0]), 1)
    assert cp.at(9.999)[0][0] == 0.0
    assert cp.at(10.001)[0][0] == 10.0
    assert cp.at(50.0)[0][0] == 10.0
    assert cp.at(-1.0)[0][0] == 0.0


def test_scalar_broadcasts_to_every_coordinate():
    cp = compile_profile(Constant(type="constant", value=0.3), 3)
    np.testing.assert_array_equal(cp.at(1.0)[0], [0.3, 0.3, 0.3])
