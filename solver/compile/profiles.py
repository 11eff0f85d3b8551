"""Target profiles z_d(t) with their time derivatives (the feedforward
zdot_ff of eq. 13 and zddot_ff of eq. 18).

Each profile is compiled once into an object with ``at(t) -> (z_d, zdot_d,
zddot_d)``, three arrays of the constraint's k coordinates. Compiled profiles
are pure functions of t.
"""

from __future__ import annotations

import math

import numpy as np

from ..spec.profiles import Constant, Ramp, Sine, Waypoints


def _vec(v, k: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return np.full(k, float(a)) if a.ndim == 0 else a.copy()


class CompiledProfile:
    constant = False
    """True if z_d never changes (the tick then evaluates it once)"""
    steady = False
    """True while ``at(t)`` returns the same values at every t until something outside changes the
    profile (a phase's constant target once its blend is over: see ``phases.PhaseProfile``); a law
    may then keep what it wrote (``laws.EachTargets``)"""

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def into(self, t: float, v: np.ndarray, d1: np.ndarray, d2: np.ndarray) -> None:
        """Write ``at(t)`` into v, d1, d2 (views of a law's rows); a profile may do it without temporaries."""
        v[...], d1[...], d2[...] = self.at(t)


class _Constant(CompiledProfile):
    constant = True
    steady = True

    def __init__(self, p: Constant, k: int):
        self.v = _vec(p.value, k)
        self.zero = np.zeros(k)

    def at(self, t):
        return self.v, self.zero, self.zero


class _Ramp(CompiledProfile):
    def __init__(self, p: Ramp, k: int):
        self.a, self.b = _vec(p.start, k), _vec(p.end, k)
        self.t0, self.T = p.t0, p.duration
        self.rate = (self.b - self.a) / self.T
        self.zero = np.zeros(k)

    def at(self, t):
        if t <= self.t0:
            return self.a, self.zero, self.zero
        if t >= self.t0 + self.T:
            return self.b, self.zero, self.zero
        return self.a + self.rate * (t - self.t0), self.rate, self.zero


class _Sine(CompiledProfile):
    def __init__(self, p: Sine, k: int):
        self.off, self.amp, self.phase = _vec(p.offset, k), _vec(p.amplitude, k), _vec(p.phase, k)
        self.w = 2 * math.pi / p.period
        with np.errstate(all="ignore"):  # a period too short for dt is refused at compile time, never run
            self.aw = self.amp * self.w  # rate amplitude
            self.aw2 = -self.amp * (self.w * self.w)  # acceleration amplitude (sign included)
        self.t0 = p.t0
        self.t1 = p.t1 if p.t1 is not None else math.inf
        self.zero = np.zeros(k)

    def at(self, t):
        if t < self.t0 or t > self.t1:
            tc = self.t0 if t < self.t0 else self.t1
            return self.off + self.amp * np.sin(self.w * (tc - self.t0) + self.phase), self.zero, self.zero
        arg = self.w * (t - self.t0) + self.phase
        s = np.sin(arg)
        return self.off + self.amp * s, self.aw * np.cos(arg), self.aw2 * s

    def into(self, t, v, d1, d2):
        # at(t)'s operations on the same operands (bit-identical), the results written in place
        if t < self.t0 or t > self.t1:
            return CompiledProfile.into(self, t, v, d1, d2)
        arg = self.w * (t - self.t0) + self.phase
        s = np.sin(arg)
        np.multiply(self.amp, s, v)
        np.add(self.off, v, v)  # off + amp sin(arg)
        np.cos(arg, arg)
        np.multiply(self.aw, arg, d1)
        np.multiply(self.aw2, s, d2)


MIN_GAP = 1e-9
"""[s] waypoints closer than this are a step (the rate between them would overflow)"""


class _Waypoints(CompiledProfile):
    def __init__(self, p: Waypoints, k: int):
        self.t = np.asarray(p.times, dtype=float)
        self.v = np.stack([_vec(v, k) for v in p.values])
        self.zero = np.zeros(k)

    def at(self, t):
        ts = self.t
        if t <= ts[0]:
            return self.v[0], self.zero, self.zero
        if t >= ts[-1]:
            return self.v[-1], self.zero, self.zero
        i = int(np.searchsorted(ts, t, side="right")) - 1
        dt = ts[i + 1] - ts[i]
        if dt <= MIN_GAP:  # a step: hold the later value
            return self.v[i + 1], self.zero, self.zero
        rate = (self.v[i + 1] - self.v[i]) / dt
        return self.v[i] + rate * (t - ts[i]), rate, self.zero


_KINDS = {"constant": _Constant, "ramp": _Ramp, "sine": _Sine, "waypoints": _Waypoints}


def compile_profile(p, k: int) -> CompiledProfile:
    return _KINDS[p.type](p, k)
