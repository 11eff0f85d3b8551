"""A sweep bound to its task: what varies, how each run's task is built from its index.

What a quantity's NAME can be:

- a template parameter (``offset_x``, ``search_radius``): the value goes to
  :func:`~taskspec.solver.instantiate`, checked against the parameter's type and limits;
- ``prior_scale``: every uncertainty's truth is drawn from its prior with the spread
  scaled, truth = mean + prior_scale * sigma * n, n ~ N(0, 1) per coordinate (1 when the
  task has uncertainties and nothing varies it);
- ``truth.OBJECT.COORD`` (COORD in x y z roll pitch yaw): the object's truth offset;
- a path into the task document, dot-separated, list items by name or index:
  ``sensors.ft.sigma``, ``estimators.seam_ekf.enabled``, ``objects.plate.friction``,
  ``plant.type``, ``constraints.0.gain``. Missing dict keys are created; the
  schema checks the result like any task file.

A run is a pure function of (sweep, index). Its grid cell is ``index // runs`` and its
repetition ``rep = index % runs``; its random draws come from
``numpy.random.default_rng(SeedSequence([seed, rep]))``, in this order: the drawn
quantities in the order they are given, then (``noise='per-run'``) a seed for every
sensor, then (``truth='prior'``) a standard normal per uncertainty coordinate. The
same repetition of two cells therefore shares its draws (common random numbers):
"estimator on" against "estimator off", or two spiral radii, meet the same worlds,
and their difference is the method's, not the dice's.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..spec.errors import Issue, TaskError, did_you_mean
from ..spec.reading import parse_task
from ..spec.task import TaskSpec
from ..spec.taskfile import to_dict
from ..spec.templates import instantiate, is_template, load_template, template_parameters
from .dists import Dist, DistError, parse_dist, valid_name
from .kpis import parse_requirement

POSE = ("x", "y", "z", "roll", "pitch", "yaw")
MAX_RUNS = 10_000_000
MAX_SEED = 2**63 - 1


class SweepError(TaskError):
    """A sweep that cannot run; every issue names where (``--vary offset_x``, ``sweeps[0].runs``)."""


@dataclass(frozen=True)
class Quantity:
    """One varied quantity: its name, distribution and what it sets."""

    name: str
    dist: Dist
    target: str
    """'param', 'prior_scale', 'path', or 'free' (a name of the user's own, only an argument of later ones:
    ``sigma=grid(0.001, 0.003)`` for ``offset_x=normal(0, sigma)``)"""
    path: tuple = ()
    """for 'path': the document path, str keys and int list indices"""
    bounds: tuple[float | None, float | None] | None = None
    """for a number parameter: its (min, max); a normal is truncated to them"""
    where: str = ""
    """where it was given, for errors: '--vary offset_x' or 'sweeps[0].vary.offset_x'"""


@dataclass
class Sweep:
    """A sweep bound to its task: ``spec(index)`` builds run ``index``'s task."""

    name: str
    task_file: Path
    document: dict
    runs: int
    seed: int = 0
    quantities: list[Quantity] = field(default_factory=list)
    truth: str = "prior"
    """'prior': uncertainties' truths drawn from their priors; 'file': the file's truths"""
    noise: str = "per-run"
    """'per-run': every sensor gets a seed of its own each run; 'fixed': the file's seeds"""
    plant: str | None = None
    kpis: list[str] = field(default_factory=list)
    worst_by: str = ""
    max_cases: int = 100
    worst_count: int = 5
    require: list[tuple[str, str, float]] = field(default_factory=list)
    """success also asks these (KPI, op, bound): ``peak_force.contact_a <= 30``"""
    base: dict = field(default_factory=dict, repr=False)
    """the task document at the defaults (template parameters at their defaults), to_dict form"""

    # ---------------------------------------------------------------- shape
    @property
    def template(self) -> bool:
        return is_template(self.document)

    @property
    def grids(self) -> list[Quantity]:
        return [q for q in self.quantities if q.dist.is_grid]

    @property
    def cells(self) -> int:
        return math.prod(len(q.dist.grid_values()) for q in self.grids) if self.grids else 1

    @property
    def total(self) -> int:
        return self.cells * self.runs

    @property
    def uses_prior(self) -> bool:
        return self.truth == "prior" and bool(self.base.get("uncertainties"))

    def describe(self) -> dict:
        """What defines the sweep's results (sweep.json): a resumed sweep must match it."""
        return {"name": self.name, "task": str(self.task_file), "task_text_sha256": _sha(self.document),
                "runs_per_cell": self.runs, "cells": self.cells, "total": self.total, "seed": self.seed,
                "vary": [{"name": q.name, "dist": str(q.dist), "kind": q.dist.kind, "args": [_plain(a) for a in q.dist.args],
                          "grid": q.dist.is_grid, "target": q.target} for q in self.quantities],
                "truth": self.truth if self.uses_prior else "file", "noise": self.noise, "plant": self.plant,
                "kpis": list(self.kpis), "worst_by": self.worst_by,
                "require": [f"{k} {op} {v:g}" for k, op, v in self.require]}

    # ---------------------------------------------------------------- one run
    def cell_values(self, cell: int) -> dict[str, Any]:
        """The grid quantities' values in grid cell ``cell`` (row-major over the grids in the order given)."""
        sizes = [len(q.dist.grid_values()) for q in self.grids]
        idx = np.unravel_index(cell, sizes) if sizes else ()
        return {q.name: q.dist.grid_values()[int(i)] for q, i in zip(self.grids, idx)}

    def draws(self, index: int) -> tuple[dict[str, Any], list[int], np.ndarray]:
        """(values of the quantities, sensor seeds, standard normals for the priors) of run ``index``."""
        cell, rep = divmod(index, self.runs)
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, rep]))
        values = self.cell_values(cell)
        env = dict(values)
        out: dict[str, Any] = {}
        for q in self.quantities:
            if q.dist.is_grid:
                out[q.name] = values[q.name]
                continue
            v = q.dist.draw(rng, env, bounds=q.bounds)
            env[q.name] = out[q.name] = v
        seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=len(self._seed_slots()))]
        normals = rng.standard_normal(self._prior_size())
        return out, seeds, normals

    def spec(self, index: int) -> tuple[dict[str, Any], TaskSpec]:
        """(the sampled values, the task) of run ``index``. Raises TaskError (or DistError) for a draw
        the task refuses: the run is then 'invalid'."""
        values, seeds, normals = self.draws(index)
        return values, self.build(values, seeds, normals)

    def build(self, values: dict[str, Any], seeds: list[int] | None = None,
              normals: np.ndarray | None = None) -> TaskSpec:
        """The task with these quantity ``values`` (template parameters, then the sensors' ``seeds``, the prior
        draws ``normals`` scaled by prior_scale, the document paths, the plant); TaskError if it is invalid."""
        params = {q.name: values[q.name] for q in self.quantities if q.target == "param"}
        doc = self._document(params)
        if seeds is not None and self.noise == "per-run":
            explicit = {q.path for q in self.quantities if q.target == "path"}
            for slot, s in zip(self._seed_slots(doc), seeds):
                if slot not in explicit:
                    _set(doc, slot, s)
        if normals is not None and self.uses_prior:
            scale = values.get("prior_scale", 1.0)
            self._draw_truths(doc, normals, float(scale))
        for q in self.quantities:
            if q.target == "path":
                _set(doc, q.path, values[q.name])
        if self.plant is not None and (doc.get("plant") or {}).get("type") != self.plant:
            doc["plant"] = {"type": self.plant}  # (--plant: that plant with its default settings)
        return parse_task(doc, source=str(self.task_file), folder=self.task_file.parent)

    def _document(self, params: dict) -> dict:
        if not self.template:
            return copy.deepcopy(self.base)
        spec = instantiate(self.document, params, source=str(self.task_file), folder=self.task_file.parent)
        return to_dict(spec)

    def _seed_slots(self, doc: dict | None = None) -> list[tuple]:
        doc = self.base if doc is None else doc
        slots = [("sensors", i, "seed") for i, s in enumerate(doc.get("sensors") or []) if isinstance(s, dict)]
        sim = doc.get("simulation") or {}
        if isinstance(sim.get("force_sensor"), dict):
            slots.append(("simulation", "force_sensor", "seed"))
        return slots

    def _prior_size(self) -> int:
        return sum(len(u.get("coords", [])) for u in self.base.get("uncertainties") or [])

    def _draw_truths(self, doc: dict, normals: np.ndarray, scale: float) -> None:
        """truth offset = mean + scale sigma n per coordinate of every uncertainty (radius: the truth's shape is
        left as the file has it)."""
        objects = {o["name"]: o for o in doc.get("objects", [])}
        k = 0
        for u in doc.get("uncertainties") or []:
            coords = u["coords"]
            sigma = _per_coord(u["sigma"], len(coords))
            mean = _per_coord(u.get("mean", 0.0), len(coords))
            obj = objects.get(u["object"])
            for j, c in enumerate(coords):
                n = float(normals[k])
                k += 1
                if obj is None or c not in POSE:
                    continue
                truth = obj.get("truth") or {}
                obj["truth"] = truth
                offset = truth.get("offset") or {}
                truth["offset"] = offset
                part, i = ("xyz", POSE.index(c)) if c in POSE[:3] else ("rpy", POSE.index(c) - 3)
                vec = list(offset.get(part, [0.0, 0.0, 0.0]))
                vec[i] = mean[j] + scale * sigma[j] * n
                offset[part] = vec


# --------------------------------------------------------------------------- building a sweep


def load_sweep_task(task_file: str | Path) -> dict:
    """The task (or template) document of a sweep; TaskError names the file."""
    return load_template(Path(task_file))


def make_sweep(task_file: str | Path, vary: list[tuple[str, str]] | dict, *, runs: int, seed: int = 0,
               truth: str = "prior", noise: str = "per-run", plant: str | None = None, kpis=(), worst_by: str = "",
               name: str | None = None, max_cases: int = 100, worst_count: int = 5, where: str = "--vary",
               require=(), check: bool = True) -> Sweep:
    """A sweep of ``task_file`` with ``vary`` ([(NAME, DIST text)], or a dict in order). Everything is checked
    before any run (and before an output folder exists): names, distributions, their values against the
    parameters' limits and the schema, run 0's task. Raises :class:`SweepError` listing every problem."""
    task_file = Path(task_file)
    issues: list[Issue] = []
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= MAX_RUNS:
        issues.append(Issue("--runs", f"must be an integer from 1 to {MAX_RUNS} (got {runs!r})"))
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        issues.append(Issue("--seed", f"must be an integer from 0 to 2**63-1 (got {seed!r})"))
    if truth not in ("prior", "file"):
        issues.append(Issue("--truth", f"must be 'prior' or 'file' (got {truth!r})"))
    if noise not in ("per-run", "fixed"):
        issues.append(Issue("--noise", f"must be 'per-run' or 'fixed' (got {noise!r})"))
    try:
        document = load_sweep_task(task_file)
        base = to_dict(instantiate(document, None, source=str(task_file), folder=task_file.parent))
    except TaskError as e:
        raise SweepError(issues + [Issue(f"{e.source or task_file}", str(i)) for i in e.issues]) from None
    sweep = Sweep(name or task_file.stem, task_file, document, runs if not issues else 1, seed if not issues else 0,
                  truth=truth, noise=noise, plant=plant, kpis=list(kpis), worst_by=worst_by, max_cases=max_cases,
                  worst_count=worst_count, base=base)
    items = list(vary.items()) if isinstance(vary, dict) else list(vary)
    params = {p.name: p for p in template_parameters(document)}
    seen: set[str] = set()
    for name, text in items:
        at = f"{where} {name}" if where == "--vary" else f"{where}.{name}"
        try:
            q = _quantity(name, text, seen, params, base, at)
        except DistError as e:
            issues.append(Issue(at, str(e)))
            continue
        if q is None:
            continue
        if q.name in seen:
            issues.append(Issue(at, "given twice"))
            continue
        seen.add(q.name)
        sweep.quantities.append(q)
    used = {r for q in sweep.quantities for r in q.dist.refs}
    for i, q in enumerate(sweep.quantities):
        if q.target == "free":
            at, why = q.where.split("\n", 1)
            if q.name not in used:
                issues.append(Issue(at, why + " (a name of your own is allowed only as another quantity's argument)"))
            sweep.quantities[i] = Quantity(q.name, q.dist, "free", where=at)
    known = kpi_names(base)
    req_at = "--require" if where == "--vary" else where.replace(".vary", ".require")
    for j, text in enumerate(require):
        try:
            sweep.require.append(parse_requirement(text))
        except ValueError as e:
            issues.append(Issue(req_at if where == "--vary" else f"{req_at}[{j}]", str(e)))
    named = [(k, "--kpi" if where == "--vary" else where.replace(".vary", ".kpis")) for k in kpis]
    named += [(worst_by, "--worst-by" if where == "--vary" else where.replace(".vary", ".worst_by"))] if worst_by else []
    named += [(r[0], req_at) for r in sweep.require]
    for k, at in named:
        if k not in known and not k.startswith("status."):
            issues.append(Issue(at,
                                f"unknown KPI '{k}'{did_you_mean(k, sorted(known))} (KPIs of this task: "
                                f"{', '.join(sorted(known))})"))
    if issues:
        raise SweepError(issues)
    for q in sweep.quantities:
        if q.target == "prior_scale" and not base.get("uncertainties"):
            issues.append(Issue(q.where, "the task has no uncertainties (nothing has a prior to draw from)"))
        issues.extend(_check_support(sweep, q, params))
    if issues:
        raise SweepError(issues)
    if check:
        try:
            sweep.spec(0)
        except (TaskError, DistError) as e:
            problems = e.issues if isinstance(e, TaskError) else [Issue("", str(e))]
            raise SweepError([Issue("run 0", str(i)) for i in problems]) from None
    return sweep


def kpi_units(base: dict) -> dict[str, str]:
    """KPI -> its unit: N for forces and a force constraint's errors, m or rad for geometric ones, s for times."""
    out = {"time_to_success": "s", "wall_s": "s", "duration_s": "s", "non_optimal_ticks": "ticks"}
    for c in base.get("constraints", []):
        force = c.get("kind") == "force"
        for k in ("final_error", "max_error"):
            out[f"{k}.{c['name']}"] = "N" if force else "m or rad"
        if force:
            out[f"peak_force.{c['name']}"] = out[f"rms_force.{c['name']}"] = "N"
    for e in base.get("estimators") or []:
        out[f"nees.{e['name']}"] = "dimensionless"
    return out


def default_worst_by(base: dict) -> str:
    """The KPI that ranks the worst runs when none is given: the peak force of the task's first force
    constraint, else the max error of its first constraint."""
    cs = base.get("constraints", [])
    force = next((c["name"] for c in cs if c.get("kind") == "force"), None)
    return f"peak_force.{force}" if force else f"max_error.{cs[0]['name']}" if cs else ""


def kpi_names(base: dict) -> set[str]:
    """The KPI columns a run of this task has (:mod:`.kpis`), but the per-status counts."""
    names = {"time_to_success", "non_optimal_ticks", "wall_s", "duration_s"}
    for c in base.get("constraints", []):
        names |= {f"final_error.{c['name']}", f"max_error.{c['name']}"}
        if c.get("kind") == "force":
            names |= {f"peak_force.{c['name']}", f"rms_force.{c['name']}"}
    names |= {f"nees.{e['name']}" for e in base.get("estimators") or []}
    return names


def _quantity(name: str, text, seen: set[str], params: dict, base: dict, at: str) -> Quantity | None:
    if not isinstance(name, str) or not valid_name(name):
        raise DistError(f"'{name}' is not a name (letters, digits, _ . -)")
    dist = parse_dist(text, seen)
    missing = [r for r in dist.refs if r not in seen]
    if missing:
        raise DistError(f"{', '.join(missing)}: not a quantity varied before this one")
    if name in params:
        p = params[name]
        bounds = (p.min, p.max) if p.type in ("number", "integer") else None
        return Quantity(name, dist, "param", bounds=bounds, where=at)
    if name == "prior_scale":
        return Quantity(name, dist, "prior_scale", where=at)
    if "." not in name and name not in base:
        try:
            _resolve(name, base, params)
        except DistError as e:  # a free quantity, for others' arguments only (checked once all are read)
            return Quantity(name, dist, "free", where=f"{at}\n{e}")
    path = _resolve(name, base, params)
    return Quantity(name, dist, "path", path=path, where=at)


def _resolve(name: str, base: dict, params: dict) -> tuple:
    """The document path a dotted NAME stands for; DistError with what is known if none."""
    parts = name.split(".")
    if parts[0] == "truth":
        if len(parts) != 3 or parts[2] not in POSE:
            raise DistError(f"'{name}': a truth is truth.OBJECT.COORD with COORD one of {' '.join(POSE)}")
        names = [o.get("name") for o in base.get("objects", [])]
        if parts[1] not in names:
            raise DistError(f"'{name}': no object '{parts[1]}'{did_you_mean(parts[1], names)} (objects: "
                            f"{', '.join(names) or 'none'})")
        c = parts[2]
        part, i = ("xyz", POSE.index(c)) if c in POSE[:3] else ("rpy", POSE.index(c) - 3)
        return ("objects", names.index(parts[1]), "truth", "offset", part, i)
    if len(parts) == 1:
        known = sorted(params) + ["prior_scale"] + sorted(base)
        what = f"not a parameter of this template ({', '.join(params)})" if params else \
            "not a parameter (this task is not a template)"
        raise DistError(f"unknown quantity '{name}': {what}, nor prior_scale, truth.OBJECT.COORD or a path into the "
                        f"task such as sensors.NAME.sigma{did_you_mean(name, known)}")
    node: Any = base
    path: list = []
    for k, seg in enumerate(parts):
        if isinstance(node, list):
            if seg.isdigit() and int(seg) < len(node):
                i = int(seg)
            else:
                names = [x.get("name") for x in node if isinstance(x, dict)]
                if seg not in names:
                    where = ".".join(parts[:k]) or "the task"
                    raise DistError(f"'{name}': {where} has no item '{seg}'{did_you_mean(seg, [n for n in names if n])}"
                                    f" (items: {', '.join(str(n) for n in names) or 'none'})")
                i = names.index(seg)
            path.append(i)
            node = node[i]
        elif isinstance(node, dict):
            if k == 0 and seg not in base and seg not in _TOP:
                raise DistError(f"unknown quantity '{name}': '{seg}' is not a part of a task "
                                f"({', '.join(_TOP)}){did_you_mean(seg, list(_TOP))}")
            if k == 0 and seg in _LISTS and not node.get(seg):
                raise DistError(f"'{name}': the task has no {seg}")
            path.append(seg)
            node = node.get(seg, {})
        else:
            raise DistError(f"'{name}': {'.'.join(parts[:k])} is a value, not a list or a group")
    return tuple(path)


_LISTS = ("robots", "objects", "features", "constraints", "phases", "transitions", "sensors", "uncertainties",
          "estimators")
_TOP = ("robots", "objects", "features", "constraints", "phases", "transitions", "sensors", "uncertainties",
        "estimators", "simulation", "control", "plant")


def _set(doc: dict, path: tuple, value: Any) -> None:
    node: Any = doc
    for seg, nxt in zip(path[:-1], path[1:]):
        if isinstance(node, list):
            node = node[seg]
            continue
        child = node.get(seg)
        if child is None:
            child = [0.0, 0.0, 0.0] if isinstance(nxt, int) and seg in ("xyz", "rpy") else {}
            node[seg] = child
        node = child
    last = path[-1]
    if isinstance(node, list) and isinstance(last, int):
        while len(node) <= last:
            node.append(0.0)
    node[last] = value


def _check_support(sweep: Sweep, q: Quantity, params: dict) -> list[Issue]:
    """The values that bound q's distribution, each through the task's own checks (with the rest at run 0's
    values): a value outside a parameter's limits, or one the schema refuses, is named here, before any run."""
    issues: list[Issue] = []
    if q.target == "param" and q.dist.kind == "normal" and not q.dist.refs and q.bounds:
        mu, s = q.dist.args
        lo, hi = q.bounds
        outside = _normal_mass_outside(mu, s, lo, hi)
        if outside > 0.01:
            p = params[q.name]
            return [Issue(q.where, f"{q.dist}: {outside:.1%} of it lies outside {q.name}'s limits ({p.limits()}); "
                                   "draws are truncated to the limits, so at most 1% may lie outside")]
    for v in q.dist.support() if q.target != "free" else ():
        if q.target == "prior_scale":
            if not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0:
                issues.append(Issue(q.where, f"{q.dist}: the prior's scale must be a number >= 0 (got {v!r})"))
            continue
        if q.target == "param":
            try:
                params[q.name].check(v)
            except ValueError as e:
                issues.append(Issue(q.where, f"{q.dist}: {_text(v)} is outside {q.name}'s limits: {e}"))
            continue
        try:
            values, seeds, normals = sweep.draws(0)
            sweep.build({**values, q.name: v}, seeds, normals)
        except (TaskError, DistError) as e:
            why = "; ".join(str(i) for i in e.issues[:3]) if isinstance(e, TaskError) else str(e)
            issues.append(Issue(q.where, f"{q.dist}: the value {_text(v)} makes an invalid task: {why}"))
    return issues[:5]


def _normal_mass_outside(mu: float, s: float, lo: float | None, hi: float | None) -> float:
    if s <= 0:
        return float((lo is not None and mu < lo) or (hi is not None and mu > hi))
    cdf = lambda x: 0.5 * (1.0 + math.erf((x - mu) / (s * math.sqrt(2.0))))  # noqa: E731
    return (cdf(lo) if lo is not None else 0.0) + (1.0 - cdf(hi) if hi is not None else 0.0)


def _per_coord(v, n: int) -> list[float]:
    return [float(x) for x in v] if isinstance(v, list) else [float(v)] * n


def _text(v) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def _plain(a):
    return a if isinstance(a, (int, float, str, bool)) else str(a)


def _sha(doc: dict) -> str:
    import hashlib

    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


__all__ = ["MAX_RUNS", "Quantity", "Sweep", "SweepError", "load_sweep_task", "make_sweep"]
