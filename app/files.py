"""The GUI's task-file writes: what a name may be, which file is which, and
the write itself.

- :func:`name_problem`: a Save As name the file system would refuse (a NUL or
  other control character, a slash, more bytes than the folder's file names
  may have) is said, not raised;
- :class:`Stamp`: a file as it was seen (device, inode, size, mtime): Save
  replaces a file without asking only if it is still the one the task was
  opened from or last saved to, and a confirmed overwrite only if it is still
  the file the question named;
- :func:`write_task`: atomic (a temporary file in the same folder, fsync,
  rename); a file it replaces keeps its permission bits (a 0600 file stays
  0600), a new one gets 0666 less the umask; and nothing is written that the
  loader would refuse: the temporary file is read back with ``load_task``
  (its size limit, nesting, numbers...) before it takes the name.
"""

from __future__ import annotations

import errno
import os
import secrets
import stat
import unicodedata
from dataclasses import dataclass
from pathlib import Path

from taskspec.solver import SaveError, TaskError, TaskSpec, dumps, load_task

NEW_FILE_MODE = 0o666
"""a new task file gets this less the umask (the kernel applies it): a document to share"""


def name_max(folder: Path) -> int:
    """How many bytes a file name may have in ``folder`` (255 where it cannot be asked)."""
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        return os.pathconf(probe, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def name_problem(name: str, folder: Path) -> str | None:
    """Why the file system would refuse ``name`` in ``folder`` (None: it would not)."""
    bad = next((c for c in name if unicodedata.category(c) == "Cc"), None)
    if bad is not None:
        return f"a file name cannot hold the control character {bad!r}"
    if "/" in name or "\\" in name:
        return f"'{name}' is not a file name of the task folder (no folders: Save As writes into {folder})"
    full = name if name.endswith(".json") else name + ".json"
    try:
        size = len(os.fsencode(full))
    except UnicodeError:
        return "a file name cannot hold unpaired surrogates"
    limit = name_max(folder)
    if size > limit:
        return f"the file name is {size} bytes long; file names in {folder} have at most {limit}"
    return None


@dataclass(frozen=True)
class Stamp:
    """A file as it was seen: which file (device, inode) and its version (size, mtime)."""

    dev: int
    ino: int
    size: int
    mtime_ns: int

    @classmethod
    def of(cls, path: Path) -> Stamp | None:
        """The file's stamp (None: there is no file; a folder or other non-file is an OSError)."""
        try:
            st = path.stat()
        except FileNotFoundError:
            return None
        if not stat.S_ISREG(st.st_mode):
            raise IsADirectoryError(f"{path} is not a regular file")
        return cls(st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def write_task(spec: TaskSpec, path: Path, *, replace: bool) -> Path:
    """Write ``spec`` to ``path`` atomically. With ``replace``, an existing file is replaced and
    keeps its permission bits; without, the file must not exist (a file that appeared meanwhile is
    not overwritten: the new one is hard-linked into place, which fails if the name is taken).
    Raises :class:`SaveError` (with the reason) if it cannot, or if the loader would refuse the
    result; then nothing has changed."""
    text = dumps(spec).encode("utf-8")
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        old = path.stat() if replace and path.exists() else None
        # a short temporary name of its own (not path's name plus a suffix: a name near the limit fits)
        tmp = folder / f".taskspec-{secrets.token_hex(6)}.tmp"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, NEW_FILE_MODE)
    except (OSError, ValueError) as e:
        raise SaveError(f"{path}: cannot write: {_reason(e)}") from None
    try:
        try:
            if old is not None:
                os.fchmod(fd, stat.S_IMODE(old.st_mode))
            with os.fdopen(fd, "wb") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
        except OSError as e:
            raise SaveError(f"{path}: cannot write: {_reason(e)}") from None
        try:
            load_task(tmp)
        except TaskError as e:
            issues = "; ".join(str(i) for i in e.issues)
            raise SaveError(f"{path.name}: not written: the task file would not load again ({issues})") from None
        try:
            _put(tmp, path, replace)
        except FileExistsError:
            raise SaveError(f"{path} appeared while it was written: not overwritten; save again") from None
        except OSError as e:
            raise SaveError(f"{path}: cannot write: {_reason(e)}") from None
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


_NO_LINKS = {errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.ENOSYS, errno.EMLINK}
"""what link() raises on a file system without hard links (FAT, some network ones)"""


def _put(tmp: Path, path: Path, replace: bool) -> None:
    """The temporary file takes the name: a rename over it (``replace``), or a link that fails if
    the name exists (then the temporary name is removed). A file system without hard links falls
    back to the rename after a last look."""
    if replace:
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path, follow_symlinks=False)
    except OSError as e:
        if e.errno not in _NO_LINKS:
            raise
        if os.path.lexists(path):
            raise FileExistsError(path) from None
        os.replace(tmp, path)
        return
    os.unlink(tmp)


def _reason(e: Exception) -> str:
    return getattr(e, "strerror", None) or str(e) or type(e).__name__
