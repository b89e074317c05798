"""Modal dialogs drawn with imgui: a file chooser, the autosave offer, unsaved changes, messages.

The file chooser is a path field with a listing of the folder, drawn by imgui itself: it works
the same everywhere, including under Xvfb where no native dialog program exists.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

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
        path = Path(self.name.strip()).expanduser()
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
class Dialogs:
    """Which modal is up. One at a time; messages queue in ``AppState.messages``."""

    file: FileDialog | None = None
    restore: CoarseShape | None = None
    """The autosaved grid on offer at start-up."""
    unsaved: bool = False
    quit_after_save: bool = False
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


def request_quit(state: AppState, dialogs: Dialogs) -> None:
    """Quit now if nothing is unsaved, else ask first."""
    if state.editor.dirty:
        log.info("unsaved changes: asking before quitting")
        dialogs.unsaved = True
    else:
        st.drop_autosave(state)
        state.should_exit = True


def save(state: AppState, dialogs: Dialogs, save_as: bool = False) -> None:
    """Save to the document's file, or ask where when there is none (or ``save_as``)."""
    if state.document is not None and not save_as:
        if st.save_shape(state, state.document):
            st.drop_autosave(state)
    else:
        dialogs.start_file("save", state)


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
    if changed and Path(text).expanduser().is_dir():
        fd.folder = Path(text).expanduser()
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
            dialogs.file = None
            _do_file(state, dialogs, fd.purpose, path)
    elif cancel:
        _close(_FILE, dialogs)
        dialogs.file = None
        dialogs.quit_after_save = False
    imgui.end_popup()


def _do_file(state: AppState, dialogs: Dialogs, purpose: str, path: Path) -> None:
    if purpose == "open":
        st.open_shape(state, path)
    elif purpose == "export":
        st.export_result(state, path)
    elif st.save_shape(state, path):
        st.drop_autosave(state)
        if dialogs.quit_after_save:
            state.should_exit = True
    dialogs.quit_after_save = False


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
    imgui.text("The sculpt has changes that are not saved to a file.")
    imgui.text("Quitting without saving keeps them in the autosave, offered at the next start.")
    if imgui.button("Save..."):
        dialogs.unsaved = False
        _close(_UNSAVED, dialogs)
        dialogs.quit_after_save = True
        dialogs.start_file("save", state)
    imgui.same_line()
    if imgui.button("Quit without saving"):
        state.should_exit = True
        dialogs.unsaved = False
        _close(_UNSAVED, dialogs)
    imgui.same_line()
    if imgui.button("Cancel") or imgui.is_key_pressed(imgui.Key.escape):
        dialogs.unsaved = False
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
    elif dialogs.unsaved:
        _unsaved_gui(state, dialogs)
    elif dialogs.file is not None:
        _file_gui(state, dialogs)


def any_open(dialogs: Dialogs, state: AppState) -> bool:
    """Whether a modal is up (the 3D panes then take no input)."""
    return bool(state.messages) or dialogs.restore is not None or dialogs.unsaved \
        or dialogs.file is not None
