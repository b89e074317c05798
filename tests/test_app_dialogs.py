"""The dialogs' decisions without a window: what waits on the unsaved-changes question, what a
save then carries out, and files the app must read back."""

import numpy as np
import pytest

from app import dialogs as dlg
from app import state as st
from app.picking import Hit
from shaddr_core.formats import load_coarse, save_coarse
from shaddr_core.shapes import CoarseShape
from tests.test_app_state import K, _state


@pytest.fixture
def state(tmp_path, monkeypatch):
    s = _state(tmp_path, monkeypatch)
    yield s
    s.worker.shutdown()


def _sculpt(state) -> np.ndarray:
    state.editor.click(Hit((10, K // 3 - 1, 10), (0, 1, 0)), "add")
    st.autosave(state)
    assert state.editor.dirty
    return state.editor.grid.copy()


@pytest.mark.parametrize("action", ["new", "open", "quit"])
def test_unsaved_changes_are_asked_about_before_new_open_or_quit(state, tmp_path, action):
    sculpt = _sculpt(state)
    pending = dlg.Pending(action)
    if action == "open":
        pending = dlg.Pending("open", tmp_path / "template.npz", as_document=False)
        save_coarse(pending.path, CoarseShape(st.default_grid(K)))
    dialogs = dlg.Dialogs()
    dlg.request(state, dialogs, pending)
    assert dialogs.unsaved is pending
    assert np.array_equal(state.editor.grid, sculpt) and not state.should_exit
    assert np.array_equal(load_coarse(state.autosave_path).occupancy, sculpt)

    dlg.carry_out(state, dialogs, pending)  # "Discard changes" / "Quit without saving"
    if action == "quit":
        assert state.should_exit
        assert np.array_equal(load_coarse(state.autosave_path).occupancy, sculpt)
    else:
        assert not np.array_equal(state.editor.grid, sculpt)
        state.editor.undo()
        assert np.array_equal(state.editor.grid, sculpt)  # still in the undo history


def test_closing_before_the_autosave_offer_is_answered_keeps_it(state):
    dialogs = dlg.Dialogs(restore=CoarseShape(st.default_grid(K)))
    st.autosave(state)
    dlg.request_quit(state, dialogs)
    assert state.should_exit and state.autosave_path.exists()


def test_a_clean_sculpt_is_replaced_at_once_and_quitting_drops_the_autosave(state):
    dialogs = dlg.Dialogs()
    dlg.request(state, dialogs, dlg.Pending("new"))
    assert dialogs.unsaved is None and not state.editor.grid.any()
    assert state.autosave_path.exists()
    dlg.request_quit(state, dialogs)
    assert state.should_exit and not state.autosave_path.exists()


def test_save_then_carries_out_what_waited(state, tmp_path):
    sculpt = _sculpt(state)
    dialogs = dlg.Dialogs()
    dlg.save(state, dialogs, then=dlg.Pending("new"))  # no document yet: the chooser opens
    assert dialogs.file is not None and dialogs.file.purpose == "save"
    assert np.array_equal(state.editor.grid, sculpt)
    dlg.do_file(state, dialogs, "save", tmp_path / "mine.npz")
    assert np.array_equal(load_coarse(tmp_path / "mine.npz").occupancy, sculpt)
    assert not state.editor.grid.any() and dialogs.after_save is None

    assert st.open_shape(state, tmp_path / "mine.npz")  # with a document: saved there
    state.editor.click(Hit((4, 0, 4), (0, 1, 0)), "add")
    dlg.save(state, dialogs, then=dlg.Pending("quit"))
    assert state.should_exit and dialogs.file is None
    assert load_coarse(tmp_path / "mine.npz").occupancy.sum() == sculpt.sum() + 1


def test_a_save_that_loses_labels_keeps_the_sculpt_unsaved(state, tmp_path):
    _sculpt(state)
    st.pick_style(state, 0)
    st.pick_style(state, 2)  # styles the whole shape: labels a .binvox cannot keep
    dialogs = dlg.Dialogs()
    dlg.save(state, dialogs, then=dlg.Pending("quit"))
    dlg.do_file(state, dialogs, "save", tmp_path / "plain.binvox")
    assert (tmp_path / "plain.binvox").exists()
    assert "style labels" in state.messages[-1] and "plain.binvox" in state.messages[-1]
    assert state.editor.dirty and not state.should_exit and state.autosave_path.exists()
    # the quit still waits, on a second choice of file, and the .binvox is not the document
    assert dialogs.file is not None and dialogs.after_save == dlg.Pending("quit")
    assert state.document is None
    dlg.do_file(state, dialogs, "save", tmp_path / "painted.npz")
    assert state.should_exit and not state.autosave_path.exists()


def test_an_empty_sculpt_saves_and_opens_but_is_not_offered_as_an_autosave(state, tmp_path):
    st.new_shape(state)
    assert st.save_shape(state, tmp_path / "empty.vox")
    _sculpt(state)
    assert st.open_shape(state, tmp_path / "empty.vox") and not state.editor.grid.any()
    st.autosave(state)
    state.editor.click(Hit((4, 0, 4), (0, 1, 0)), "add")
    assert st.read_autosave(state) is None  # an empty autosave holds nothing to restore


def test_the_file_chooser_turns_unusable_paths_into_its_error_line(tmp_path):
    fd = dlg.FileDialog("open", tmp_path)
    for name, error in (("~no-such-user-here/x.npz", "not a usable path"),
                        ("x" * 300 + ".npz", "not a usable path"),
                        ("missing.npz", "no such file"), ("notes.txt", "not a shape file")):
        fd.name, fd.error = name, None
        assert fd.chosen() is None and error in fd.error
    fd.go_to("~no-such-user-here")
    assert fd.folder == tmp_path and "no-such-user-here" in fd.error
    fd.go_to(str(tmp_path / ("y" * 300)))
    assert fd.folder == tmp_path and fd.error
    (tmp_path / "sub").mkdir()
    fd.go_to(str(tmp_path / "sub"))
    assert fd.folder == tmp_path / "sub" and fd.error is None
    save = dlg.FileDialog("save", tmp_path)
    save.name = "tower"
    assert save.chosen() == tmp_path / "tower.npz"
