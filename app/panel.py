"""The side panel (imgui): files, templates, mode, brush, styles with previews, live figures, keys.

``gui(state, ...)`` is called once per frame and acts on button presses inline. The style
preview textures are GL objects owned by :class:`Thumbnails` and freed by its ``release``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import moderngl
import numpy as np
from imgui_bundle import imgui
from PIL import Image

from app import dialogs as dlg
from app import state as st
from app.controls import KEY_MAP, Pointer, set_editing
from app.dialogs import Dialogs
from app.editor import BRUSH_SIZES
from app.layout import Layout, Rect
from app.meshes import STYLE_TINTS
from app.state import AppState, style_caption

log = logging.getLogger(__name__)

THUMB = 64
_ERROR = imgui.ImVec4(1.0, 0.45, 0.4, 1.0)
_DIM = imgui.ImVec4(0.65, 0.67, 0.7, 1.0)
_SELECTED = imgui.ImVec4(0.95, 0.75, 0.25, 1.0)


class Thumbnails:
    """GL textures of the style previews, one per style (None where a style has no picture)."""

    def __init__(self, ctx: moderngl.Context, previews: list[Path | None]) -> None:
        self.textures: list[moderngl.Texture | None] = []
        for path in previews:
            self.textures.append(_texture(ctx, path) if path is not None else None)

    def release(self) -> None:
        for tex in self.textures:
            if tex is not None:
                tex.release()
        self.textures = []


def _texture(ctx: moderngl.Context, path: Path) -> moderngl.Texture | None:
    try:
        with Image.open(path) as im:
            rgba = np.asarray(im.convert("RGBA").resize((THUMB * 2, THUMB * 2)))
    except OSError as exc:
        log.warning("style preview %s unreadable: %s", path, exc)
        return None
    tex = ctx.texture((rgba.shape[1], rgba.shape[0]), 4, np.ascontiguousarray(rgba).tobytes())
    tex.filter = moderngl.LINEAR, moderngl.LINEAR
    return tex


def _files(state: AppState, dialogs: Dialogs, templates: list[Path]) -> None:
    if imgui.button("New"):
        dlg.request(state, dialogs, dlg.Pending("new"))
    imgui.same_line()
    if imgui.button("Open..."):
        dialogs.start_file("open", state)
    imgui.same_line()
    if imgui.button("Save"):
        dlg.save(state, dialogs)
    imgui.same_line()
    if imgui.button("Save as..."):
        dlg.save(state, dialogs, save_as=True)
    imgui.same_line()
    if imgui.button("Export..."):
        dialogs.start_file("export", state)
    name = state.document.name if state.document else "(not saved to a file)"
    imgui.text_colored(_DIM, f"{name}{' *' if state.editor.dirty else ''}")
    if templates:
        imgui.text("Templates")
        for i, path in enumerate(templates):
            if i % 3:
                imgui.same_line()
            clicked = imgui.button(f"{path.stem}##tpl{i}", imgui.ImVec2(96, 0))
            if imgui.is_item_hovered():
                imgui.set_tooltip(f"open the template {path.name}")
            if clicked:
                dlg.request(state, dialogs, dlg.Pending("open", path, as_document=False))


def _editing(state: AppState, ptr: Pointer) -> None:
    if imgui.radio_button("Editing", state.editing):
        set_editing(state, ptr, True)
    imgui.same_line()
    if imgui.radio_button("Viewing", not state.editing):
        set_editing(state, ptr, False)
    imgui.same_line()
    imgui.text_colored(_DIM, "(Space)")
    if imgui.radio_button("Sculpt", not state.painting):
        st.set_painting(state, False)
    imgui.same_line()
    if imgui.radio_button("Paint styles", state.painting):
        st.set_painting(state, True)
    imgui.same_line()
    imgui.text_colored(_DIM, "(P)")
    imgui.text("Brush")
    for size in BRUSH_SIZES:
        imgui.same_line()
        if imgui.radio_button(f"{size}##brush", state.editor.brush == size):
            state.editor.brush = size
    imgui.text("Mirror")
    mirror = list(state.editor.mirror)
    for axis, name in enumerate("XYZ"):
        imgui.same_line()
        _, mirror[axis] = imgui.checkbox(f"{name}##mirror", mirror[axis])
    state.editor.mirror = tuple(mirror)
    imgui.begin_disabled(not state.editor.undo_stack)
    if imgui.button("Undo"):
        st.undo(state)
    imgui.end_disabled()
    imgui.same_line()
    imgui.begin_disabled(not state.editor.redo_stack)
    if imgui.button("Redo"):
        st.redo(state)
    imgui.end_disabled()
    imgui.same_line()
    if imgui.button("Reset view"):
        state.camera.reset()
    imgui.text_colored(_DIM, f"{int(state.editor.grid.sum())} voxels")


def _tint(i: int) -> imgui.ImVec4:
    r, g, b = (float(c) for c in STYLE_TINTS[i % len(STYLE_TINTS)])
    return imgui.ImVec4(r, g, b, 1.0)


def _styles(state: AppState, thumbs: Thumbnails) -> None:
    imgui.text_colored(_DIM, "paint: the brush's style" if state.painting
                       else "click: the whole shape's style")
    style = imgui.get_style()
    cell = THUMB + 2 * style.frame_padding.x + style.item_spacing.x
    per_row = max(1, int((imgui.get_content_region_avail().x + style.item_spacing.x) // cell))
    for i, name in enumerate(state.style_names):
        if i % per_row:
            imgui.same_line()
        selected = i == state.editor.style
        imgui.push_style_color(imgui.Col_.button, _SELECTED if selected else _tint(i))
        tex = thumbs.textures[i] if i < len(thumbs.textures) else None
        if tex is not None:
            clicked = imgui.image_button(f"style{i}", imgui.ImTextureRef(tex.glo),
                                         imgui.ImVec2(THUMB, THUMB))
        else:
            size = imgui.ImVec2(THUMB + 2 * style.frame_padding.x,
                                THUMB + 2 * style.frame_padding.y)
            clicked = imgui.button(f"{i + 1}##style{i}", size)
        imgui.pop_style_color()
        if imgui.is_item_hovered():
            imgui.set_tooltip(f"{i + 1}: {name}")
        if clicked:
            st.pick_style(state, i)
    names = state.style_names
    present = np.unique(state.editor.labels[state.editor.grid])
    imgui.text("In the shape:")
    for i in present:
        imgui.same_line()
        imgui.color_button(f"##tint{i}", _tint(int(i)), imgui.ColorEditFlags_.no_tooltip,
                           imgui.ImVec2(12, 12))
        imgui.same_line()
        imgui.text(names[int(i)] if i < len(names) else str(int(i)))
    textures = ["per voxel (as geometry)", *names]
    current = 0 if state.texture_style is None else state.texture_style + 1
    imgui.set_next_item_width(200)
    changed, t = imgui.combo("texture", current, textures)
    if changed:
        st.set_texture_style(state, None if t == 0 else t - 1)
    label = state.editor.style
    partner, weight = state.blends.get(label, (state.blend_partner, 0.0))
    imgui.set_next_item_width(200)
    changed_p, partner = imgui.combo(f"blend {names[label]} with", partner, names)
    imgui.set_next_item_width(200)
    changed_w, weight = imgui.slider_float("blend", weight, 0.0, 1.0, "%.2f")
    if changed_p or changed_w:
        st.set_blend(state, partner, weight)
    imgui.text_colored(_DIM, "texture and blends are not saved with the shape")


def _figures(state: AppState) -> None:
    f = state.figures
    if state.model is not None:
        imgui.text_colored(_DIM, f"model: {state.model.name}")
        if imgui.is_item_hovered():
            imgui.set_tooltip(str(state.model))
    imgui.text("busy" if f.busy else "idle")
    imgui.same_line()
    latency = "-" if f.latency_ms is None else f"{f.latency_ms:.0f} ms"
    imgui.text(f"  last latency {latency}")
    if f.half_latency_ms is not None:
        imgui.text_colored(_DIM, f"a new shape shows at K/2 first: {f.half_latency_ms:.0f} ms")
        if imgui.is_item_hovered():
            imgui.set_tooltip("the geometry generator's intermediate output, at half the "
                              "resolution, while the full one is computed")
    imgui.text(f"triangles {f.triangles:,}   results {f.results}")
    imgui.text(f"frame {f.frame_ms:.1f} ms")
    if f.timings:
        parts = ", ".join(f"{k.removesuffix('_ms')} {v:.0f}" for k, v in f.timings.items()
                          if k.endswith("_ms"))
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(_DIM, f"ms: {parts}")
        imgui.pop_text_wrap_pos()
    if f.error:
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(_ERROR, f"inference failed: {f.error}")
        imgui.text_colored(_DIM, "the sculpt is kept; the next edit tries again")
        imgui.pop_text_wrap_pos()


def _keys() -> None:
    if imgui.begin_table("keys", 2, imgui.TableFlags_.row_bg):
        for keys, what in KEY_MAP:
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text_colored(_DIM, keys)
            imgui.table_next_column()
            imgui.text(what)
        imgui.end_table()


def gui(state: AppState, dialogs: Dialogs, ptr: Pointer, thumbs: Thumbnails,
        templates: list[Path], rect: Rect) -> None:
    """Draw the panel in ``rect`` (window pixels) and act on what was clicked."""
    x, y, w, h = rect
    imgui.set_next_window_pos(imgui.ImVec2(x, y))
    imgui.set_next_window_size(imgui.ImVec2(w, h))
    flags = (imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize
             | imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.no_title_bar)
    imgui.begin("ShaDDR Studio", None, flags)
    imgui.text(f"ShaDDR Studio - {state.category.name}")
    imgui.separator_text("Shape")
    _files(state, dialogs, templates)
    imgui.separator_text("Editing")
    _editing(state, ptr)
    imgui.separator_text("Style")
    _styles(state, thumbs)
    imgui.separator_text("Detailizer")
    _figures(state)
    if imgui.collapsing_header("Keys"):
        _keys()
    imgui.end()


def captions(state: AppState, lay: Layout) -> None:
    """A line of text at the top of each 3D pane: what it shows, and why it may be empty."""
    draw = imgui.get_background_draw_list()
    col = imgui.color_convert_float4_to_u32(_DIM)
    if lay.coarse is not None:
        x, y, _, _ = lay.coarse
        draw.add_text(imgui.ImVec2(x + 10, y + 8), col,
                      f"Coarse {state.category.coarse}^3 - brush {state.editor.brush}"
                      + (f" - painting {state.style_names[state.editor.style]}"
                         if state.painting else ""))
    x, y, _, _ = lay.detail
    side = state.category.fine // (2 if state.figures.half_shown else 1)
    text = f"Detailed {side}^3 - {style_caption(state)}"
    if state.figures.error:
        text += " - inference failed (see the panel)"
    elif state.mesh is None:
        text += " - waiting for the first result"
    elif not len(state.mesh.faces):
        text += " - the model gave no surface for this shape"
    if state.figures.half_shown and state.figures.busy:
        text += f" - refining to {state.category.fine}^3..."
    elif state.figures.busy:
        text += " - updating..."
    draw.add_text(imgui.ImVec2(x + 10, y + 8), col, text)
