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
from app.editor import Box, Editor
from shaddr_core import paths
from shaddr_core.categories import Category
from shaddr_core.errors import ShaddrError
from shaddr_core.formats import COARSE_SUFFIXES, load_coarse, save_coarse
from shaddr_core.formats.mesh import export_mesh
from shaddr_core.shapes import CoarseShape, Mesh
from shaddr_core.worker import InferenceWorker, Request, Result, WorkerError

log = logging.getLogger(__name__)


@dataclass
class Figures:
    """What the panel shows about inference and drawing."""

    busy: bool = False
    latency_ms: float | None = None
    """Submit-to-result time of the last result."""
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
    geometry_style: int = 0
    texture_style: int = 0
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
    state.worker.submit(Request(coarse=state.editor.grid.copy(),
                                geometry_style=state.geometry_style,
                                texture_style=state.texture_style,
                                changed=changed, request_id=rid))
    state.sent_at[rid] = time.perf_counter()
    state.latest_sent = rid
    state.figures.busy = True
    return rid


def poll(state: AppState) -> int:
    """Take whatever the worker has finished; never blocks. Returns how many messages came."""
    messages = state.worker.poll()
    for msg in messages:
        sent = state.sent_at.pop(msg.request_id, None)
        for rid in [r for r in state.sent_at if r < msg.request_id]:
            del state.sent_at[rid]  # superseded: the worker skipped them
        if isinstance(msg, Result):
            state.mesh = msg.mesh
            state.mesh_changed = True
            state.figures.error = None
            state.figures.timings = dict(msg.timings)
            state.figures.triangles = len(msg.mesh.faces)
            state.figures.results += 1
            if sent is not None:
                state.figures.latency_ms = (time.perf_counter() - sent) * 1000.0
            log.info("result %d: %d triangles, %.0f ms, %d frames drawn meanwhile",
                     msg.request_id, len(msg.mesh.faces), state.figures.latency_ms or 0.0,
                     state.figures.frames_busy)
            state.figures.frames_busy = 0
        elif isinstance(msg, WorkerError):
            state.figures.error = msg.message
            log.warning("inference failed for request %d: %s", msg.request_id, msg.message)
        if msg.request_id >= 0:  # -1: the models failed to load; the requests answer too
            state.figures.busy = msg.request_id < state.latest_sent
    return len(messages)


def set_styles(state: AppState, geometry: int, texture: int) -> None:
    """Choose the geometry and texture styles; the whole shape is re-detailized."""
    n = len(state.style_names)
    geometry, texture = min(max(geometry, 0), n - 1), min(max(texture, 0), n - 1)
    if (geometry, texture) == (state.geometry_style, state.texture_style):
        return
    state.geometry_style, state.texture_style = geometry, texture
    rid = submit(state, None)
    log.info("style: geometry %d, texture %d (request %d)", geometry, texture, rid)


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
        save_coarse(state.autosave_path, CoarseShape(state.editor.grid.copy()),
                    state.category.name)
    except (ShaddrError, OSError) as exc:
        tell(state, f"autosave failed: {exc}")


def read_autosave(state: AppState) -> np.ndarray | None:
    """The autosaved grid if there is one that differs from the sculpt now open."""
    if not state.autosave_path.is_file():
        return None
    grid = read_shape(state, state.autosave_path)
    if grid is None or np.array_equal(grid, state.editor.grid):
        return None
    return grid


def restore_autosave(state: AppState, grid: np.ndarray) -> None:
    """Take the autosaved grid back (undoable; unsaved until saved to a file)."""
    state.editor.replace(grid)
    state.grid_changed = True
    submit(state, None)
    log.info("restored the autosave: %d voxels", int(grid.sum()))


def drop_autosave(state: AppState) -> None:
    """Forget the autosave: the sculpt is safe elsewhere, or the user discarded it."""
    state.autosave_path.unlink(missing_ok=True)


# --- documents ---------------------------------------------------------------------------
def read_shape(state: AppState, path: Path) -> np.ndarray | None:
    """A file's grid fitted to the category, or None with a message saying why not."""
    try:
        return load_coarse(path, state.category.name).occupancy
    except ShaddrError as exc:
        tell(state, f"cannot open: {exc}")
    except Exception as exc:  # noqa: BLE001 - a corrupt file must never end the session
        tell(state, f"cannot open {path}: {type(exc).__name__}: {exc}")
    return None


def open_shape(state: AppState, path: Path, as_document: bool = True) -> bool:
    """Replace the sculpt by a file's (undoable); False, with a message, if it cannot be read."""
    grid = read_shape(state, path)
    if grid is None:
        return False
    state.editor.replace(grid)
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
    """Save the sculpt; False, with a message, on failure."""
    try:
        save_coarse(path, CoarseShape(state.editor.grid.copy()), state.category.name)
    except ShaddrError as exc:
        tell(state, f"cannot save: {exc}")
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
    try:
        export_mesh(path, state.mesh)
    except ShaddrError as exc:
        tell(state, f"cannot export: {exc}")
        return False
    log.info("exported %s", path)
    return True
