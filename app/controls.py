"""Mouse and keyboard: what a press, a drag, the wheel or a key does to the app state.

The window queues raw glfw events; :func:`handle` applies them once per frame, after checking
that imgui does not want them. A left press on the grid or the ground starts an add stroke, a
right press on a voxel a remove stroke; in paint mode (P) a left press on a voxel starts a
paint stroke (the brush's style onto existing voxels) and a right press on one takes its
style for the brush. Anywhere else the drag moves the camera (left orbits, right pans,
middle zooms).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import glfw
import numpy as np

from app import state as st
from app.editor import union_box
from app.layout import Layout, Rect, contains
from app.picking import Hit, pick
from app.state import AppState

log = logging.getLogger(__name__)

STROKE_SAMPLE_PX = 3.0
"""Spacing of the picks along a fast mouse motion, so a stroke has no gaps."""
WHEEL_ZOOM = 0.88
DRAG_ZOOM_PER_PX = 0.006

BRUSH_KEYS = {glfw.KEY_Q: 1, glfw.KEY_W: 3, glfw.KEY_E: 5, glfw.KEY_R: 7}
STYLE_KEYS = {**{glfw.KEY_1 + i: i for i in range(9)}, **{glfw.KEY_KP_1 + i: i for i in range(9)}}

KEY_MAP = (
    ("Left-click / drag on the grid", "add voxels (a stroke)"),
    ("Right-click / drag on a voxel", "remove voxels"),
    ("P", "paint mode: left paints the style, right picks it"),
    ("Left-drag on empty space", "orbit"),
    ("Right-drag on empty space", "pan"),
    ("Middle-drag, wheel", "zoom"),
    ("Home or F", "reset the view"),
    ("Q / W / E / R", "brush 1 / 3 / 5 / 7"),
    ("1-8, numpad 1-8", "style (in paint mode: the brush's)"),
    ("Space", "editing / viewing"),
    ("Ctrl+Z", "undo"),
    ("Ctrl+Shift+Z, Ctrl+Y", "redo"),
    ("Ctrl+N / O / S", "new / open / save"),
    ("Ctrl+E", "export the detailed mesh"),
    ("Ctrl+Q", "quit"),
)


@dataclass
class Drag:
    """The gesture in progress between a press and its release."""

    button: int
    action: str
    """'stroke', 'orbit', 'pan' or 'zoom'."""
    pane: Rect
    x: float
    y: float


@dataclass
class Pointer:
    """Where the mouse is and what it is doing."""

    x: float = -1.0
    y: float = -1.0
    drag: Drag | None = None
    hover: Hit | None = None
    camera_moved: bool = False
    """The camera moved this frame (the detailed pane may draw its lighter mesh)."""


def _pane_at(lay: Layout, x: float, y: float) -> Rect | None:
    for rect in (lay.coarse, lay.detail):
        if contains(rect, x, y):
            return rect
    return None


def pick_at(state: AppState, lay: Layout, x: float, y: float) -> Hit | None:
    """What the cursor at window pixel ``(x, y)`` points at in the coarse pane, if anywhere."""
    if not state.editing or not contains(lay.coarse, x, y):
        return None
    px, py, w, h = lay.coarse
    origin, direction = state.camera.ray(x - px, y - py, w, h)
    return pick(state.editor.pick_grid, origin, direction)


def _press(state: AppState, ptr: Pointer, lay: Layout, button: int) -> None:
    pane = _pane_at(lay, ptr.x, ptr.y)
    if pane is None:
        return
    hit = pick_at(state, lay, ptr.x, ptr.y)
    action = {glfw.MOUSE_BUTTON_LEFT: "orbit", glfw.MOUSE_BUTTON_RIGHT: "pan",
              glfw.MOUSE_BUTTON_MIDDLE: "zoom"}.get(button)
    if action is None:
        return
    mode = {glfw.MOUSE_BUTTON_LEFT: "add", glfw.MOUSE_BUTTON_RIGHT: "remove"}.get(button)
    if state.painting and mode is not None:
        if hit is not None and not hit.ground and mode == "remove":  # the eyedropper
            st.pick_style(state, int(state.editor.labels[hit.voxel]))
            ptr.drag = Drag(button, "pick", pane, ptr.x, ptr.y)
            return
        mode = "paint"
    if hit is not None and mode is not None and (mode == "add" or not hit.ground):
        state.editor.begin_stroke(mode)
        _paint(state, state.editor.dab(hit))
        action = "stroke"
    ptr.drag = Drag(button, action, pane, ptr.x, ptr.y)


def _paint(state: AppState, changed) -> None:
    if changed is not None:
        state.grid_changed = True
        st.submit(state, changed)


def _release(state: AppState, ptr: Pointer, button: int) -> None:
    if ptr.drag is None or ptr.drag.button != button:
        return
    if ptr.drag.action == "stroke":
        st.stroke_done(state, state.editor.end_stroke())
    ptr.drag = None


def _move(state: AppState, ptr: Pointer, lay: Layout, x: float, y: float) -> None:
    drag = ptr.drag
    if drag is None:
        return
    dx, dy = x - drag.x, y - drag.y
    if drag.action == "stroke" and state.editor.stroke_mode is None:
        ptr.drag = None  # a key (undo, a style, New) ended the stroke under the drag
        return
    if drag.action == "stroke":
        steps = max(1, int(math.hypot(dx, dy) / STROKE_SAMPLE_PX))
        changed = None
        for t in np.linspace(1.0 / steps, 1.0, steps):
            hit = pick_at(state, lay, drag.x + dx * t, drag.y + dy * t)
            changed = union_box(changed, state.editor.dab(hit))
        _paint(state, changed)
    elif drag.action == "orbit":
        state.camera.orbit(dx, dy)
    elif drag.action == "pan":
        state.camera.pan(dx, dy, drag.pane[3])
    elif drag.action == "zoom":
        state.camera.zoom(math.exp(dy * DRAG_ZOOM_PER_PX))
    ptr.camera_moved |= drag.action != "stroke"
    drag.x, drag.y = x, y


def key(state: AppState, ptr: Pointer, keycode: int, mods: int) -> str | None:
    """Apply a key press; returns the name of a dialog to open ('open', 'save', ...), if any."""
    ctrl, shift = bool(mods & glfw.MOD_CONTROL), bool(mods & glfw.MOD_SHIFT)
    if ctrl:
        if keycode == glfw.KEY_Z:
            (st.redo if shift else st.undo)(state)
        elif keycode == glfw.KEY_Y:
            st.redo(state)
        else:
            return {glfw.KEY_N: "new", glfw.KEY_O: "open", glfw.KEY_S: "save",
                    glfw.KEY_E: "export", glfw.KEY_Q: "quit"}.get(keycode)
        return None
    if keycode == glfw.KEY_SPACE:
        set_editing(state, ptr, not state.editing)
    elif keycode in BRUSH_KEYS:
        state.editor.brush = BRUSH_KEYS[keycode]
        log.info("brush %d", state.editor.brush)
    elif keycode in STYLE_KEYS and STYLE_KEYS[keycode] < len(state.style_names):
        st.pick_style(state, STYLE_KEYS[keycode])
    elif keycode == glfw.KEY_P:
        st.set_painting(state, not state.painting)
    elif keycode in (glfw.KEY_HOME, glfw.KEY_F):
        state.camera.reset()
    return None


def set_editing(state: AppState, ptr: Pointer, editing: bool) -> None:
    """Switch between editing (grid + result side by side) and viewing (the result alone)."""
    if editing == state.editing:
        return
    if ptr.drag is not None and ptr.drag.action == "stroke":
        st.stroke_done(state, state.editor.end_stroke())
    ptr.drag = None
    state.editing = editing
    log.info("mode: %s", "editing" if editing else "viewing")


def handle(state: AppState, ptr: Pointer, lay: Layout, events: list[tuple],
           mouse_free: bool, keys_free: bool) -> list[str]:
    """Apply the queued input events of one frame; returns the dialogs keys asked for.

    events : ('button', button, action, mods) / ('move', x, y) / ('scroll', dy) /
    ('key', key, mods) tuples in arrival order. ``mouse_free`` / ``keys_free`` are False when
    imgui wants the mouse / keyboard (a press over the panel starts nothing here).
    """
    asks = []
    ptr.camera_moved = False
    for ev in events:
        kind = ev[0]
        if kind == "move":
            ptr.x, ptr.y = ev[1], ev[2]
            _move(state, ptr, lay, ev[1], ev[2])
        elif kind == "button":
            _, button, action, _mods = ev
            if action == glfw.PRESS and mouse_free and ptr.drag is None:
                _press(state, ptr, lay, button)
            elif action == glfw.RELEASE:
                _release(state, ptr, button)
        elif kind == "scroll" and mouse_free and _pane_at(lay, ptr.x, ptr.y) is not None:
            state.camera.zoom(WHEEL_ZOOM ** ev[1])
            ptr.camera_moved = True
        elif kind == "key" and keys_free:
            ask = key(state, ptr, ev[1], ev[2])
            if ask:
                asks.append(ask)
    ptr.hover = None
    if ptr.drag is None or ptr.drag.action == "stroke":
        ptr.hover = pick_at(state, lay, ptr.x, ptr.y) if mouse_free or ptr.drag else None
    return asks


def brush_mode(state: AppState, ptr: Pointer) -> str:
    """Which highlight to show: paint in paint mode, remove while a right-button stroke is
    on, else add."""
    if state.painting:
        return "paint"
    if ptr.drag is not None and ptr.drag.button == glfw.MOUSE_BUTTON_RIGHT:
        return "remove"
    return "add"

