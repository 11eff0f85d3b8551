"""The compiled tick (``taskspec.solver.native._tick``): C++ on Pinocchio's headers, bound with
pybind11. Everything else of the package is declared in pyproject.toml.

The headers come from the build environment (pyproject's ``[build-system] requires``): Pinocchio
and Boost from the ``pin`` wheel's ``cmeel.prefix``, Eigen from ``cmeel-eigen``. Nothing is
linked against the ``pin`` wheel's libraries: the extension rebuilds the model from the Python
model's joints and frames (see ``solver/native/src/tick.cpp``), so any ``pin`` at run time works.

The extension is optional: without a C++17 compiler ``pip install .`` still installs the package,
which then runs the whole tick on the Python path (``taskspec.solver.native.WHY_NOT`` says so, and
``tests/test_native.py`` fails: the project's own CI must build it).

The QP levels (``src/qp_level.cpp``) use DAQP (a dual active-set solver, C) and, as its second
opinion, piqp's C++ (header-only, on Eigen: the dense solver the Python path calls). Their sources are
in their source distributions on the package index, not in their wheels: the build fetches the sdist
of the installed version of each (``pip download``, so the user's index settings hold, else PyPI's
simple index, SHA-256 checked) and keeps DAQP's ``csrc/`` and piqp's ``include/`` in
``build/<package>-<version>/`` (or reads ``TASKSPEC_DAQP_SOURCE``, ``TASKSPEC_PIQP_SOURCE``). Without
them the extension is built without the QP levels: those ticks then run on the Python path.

The sources compile in parallel (``TASKSPEC_BUILD_JOBS``, default: every core).

A build of the same source with the same compiler, flags and headers is reused from
``build/native-cache/`` (a cache like ccache's, keyed on all of those): the editable install and the
wheel that ``tests/test_install.py`` builds compile the extension once between them. Delete the
folder, or set ``TASKSPEC_NATIVE_CACHE=0``, to compile afresh.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import pybind11
from pybind11.setup_helpers import ParallelCompile, Pybind11Extension, build_ext
from setuptools import setup

HERE = Path(__file__).resolve().parent
CACHE = HERE / "build" / "native-cache"


def _cmeel_include(marker: str) -> str:
    """The first ``cmeel.prefix/include`` on sys.path that holds ``marker``."""
    for entry in sys.path:
        inc = Path(entry) / "cmeel.prefix" / "include"
        if (inc / marker).exists():
            return str(inc)
    raise RuntimeError(f"no cmeel.prefix/include/{marker} on sys.path: the build needs pin and cmeel-eigen")


def _download_sdist(package: str, version: str, folder: str) -> Path:
    """The sdist of ``package`` ``version`` into ``folder``: through pip (the user's index settings hold),
    else, where pip cannot run (an isolated build environment may hide it, and pip also builds an sdist's
    metadata, which needs the package's own build tools), from PyPI's simple index (its JSON form) with
    the archive's SHA-256 checked."""
    name = f"{package}-{version}.tar.gz"
    # --no-binary for the package alone: its build tools (for the metadata pip prepares) come as wheels
    cmd = [sys.executable, "-m", "pip", "download", f"{package}=={version}", "--no-binary", package, "--no-deps",
           "-q", "-d", folder]
    if subprocess.run(cmd, capture_output=True, timeout=600).returncode == 0 and (Path(folder) / name).exists():
        return Path(folder) / name
    import json
    import urllib.request

    req = urllib.request.Request(f"https://pypi.org/simple/{package}/",  # PEP 691: the simple index as JSON
                                 headers={"Accept": "application/vnd.pypi.simple.v1+json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        sdist = next(f for f in json.load(r)["files"] if f["filename"] == name)
    with urllib.request.urlopen(sdist["url"], timeout=300) as r:
        blob = r.read()
    if hashlib.sha256(blob).hexdigest() != sdist["hashes"]["sha256"]:
        raise OSError(f"{name} does not match its SHA-256")
    out = Path(folder) / name
    out.write_bytes(blob)
    return out


_SOURCES = {"piqp": "include", "daqp": "csrc"}
"""the folder of each package's sdist the build needs: piqp's C++ headers, DAQP's C sources and headers"""


def _fetch(package: str, version: str, dest: Path) -> None:
    """``_SOURCES[package]`` of its sdist of ``version`` into ``dest`` (atomically: a folder renamed)."""
    sub = _SOURCES[package]
    with tempfile.TemporaryDirectory() as tmp:
        sdist = _download_sdist(package, version, tmp)
        with tarfile.open(sdist) as tar:
            members = [m for m in tar.getmembers() if m.isfile() and m.name.split("/")[1:2] == [sub]]
            tar.extractall(tmp, members=members, filter="data")
        got = next(Path(tmp).glob(f"{package}-*/{sub}"))
        part = dest.with_name(dest.name + ".part")
        shutil.rmtree(part, ignore_errors=True)
        part.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(got, part / sub)
        if not dest.exists():
            os.replace(part, dest)
        shutil.rmtree(part, ignore_errors=True)


def _source_of(package: str, marker: str) -> tuple[Path, str] | None:
    """(the folder of the package's sdist part the build needs, its version) for the compiled QP levels, or
    None (with why, on stderr): the version installed in the build environment, fetched once into
    build/<package>-<version>/ (or given by TASKSPEC_<PACKAGE>_SOURCE)."""
    try:
        version = importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        print(f"taskspec: {package} is not in the build environment: the compiled QP levels are built without it",
              file=sys.stderr)
        return None
    given = os.environ.get(f"TASKSPEC_{package.upper()}_SOURCE")
    if given:
        return Path(given), version
    dest = HERE / "build" / f"{package}-{version}"
    if not (dest / _SOURCES[package] / marker).exists():
        try:
            _fetch(package, version, dest)
        except (OSError, ValueError, KeyError, subprocess.SubprocessError, StopIteration, tarfile.TarError) as e:
            print(f"taskspec: could not fetch {package} {version}'s sources ({e}): the compiled QP levels are "
                  f"built without it (set TASKSPEC_{package.upper()}_SOURCE to its sdist's {_SOURCES[package]}/)",
                  file=sys.stderr)
            return None
    return dest / _SOURCES[package], version


def _extensions():
    try:
        pin_inc = _cmeel_include("pinocchio/multibody.hpp")
        eigen_inc = str(Path(_cmeel_include("eigen3/Eigen/Core")) / "eigen3")
    except RuntimeError as e:
        print(f"taskspec: not building the compiled tick: {e}", file=sys.stderr)
        return []
    piqp = _source_of("piqp", "piqp/piqp.hpp")
    daqp = _source_of("daqp", "include/api.h")
    sources = ["solver/native/src/tick.cpp", "solver/native/src/qp_level.cpp"]
    include = [pin_inc, eigen_inc, "solver/native/src"]
    macros = [("BOOST_MPL_LIMIT_LIST_SIZE", "30"), ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
              ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None), ("NDEBUG", None)]
    if piqp:
        include.append(str(piqp[0]))
        macros.append(("TASKSPEC_PIQP_VERSION", f'"{piqp[1]}"'))
    if daqp:  # DAQP's C sources, compiled into the extension (gcc by their suffix)
        sources += sorted(str(p.relative_to(HERE)) if p.is_relative_to(HERE) else str(p)
                          for p in (daqp[0] / "src").glob("*.c"))
        include.append(str(daqp[0] / "include"))
        macros.append(("TASKSPEC_DAQP_VERSION", f'"{daqp[1]}"'))
    return [Pybind11Extension(
        "taskspec.solver.native._tick",
        sources,
        include_dirs=include,
        # what Pinocchio's CMake target sets for its users: Boost.MPL lists long enough for its
        # joint variant (25 kinds); no template instantiation declared (header-only use)
        define_macros=macros,
        # -O2 after Python's own -O3 (no measurable difference, less compile time); -g0: no debug
        # information for Pinocchio's templates (it doubles the object and slows the build)
        extra_compile_args=["-O2", "-g0"],
        cxx_std=17,
        optional=True,
    )]


def _key(ext, compiler_cmd: list[str]) -> str:
    """What the built extension depends on: its sources, the headers' versions, compiler and flags."""
    h = hashlib.sha256()
    for src in sorted(set(ext.sources) | {str(p) for p in Path("solver/native/src").glob("*.hpp")}):
        h.update(Path(src).read_bytes())
    for inc in ext.include_dirs:
        for marker in ("pinocchio/config.hpp", "Eigen/src/Core/util/Macros.h"):
            f = Path(inc) / marker
            if f.exists():
                h.update(f.read_bytes())
    h.update(pybind11.__version__.encode())
    h.update(repr((ext.define_macros, ext.extra_compile_args, ext.extra_link_args, sys.version)).encode())
    try:
        h.update(subprocess.run([compiler_cmd[0], "--version"], capture_output=True, check=False).stdout)
    except OSError:
        pass
    return h.hexdigest()[:24]


class CachedBuildExt(build_ext):
    """build_ext that reuses a build of the same key from build/native-cache/ (see the docstring)."""

    def build_extension(self, ext):
        if os.environ.get("TASKSPEC_NATIVE_CACHE", "1") == "0":
            return super().build_extension(ext)
        target = Path(self.get_ext_fullpath(ext.name))
        cached = CACHE / f"{ext.name}-{_key(ext, self.compiler.compiler_so)}{target.suffix}"
        if cached.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(cached, target)
            print(f"taskspec: reusing {cached.relative_to(HERE)}")
            return None
        super().build_extension(ext)
        if target.exists():
            CACHE.mkdir(parents=True, exist_ok=True)
            tmp = cached.with_suffix(".tmp")
            shutil.copy2(target, tmp)
            os.replace(tmp, cached)  # atomic: a concurrent build never reads half a file
        return None


ParallelCompile("TASKSPEC_BUILD_JOBS", default=0).install()
setup(ext_modules=_extensions(), cmdclass={"build_ext": CachedBuildExt})
