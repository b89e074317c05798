"""Input handling without a window: presses, drags, the wheel and keys on the app state."""

import glfw
import numpy as np
import pytest

from app import controls
from app import state as st
from app.camera import OrbitCamera
from app.controls import Pointer
from app.editor import Editor
from app.layout import layout
from app.state import AppState, default_grid
from shaddr_core.categories import get_category

K = 32
W, H = 1000, 600


class RecordingWorker:
    """Collects the requests the app sends (the real worker is tested in test_worker)."""

    def __init__(self):
        self.requests = []

    def submit(self, request):
        self.requests.append(request)

    def poll(self):
        return []


@pytest.fixture
def app(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADDR_HOME", str(tmp_path))
    state = AppState(category=get_category("building"), editor=Editor(default_grid(K)),
                     camera=OrbitCamera.framing(K), worker=RecordingWorker(),
                     style_names=[f"s{i}" for i in range(8)])
    return state, Pointer(), layout(W, H, editing=True)


def _pixel(lay, point):
    x, y, w, h = lay.coarse
    px, py = OrbitCamera.framing(K).project(np.asarray(point, float), w, h)
    return x + px, y + py


TOP_Y = K // 3  # default_grid's block height


def _events(*evs):
    return list(evs)


def _click(state, ptr, lay, xy, button=glfw.MOUSE_BUTTON_LEFT, mouse_free=True):
    controls.handle(state, ptr, lay, _events(("move", *xy), ("button", button, glfw.PRESS, 0),
                                             ("button", button, glfw.RELEASE, 0)),
                    mouse_free, True)


def test_left_click_on_the_top_adds_above_and_sends_the_box(app):
    state, ptr, lay = app
    before = state.editor.grid.copy()
    _click(state, ptr, lay, _pixel(lay, (16.5, TOP_Y, 16.5)))
    assert np.argwhere(state.editor.grid & ~before).tolist() == [[16, TOP_Y, 16]]
    req = state.worker.requests[-1]
    assert req.changed == ((16, TOP_Y, 16), (17, TOP_Y + 1, 17))
    assert req.coarse[16, TOP_Y, 16] and state.autosave_path.is_file()
    assert ptr.drag is None


def test_a_press_imgui_wants_does_nothing(app):
    state, ptr, lay = app
    before = state.editor.grid.copy()
    _click(state, ptr, lay, _pixel(lay, (16.5, TOP_Y, 16.5)), mouse_free=False)
    assert np.array_equal(state.editor.grid, before) and not state.worker.requests


def test_right_click_removes_and_right_drag_on_the_sky_pans(app):
    state, ptr, lay = app
    before = state.editor.grid.copy()
    _click(state, ptr, lay, _pixel(lay, (16.5, TOP_Y, 16.5)), glfw.MOUSE_BUTTON_RIGHT)
    assert np.argwhere(before & ~state.editor.grid).tolist() == [[16, TOP_Y - 1, 16]]
    target = state.camera.target.copy()
    x, y, w, _ = lay.coarse
    controls.handle(state, ptr, lay, _events(
        ("move", x + w / 2, y + 5), ("button", glfw.MOUSE_BUTTON_RIGHT, glfw.PRESS, 0),
        ("move", x + w / 2 + 40, y + 25), ("button", glfw.MOUSE_BUTTON_RIGHT, glfw.RELEASE, 0)),
        True, True)
    assert not np.allclose(state.camera.target, target)


def test_left_drag_paints_one_stroke_and_on_the_sky_orbits(app):
    state, ptr, lay = app
    before = state.editor.grid.copy()
    start, end = _pixel(lay, (9.5, TOP_Y, 12.5)), _pixel(lay, (22.5, TOP_Y, 12.5))
    controls.handle(state, ptr, lay, _events(
        ("move", *start), ("button", glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0), ("move", *end)),
        True, True)
    assert ptr.drag.action == "stroke"
    controls.handle(state, ptr, lay, _events(("button", glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE,
                                              0)), True, True)
    added = np.argwhere(state.editor.grid & ~before)
    assert set(added[:, 0]) == set(range(9, 23))  # no gaps along a fast motion
    assert set(added[:, 1]) == {TOP_Y}
    assert len(state.editor.undo_stack) == 1
    yaw = state.camera.yaw
    x, y, w, _ = lay.coarse
    controls.handle(state, ptr, lay, _events(
        ("move", x + 20, y + 5), ("button", glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0),
        ("move", x + 80, y + 5)), True, True)
    assert ptr.camera_moved and state.camera.yaw != yaw
    controls.handle(state, ptr, lay, _events(("button", glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE,
                                              0)), True, True)
    assert len(state.editor.undo_stack) == 1


def test_the_detail_pane_only_moves_the_camera(app):
    state, ptr, lay = app
    before = state.editor.grid.copy()
    x, y, w, h = lay.detail
    yaw = state.camera.yaw
    controls.handle(state, ptr, lay, _events(
        ("move", x + w / 2, y + h / 2), ("button", glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0),
        ("move", x + w / 2 + 30, y + h / 2), ("button", glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE, 0),
        ("scroll", 1.0)), True, True)
    assert np.array_equal(state.editor.grid, before)
    assert state.camera.yaw != yaw and state.camera.distance < K * 2.6


def test_keys(app):
    state, ptr, lay = app
    for key, size in ((glfw.KEY_W, 3), (glfw.KEY_E, 5), (glfw.KEY_R, 7), (glfw.KEY_Q, 1)):
        controls.handle(state, ptr, lay, [("key", key, 0)], True, True)
        assert state.editor.brush == size
    controls.handle(state, ptr, lay, [("key", glfw.KEY_KP_3, 0)], True, True)
    assert state.editor.style == 2 and (state.editor.labels == 2).all()
    assert state.worker.requests[-1].changed is None  # a style change redoes everything
    assert (state.worker.requests[-1].styles.texture == 2).all()
    controls.handle(state, ptr, lay, [("key", glfw.KEY_5, 0)], True, True)
    assert state.editor.style == 4
    controls.handle(state, ptr, lay, [("key", glfw.KEY_9, 0)], True, True)
    assert state.editor.style == 4  # there is no ninth style
    controls.handle(state, ptr, lay, [("key", glfw.KEY_P, 0)], True, True)
    assert state.painting
    controls.handle(state, ptr, lay, [("key", glfw.KEY_2, 0)], True, True)
    assert state.editor.style == 1 and (state.editor.labels == 4).all()  # only the brush
    controls.handle(state, ptr, lay, [("key", glfw.KEY_P, 0)], True, True)
    assert not state.painting
    controls.handle(state, ptr, lay, [("key", glfw.KEY_SPACE, 0)], True, True)
    assert not state.editing
    controls.handle(state, ptr, lay, [("key", glfw.KEY_SPACE, 0)], True, False)
    assert not state.editing  # a text field has the keyboard
    before = state.editor.grid.copy()
    state.editing = True
    _click(state, ptr, lay, _pixel(lay, (16.5, TOP_Y, 16.5)))
    edited = state.editor.grid.copy()
    controls.handle(state, ptr, lay, [("key", glfw.KEY_Z, glfw.MOD_CONTROL)], True, True)
    assert np.array_equal(state.editor.grid, before)
    controls.handle(state, ptr, lay, [("key", glfw.KEY_Z, glfw.MOD_CONTROL | glfw.MOD_SHIFT)],
                    True, True)
    assert np.array_equal(state.editor.grid, edited)
    controls.handle(state, ptr, lay, [("key", glfw.KEY_Z, glfw.MOD_CONTROL)], True, True)
    controls.handle(state, ptr, lay, [("key", glfw.KEY_Y, glfw.MOD_CONTROL)], True, True)
    assert np.array_equal(state.editor.grid, edited)
    state.camera.orbit(50, 50)
    controls.handle(state, ptr, lay, [("key", glfw.KEY_HOME, 0)], True, True)
    assert state.camera.yaw == OrbitCamera.framing(K).yaw
    asks = controls.handle(state, ptr, lay, [("key", glfw.KEY_O, glfw.MOD_CONTROL),
                                             ("key", glfw.KEY_Q, glfw.MOD_CONTROL)], True, True)
    assert asks == ["open", "quit"]


def test_hover_shows_the_footprint_only_in_the_coarse_pane_while_editing(app):
    state, ptr, lay = app
    controls.handle(state, ptr, lay, [("move", *_pixel(lay, (16.5, TOP_Y, 16.5)))], True, True)
    assert ptr.hover is not None and ptr.hover.voxel == (16, TOP_Y - 1, 16)
    state.editor.brush = 3
    assert state.editor.footprint(ptr.hover, controls.brush_mode(state, ptr)) == [
        ((15, TOP_Y, 15), (18, TOP_Y + 3, 18))]
    controls.handle(state, ptr, lay, [("move", *_pixel(lay, (16.5, TOP_Y, 16.5)))], False, True)
    assert ptr.hover is None  # over imgui
    state.editing = False
    controls.handle(state, ptr, lay, [("move", *_pixel(lay, (16.5, TOP_Y, 16.5)))], True, True)
    assert ptr.hover is None


def test_paint_mode_paints_existing_voxels_and_right_click_picks_a_style(app):
    state, ptr, lay = app
    before = state.editor.grid.copy()
    st.set_painting(state, True)
    state.editor.style = 3
    state.editor.brush = 3
    _click(state, ptr, lay, _pixel(lay, (16.5, TOP_Y, 16.5)))
    assert np.array_equal(state.editor.grid, before)  # nothing added or removed
    painted = state.editor.grid & (state.editor.labels == 3)
    assert painted.sum() == 9 * 3  # the 3x3 brush, three voxels deep
    assert painted[15:18, TOP_Y - 3:TOP_Y, 15:18].all()
    request = state.worker.requests[-1]
    assert request.changed == ((15, TOP_Y - 3, 15), (18, TOP_Y, 18))
    assert (request.styles.geometry[painted] == 3).all()
    assert controls.brush_mode(state, ptr) == "paint"
    state.editor.style = 0
    _click(state, ptr, lay, _pixel(lay, (16.5, TOP_Y, 16.5)), glfw.MOUSE_BUTTON_RIGHT)
    assert state.editor.style == 3 and np.array_equal(state.editor.grid, before)
    controls.handle(state, ptr, lay, [("key", glfw.KEY_Z, glfw.MOD_CONTROL)], True, True)
    assert not (state.editor.labels == 3).any()  # painting is undoable


def test_a_style_key_during_a_stroke_ends_it_and_the_drag_goes_on_safely(app):
    state, ptr, lay = app
    x, y = _pixel(lay, (16.5, TOP_Y, 16.5))
    controls.handle(state, ptr, lay, _events(
        ("move", x, y), ("button", glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0)), True, True)
    assert state.editor.stroke_mode == "add"
    controls.handle(state, ptr, lay, [("key", glfw.KEY_3, 0), ("move", x + 20, y),
                                      ("button", glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE, 0)],
                    True, True)
    assert state.editor.stroke_mode is None and ptr.drag is None
    assert (state.editor.labels == 2).all()
