"""Editing the coarse grid: cube brushes, strokes, style painting, mirror symmetry, undo and redo.

The grid has a style label per voxel (local style control): adding voxels gives them the
brush's style, and a paint stroke sets the style of existing voxels without adding or removing
any. No window here: the editor takes picks (:class:`app.picking.Hit`) and returns the box each
change touched, which is what the inference worker needs to update only that part.
A box is ``(lo, hi)``, two integer triples, ``lo`` inclusive and ``hi`` exclusive.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app.picking import Hit
from shaddr_core.errors import GridError

BRUSH_SIZES = (1, 3, 5, 7)
MAX_UNDO = 200
MODES = ("add", "remove", "paint")
"""Stroke modes: add voxels, remove voxels, paint the style of existing voxels."""

Box = tuple[tuple[int, int, int], tuple[int, int, int]]


def brush_box(hit: Hit, size: int, mode: str, k: int) -> Box | None:
    """The cube a brush of side ``size`` covers for a pick, clipped to the ``k^3`` grid.

    Adding puts the cube on the hit face's side, starting in the empty cell beside the face;
    removing and painting dig the cube into the surface, starting with the hit voxel. Across
    the normal the cube is centred on the hit. None when nothing is left inside the grid (or
    removing or painting the ground).
    """
    if size not in BRUSH_SIZES:
        raise ValueError(f"brush size must be one of {BRUSH_SIZES}, got {size}")
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if mode != "add" and hit.ground:
        return None
    axis = next(a for a in range(3) if hit.normal[a] != 0)
    sign = hit.normal[axis]
    start = hit.beside if mode == "add" else hit.voxel
    lo, hi = [], []
    for a in range(3):
        if a != axis:
            lo.append(start[a] - size // 2)
            hi.append(start[a] + size // 2 + 1)
        elif (sign > 0) == (mode == "add"):  # grows towards +axis
            lo.append(start[a])
            hi.append(start[a] + size)
        else:
            lo.append(start[a] - size + 1)
            hi.append(start[a] + 1)
    return clip_box((tuple(lo), tuple(hi)), k)


def clip_box(box: Box, k: int) -> Box | None:
    """``box`` cut to ``[0, k)^3``, or None when nothing is left."""
    lo = tuple(max(0, v) for v in box[0])
    hi = tuple(min(k, v) for v in box[1])
    if any(h <= low for low, h in zip(lo, hi, strict=True)):
        return None
    return lo, hi


def union_box(a: Box | None, b: Box | None) -> Box | None:
    """The smallest box holding both (either may be None)."""
    if a is None or b is None:
        return a or b
    return (tuple(min(x, y) for x, y in zip(a[0], b[0], strict=True)),
            tuple(max(x, y) for x, y in zip(a[1], b[1], strict=True)))


def mirror_boxes(box: Box, mirror: tuple[bool, bool, bool], k: int) -> list[Box]:
    """``box`` and its mirror images across the mid-plane of every mirrored axis (deduplicated)."""
    boxes = [box]
    for axis in range(3):
        if not mirror[axis]:
            continue
        for lo, hi in list(boxes):
            lo2, hi2 = list(lo), list(hi)
            lo2[axis], hi2[axis] = k - hi[axis], k - lo[axis]
            image = (tuple(lo2), tuple(hi2))
            if image not in boxes:
                boxes.append(image)
    return boxes


def changed_box(before: np.ndarray, after: np.ndarray) -> Box | None:
    """Bounding box of the voxels that differ between two grids of one shape."""
    return bounding_box_of(before != after)


def bounding_box_of(diff: np.ndarray) -> Box | None:
    """Bounding box of the True voxels of a bool grid (None if there are none)."""
    if not diff.any():
        return None
    lo, hi = [], []
    for axis in range(3):
        others = tuple(a for a in range(3) if a != axis)
        idx = np.flatnonzero(diff.any(axis=others))
        lo.append(int(idx[0]))
        hi.append(int(idx[-1]) + 1)
    return tuple(lo), tuple(hi)


def _slices(box: Box) -> tuple[slice, slice, slice]:
    return tuple(slice(lo, hi) for lo, hi in zip(box[0], box[1], strict=True))


@dataclass
class Edit:
    """One undo step: the box it touched and the voxels and labels there before and after."""

    box: Box
    before: np.ndarray
    after: np.ndarray
    labels_before: np.ndarray
    labels_after: np.ndarray


@dataclass
class Editor:
    """The coarse grid under edit, with its style labels, brush, symmetry and history.

    grid : (k, k, k) bool, [x, y, z] with y up
    labels : (k, k, k) uint8 style per voxel (meaningful where ``grid`` is set); default all
        ``style``
    style : the brush's style: what added and painted voxels get
    mirror : per axis, whether every edit is mirrored across that axis's mid-plane
    """

    grid: np.ndarray
    labels: np.ndarray | None = None
    brush: int = 1
    style: int = 0
    mirror: tuple[bool, bool, bool] = (False, False, False)
    undo_stack: list[Edit] = field(default_factory=list)
    redo_stack: list[Edit] = field(default_factory=list)
    stroke_mode: str | None = None
    """'add', 'remove' or 'paint' while a stroke is in progress, else None."""
    _stroke_base: np.ndarray | None = field(default=None, repr=False)
    _stroke_labels: np.ndarray | None = field(default=None, repr=False)
    _saved: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        grid = np.asarray(self.grid)
        if grid.ndim != 3 or len(set(grid.shape)) != 1 or grid.dtype != np.bool_:
            raise GridError(f"expected a cubic bool grid, got {grid.dtype} {grid.shape}")
        self.grid = grid.copy()
        self.labels = (np.full(grid.shape, self.style, np.uint8) if self.labels is None
                       else self._checked_labels(self.labels))
        self.mark_saved()

    @property
    def k(self) -> int:
        return self.grid.shape[0]

    def _checked(self, grid: np.ndarray, dtype: type = np.bool_, what: str = "bool grid"
                 ) -> np.ndarray:
        """A copy of ``grid`` if it has this editor's shape and ``dtype``, else GridError."""
        grid = np.asarray(grid)
        if grid.shape != self.grid.shape or grid.dtype != dtype:
            raise GridError(f"expected a {what} of shape {self.grid.shape}, "
                            f"got {grid.dtype} {grid.shape}")
        return grid.copy()

    def _checked_labels(self, labels: np.ndarray) -> np.ndarray:
        return self._checked(labels, np.uint8, "uint8 label grid")

    # --- what the brush would touch --------------------------------------------------
    def footprint(self, hit: Hit | None, mode: str) -> list[Box]:
        """The boxes a dab at ``hit`` would paint, mirrors included (for the highlight)."""
        if hit is None:
            return []
        box = brush_box(hit, self.brush, mode, self.k)
        return [] if box is None else mirror_boxes(box, self.mirror, self.k)

    @property
    def pick_grid(self) -> np.ndarray:
        """The grid to pick against: during an add stroke, the grid as the stroke began.

        Picking the growing grid would make an add stroke climb towards the camera with every
        dab; against the stroke's base it slides over the surface the artist started on.
        """
        if self.stroke_mode == "add" and self._stroke_base is not None:
            return self._stroke_base
        return self.grid

    # --- strokes --------------------------------------------------------------------
    def begin_stroke(self, mode: str) -> None:
        """Start a stroke: every dab until :meth:`end_stroke` is one undo step."""
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if self.stroke_mode is not None:
            self.end_stroke()
        self.stroke_mode = mode
        self._stroke_base = self.grid.copy()
        self._stroke_labels = self.labels.copy()

    def dab(self, hit: Hit | None) -> Box | None:
        """Apply the brush at ``hit`` within the current stroke; the box that changed, if any.

        Added voxels and painted existing ones take the brush's ``style``."""
        if self.stroke_mode is None:
            raise RuntimeError("dab() outside a stroke: call begin_stroke() first")
        changed = None
        for box in self.footprint(hit, self.stroke_mode):
            s = _slices(box)
            region, labels = self.grid[s], self.labels[s]
            if self.stroke_mode == "paint":
                target = region & (labels != self.style)
                labels[target] = self.style
            else:
                value = self.stroke_mode == "add"
                target = region != value
                region[target] = value
                if value:
                    labels[target] = self.style
            if target.any():
                changed = union_box(changed, box)
        return changed

    def end_stroke(self) -> Box | None:
        """Close the stroke into one undo step; the box the whole stroke changed, if any."""
        if self.stroke_mode is None or self._stroke_base is None:
            return None
        base, labels = self._stroke_base, self._stroke_labels
        self._stroke_base = self._stroke_labels = self.stroke_mode = None
        return self._record(base, labels)

    def _record(self, before: np.ndarray, labels_before: np.ndarray) -> Box | None:
        box = bounding_box_of((before != self.grid) | (labels_before != self.labels))
        if box is not None:
            s = _slices(box)
            self.undo_stack.append(Edit(box, before[s].copy(), self.grid[s].copy(),
                                        labels_before[s].copy(), self.labels[s].copy()))
            del self.undo_stack[:-MAX_UNDO]
            self.redo_stack.clear()
        return box

    def click(self, hit: Hit | None, mode: str) -> Box | None:
        """One dab as its own stroke (a click without a drag)."""
        self.begin_stroke(mode)
        self.dab(hit)
        return self.end_stroke()

    # --- whole-grid changes and history ----------------------------------------------
    def replace(self, grid: np.ndarray, labels: np.ndarray | None = None) -> Box | None:
        """Put a whole new grid in (New, Open, a template): undoable like any edit.

        labels : its style labels (default: all the brush's style)"""
        grid = self._checked(grid)
        labels = (np.full(grid.shape, self.style, np.uint8) if labels is None
                  else self._checked_labels(labels))
        if self.stroke_mode is not None:
            self.end_stroke()
        before, self.grid = self.grid, grid
        labels_before, self.labels = self.labels, labels
        return self._record(before, labels_before)

    def restyle(self, style: int) -> Box | None:
        """Give every voxel the style ``style`` (and make it the brush's): undoable."""
        self.style = style
        return self.replace(self.grid, np.full(self.grid.shape, style, np.uint8))

    def undo(self) -> Box | None:
        """Revert the last edit; the box it touched, or None when there is nothing to undo."""
        return self._step(self.undo_stack, self.redo_stack, after=False)

    def redo(self) -> Box | None:
        """Re-apply the last undone edit; the box it touched, or None."""
        return self._step(self.redo_stack, self.undo_stack, after=True)

    def _step(self, source: list[Edit], target: list[Edit], after: bool) -> Box | None:
        """Move the newest edit of ``source`` to ``target``, writing its after (or before)
        voxels and labels back."""
        if self.stroke_mode is not None:
            self.end_stroke()
        if not source:
            return None
        edit = source.pop()
        s = _slices(edit.box)
        self.grid[s] = edit.after if after else edit.before
        self.labels[s] = edit.labels_after if after else edit.labels_before
        target.append(edit)
        return edit.box

    # --- saved state ------------------------------------------------------------------
    def mark_saved(self) -> None:
        """The current grid and labels are what is on disk now."""
        self._saved = (self.grid.copy(), self.labels.copy())

    @property
    def dirty(self) -> bool:
        """Whether the grid or the labels of its voxels differ from what was last saved."""
        grid, labels = self._saved
        if not np.array_equal(self.grid, grid):
            return True
        return not np.array_equal(self.labels[self.grid], labels[grid])
