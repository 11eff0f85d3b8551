"""Task panel: new from the task library, open, save, save as; name and
description; the unsaved-changes mark.

No work is lost: New and Open ask before discarding unsaved changes, and no
file is replaced without a question naming it (a modal with the choice;
Cancel leaves everything as it was): Save writes the file the task was
opened from or last saved to, without asking only while that file is in the
task folder, unchanged on disk and not a task of the shipped library; Save
As asks before writing over any other file. An empty task name is refused, and so is a file name that is
only an extension or that the file system would refuse (said in the tab)."""

from __future__ import annotations

from collections.abc import Callable

from taskspec.solver import TaskSpec

from ..binding import Binder, set_markdown, set_options, set_value
from ..document import EMPTY_TEMPLATE
from ..files import Stamp
from ..state import AppState


def _set_name(d: dict, v: str) -> None:
    if not v.strip():
        raise ValueError("name: a task needs a name (it is what Save As proposes as the file name)")
    d["name"] = v


class TaskPanel:
    def __init__(self, gui, state: AppState, binder: Binder, *,
                 confirm: Callable[[str, str, str, Callable[[], None]], None] | None = None):
        self.state = state
        self.origin = origin = binder.origin
        self.confirm = confirm or (lambda title, text, yes, action: action())
        self._shown_file: str | None = "?"
        self.file = gui.add_markdown("")
        self.name = binder.bind(gui.add_text("name", ""), "task name", lambda s: s.name, _set_name)
        self.description = binder.bind(gui.add_text("description", "", multiline=True), "task description",
                                       lambda s: s.description, lambda d, v: d.__setitem__("description", v))
        gui.add_divider()
        self.template = gui.add_dropdown("template", state.templates_list(), initial_value=EMPTY_TEMPLATE,
                                         hint="every task in the task library (saved_tasks/)")
        self.new = gui.add_button("New", hint="a new task, copied from the template")
        self.open_file = gui.add_dropdown("file", ("—",), hint=f"task files in {state.folder}")
        self.open = gui.add_button("Open")
        gui.add_divider()
        self.save = gui.add_button("Save", hint="write the task file (atomically)")
        self.save_name = gui.add_text("save as", "", hint=f"file name in {state.folder}")
        self.save_as = gui.add_button("Save As")
        gui.add_divider()
        self.run_folder = gui.add_text("run folder", "", hint="the --out folder of a taskspec run, or of a sweep")
        self.open_run = gui.add_button("Open run…", hint="replay a finished run (or a sweep's table of runs) on a "
                                                         "page of its own")
        self.run_link = gui.add_markdown("")
        gui.add_divider()
        self.operator_view = gui.add_button("Operator view", hint="this tab as the machine operator sees the task: "
                                                                  "its parameters, Start / Stop, the phase, "
                                                                  "the verdict and the key figures")

        self.new.on_click(lambda _: self.do_new())
        self.open.on_click(lambda _: self.do_open())
        self.save.on_click(lambda _: self.do_save() if state.path is not None else self.do_save_as())
        self.save_as.on_click(lambda _: self.do_save_as())

    # ------------------------------------------------------------------ actions that may lose work

    def _unless_unsaved(self, what: str, action: Callable[[], None]) -> None:
        st = self.state
        if st.dirty:
            name = st.filename or st.spec.name
            self.confirm(f"Discard unsaved changes to {name}?",
                         f"{what} replaces the task in every tab. The changes since it was last opened or saved "
                         "are lost (Save or Save As first to keep them).", "Discard", action)
        else:
            action()

    def do_new(self) -> None:
        template = self.template.value
        self._unless_unsaved(f"New (from {template})",
                             lambda: self.state.new_from_template(template, origin=self.origin))

    def do_open(self) -> None:
        name = self.open_file.value
        if name == "—":
            self.state.say("no task file in the folder to open", error=True, origin=self.origin)
            return
        self._unless_unsaved(f"Open {name}", lambda: self.state.open(name, origin=self.origin))

    def do_save(self) -> None:
        self._save(None)

    def do_save_as(self) -> None:
        self._save(self.save_name.value)

    def _save(self, name: str | None) -> None:
        """Save (``name`` None) or Save As ``name``: asked first if the plan says so."""
        st = self.state
        plan, why = st.save_plan(name)
        if plan is None:
            st.say(f"not saved: {why}", error=True, origin=self.origin)
        elif plan.question is not None:
            self.confirm(plan.title, plan.question, plan.yes, lambda: st.save(name, origin=self.origin, confirmed=plan))
        else:
            st.save(name, origin=self.origin)

    def refresh(self, spec: TaskSpec) -> None:
        st = self.state
        path = st.path
        if path is None:
            shown = "(no file yet: use Save As)"
        else:
            shown = path.name if st.in_folder(path) else str(path)
        if st.dirty:
            mark = " ● **unsaved changes**"
        elif path is None:
            mark = ""
        else:
            mark = self._file_mark(path)
        set_markdown(self.file, f"**file:** `{shown}`{mark}  \nfolder: `{st.folder}`")
        set_options(self.open_file, st.folder_files())
        set_options(self.template, st.templates_list())
        if st.filename != self._shown_file or not self.save_name.value:
            self._shown_file = st.filename
            set_value(self.save_name, st.filename or f"{spec.name}.json")

    def _file_mark(self, path) -> str:
        st = self.state
        try:
            now = Stamp.of(path)
        except OSError:
            now = None
        if now is None:
            return " (not on disk: Save writes it)"
        if now != st.stamp:
            return " (changed on disk since it was opened or saved: Save asks)"
        if not st.in_folder(path):
            return " (saved; outside the task folder: Save asks, Save As writes into the folder)"
        return " (saved)"
