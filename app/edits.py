"""Edits of the task as a JSON dict (the full ``model_dump`` of a TaskSpec).

Each function changes the dict in place; :meth:`AppState.edit` then
validates and compiles the result and refuses it if anything is wrong. So
these functions need not check much: they do what the user asked, and they
keep names that refer to one another consistent (renaming an object renames
it in its features), because a rename should never break a task.
Removing something that others still refer to is *not* patched up: the edit
is refused and the message says what still refers to it.
"""

from __future__ import annotations

from taskspec.solver.inspect import DEFAULT_CHART, kinds


def unique_name(existing, base: str) -> str:
    names = set(existing)
    if base not in names:
        return base
    i = 2
    while f"{base}_{i}" in names:
        i += 1
    return f"{base}_{i}"


def find(items: list[dict], name: str) -> dict:
    for it in items:
        if it["name"] == name:
            return it
    raise KeyError(f"no '{name}'")


def remove(items: list[dict], name: str) -> None:
    items.remove(find(items, name))


def toggle(names: list[str], name: str, on: bool, order) -> list[str]:
    """``names`` with ``name`` in or out, in the order of ``order``."""
    chosen = (set(names) | {name}) if on else (set(names) - {name})
    return [n for n in order if n in chosen]


def carry_lists(item: dict, fields, old: list[str], new: list[str]) -> None:
    """Per-coordinate lists of ``item`` re-indexed from coordinates ``old``
    to ``new``: kept coordinates keep their entry, a new one gets the first
    entry (scalars stay scalars)."""
    for key in fields:
        v = item.get(key)
        if not isinstance(v, list) or not v:
            continue
        item[key] = [v[old.index(c)] if c in old and old.index(c) < len(v) else v[0] for c in new]


def swap_pair(item: dict, pair: tuple[str, str], key: str, value) -> None:
    """``item[key] = value``, where the two fields of ``pair`` must differ (f1 and f2): choosing the
    other one's value swaps them, so they can be set one after the other in any order (not a
    refused edit and a second one)."""
    other = pair[1] if key == pair[0] else pair[0]
    if item.get(other) == value and item.get(key) != value:
        item[other] = item.get(key)
    item[key] = value


def rename_robot(d: dict, old: str, new: str) -> None:
    find(d["robots"], old)["name"] = new

    def moved(ref: str) -> str:
        robot, sep, rest = ref.partition("/")
        return f"{new}/{rest}" if sep and robot == old else ref

    for r in d["robots"]:
        r["mount"] = moved(r["mount"])
    for o in d["objects"]:
        o["parent"] = moved(o["parent"])
    for key in ("rest", "joint_weights"):
        d["posture"][key] = {moved(j): v for j, v in d["posture"][key].items()}


def remove_robot(d: dict, name: str) -> None:
    """Its posture entries go with it; objects on it must be moved first."""
    remove(d["robots"], name)
    for key in ("rest", "joint_weights"):
        d["posture"][key] = {j: v for j, v in d["posture"][key].items() if j.partition("/")[0] != name}


def rename_object(d: dict, old: str, new: str) -> None:
    find(d["objects"], old)["name"] = new
    for f in d["features"]:
        if f["object"] == old:
            f["object"] = new


def remove_object(d: dict, name: str) -> None:
    """Refused by validation while a feature is still on it."""
    remove(d["objects"], name)


def remove_feature(d: dict, name: str) -> None:
    """Refused by validation while a constraint still uses it."""
    remove(d["features"], name)


def rename_feature(d: dict, old: str, new: str) -> None:
    find(d["features"], old)["name"] = new
    for c in d["constraints"]:
        for key in ("f1", "f2"):
            if c[key] == old:
                c[key] = new


def rename_constraint(d: dict, old: str, new: str) -> None:
    """Every reference follows: the simulated contact, the phases' active
    lists and overrides, and the monitors (``error_below.constraint``, a
    threshold's ``<constraint>/<quantity>`` signal)."""
    find(d["constraints"], old)["name"] = new
    contacts = d["simulation"]["contacts"]
    if old in contacts:
        contacts[new] = contacts.pop(old)
    for ph in d.get("phases") or []:
        if ph.get("constraints"):
            ph["constraints"] = [new if c == old else c for c in ph["constraints"]]
        if old in (ph.get("overrides") or {}):
            ph["overrides"] = {new if k == old else k: v for k, v in ph["overrides"].items()}
    for tr in d.get("transitions") or []:
        _rename_in_monitor(tr.get("when") or {}, old, new)


def _rename_in_monitor(m: dict, old: str, new: str) -> None:
    if m.get("type") in ("all", "any"):
        for sub in m.get("of") or []:
            _rename_in_monitor(sub, old, new)
    elif m.get("type") == "error_below" and m.get("constraint") == old:
        m["constraint"] = new
    elif m.get("type") == "threshold":
        name, sep, qty = str(m.get("signal", "")).rpartition("/")
        if sep and name == old:
            m["signal"] = f"{new}/{qty}"


def remove_constraint(d: dict, name: str) -> None:
    """Its simulated contact goes with it, and its place in the phases' active
    lists and overrides (a monitor on it keeps it: the edit is then refused
    with that monitor's path)."""
    remove(d["constraints"], name)
    d["simulation"]["contacts"].pop(name, None)
    for ph in d.get("phases") or []:
        if ph.get("constraints"):
            ph["constraints"] = [c for c in ph["constraints"] if c != name]
        (ph.get("overrides") or {}).pop(name, None)


# ------------------------------------------------------------------ constraints

_PROFILE_VECTORS = ("value", "start", "end", "offset", "amplitude", "phase")


def _resize(v, keep: list[int | None], fill):
    """A per-coordinate list re-indexed to new coordinates (None = new entry)."""
    if not isinstance(v, list):
        return v
    return [v[i] if i is not None else (fill if fill is not None else v[0]) for i in keep]


def chart_coords(c: dict) -> tuple[str, ...]:
    """The coordinates the constraint's chart offers, in the chart's order."""
    return kinds("chart")[c.get("chart") or DEFAULT_CHART].coords


def _per_coordinate(c: dict, change) -> None:
    """Apply ``change`` to every value that may hold one entry per coordinate."""
    for key in ("target", "lower", "upper"):
        prof = c.get(key)
        if not prof:
            continue
        for field in _PROFILE_VECTORS:
            if field in prof:
                prof[field] = change(prof[field], 0.0)
        if prof.get("type") == "waypoints":
            prof["values"] = [change(v, 0.0) for v in prof["values"]]
    c["weight"] = change(c["weight"], None)
    if c.get("force"):
        c["force"]["stiffness"] = change(c["force"]["stiffness"], None)


def set_coords(c: dict, coords: list[str]) -> None:
    """Change the constrained coordinates (kept in the order of the
    constraint's chart, e.g. x, y, z, alpha, beta, gamma), carrying
    per-coordinate lists along: entries of kept coordinates stay, new ones
    get 0 (targets) or the first entry (weights, stiffness)."""
    coords = [x for x in chart_coords(c) if x in coords]
    old = list(c["coords"])
    keep = [old.index(x) if x in old else None for x in coords]
    _per_coordinate(c, lambda v, fill: _resize(v, keep, fill))
    c["coords"] = coords


def set_chart(c: dict, chart: str) -> None:
    """Change the constraint's chart. The old coordinates mean nothing in the
    new chart, so it constrains the new chart's first coordinate, and every
    per-coordinate list becomes its first entry (one number for all
    coordinates): the author picks the coordinates next, and the values
    follow them as :func:`set_coords` says."""
    if (c.get("chart") or DEFAULT_CHART) == chart:
        return
    c["chart"] = chart
    c["coords"] = [kinds("chart")[chart].coords[0]]
    _per_coordinate(c, lambda v, _fill: v[0] if isinstance(v, list) and v else v)


def _first_value(prof: dict | None):
    if not prof:
        return 0.0
    for field in ("value", "start", "offset"):
        if field in prof:
            return prof[field]
    if prof.get("values"):
        return prof["values"][0]
    return 0.0


def default_profile(kind: str, like: dict | None) -> dict:
    """A profile of type ``kind`` that starts where ``like`` starts."""
    v = _first_value(like)
    if kind == "constant":
        return {"type": "constant", "value": v}
    if kind == "ramp":
        return {"type": "ramp", "start": v, "end": v, "t0": 0.0, "duration": 1.0}
    if kind == "sine":
        return {"type": "sine", "offset": v, "amplitude": 0.0, "period": 1.0, "phase": 0.0, "t0": 0.0, "t1": None}
    if kind == "waypoints":
        return {"type": "waypoints", "times": [0.0], "values": [v]}
    raise ValueError(f"unknown profile type '{kind}'")


def set_relation(c: dict, relation: str) -> None:
    """'range' takes lower and upper profiles, the others a target: carry
    the profiles over so that switching is one click."""
    if relation == "range" and c["relation"] != "range":
        base = c.get("target") or default_profile("constant", None)
        c["lower"], c["upper"], c["target"] = dict(base), dict(base), None
    elif relation != "range" and c["relation"] == "range":
        c["target"] = c.get("lower") or default_profile("constant", None)
        c["lower"] = c["upper"] = None
    c["relation"] = relation


def set_kind(c: dict, kind: str, d: dict) -> None:
    """A force constraint needs force settings (a compliant one a stiffness matrix: its diagonal from k, and
    back); a geometric one must not have them."""
    if kind == "force" and not c.get("force"):
        c["force"] = {"stiffness": 1000.0, "sign": -1}
    k = len(c.get("coords") or [])
    if kind == "compliant":  # a stiffness matrix: k on the diagonal of the coordinates' block
        f = c.get("force") or {"sign": -1}
        ks = f.get("stiffness", 1000.0)
        if not (isinstance(ks, list) and ks and isinstance(ks[0], list)):
            ks = ks if isinstance(ks, list) and len(ks) == k else [ks if isinstance(ks, (int, float)) else 1000.0] * k
            f = {**f, "stiffness": [[float(ks[i]) if i == j else 0.0 for j in range(k)] for i in range(k)],
                 "frame": "coords", "damping": 0.0}
        c["force"] = f
    elif kind == "force" and isinstance((c.get("force") or {}).get("stiffness"), list) \
            and c["force"]["stiffness"] and isinstance(c["force"]["stiffness"][0], list):
        m = c["force"]["stiffness"]  # from a matrix back to k per coordinate: its diagonal (a 6 x 6's at the coords)
        idx = list(range(k))
        if len(m) == 6 and k != 6:
            chart = kinds("chart").get(c.get("chart") or DEFAULT_CHART)
            coords = list(chart.coords) if chart is not None else []
            idx = [coords.index(x) if x in coords else 0 for x in c["coords"]]
        c["force"] = {**c["force"], "stiffness": [float(m[i][i]) for i in idx if i < len(m)], "frame": "coords"}
    sim = d["simulation"]["contacts"].get(c["name"])
    if sim is not None:  # the simulated contact follows: a matrix is a compliant mount's, k_real a surface's
        drop = ("stiffness", "damping", "opening") if kind == "compliant" else ("matrix",) if kind == "force" else ()
        for key in drop:
            sim.pop(key, None)
    if kind == "geometric":
        c["force"] = None
        d["simulation"]["contacts"].pop(c["name"], None)
    c["kind"] = kind
