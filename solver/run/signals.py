"""Signals during a run: SIGINT, SIGTERM and SIGHUP stop it alike, and
never while a file is being written.

    with SignalGuard() as guard:      # installs the handlers (main thread only; elsewhere it does nothing)
        log = simulate(task, guard=guard)          # the first signal stops the loop (Interrupted)
        write_outputs(log, out, guard=guard)       # further signals are recorded, not raised

The first signal raises :class:`Interrupted` (a KeyboardInterrupt, so code
that handles Ctrl-C handles all three) at once, unless the guard is
*holding*: while it holds, a signal is only recorded. After the first one
has been raised the guard holds by itself, so a second signal can never
break into the code that saves what the first one stopped. The writer
lets go (:meth:`SignalGuard.release`) only around work that may be cut
short and leaves nothing half-written (drawing the plots), and checks
:attr:`SignalGuard.received` between files.

The exit code of a run stopped by signal N is 128 + N (130 SIGINT, 143
SIGTERM, 129 SIGHUP).
"""

from __future__ import annotations

import os
import signal
import threading

HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""the signals a run treats as 'stop and keep what was done'"""


def signal_name(signum: int) -> str:
    """'SIGINT', 'SIGTERM', ... (the number itself for one Python does not name)."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal: ``signum`` and ``name`` say which (Ctrl-C is SIGINT)."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal_name(signum))
        self.signum = int(signum)
        self.name = signal_name(signum)


def interrupt_signal(exc: BaseException) -> int:
    """The signal number of a KeyboardInterrupt (a plain one, from Python's own handler, is SIGINT)."""
    return getattr(exc, "signum", signal.SIGINT)


class SignalGuard:
    """The handlers of :data:`HANDLED` for the time of a ``with`` block (see the module docstring)."""

    def __init__(self, notice: bool = True):
        self.received: list[int] = []
        """every signal received, in order"""
        self.holding = False
        self.notice = notice
        """print one line on stderr when a signal is held back"""
        self._old: dict[int, object] = {}

    @property
    def first(self) -> int | None:
        """The first signal received (the one that decides the exit code), or None."""
        return self.received[0] if self.received else None

    def __enter__(self) -> SignalGuard:
        if threading.current_thread() is threading.main_thread():
            for s in HANDLED:
                try:
                    self._old[s] = signal.signal(s, self._handle)
                except (OSError, ValueError):  # pragma: no cover - a platform without it
                    pass
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old.clear()

    def hold(self) -> None:
        """From now on a signal is recorded, not raised."""
        self.holding = True

    def release(self) -> None:
        """Signals raise again (if one came while holding, it is in :attr:`received`; nothing is raised for it)."""
        self.holding = False

    def _handle(self, signum, frame) -> None:
        self.received.append(signum)
        if self.holding:
            if self.notice:
                os.write(2, f"{signal_name(signum)} received: stopping once what is done is saved\n".encode())
            return
        self.holding = True  # the code that saves the run must not be broken into by a second signal
        raise Interrupted(signum)


class NoGuard:
    """What a caller without a :class:`SignalGuard` gets: holds nothing, has received nothing."""

    received: list[int] = []
    first = None
    holding = False

    def hold(self) -> None:
        """Nothing to hold."""

    def release(self) -> None:
        """Nothing to release."""


__all__ = ["HANDLED", "Interrupted", "NoGuard", "SignalGuard", "interrupt_signal", "signal_name"]
