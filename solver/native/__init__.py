"""The compiled tick: the controller side of a tick in native code (``src/tick.cpp``, C++ on
Pinocchio's headers, bound with pybind11, built by ``pip install .``).

Python stays the reference implementation; this package only says whether the extension is
there and whether to use it:

- :data:`AVAILABLE`: the extension imported; else :data:`WHY_NOT` says why (not built, or it
  failed to load).
- :func:`wanted`: the environment variable ``TASKSPEC_TICK`` chooses the path: ``auto`` (the
  default: native where the task has compiled twins for what it uses), ``python`` (always the
  reference path), ``native`` (like auto, but a missing extension is an error, not a fallback).

What runs natively today: the kinematics stage (joint Jacobians, the placement and Jacobian of
every robot-attached feature, the rows of the pose, distance, cylindrical and spherical charts),
and in one more call the first-order laws, the joint-velocity bounds, the posture rate and the
closed form of the priority levels (and, with ``TASKSPEC_QP=native``, their QPs: :func:`qp_choice`);
the MuJoCo plant's servo substep. The rest of the tick runs
in Python. :class:`taskspec.solver.control.kinematics.Kinematics` (``path``) and
:class:`taskspec.solver.control.controller.QPController` (``path``, ``laws_path``) say which
path they took and why; ``Controller.tick_path`` gathers it for the summary.
"""

from __future__ import annotations

import importlib
import importlib.util
import os

_tick = None
if importlib.util.find_spec(f"{__name__}._tick") is None:  # installed without a C++ compiler
    WHY_NOT = "the compiled extension taskspec.solver.native._tick was not built (pip install . needs g++)"
else:
    try:
        _tick = importlib.import_module(f"{__name__}._tick")
    except ImportError as e:  # built, but it does not load here
        WHY_NOT = f"the compiled extension taskspec.solver.native._tick does not load: {e}"
    else:
        WHY_NOT = ""

AVAILABLE = _tick is not None

ENV = "TASKSPEC_TICK"
CHOICES = ("auto", "python", "native")


def choice() -> str:
    """The path ``TASKSPEC_TICK`` asks for (auto, python or native); ValueError naming the choices."""
    v = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if v not in CHOICES:
        raise ValueError(f"{ENV}={v!r}: use one of {', '.join(CHOICES)}")
    return v


def wanted() -> tuple[bool, str]:
    """(use the compiled path where it can run, why not if not). ``TASKSPEC_TICK=native`` without
    the extension raises RuntimeError: asked for, and not there, is not a silent fallback."""
    c = choice()
    if c == "python":
        return False, f"{ENV}=python"
    if not AVAILABLE:
        if c == "native":
            raise RuntimeError(f"{ENV}=native, but {WHY_NOT}")
        return False, WHY_NOT
    return True, ""


QP_ENV = "TASKSPEC_QP"
QP_CHOICES = ("python", "native")


def qp_choice() -> str:
    """Where the ticks that need a QP are solved, as ``TASKSPEC_QP`` asks: ``python`` (the default: the
    compiled call hands such a tick back to the Python path, so the compiled log is the reference's to
    round-off) or ``native`` (piqp's dense solver in C++ within the compiled call, also for plans with
    inequality and hard rows: the same solver and settings as the Python path, but another build of it,
    so the two agree to its tolerance, not to round-off). ValueError naming the choices."""
    v = os.environ.get(QP_ENV, "python").strip().lower() or "python"
    if v not in QP_CHOICES:
        raise ValueError(f"{QP_ENV}={v!r}: use one of {', '.join(QP_CHOICES)}")
    return v


def extension():
    """The compiled module (None when not :data:`AVAILABLE`)."""
    return _tick


__all__ = ["AVAILABLE", "CHOICES", "ENV", "QP_CHOICES", "QP_ENV", "WHY_NOT", "choice", "extension", "qp_choice",
           "wanted"]
