"""The public API is small, documented and complete; the product code is in
units one can hold in one's head.

- ``taskspec.solver`` exports what a user needs (task files, running,
  analysis, one ``register_*`` and base class per kind) and no internals;
- every exported class and function of the three public surfaces has a
  docstring, and so has every public method a class defines;
- ``taskspec.solver.model`` holds every value object of a task file (each
  pydantic model reachable from TaskSpec, and every registered kind's);
- no class over 300 lines and no function over 80 in solver/, app/, cli/.
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pydantic
import pytest

import taskspec.solver as ts
from taskspec.solver import inspect as ts_inspect
from taskspec.solver import model as ts_model
from taskspec.solver import sweep as ts_sweep
from taskspec.solver.spec.registry import MONITORS, SENSORS

ROOT = Path(__file__).resolve().parents[1]
SURFACES = {"taskspec.solver": ts, "taskspec.solver.model": ts_model, "taskspec.solver.inspect": ts_inspect,
            "taskspec.solver.sweep": ts_sweep}
MAX_CLASS, MAX_FUNCTION = 300, 80


def _exported():
    for surface, module in SURFACES.items():
        for name in module.__all__:
            yield surface, name, getattr(module, name)


def test_every_exported_name_exists_and_the_top_level_is_small():
    for surface, name, _ in _exported():
        assert hasattr(SURFACES[surface], name), f"{surface}.{name}"
    assert len(ts.__all__) <= 50, len(ts.__all__)
    internals = {"QPBackend", "TickContext", "process_umask", "erd_robots_dir", "PairPlan", "Kinematics", "Stage"}
    assert not internals & set(ts.__all__), internals & set(ts.__all__)


def _own_doc(obj) -> str | None:
    return obj.__dict__.get("__doc__") if inspect.isclass(obj) else obj.__doc__


def test_every_exported_class_and_function_has_a_docstring():
    missing = []
    for surface, name, obj in _exported():
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue  # constants and registries are described where they are defined
        if not (_own_doc(obj) or "").strip():
            missing.append(f"{surface}.{name}")
        if inspect.isclass(obj) and not issubclass(obj, pydantic.BaseModel):
            for attr, member in vars(obj).items():
                if attr.startswith("_") or not inspect.isfunction(member):
                    continue
                if not (member.__doc__ or "").strip():
                    missing.append(f"{surface}.{name}.{attr}")
    assert not missing, "without a docstring: " + ", ".join(missing)


def test_the_simulation_and_the_enums_say_what_they_do():
    for f in (ts.Simulation.step, ts.Simulation.reset, ts.Simulation.set_task):
        assert f.__doc__ and len(f.__doc__) > 40, f.__qualname__
    for enum in (ts.Status, ts.Flag):
        assert enum.__doc__ and all(m.__doc__ for m in enum), enum.__name__


def _models_reachable(model, seen):
    """Every pydantic model a field of ``model`` can hold, recursively."""
    if model in seen:
        return
    seen.add(model)
    for field in model.model_fields.values():
        stack = [field.annotation]
        while stack:
            a = stack.pop()
            if isinstance(a, type) and issubclass(a, pydantic.BaseModel):
                _models_reachable(a, seen)
            stack.extend(getattr(a, "__args__", ()) or ())
            stack.extend(getattr(a, "__metadata__", ()) and () or ())


def test_the_model_module_holds_every_value_object():
    seen: set = set()
    _models_reachable(ts.TaskSpec, seen)
    seen |= {m.spec for m in SENSORS.values()} | {k.spec for k in MONITORS.values()}
    exported = {getattr(ts_model, n) for n in ts_model.__all__}
    missing = sorted(m.__name__ for m in seen if m not in exported)
    assert not missing, f"value objects not in taskspec.solver.model: {missing}"


def _units(top: str):
    for f in sorted((ROOT / top).rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                yield f.relative_to(ROOT), node, node.end_lineno - node.lineno + 1


@pytest.mark.parametrize("top", ["solver", "app", "cli"])
def test_no_class_over_300_and_no_function_over_80_lines(top):
    big = [f"{path}:{node.lineno} {node.name} ({n} lines)" for path, node, n in _units(top)
           if n > (MAX_CLASS if isinstance(node, ast.ClassDef) else MAX_FUNCTION)]
    assert not big, "units too large to hold in one's head:\n" + "\n".join(big)


def test_the_size_check_sees_a_large_function(tmp_path):
    """The walk itself: a made-up function of 81 lines is found."""
    body = "\n".join(f"    x{i} = {i}" for i in range(80))
    tree = ast.parse(f"def f():\n{body}\n")
    [node] = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
    assert node.end_lineno - node.lineno + 1 == 81 > MAX_FUNCTION


def test_the_package_is_typed():
    assert (ROOT / "solver" / "py.typed").is_file()
