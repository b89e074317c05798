"""The glfw window and its frame loop: input -> state -> worker results -> draw -> swap.

GL objects are made after the context exists and freed before it goes (viewport, style
thumbnails, imgui's renderer). glfw callbacks only queue events; the frame applies them.
"""

from __future__ import annotations

# imgui_bundle first, so that glfw binds the GLFW library imgui-bundle ships
import imgui_bundle  # isort: skip
from imgui_bundle import imgui  # isort: skip
import ctypes
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import glfw
import moderngl

from app import controls
from app import dialogs as dlg
from app import panel as pnl
from app import state as st
from app.camera import OrbitCamera
from app.controls import Pointer
from app.decimate import preview_mesh
from app.editor import Editor
from app.layout import layout
from app.meshes import style_tints
from app.state import AppState
from app.viewport import Viewport, brush_color
from shaddr_core.categories import Category
from shaddr_core.worker import InferenceWorker

log = logging.getLogger(__name__)

IDLE_WAIT_S = 0.1
BUSY_WAIT_S = 0.02
FRAME_SMOOTHING = 0.9
FPS_LOG_S = 2.0
FONT_PX = 15.0
SETTLE_FRAMES = 3
"""Frames drawn after input, for imgui's hover and click states to settle."""
HEARTBEAT_S = 0.5
"""While the worker is busy and nothing else happens, redraw this often (live figures)."""


@dataclass
class Options:
    """What the command line asked for."""

    category: Category
    checkpoint: Path | None
    open_file: Path | None
    width: int
    height: int


def _create_window(width: int, height: int, title: str):
    if not glfw.init():
        raise RuntimeError("cannot initialise GLFW (is there a display?)")
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    window = glfw.create_window(width, height, title, None, None)
    if not window:
        glfw.terminate()
        raise RuntimeError("cannot open an OpenGL 3.3 window")
    glfw.make_context_current(window)
    glfw.swap_interval(1)
    return window


def _install_callbacks(window, events: list[tuple]) -> None:
    """glfw callbacks that only queue; imgui's backend chains them (installed before it)."""
    glfw.set_mouse_button_callback(
        window, lambda _w, b, a, m: events.append(("button", b, a, m)))
    glfw.set_cursor_pos_callback(window, lambda _w, x, y: events.append(("move", x, y)))
    glfw.set_scroll_callback(window, lambda _w, _dx, dy: events.append(("scroll", dy)))

    def on_key(_w, key, _scancode, action, mods):
        if action == glfw.PRESS or (action == glfw.REPEAT and key in (glfw.KEY_Z, glfw.KEY_Y)):
            events.append(("key", key, mods))

    glfw.set_key_callback(window, on_key)
    glfw.set_window_refresh_callback(window, lambda _w: events.append(("refresh",)))


def _initial_state(opts: Options, worker: InferenceWorker,
                   style_names: list[str]) -> tuple[AppState, dlg.Dialogs]:
    """The sculpt to start on (--open, else the first template), the autosave on offer."""
    cat = opts.category
    k = cat.coarse
    editor = Editor(st.default_grid(k), mirror=(False, False, cat.symmetric))
    state = AppState(category=cat, editor=editor, camera=OrbitCamera.framing(k), worker=worker,
                     style_names=style_names, model=opts.checkpoint)
    dialogs = dlg.Dialogs()
    templates = st.templates(cat.name)
    start = opts.open_file or (templates[0] if templates else None)
    if start is not None:
        shape = st.read_shape(state, start)
        if shape is not None:
            editor.grid[...] = shape.occupancy
            editor.labels[...] = shape.labels
            editor.style = st.dominant_style(shape)
            editor.mark_saved()
            state.document = opts.open_file
    dialogs.restore = st.read_autosave(state)
    if dialogs.restore is not None:
        log.info("offering the autosave back: %d voxels",
                 int(dialogs.restore.occupancy.sum()))
    st.submit(state, None)
    return state, dialogs


def run(opts: Options, worker: InferenceWorker, style_names: list[str],
        previews: list[Path | None]) -> int:
    """Open the window and run until the user quits; returns the exit code.

    worker : an InferenceWorker, already started; closed by the caller
    """
    window = _create_window(opts.width, opts.height,
                            f"ShaDDR Studio - {opts.category.name}")
    ctx = moderngl.create_context()
    log.info("OpenGL: %s", ctx.info["GL_RENDERER"])
    events: list[tuple] = []
    _install_callbacks(window, events)
    imgui.create_context()
    imgui.get_io().set_ini_filename(None)
    imgui.style_colors_dark()
    _load_font()
    window_address = ctypes.cast(window, ctypes.c_void_p).value
    imgui.backends.glfw_init_for_opengl(window_address, True)
    imgui.backends.opengl3_init("#version 330")
    viewport = Viewport(ctx, opts.category.coarse, opts.category.upsample)
    thumbs = pnl.Thumbnails(ctx, previews)
    try:
        state, dialogs = _initial_state(opts, worker, style_names)
        _loop(window, ctx, events, state, dialogs, viewport, thumbs)
    finally:
        thumbs.release()
        viewport.release()
        imgui.backends.opengl3_shutdown()
        imgui.backends.glfw_shutdown()
        imgui.destroy_context()
        ctx.release()
        glfw.destroy_window(window)
        glfw.terminate()
    return 0


def _loop(window, ctx: moderngl.Context, events: list[tuple], state: AppState,
          dialogs: dlg.Dialogs, viewport: Viewport, thumbs: pnl.Thumbnails) -> None:
    """Frames until the user quits. A frame is drawn only when something can have changed:
    input arrived, a result came, or a heartbeat for the live figures; an idle app sleeps."""
    ptr = Pointer()
    templates = st.templates(state.category.name)
    meter = FrameMeter()
    settle, last_draw = SETTLE_FRAMES, 0.0
    while not state.should_exit:
        # imgui takes queued input a little per frame: draw until its queue is empty
        backlog = len(imgui.get_current_context().input_events_queue) > 0
        quick = state.figures.busy or backlog
        glfw.wait_events_timeout(BUSY_WAIT_S if quick else IDLE_WAIT_S)
        start = time.perf_counter()
        if backlog:
            settle = max(settle, 1)
        if glfw.window_should_close(window):
            glfw.set_window_should_close(window, False)
            dlg.request_quit(state, dialogs)
            settle = SETTLE_FRAMES
        width, height = glfw.get_window_size(window)
        fb_width, fb_height = glfw.get_framebuffer_size(window)
        if width == 0 or height == 0:  # minimised
            events.clear()
            continue
        if events:
            settle = SETTLE_FRAMES
        lay = layout(width, height, state.editing)
        io = imgui.get_io()
        modal = dlg.any_open(dialogs, state)
        # keys: imgui's want_capture_keyboard lags a frame behind a modal that just closed;
        # a text field being typed in and our own modals are what must keep them
        asks = controls.handle(state, ptr, lay, events, not (io.want_capture_mouse or modal),
                               not (io.want_text_input or modal))
        events.clear()
        for ask in asks:
            _ask(state, dialogs, ask)
        if st.poll(state):
            settle = max(settle, 1)
        heartbeat = state.figures.busy and start - last_draw >= HEARTBEAT_S
        if settle == 0 and not heartbeat and not state.grid_changed:
            continue
        settle = max(settle - 1, 0)
        last_draw = start
        _upload(state, viewport, ptr)

        imgui.backends.opengl3_new_frame()
        imgui.backends.glfw_new_frame()
        imgui.new_frame()
        pnl.gui(state, dialogs, ptr, thumbs, templates, lay.panel)
        pnl.captions(state, lay)
        dlg.gui(state, dialogs)
        imgui.render()

        ctx.screen.use()
        ctx.viewport = (0, 0, fb_width, fb_height)
        ctx.clear(*_panel_background(), 1.0)
        scale = fb_width / width
        if lay.coarse is not None:
            brush = brush_color(controls.brush_mode(state, ptr), state.editor.style)
            viewport.draw_coarse(lay.coarse, height, state.camera, brush, scale)
        viewport.draw_detail(lay.detail, height, state.camera, ptr.camera_moved, scale)
        imgui.backends.opengl3_render_draw_data(imgui.get_draw_data())
        glfw.swap_buffers(window)
        meter.frame(state.figures, start)


class FrameMeter:
    """Per-frame work time (smoothed into ``Figures.frame_ms``) and a periodic fps log line."""

    def __init__(self) -> None:
        self.since = time.perf_counter()
        self.frames = 0
        self.work_s = 0.0

    def frame(self, figures, start: float) -> None:
        now = time.perf_counter()
        work_ms = (now - start) * 1000.0
        figures.frame_ms = work_ms if figures.frame_ms == 0 else (
            FRAME_SMOOTHING * figures.frame_ms + (1 - FRAME_SMOOTHING) * work_ms)
        self.frames += 1
        self.work_s += now - start
        figures.frames_busy += figures.busy
        if now - self.since >= FPS_LOG_S:
            log.debug("frames: %.1f fps over %.1f s, %.1f ms work per frame, busy=%s",
                      self.frames / (now - self.since), now - self.since,
                      self.work_s * 1000.0 / self.frames, figures.busy)
            self.since, self.frames, self.work_s = now, 0, 0.0


def _load_font() -> None:
    """imgui-bundle's DroidSans when the wheel ships it, else imgui's built-in font."""
    font = Path(imgui_bundle.__file__).parent / "assets" / "fonts" / "DroidSans.ttf"
    if font.is_file():
        imgui.get_io().fonts.add_font_from_file_ttf(str(font), FONT_PX)


def _panel_background() -> tuple[float, float, float]:
    c = imgui.get_style().color_(imgui.Col_.window_bg)
    return c.x, c.y, c.z


def _upload(state: AppState, viewport: Viewport, ptr: Pointer) -> None:
    """Push changed content to GL buffers: only what changed since the last frame."""
    if state.grid_changed:
        viewport.set_grid(state.editor.grid, style_tints(state.editor.labels))
        state.grid_changed = False
    if state.mesh_changed:
        mesh = state.mesh
        viewport.set_mesh(mesh, None if mesh is None else preview_mesh(mesh))
        state.mesh_changed = False
    mode = controls.brush_mode(state, ptr)
    viewport.set_brush(state.editor.footprint(ptr.hover, mode) if state.editing else [])


def _ask(state: AppState, dialogs: dlg.Dialogs, ask: str) -> None:
    if ask == "new":
        dlg.request(state, dialogs, dlg.Pending("new"))
    elif ask == "save":
        dlg.save(state, dialogs)
    elif ask == "quit":
        dlg.request_quit(state, dialogs)
    else:  # open / export
        dialogs.start_file(ask, state)
