"""The distributions a sweep draws from, and their text form (``--vary NAME=DIST``).

    uniform(a, b)        U[a, b)                       (a <= b)
    normal(mu, sigma)    N(mu, sigma^2)                (sigma >= 0)
    choice(v1, v2, ...)  one of the values, each with probability 1/k
    grid(v1, v2, ...)    every value: the sweep runs each grid cell (the product of all grids)
    linspace(a, b, n)    a grid of n values evenly spaced from a to b, both included
    v                    a fixed value (a bare literal)

An argument is a number, ``true`` / ``false``, a string (bare or quoted) or
the name of a quantity varied before this one: ``--vary sigma=grid(0.001,0.003)
--vary offset_x=normal(0,sigma)`` draws the offset with each cell's sigma.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

KINDS = ("uniform", "normal", "choice", "grid", "linspace", "fixed")
_CALL = re.compile(r"^\s*([A-Za-z_]+)\s*\((.*)\)\s*$", re.S)
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")


class DistError(ValueError):
    """A distribution's text or arguments are wrong; the message says which and why."""


@dataclass(frozen=True)
class Ref:
    """An argument that is another varied quantity's value in the same run."""

    name: str

    def __str__(self) -> str:
        return self.name


def _literal(text: str, known: set[str]) -> Any:
    t = text.strip()
    if not t:
        raise DistError("an empty argument")
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "'\"":
        return t[1:-1]
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        v = int(t) if re.fullmatch(r"[+-]?\d+", t) else float(t)
    except ValueError:
        return Ref(t) if t in known else t
    if isinstance(v, float) and not math.isfinite(v):
        raise DistError(f"'{t}' is not a finite number")
    return v


@dataclass(frozen=True)
class Dist:
    """One distribution: its kind and its arguments (literals or :class:`Ref`)."""

    kind: str
    args: tuple

    @property
    def is_grid(self) -> bool:
        return self.kind in ("grid", "linspace")

    @property
    def refs(self) -> list[str]:
        return [a.name for a in self.args if isinstance(a, Ref)]

    def grid_values(self) -> list:
        """The values of a grid, in order."""
        if self.kind == "grid":
            return list(self.args)
        a, b, n = self.args
        # (to 12 significant digits: linspace(0, 1.2, 5) is 0.9, not 0.8999999999999999, in the table too)
        return [float(f"{x:.12g}") for x in np.linspace(float(a), float(b), int(n))]

    def support(self) -> list:
        """Values that bound what it can draw (for checks made before any run): the ends of a uniform,
        mu +- 2.576 sigma of a normal (99% of its mass), every value of a choice or grid."""
        if self.refs:
            return []
        if self.kind == "uniform":
            return list(self.args)
        if self.kind == "normal":
            mu, s = self.args
            return [mu - 2.576 * s, mu + 2.576 * s] if s > 0 else [mu]
        if self.kind == "fixed":
            return [self.args[0]]
        return self.grid_values() if self.is_grid else list(self.args)

    def draw(self, rng: np.random.Generator, env: dict[str, Any], *, bounds=None) -> Any:
        """One value (not for grids: their value comes from the cell). ``env``: the values drawn so far in
        this run (for :class:`Ref` arguments); ``bounds`` (lo, hi): a normal is truncated to them
        (redrawn, so its shape inside is kept)."""
        args = [env[a.name] if isinstance(a, Ref) else a for a in self.args]
        if self.kind == "fixed":
            return args[0]
        if self.kind == "choice":
            return args[int(rng.integers(len(args)))]
        a, b = (_number(x, self) for x in args)
        if self.kind == "uniform":
            if a > b:
                raise DistError(f"{self}: lower end {a:g} > upper end {b:g}")
            return float(rng.uniform(a, b))
        if b < 0:
            raise DistError(f"{self}: sigma must be >= 0 (got {b:g})")
        lo, hi = bounds if bounds is not None else (None, None)
        for _ in range(1000):
            v = float(rng.normal(a, b)) if b > 0 else float(a)
            if (lo is None or v >= lo) and (hi is None or v <= hi):
                return v
        raise DistError(f"{self}: no draw in 1000 fell inside the limits [{lo:g}, {hi:g}]")

    def __str__(self) -> str:
        if self.kind == "fixed":
            return _text(self.args[0])
        return f"{self.kind}({', '.join(_text(a) for a in self.args)})"


def _text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _number(v: Any, d: Dist) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise DistError(f"{d}: '{v}' is not a number")
    return float(v)


def parse_dist(text: str, known: set[str] = frozenset()) -> Dist:
    """``normal(0, 0.003)`` -> Dist('normal', (0, 0.003)); a bare literal is fixed. ``known``: the names of
    quantities varied before (an argument naming one is a :class:`Ref`). Raises :class:`DistError`."""
    if not isinstance(text, str):
        return Dist("fixed", (text,))
    m = _CALL.match(text)
    if not m:
        if "(" in text or ")" in text:
            raise DistError(f"'{text}' is not a distribution: expected one of {', '.join(KINDS[:-1])}(...)")
        return Dist("fixed", (_literal(text, set(known)),))  # (a known name: the same value as that quantity)
    kind, inner = m.group(1).lower(), m.group(2)
    if kind not in KINDS[:-1]:
        raise DistError(f"unknown distribution '{m.group(1)}': expected one of {', '.join(KINDS[:-1])}")
    args = tuple(_literal(a, set(known)) for a in inner.split(",")) if inner.strip() else ()
    d = Dist(kind, args)
    _check(d)
    return d


def _check(d: Dist) -> None:
    n = len(d.args)
    if d.kind in ("uniform", "normal"):
        if n != 2:
            raise DistError(f"{d.kind} takes 2 arguments ({'a, b' if d.kind == 'uniform' else 'mu, sigma'}), got {n}")
        for a in d.args:
            if not isinstance(a, Ref):
                _number(a, d)
        a, b = d.args
        if d.kind == "uniform" and not d.refs and a > b:
            raise DistError(f"{d}: lower end {a:g} > upper end {b:g}")
        if d.kind == "normal" and not isinstance(b, Ref) and b < 0:
            raise DistError(f"{d}: sigma must be >= 0 (got {b:g})")
    elif d.kind == "linspace":
        if n != 3 or d.refs:
            raise DistError(f"linspace takes 3 numbers (a, b, n), got {n} arguments")
        for a in d.args:
            _number(a, d)
        if not (isinstance(d.args[2], int) and d.args[2] >= 1):
            raise DistError(f"{d}: n must be an integer >= 1 (got {d.args[2]})")
    else:  # choice, grid
        if n < 1:
            raise DistError(f"{d.kind} takes at least one value")
        if d.kind == "grid" and d.refs:
            raise DistError(f"{d}: a grid's values must be literals (a grid is not drawn per run)")


def valid_name(name: str) -> bool:
    return bool(_NAME.match(name))


__all__ = ["Dist", "DistError", "KINDS", "Ref", "parse_dist", "valid_name"]
