"""The package installs as a user installs it: a wheel built from the checkout
(what ``pip install .`` builds), installed into a fresh virtual environment,
gives a working ``taskspec`` command with its compiled tick, runs a shipped task
whose robot is a URDF of the shipped assets, and runs every example, all from a
folder that is not the checkout. (The wheel's build reuses the compiled tick
the editable install built from the same source, headers and flags: see setup.py.)

The wheel's own code and data come from the wheel; its dependencies (pin,
viser, ... : hundreds of MB) are taken from this project's environment
through a path file, and ``pip check`` proves the wheel's requirements are met
by them. The project's editable install is not visible there (its finder is a
``.pth`` hook that only runs in its own site-packages), so a missing
subpackage or data file fails here exactly as it would for a user.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("[0-9][0-9]_*.py"))
TOPS = {"solver": "taskspec.solver", "app": "taskspec.app", "cli": "taskspec.cli"}


def test_every_package_folder_is_in_pyproject():
    """A folder with an __init__.py that pyproject.toml does not list would be left out of the wheel."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = set()
    for top, name in TOPS.items():
        for init in (ROOT / top).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / top).parts
            found.add(".".join((name, *rel)))
    assert found - listed == set(), f"packages missing from pyproject.toml: {sorted(found - listed)}"
    assert listed - found <= {"taskspec.assets", "taskspec.saved_tasks"}, sorted(listed - found)


def _run(args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=600, **kw)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh venv with the wheel of this checkout installed (not editable); returns its bin/."""
    tmp = tmp_path_factory.mktemp("install")
    wheels = tmp / "wheels"
    proc = _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(ROOT)])
    assert proc.returncode == 0, proc.stderr[-3000:]
    (wheel,) = wheels.glob("taskspec-*.whl")
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    proc = _run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)])
    assert proc.returncode == 0, proc.stderr[-3000:]
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    deps = Path(sysconfig.get_paths()["purelib"])
    (site / "aaa_project_dependencies.pth").write_text(f"{deps}\n")  # first: the path files below import from it
    for pth in deps.glob("*.pth"):  # e.g. cmeel's, which puts Pinocchio on the path; never the editable finder
        if not pth.name.startswith("__editable__"):
            (site / pth.name).write_text(pth.read_text())
    return env_dir / "bin"


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.mark.slow
def test_the_wheel_is_the_package(installed: Path, tmp_path: Path):
    """taskspec imports from the venv's site-packages, not from the checkout, with its data beside it."""
    code = ("import taskspec.solver as s, taskspec.app, taskspec.cli; from taskspec.solver.spec import assets; "
            "from taskspec.solver import native; "
            "print(s.__file__); print(assets.ASSETS / 'robots' / 'planar_3r.urdf'); print(assets.SAVED_TASKS); "
            "print(native.extension().__file__ if native.AVAILABLE else 'none:' + native.WHY_NOT.replace(' ', '_'))")
    proc = _run([str(installed / "python"), "-c", code], cwd=tmp_path, env=_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    solver_file, urdf, library, extension = proc.stdout.split()
    # the compiled tick is in the wheel, and loads from it
    assert not extension.startswith("none:"), extension
    assert Path(extension).resolve().is_relative_to(installed.parent.resolve()), extension
    venv_root = installed.parent.resolve()
    assert Path(solver_file).resolve().is_relative_to(venv_root), solver_file
    assert Path(urdf).is_file() and Path(urdf).resolve().is_relative_to(venv_root)
    assert (Path(library) / "MANIFEST").is_file() and (Path(library) / "templates" / "peg_in_hole.json").is_file()
    proc = _run([str(installed / "python"), "-m", "pip", "check"], env=_env())
    assert proc.returncode == 0, f"the wheel's requirements are not met:\n{proc.stdout}{proc.stderr}"


@pytest.mark.slow
def test_the_installed_command_runs_a_shipped_task(installed: Path, tmp_path: Path):
    proc = _run([str(installed / "taskspec"), "--help"], cwd=tmp_path, env=_env())
    assert proc.returncode == 0 and "run" in proc.stdout and "gui" in proc.stdout, proc.stderr[-3000:]
    (tmp_path / "saved_tasks").mkdir()
    task = tmp_path / "saved_tasks" / "planar_unfold.json"  # its robot is assets/robots/planar_3r.urdf
    task.write_text((ROOT / "saved_tasks" / "planar_unfold.json").read_text())
    proc = _run([str(installed / "taskspec"), "run", "saved_tasks/planar_unfold.json", "--out", "out", "--no-plots",
                 "--quiet"], cwd=tmp_path, env=_env())
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert {"log.npz", "log.csv", "summary.json"} <= {p.name for p in (tmp_path / "out").iterdir()}


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_runs_on_the_installed_package(installed: Path, tmp_path: Path, path: Path):
    args = [str(installed / "python"), str(path)]
    if path.stem == "00_run_a_task":
        args += ["--duration", "3", "--out", str(tmp_path / "out")]
    proc = _run(args, cwd=tmp_path, env=_env())
    assert proc.returncode == 0, f"{path.name}:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
