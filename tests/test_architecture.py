"""The tree is the architecture: solver/'s folders are layers, imports run
one way (down), no module imports itself back through others, and no import
hides inside a function to dodge a cycle.

The layers, bottom first (README, "Layout"):

    spec -> compile -> control -> sensing -> estimation -> tick -> plants -> run -> sweep -> (api, model, inspect)

A module may import its own layer and the layers below it. The facades at
the top (``api``, ``model``, ``inspect``, the package ``__init__``) may import
anything. Imports under ``if TYPE_CHECKING:`` are not run and do not count.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOLVER = ROOT / "solver"
LAYERS = ("spec", "compile", "native", "control", "sensing", "estimation", "tick", "plants", "run", "sweep")
FACADES = {"api", "model", "inspect", ""}


def _module_name(f: Path) -> tuple[str, bool]:
    parts = list(f.relative_to(SOLVER).with_suffix("").parts)
    is_pkg = parts[-1] == "__init__"
    if is_pkg:
        parts = parts[:-1]
    return ".".join(parts), is_pkg


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for sub in node.body:
                for n in ast.walk(sub):
                    skip.add(id(n))
    return skip


def runtime_imports() -> dict[str, list[tuple[str, bool, int]]]:
    """module -> [(imported solver module, inside a function?, line)] for every runtime import."""
    out: dict[str, list[tuple[str, bool, int]]] = {}
    files = sorted(SOLVER.rglob("*.py"))
    known = {_module_name(f)[0] for f in files}
    for f in files:
        name, is_pkg = _module_name(f)
        pkg = name.split(".") if is_pkg else name.split(".")[:-1]
        if name == "":
            pkg = []
        tree = ast.parse(f.read_text())
        skip = _type_checking_nodes(tree)
        in_function = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for n in ast.walk(node):
                    in_function.add(id(n))
        deps = []
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            targets = []
            if isinstance(node, ast.ImportFrom) and node.level:
                base = pkg[: len(pkg) - (node.level - 1)] if node.level > 1 else list(pkg)
                mod = ".".join(base + ([node.module] if node.module else []))
                targets.append(mod)
                for a in node.names:  # `from . import x`: x may be a module
                    sub = f"{mod}.{a.name}" if mod else a.name
                    if sub in known:
                        targets.append(sub)
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                mods = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                for m in mods:
                    if m.startswith("taskspec.solver"):
                        targets.append(m[len("taskspec.solver"):].lstrip("."))
            for t in targets:
                if t in known and t != name:
                    deps.append((t, id(node) in in_function, node.lineno))
        out[name] = deps
    return out


def layer(module: str) -> int | None:
    head = module.split(".")[0]
    if module in FACADES or head in FACADES:
        return len(LAYERS)
    return LAYERS.index(head) if head in LAYERS else None


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _package_parents(module: str) -> set[str]:
    """Importing a.b.c runs a/__init__ and a/b/__init__ first: an edge to each."""
    parts = module.split(".")
    return {".".join(parts[:k]) for k in range(1, len(parts))}


def test_every_module_is_in_a_layer():
    stray = [m for m in runtime_imports() if layer(m) is None]
    assert not stray, f"modules outside the layers {LAYERS}: {stray} (README, Layout)"


def test_no_import_from_a_lower_layer_to_a_higher_one():
    bad = []
    for mod, deps in runtime_imports().items():
        lm = layer(mod)
        for dep, _, line in deps:
            ld = layer(dep)
            if lm is not None and ld is not None and ld > lm:
                bad.append(f"solver/{mod.replace('.', '/')} line {line} imports {dep} "
                           f"({LAYERS[ld] if ld < len(LAYERS) else 'facade'} is above {LAYERS[lm]})")
    assert not bad, "imports that go up a layer:\n" + "\n".join(bad)


def test_no_import_cycle():
    graph: dict[str, set[str]] = {}
    for mod, deps in runtime_imports().items():
        edges = graph.setdefault(mod, set())
        for dep, _, _ in deps:
            edges.add(dep)
            edges |= _package_parents(dep) - {mod} - _package_parents(mod)
    cycles = _cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_no_import_inside_a_function():
    """A function-level import of a solver module exists only to dodge a cycle: the layers make it unneeded."""
    late = [f"solver/{mod.replace('.', '/')} line {line}: {dep}" for mod, deps in runtime_imports().items()
            for dep, inside, line in deps if inside]
    assert not late, "imports inside functions:\n" + "\n".join(late)


def test_the_checker_sees_a_cycle_and_an_upward_import():
    """The walk itself: a made-up graph with a cycle is found, a made-up upward import is classified as such."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert layer("spec.task") < layer("control.qp") < layer("run.runner") < layer("api")
    assert layer("nowhere.x") is None


@pytest.mark.parametrize("top", ["app", "cli"])
def test_app_and_cli_import_only_the_public_api(top):
    """app/ and cli/ are clients of taskspec.solver, taskspec.solver.model, taskspec.solver.inspect and
    taskspec.solver.sweep."""
    public = {"taskspec.solver", "taskspec.solver.model", "taskspec.solver.inspect", "taskspec.solver.sweep"}
    bad = []
    for f in sorted((ROOT / top).rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            mods = []
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                mods = [node.module]
                if node.module == "taskspec.solver":
                    mods = [f"taskspec.solver.{a.name}" if f"taskspec.solver.{a.name}" in public else "taskspec.solver"
                            for a in node.names]
            for m in mods:
                if m.startswith("taskspec.solver") and m not in public:
                    bad.append(f"{f.relative_to(ROOT)} line {node.lineno}: {m}")
    assert not bad, "imports of solver internals:\n" + "\n".join(bad)
