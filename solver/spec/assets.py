"""Where the files a task names are: robot descriptions and meshes.

A task names a file by a path relative to the project, under ``assets/``
(``assets/robots/planar_3r.urdf``). The shipped ``assets/`` folder is package
data: it lies beside ``solver/`` in the checkout and beside
``taskspec/solver`` in an installed package, so :data:`ASSETS` is found
through the package, never through the current directory.
"""

from __future__ import annotations

import re
from pathlib import Path

from .base import short as _short

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
"""the folder holding solver/, assets/ and saved_tasks/ (the checkout, or site-packages/taskspec)"""
ASSETS = PACKAGE_ROOT / "assets"
"""the shipped robot descriptions and meshes"""
SAVED_TASKS = PACKAGE_ROOT / "saved_tasks"
"""the shipped task library and its templates"""

def check_project_path(path: str) -> str:
    """A file a task loads (a URDF, a mesh) is named by a relative path under
    the project's ``assets/`` folder: no absolute path, no '..', no
    backslash or control character. Raises ValueError saying why."""
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in path) or "\\" in path:
        raise ValueError("a file path has no backslashes or control characters; use '/'")
    if path.startswith(("/", "~")) or re.match(r"^[A-Za-z]:", path):
        raise ValueError(f"'{_short(path)}' is an absolute path: name a file under assets/, relative to the project")
    parts = path.split("/")
    if ".." in parts:
        raise ValueError(f"'{_short(path)}' leaves its folder ('..'): name a file under assets/, relative to the "
                         "project")
    if parts[0] != "assets" or len(parts) < 2 or not parts[-1]:
        raise ValueError(f"'{_short(path)}' is not under assets/: task files load files from the project's assets/ "
                         "folder only")
    return path



def asset_file(relative: str, what: str = "file") -> Path:
    """The absolute path of a file a task names (a URDF, a mesh): under
    assets/, no absolute path, no '..', and not a symbolic link out of
    assets/ either. Raises ValueError saying why; the message names the file
    as written, never a resolved path outside the folder."""
    check_project_path(relative)
    root = ASSETS.resolve()
    path = (PACKAGE_ROOT / relative).resolve()
    if not path.is_relative_to(root):
        raise ValueError(f"{what} '{_short(relative)}' leads out of the assets/ folder (a symbolic link?)")
    if not path.is_file():
        raise ValueError(f"{what} '{_short(relative)}' not found in the assets/ folder")
    return path
