"""The one state object of the app and what changes it: documents, inference, autosave.

Nothing here draws or reads input. The GUI layer calls these functions and reads the state;
the inference worker is reached only through ``submit`` / ``poll`` (docs/architecture.md),
so a frame never waits on the model.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app.camera import OrbitCamera
from app.editor import Box, Editor, bounding_box_of
from shaddr_core import paths
from shaddr_core.categories import Category
from shaddr_core.errors import ShaddrError
from shaddr_core.formats import COARSE_SUFFIXES, drops_labels, load_coarse, save_coarse
from shaddr_core.formats.mesh import export_mesh
from shaddr_core.shapes import CoarseShape, Mesh
from shaddr_core.style_field import StyleField
from shaddr_core.worker import InferenceWorker, Request, Result, WorkerError

log = logging.getLogger(__name__)


@dataclass
class Figures:
    """What the panel shows about inference and drawing."""

    busy: bool = False
    latency_ms: float | None = None
    """Submit-to-result time of the last final result."""
    half_latency_ms: float | None = None
    """Submit-to-result time of the last K/2 result (a full regeneration shows it first)."""
    half_shown: bool = False
    """The mesh shown is a K/2 result: its final one is still coming, or failed."""
    timings: dict[str, float] = field(default_factory=dict)
    """The worker's own split of the last result's time, in milliseconds."""
    triangles: int = 0
    error: str | None = None
    frame_ms: float = 0.0
    """Smoothed work per frame (input, upload, draw, swap), without the idle wait."""
    results: int = 0
    frames_busy: int = 0
    """Frames drawn while the worker was busy, since the last result."""


@dataclass
class AppState:
    """Everything the app knows; passed explicitly to every gui / input function."""

    category: Category
    editor: Editor
    camera: OrbitCamera
    worker: InferenceWorker
    style_names: list[str]
    editing: bool = True
    painting: bool = False
    """Paint mode: the brush sets the style of existing voxels instead of adding or removing."""
    texture_style: int | None = None
    """One texture style for the whole shape, or None: each voxel's label (as its geometry)."""
    blends: dict[int, tuple[int, float]] = field(default_factory=dict)
    """Style label -> (partner style, weight): the voxels of that label mix the two styles."""
    blend_partner: int = 0
    """The partner the panel's blend slider mixes the brush's style with."""
    mesh: Mesh | None = None
    mesh_changed: bool = True
    grid_changed: bool = True
    document: Path | None = None
    """The file the sculpt was opened from or saved to (None: a template or a new shape)."""
    model: Path | None = None
    """The checkpoint the worker loads (shown in the panel)."""
    figures: Figures = field(default_factory=Figures)
    messages: list[str] = field(default_factory=list)
    """One-line messages waiting to be shown to the user (bad files, failed saves)."""
    should_exit: bool = False
    next_request: int = 1
    sent_at: dict[int, float] = field(default_factory=dict)
    latest_sent: int = 0

    @property
    def autosave_path(self) -> Path:
        return autosave_path(self.category.name)


def autosave_path(category: str) -> Path:
    """Where the app keeps the sculpt of a category between sessions."""
    return paths.user_dir() / "autosave" / f"{category}.npz"


def templates(category: str) -> list[Path]:
    """The bundled coarse templates of a category, sorted by name."""
    folder = paths.templates_dir(category)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in COARSE_SUFFIXES)


def default_grid(k: int) -> np.ndarray:
    """A plain block standing on the ground: the start when no template is bundled.

    returns : (k, k, k) bool
    """
    grid = np.zeros((k, k, k), bool)
    a, b = k // 4, k - k // 4
    grid[a:b, : k // 3, a:b] = True
    return grid


def tell(state: AppState, message: str) -> None:
    """Queue a one-line message for the user (shown in a modal) and log it."""
    log.warning("%s", message)
    state.messages.append(message)


# --- inference ---------------------------------------------------------------------------
def submit(state: AppState, changed: Box | None) -> int:
    """Send the current grid to the worker; ``changed`` is the edited box (None: everything).

    Returns the request's id."""
    rid = state.next_request
    state.next_request += 1
    grid = state.editor.grid
    styles = StyleField.from_labels(grid, state.editor.labels, texture=state.texture_style,
                                    blend=state.blends)
    state.worker.submit(Request(coarse=grid, changed=changed, request_id=rid, styles=styles))
    state.sent_at[rid] = time.perf_counter()
    state.latest_sent = rid
    state.figures.busy = True
    return rid


def poll(state: AppState) -> int:
    """Take whatever the worker has finished; never blocks. Returns how many messages came."""
    messages = state.worker.poll()
    for msg in messages:
        early = isinstance(msg, Result) and not msg.final  # its final result follows
        sent = (state.sent_at.get if early else state.sent_at.pop)(msg.request_id, None)
        for rid in [r for r in state.sent_at if r < msg.request_id]:
            del state.sent_at[rid]  # superseded: the worker skipped them
        if isinstance(msg, Result):
            state.mesh = msg.mesh
            state.mesh_changed = True
            f = state.figures
            f.error = None
            f.half_shown = early
            f.timings = dict(msg.timings)
            f.triangles = len(msg.mesh.faces)
            f.results += 1
            if sent is not None:
                ms = (time.perf_counter() - sent) * 1000.0
                if early:
                    f.half_latency_ms = ms
                else:
                    f.latency_ms = ms
            log.info("result %d%s: %d triangles, %.0f ms, %d frames drawn meanwhile",
                     msg.request_id, " (K/2)" if early else "", len(msg.mesh.faces),
                     (f.half_latency_ms if early else f.latency_ms) or 0.0, f.frames_busy)
            f.frames_busy = 0
        elif isinstance(msg, WorkerError):
            state.figures.error = msg.message
            log.warning("inference failed for request %d: %s", msg.request_id, msg.message)
        if msg.request_id >= 0:  # -1: the models failed to load; the requests answer too
            state.figures.busy = msg.request_id < state.latest_sent or early
    return len(messages)


def _clamp_style(state: AppState, style: int) -> int:
    return min(max(int(style), 0), len(state.style_names) - 1)


def pick_style(state: AppState, style: int) -> None:
    """Choose the brush's style (numpad, a thumbnail). Outside paint mode the whole shape
    takes it too, geometry and texture (an undoable edit); in paint mode only the brush."""
    style = _clamp_style(state, style)
    if state.painting:
        state.editor.style = style
        log.info("paint style %d", style)
        return
    state.texture_style = None
    box = state.editor.restyle(style)
    state.grid_changed = True
    rid = submit(state, None)
    if box is not None:
        autosave(state)
    log.info("style %d for the whole shape (request %d)", style, rid)


def set_texture_style(state: AppState, texture: int | None) -> None:
    """One texture style for the whole shape (None: each voxel's own label)."""
    texture = None if texture is None else _clamp_style(state, texture)
    if texture == state.texture_style:
        return
    state.texture_style = texture
    submit(state, None)
    log.info("texture style: %s", "per voxel" if texture is None else texture)


def set_blend(state: AppState, partner: int, weight: float) -> None:
    """Mix the voxels of the brush's style with ``partner`` by ``weight`` (0 .. 1); the
    partner stays chosen for the slider even at weight 0."""
    label = state.editor.style
    partner, weight = _clamp_style(state, partner), float(min(max(weight, 0.0), 1.0))
    state.blend_partner = partner
    entry = (partner, weight) if weight > 0 and partner != label else None
    if state.blends.get(label) == entry:
        return
    if entry is None:
        state.blends.pop(label, None)
    else:
        state.blends[label] = entry
    region = bounding_box_of(state.editor.grid & (state.editor.labels == label))
    if region is not None:  # only those voxels' codes change: an incremental update
        submit(state, region)


def set_painting(state: AppState, painting: bool) -> None:
    """Switch the brush between sculpting (add / remove) and painting styles."""
    state.painting = painting
    log.info("brush: %s", "paint styles" if painting else "sculpt")


def style_caption(state: AppState) -> str:
    """The styles of the shape in a few words: "brick", "brick + glass / texture stone"..."""
    names = state.style_names
    labels = np.unique(state.editor.labels[state.editor.grid])
    if not len(labels):
        labels = np.array([state.editor.style])
    text = " + ".join(names[i] if i < len(names) else str(i) for i in labels.tolist())
    if state.texture_style is not None:
        text += f" / texture {names[state.texture_style]}"
    mixes = [f"{names[a]} {100 * w:.0f}% {names[b]}" for a, (b, w) in sorted(state.blends.items())
             if a in labels]
    if mixes:
        text += f" (blend {', '.join(mixes)})"
    return text


# --- edits -------------------------------------------------------------------------------
def edited(state: AppState, changed: Box | None) -> None:
    """After a whole edit (undo, redo): redraw, send it to the worker, autosave."""
    if changed is None:
        return
    state.grid_changed = True
    submit(state, changed)
    autosave(state)


def stroke_done(state: AppState, changed: Box | None) -> None:
    """A stroke ended: its dabs went to the worker already; keep it safe on disk."""
    if changed is not None:
        log.info("edit: %d voxels in %s", int(state.editor.grid.sum()), changed)
        autosave(state)


def undo(state: AppState) -> None:
    edited(state, state.editor.undo())


def redo(state: AppState) -> None:
    edited(state, state.editor.redo())


def autosave(state: AppState) -> None:
    """Write the sculpt to the user folder (atomically); a failure becomes a message."""
    try:
        state.autosave_path.parent.mkdir(parents=True, exist_ok=True)
        save_coarse(state.autosave_path, _shape(state), state.category.name)
    except (ShaddrError, OSError) as exc:
        tell(state, f"autosave failed: {exc}")


def _shape(state: AppState) -> CoarseShape:
    return CoarseShape(state.editor.grid.copy(), state.editor.labels.copy())


def read_autosave(state: AppState) -> CoarseShape | None:
    """The autosaved sculpt if there is one that is not empty and differs from the sculpt now
    open."""
    if not state.autosave_path.is_file():
        return None
    shape = read_shape(state, state.autosave_path)
    if shape is None or not shape.occupancy.any():
        return None
    grid, labels = shape.occupancy, shape.labels
    if np.array_equal(grid, state.editor.grid) and \
            np.array_equal(labels[grid], state.editor.labels[grid]):
        return None
    return shape


def restore_autosave(state: AppState, shape: CoarseShape) -> None:
    """Take the autosaved sculpt back (undoable; unsaved until saved to a file)."""
    state.editor.replace(shape.occupancy, shape.labels)
    state.grid_changed = True
    submit(state, None)
    log.info("restored the autosave: %d voxels", int(shape.occupancy.sum()))


def drop_autosave(state: AppState) -> None:
    """Forget the autosave: the sculpt is safe elsewhere, or the user discarded it."""
    state.autosave_path.unlink(missing_ok=True)


# --- documents ---------------------------------------------------------------------------
def read_shape(state: AppState, path: Path) -> CoarseShape | None:
    """A file's grid fitted to the category, with style labels (the brush's style where the
    file has none or names a style this model lacks, which a message then says), or None
    with a message saying why not."""
    try:
        shape = load_coarse(path, state.category.name, allow_empty=True)
    except ShaddrError as exc:
        tell(state, f"cannot open: {exc}")
        return None
    except Exception as exc:  # noqa: BLE001 - a corrupt file must never end the session
        tell(state, f"cannot open {path}: {type(exc).__name__}: {exc}")
        return None
    style = state.editor.style
    labels = shape.labels
    if labels is None:
        labels = np.full(shape.occupancy.shape, style, np.uint8)
    unknown = shape.occupancy & (labels >= len(state.style_names))
    if unknown.any():
        labels = np.where(unknown, np.uint8(style), labels)
        tell(state, f"{path}: {int(unknown.sum())} voxels have style labels the model does "
                    f"not have (above {len(state.style_names)}); they take style {style + 1}")
    return CoarseShape(shape.occupancy, labels)


def dominant_style(shape: CoarseShape) -> int:
    """The style label of most of a shape's voxels (0 for an empty one): the brush's style
    after opening it."""
    counts = np.bincount(shape.labels[shape.occupancy], minlength=1)
    return int(np.argmax(counts))


def open_shape(state: AppState, path: Path, as_document: bool = True) -> bool:
    """Replace the sculpt by a file's (undoable); False, with a message, if it cannot be read."""
    shape = read_shape(state, path)
    if shape is None:
        return False
    state.editor.replace(shape.occupancy, shape.labels)
    state.editor.style = dominant_style(shape)
    state.editor.mark_saved()
    state.document = path if as_document else None
    state.grid_changed = True
    submit(state, None)
    autosave(state)
    log.info("opened %s", path)
    return True


def new_shape(state: AppState) -> None:
    """Start from an empty grid (undoable)."""
    state.editor.replace(np.zeros_like(state.editor.grid))
    state.editor.mark_saved()
    state.document = None
    state.grid_changed = True
    submit(state, None)
    autosave(state)


def save_shape(state: AppState, path: Path) -> bool:
    """Save the sculpt; False, with a message, on failure. A format that cannot keep the
    style labels (.binvox) saves the voxels, says so, and leaves the sculpt unsaved: the
    labels stay in the autosave."""
    shape = _shape(state)
    try:
        save_coarse(path, shape, state.category.name)
    except ShaddrError as exc:
        tell(state, f"cannot save: {exc}")
        return False
    if drops_labels(path, shape):
        tell(state, f"saved {path} without its style labels ({path.suffix} keeps none): save "
                    f"as .npz or .vox to keep them")
        return False
    state.editor.mark_saved()
    state.document = path
    log.info("saved %s", path)
    return True


def export_result(state: AppState, path: Path) -> bool:
    """Export the latest detailed mesh with its vertex colours; False, with a message."""
    if state.mesh is None:
        tell(state, "nothing to export yet: no detailed result has arrived")
        return False
    if state.figures.half_shown:
        tell(state, f"nothing exported: the result shown is the K/2 one "
                    f"({state.category.fine // 2}^3); export when the "
                    f"{state.category.fine}^3 one has arrived")
        return False
    try:
        export_mesh(path, state.mesh)
    except ShaddrError as exc:
        tell(state, f"cannot export: {exc}")
        return False
    log.info("exported %s", path)
    return True
