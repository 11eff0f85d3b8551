"""What the GUI says: the latest message per tab (a refusal, an error, what
an action did), and the one for every tab. A tab shows the newer of its own
and the common one; a refusal is history once the same tab's next edit is
accepted.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass
class Message:
    text: str
    error: bool
    origin: object | None
    """the session (tab) it is for; None: every tab"""
    at: float
    """time.monotonic() when said"""


class MessageBoard:
    """The latest message per tab (key: its session; None: for every tab). ``say`` tells the
    listeners (``emit('message', origin)``); ``tell`` only writes (a part of a change that emits)."""

    def __init__(self, lock, emit: Callable[[str, object], None]):
        self.lock = lock
        self.emit = emit
        self.latest: dict[object, Message] = {}

    def tell(self, text: str, error: bool, origin) -> None:
        self.latest[origin] = Message(text, error, origin, time.monotonic())

    def say(self, text: str, *, error: bool = False, origin=None) -> None:
        """A message for one tab (``origin``) or for every tab (None)."""
        with self.lock:
            self.tell(text, error, origin)
            self.emit("message", origin)

    def message_for(self, origin) -> Message | None:
        """The newest message a tab shows: its own or one for every tab."""
        with self.lock:
            mine, everyone = self.latest.get(origin), self.latest.get(None)
            if mine is None or (everyone is not None and everyone.at > mine.at):
                return everyone
            return mine

    @property
    def message(self) -> Message | None:
        """The newest message of all."""
        with self.lock:
            return max(self.latest.values(), key=lambda m: m.at, default=None)

    def forget_tab(self, origin) -> None:
        with self.lock:
            self.latest.pop(origin, None)

    def clear(self) -> None:
        self.latest.clear()

    def drop_refusal(self, origin) -> None:
        """The tab's edit was accepted: its refusal, if it shows one, is history."""
        msg = self.latest.get(origin)
        if msg is not None and msg.error:
            del self.latest[origin]
