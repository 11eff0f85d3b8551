"""JSON panel: the task file as Save would write it (read-only), with a
button that copies it to the clipboard."""

from __future__ import annotations

from taskspec.solver import dumps

from ..client_js import copy_button_html


class JsonPanel:
    def __init__(self, gui, state):
        self.state = state
        self.html = gui.add_html(copy_button_html(dumps(state.spec)))
        self._revision = None
        self.text = dumps(state.spec)

    def update(self) -> None:
        """Show the current task (called a few times a second: a drag edits it 20 times a second)."""
        with self.state.lock:
            if self.state.revision == self._revision:
                return
            self._revision = self.state.revision
            text = dumps(self.state.spec)
        if text != self.text:
            self.text = text
            self.html.content = copy_button_html(text)
