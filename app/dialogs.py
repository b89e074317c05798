"""Modal dialogs drawn with imgui: a file chooser, the autosave offer, unsaved changes, messages.

The file chooser is a path field with a listing of the folder, drawn by imgui itself: it works
the same everywhere, including under Xvfb where no native dialog program exists.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from imgui_bundle import imgui

from app import state as st
from app.state import AppState
from shaddr_core.formats import COARSE_SUFFIXES
from shaddr_core.formats.mesh import MESH_SUFFIXES
from shaddr_core.shapes import CoarseShape

log = logging.getLogger(__name__)

_FILE = "Choose a file###file"
_RESTORE = "Restore the autosaved sculpt?###restore"
_UNSAVED = "Unsaved changes###unsaved"
_MESSAGE = "Message###message"
_ERROR_COLOR = imgui.ImVec4(1.0, 0.45, 0.4, 1.0)


@dataclass
class FileDialog:
    """A path chooser: ``purpose`` is 'open', 'save' or 'export'."""

    purpose: str
    folder: Path
    name: str = ""
    error: str | None = None

    @property
    def suffixes(self) -> tuple[str, ...]:
        return MESH_SUFFIXES if self.purpose == "export" else COARSE_SUFFIXES

    def go_to(self, text: str) -> None:
        """Show the folder typed in the folder field, or say why not."""
        try:
            folder = Path(text).expanduser()
            if not folder.is_dir():
                raise NotADirectoryError("no such folder")
        except (OSError, RuntimeError) as exc:  # a name too long, an unknown ~user
            self.error = f"cannot show {text}: {exc}"
            return
        self.folder, self.error = folder, None

    def listing(self) -> tuple[list[Path], list[Path]]:
        """Sub-folders and matching files of the folder (hidden ones left out)."""
        try:
            entries = sorted(p for p in self.folder.iterdir() if not p.name.startswith("."))
        except OSError as exc:
            self.error = f"cannot list {self.folder}: {exc.strerror or exc}"
            return [], []
        folders = [p for p in entries if p.is_dir()]
        files = [p for p in entries if p.is_file() and p.suffix.lower() in self.suffixes]
        return folders, files

    def chosen(self) -> Path | None:
        """The path the fields name, or None with ``error`` set."""
        if not self.name.strip():
            self.error = "type or pick a file name"
            return None
        try:
            return self._checked(self.name.strip())
        except (OSError, RuntimeError) as exc:  # a name too long, an unknown ~user
            self.error = f"not a usable path: {self.name.strip()}: {exc}"
            return None

    def _checked(self, name: str) -> Path | None:
        path = Path(name).expanduser()
        path = path if path.is_absolute() else self.folder / path
        if path.suffix.lower() not in self.suffixes:
            if self.purpose == "open":
                self.error = f"not a shape file; expected one of {', '.join(self.suffixes)}"
                return None
            path = path.with_name(path.name + self.suffixes[-1 if self.purpose == "save" else 0])
        if self.purpose == "open" and not path.is_file():
            self.error = f"no such file: {path}"
            return None
        if self.purpose != "open" and not path.parent.is_dir():
            self.error = f"no such folder: {path.parent}"
            return None
        return path


@dataclass
class Pending:
    """An action that closes or replaces the sculpt: 'quit', 'new' or 'open' (``path``, as the
    document or as a template)."""

    action: Literal["quit", "new", "open"]
    path: Path | None = None
    as_document: bool = True

    def describe(self) -> str:
        """'quitting', 'a new shape' or 'opening NAME'."""
        if self.action == "open":
            return f"opening {self.path.name if self.path else '?'}"
        return "quitting" if self.action == "quit" else "a new shape"


@dataclass
class Dialogs:
    """Which modal is up. One at a time; messages queue in ``AppState.messages``."""

    file: FileDialog | None = None
    restore: CoarseShape | None = None
    """The autosaved grid on offer at start-up."""
    unsaved: Pending | None = None
    """The action waiting on the unsaved-changes question."""
    after_save: Pending | None = None
    """The action to carry out once the save dialog has saved."""
    _opened: set[str] = field(default_factory=set)

    def start_file(self, purpose: str, state: AppState) -> None:
        base = state.document.parent if state.document else Path.home()
        name = state.document.stem if state.document and purpose != "open" else ""
        self.file = FileDialog(purpose, base if base.is_dir() else Path.home(), name)


def _modal(name: str, dialogs: Dialogs) -> bool:
    """Open the popup on its first frame; True while it is drawn."""
    if name not in dialogs._opened:
        imgui.open_popup(name)
        dialogs._opened.add(name)
    center = imgui.get_main_viewport().get_center()
    imgui.set_next_window_pos(center, imgui.Cond_.appearing, imgui.ImVec2(0.5, 0.5))
    shown, _ = imgui.begin_popup_modal(name, None, imgui.WindowFlags_.always_auto_resize)
    if not shown:  # imgui closed it (another modal took its place): open it again next frame
        dialogs._opened.discard(name)
    return shown


def _close(name: str, dialogs: Dialogs) -> None:
    imgui.close_current_popup()
    dialogs._opened.discard(name)
    log.debug("dialog closed: %s", name.split("###")[-1])


def _enter() -> bool:
    return imgui.is_key_pressed(imgui.Key.enter) or imgui.is_key_pressed(imgui.Key.keypad_enter)


def request(state: AppState, dialogs: Dialogs, pending: Pending) -> None:
    """Carry out an action that closes or replaces the sculpt now if nothing is unsaved, else
    ask first."""
    if state.editor.dirty:
        log.info("unsaved changes: asking before %s", pending.describe())
        dialogs.unsaved = pending
    else:
        carry_out(state, dialogs, pending)


def request_quit(state: AppState, dialogs: Dialogs) -> None:
    """Quit now if nothing is unsaved, else ask first (the close button, Ctrl+Q)."""
    request(state, dialogs, Pending("quit"))


def carry_out(state: AppState, dialogs: Dialogs, pending: Pending) -> None:
    """Do the action, unsaved changes or not. Quitting keeps the autosave when the sculpt is
    unsaved or the autosave's offer is not answered yet."""
    if pending.action == "quit":
        if not state.editor.dirty and dialogs.restore is None:
            st.drop_autosave(state)
        state.should_exit = True
    elif pending.action == "new":
        st.new_shape(state)
    elif pending.action == "open" and pending.path is not None:
        st.open_shape(state, pending.path, pending.as_document)
    else:
        raise ValueError(f"not an action: {pending}")


def save(state: AppState, dialogs: Dialogs, save_as: bool = False,
         then: Pending | None = None) -> None:
    """Save to the document's file, or ask where when there is none, for ``save_as``, or when
    that save failed while ``then`` waits on it; carry out ``then`` once saved."""
    if state.document is not None and not save_as:
        if st.save_shape(state, state.document):
            saved(state, dialogs, then)
            return
        if then is None:
            return
    dialogs.after_save = then
    dialogs.start_file("save", state)


def saved(state: AppState, dialogs: Dialogs, then: Pending | None) -> None:
    """After a successful save: the autosave is not needed; carry out what waited on it."""
    st.drop_autosave(state)
    if then is not None:
        carry_out(state, dialogs, then)


def _file_gui(state: AppState, dialogs: Dialogs) -> None:
    fd = dialogs.file
    if not _modal(_FILE, dialogs):
        return
    imgui.text({"open": "Open a coarse shape", "save": "Save the coarse shape",
                "export": "Export the detailed mesh"}[fd.purpose]
               + f" ({' '.join(fd.suffixes)})")
    if imgui.button("Up"):
        fd.folder = fd.folder.parent
    imgui.same_line()
    imgui.set_next_item_width(520)
    changed, text = imgui.input_text("##folder", str(fd.folder),
                                     imgui.InputTextFlags_.enter_returns_true)
    if changed:
        fd.go_to(text)
    folders, files = fd.listing()
    imgui.begin_child("##listing", imgui.ImVec2(560, 260), imgui.ChildFlags_.borders)
    for p in folders:
        if imgui.selectable(f"[{p.name}]", False, imgui.SelectableFlags_.allow_double_click)[0] \
                and imgui.is_mouse_double_clicked(imgui.MouseButton_.left):
            fd.folder = p
    for p in files:
        if imgui.selectable(p.name, fd.name == p.name)[0]:
            fd.name = p.name
    imgui.end_child()
    imgui.set_next_item_width(560)
    if imgui.is_window_appearing():
        imgui.set_keyboard_focus_here()
    _, fd.name = imgui.input_text("##name", fd.name)
    if fd.error:
        imgui.text_colored(_ERROR_COLOR, fd.error)
    ok = imgui.button({"open": "Open", "save": "Save", "export": "Export"}[fd.purpose]) \
        or _enter()
    imgui.same_line()
    cancel = imgui.button("Cancel") or imgui.is_key_pressed(imgui.Key.escape)
    if ok:
        fd.error = None
        path = fd.chosen()
        if path is not None:
            _close(_FILE, dialogs)
            do_file(state, dialogs, fd.purpose, path)
    elif cancel:
        _close(_FILE, dialogs)
        dialogs.file = None
        dialogs.after_save = None
    imgui.end_popup()


def do_file(state: AppState, dialogs: Dialogs, purpose: str, path: Path) -> None:
    """What the file chooser's button does with the chosen path (the chooser closes)."""
    dialogs.file = None
    then, dialogs.after_save = dialogs.after_save, None
    if purpose == "open":
        request(state, dialogs, Pending("open", path))
    elif purpose == "export":
        st.export_result(state, path)
    elif st.save_shape(state, path):
        saved(state, dialogs, then)
    elif then is not None:  # ask again, so that what waits on the save is not dropped
        dialogs.after_save = then
        dialogs.start_file("save", state)


def _restore_gui(state: AppState, dialogs: Dialogs) -> None:
    if not _modal(_RESTORE, dialogs):
        return
    imgui.text("The last session left a sculpt that was never saved:")
    imgui.text(f"{int(dialogs.restore.occupancy.sum())} voxels, in {state.autosave_path}")
    if imgui.button("Restore") or _enter():
        st.restore_autosave(state, dialogs.restore)
        dialogs.restore = None
        _close(_RESTORE, dialogs)
    imgui.same_line()
    if imgui.button("Discard") or imgui.is_key_pressed(imgui.Key.escape):
        st.drop_autosave(state)
        dialogs.restore = None
        _close(_RESTORE, dialogs)
    imgui.end_popup()


def _unsaved_gui(state: AppState, dialogs: Dialogs) -> None:
    if not _modal(_UNSAVED, dialogs):
        return
    pending = dialogs.unsaved
    imgui.text("The sculpt has changes that are not saved to a file.")
    if pending.action == "quit":
        imgui.text("Quitting without saving keeps them in the autosave, offered at the next "
                   "start.")
    else:
        what = pending.describe()
        imgui.text(f"{what[0].upper()}{what[1:]} replaces them; Undo brings them back until "
                   "you quit.")
    if imgui.button("Save" if state.document is not None else "Save..."):
        dialogs.unsaved = None
        _close(_UNSAVED, dialogs)
        save(state, dialogs, then=pending)
    imgui.same_line()
    if imgui.button("Quit without saving" if pending.action == "quit" else "Discard changes"):
        dialogs.unsaved = None
        _close(_UNSAVED, dialogs)
        carry_out(state, dialogs, pending)
    imgui.same_line()
    if imgui.button("Cancel") or imgui.is_key_pressed(imgui.Key.escape):
        dialogs.unsaved = None
        _close(_UNSAVED, dialogs)
    imgui.end_popup()


def _message_gui(state: AppState, dialogs: Dialogs) -> None:
    if not _modal(_MESSAGE, dialogs):
        return
    imgui.push_text_wrap_pos(560)
    imgui.text_colored(_ERROR_COLOR, state.messages[0])
    imgui.pop_text_wrap_pos()
    if imgui.button("OK") or _enter() or imgui.is_key_pressed(imgui.Key.escape):
        state.messages.pop(0)
        _close(_MESSAGE, dialogs)
    imgui.end_popup()


def gui(state: AppState, dialogs: Dialogs) -> None:
    """Draw whichever modal is up (call once per frame, outside any window)."""
    if state.messages:
        _message_gui(state, dialogs)
    elif dialogs.restore is not None:
        _restore_gui(state, dialogs)
    elif dialogs.unsaved is not None:
        _unsaved_gui(state, dialogs)
    elif dialogs.file is not None:
        _file_gui(state, dialogs)


def any_open(dialogs: Dialogs, state: AppState) -> bool:
    """Whether a modal is up (the 3D panes then take no input)."""
    return bool(state.messages) or dialogs.restore is not None or dialogs.unsaved is not None \
        or dialogs.file is not None
