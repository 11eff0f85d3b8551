"""The compiled tick (``taskspec.solver.native._tick``): C++ on Pinocchio's headers, bound with
pybind11. Everything else of the package is declared in pyproject.toml.

The headers come from the build environment (pyproject's ``[build-system] requires``): Pinocchio
and Boost from the ``pin`` wheel's ``cmeel.prefix``, Eigen from ``cmeel-eigen``. Nothing is
linked against the ``pin`` wheel's libraries: the extension rebuilds the model from the Python
model's joints and frames (see ``solver/native/src/tick.cpp``), so any ``pin`` at run time works.

The extension is optional: without a C++17 compiler ``pip install .`` still installs the package,
which then runs the whole tick on the Python path (``taskspec.solver.native.WHY_NOT`` says so, and
``tests/test_native.py`` fails: the project's own CI must build it).

A build of the same source with the same compiler, flags and headers is reused from
``build/native-cache/`` (a cache like ccache's, keyed on all of those): the editable install and the
wheel that ``tests/test_install.py`` builds compile the extension once between them. Delete the
folder, or set ``TASKSPEC_NATIVE_CACHE=0``, to compile afresh.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pybind11
from pybind11.setup_helpers import Pybind11Extension, build_ext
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


def _extensions():
    try:
        pin_inc = _cmeel_include("pinocchio/multibody.hpp")
        eigen_inc = str(Path(_cmeel_include("eigen3/Eigen/Core")) / "eigen3")
    except RuntimeError as e:
        print(f"taskspec: not building the compiled tick: {e}", file=sys.stderr)
        return []
    return [Pybind11Extension(
        "taskspec.solver.native._tick",
        ["solver/native/src/tick.cpp"],
        include_dirs=[pin_inc, eigen_inc],
        # what Pinocchio's CMake target sets for its users: Boost.MPL lists long enough for its
        # joint variant (25 kinds); no template instantiation declared (header-only use)
        define_macros=[("BOOST_MPL_LIMIT_LIST_SIZE", "30"), ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
                       ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None), ("NDEBUG", None)],
        # -O2 after Python's own -O3 (no measurable difference, less compile time); -g0: no debug
        # information for Pinocchio's templates (it doubles the object and slows the build)
        extra_compile_args=["-O2", "-g0"],
        cxx_std=17,
        optional=True,
    )]


def _key(ext, compiler_cmd: list[str]) -> str:
    """What the built extension depends on: its sources, the headers' versions, compiler and flags."""
    h = hashlib.sha256()
    for src in ext.sources:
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


setup(ext_modules=_extensions(), cmdclass={"build_ext": CachedBuildExt})
