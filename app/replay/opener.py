"""'Open run…' in the editor's page: a finished run (``taskspec run``'s --out folder) or a sweep's folder,
replayed on a page of its own beside the editor's.

The replay is what ``taskspec gui --replay FOLDER`` serves (:class:`~.viewer.ReplayViewer`, or a sweep's
:class:`~.sweep.SweepBrowser`), on a server of its own in this process: the same host, a free port, and
the editor's access token (its page is guarded as the editor's is: its own origin and the token). One
replay at a time: opening another stops the previous one; the editor's stop stops it. The tab that asked
gets the replay page's URL. A folder that is not a run or a sweep is refused with the reason
(:class:`~.run.ReplayError`), and nothing is started.
"""

from __future__ import annotations

import contextlib
import io
import socket
import threading
from pathlib import Path

from taskspec.solver import TaskError
from taskspec.solver.inspect import is_sweep_folder, open_sweep

from ..access import Access, guarded_server, page_url
from .run import ReplayError, load_run
from .sweep import SweepBrowser
from .viewer import ReplayViewer


def free_port(host: str) -> int:
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host if host not in ("0.0.0.0", "::") else "", 0))
        return int(s.getsockname()[1])


class RunOpener:
    """Replays opened from the editor (see the module docstring). ``token``: the editor's access token (None:
    a fresh one, as for an unguarded editor in the tests)."""

    def __init__(self, host: str = "127.0.0.1", token: str | None = None):
        self.host = host
        self.token = token
        self._lock = threading.Lock()
        self._open: tuple[object, object] | None = None
        """(server, what it serves) of the replay now open"""
        self.folder: Path | None = None

    def open(self, folder: str | Path) -> str:
        """Serve the replay of ``folder``; returns its page's URL. ReplayError says why it cannot be."""
        folder = Path(str(folder).strip()).expanduser()
        if not str(folder) or str(folder) == ".":
            raise ReplayError("give the folder of a run (taskspec run --out) or of a sweep")
        if is_sweep_folder(folder):
            try:
                open_sweep(folder)
            except TaskError as e:
                raise ReplayError(f"'{folder}' is not a readable sweep: {e}") from None
            make = lambda server: SweepBrowser(server, folder)  # noqa: E731
        else:
            run = load_run(folder)  # ReplayError: not a run, or not this taskspec's
            make = lambda server: ReplayViewer(server, [run])  # noqa: E731
        with self._lock:
            self._close()
            access = Access(self.host, self.token, quiet=True)
            with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: its URL has no token
                server = guarded_server(self.host, free_port(self.host), access, label="taskspec replay",
                                        verbose=False)
            try:
                served = make(server)
            except Exception:
                server.stop()
                raise
            self._open, self.folder = (server, served), folder
            return page_url(self.host, server.get_port(), access.token)

    @property
    def served(self):
        """What the open replay serves (a ReplayViewer or a SweepBrowser), or None."""
        return None if self._open is None else self._open[1]

    def _close(self) -> None:
        if self._open is not None:
            server, served = self._open
            self._open = None
            served.stop()
            server.stop()

    def stop(self) -> None:
        with self._lock:
            self._close()


__all__ = ["RunOpener", "free_port"]
