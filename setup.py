"""The compiled tick (``taskspec.solver.native._tick``): C++ on Pinocchio's headers, bound with
pybind11. Everything else of the package is declared in pyproject.toml.

The headers come from the build environment (pyproject's ``[build-system] requires``): Pinocchio
and Boost from the ``pin`` wheel's ``cmeel.prefix``, Eigen from ``cmeel-eigen``. Nothing is
linked against the ``pin`` wheel's libraries: the extension rebuilds the model from the Python
model's joints and frames (see ``solver/native/src/tick.cpp``), so any ``pin`` at run time works.

The extension is optional: without a C++17 compiler ``pip install .`` still installs the package,
which then runs the whole tick on the Python path (``taskspec.solver.native.WHY_NOT`` says so, and
``tests/test_native.py`` fails: the project's own CI must build it).
"""

from __future__ import annotations

import sys
from pathlib import Path

from pybind11.setup_helpers import Pybind11Extension, build_ext
from setuptools import setup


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
        extra_compile_args=["-O2"],
        cxx_std=17,
        optional=True,
    )]


setup(ext_modules=_extensions(), cmdclass={"build_ext": build_ext})
