"""Vertex arrays for the viewport, built with numpy: voxel faces, box outlines, the ground grid.

Everything is in world units (coarse voxels, y up). The functions return flat float32 arrays
ready for a GL buffer; the layouts are written next to each function.
"""

from __future__ import annotations

import numpy as np

from app.editor import Box

# For each face direction: the normal and the unit square's corners (two triangles), as
# offsets from the voxel's min corner, wound counter-clockwise seen from outside.
_FACES = {
    (1, 0, 0): [(1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1)],
    (-1, 0, 0): [(0, 0, 0), (0, 0, 1), (0, 1, 1), (0, 1, 0)],
    (0, 1, 0): [(0, 1, 0), (0, 1, 1), (1, 1, 1), (1, 1, 0)],
    (0, -1, 0): [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)],
    (0, 0, 1): [(0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)],
    (0, 0, -1): [(0, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 0)],
}
_SQUARE_UV = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], np.float32)
_TRIANGLES = (0, 1, 2, 0, 2, 3)
VOXEL_FLOATS = 11
"""Floats per voxel-face vertex: position (3), normal (3), face uv (2), tint (3)."""

STYLE_TINTS = np.array([
    (1.00, 0.62, 0.55), (0.58, 0.78, 1.00), (0.62, 0.95, 0.60), (1.00, 0.88, 0.50),
    (0.82, 0.66, 1.00), (0.55, 0.95, 0.92), (1.00, 0.70, 0.88), (0.85, 0.85, 0.62),
], np.float32)
"""The coarse view's tint of each style label (cycled past eight)."""


def style_tints(labels: np.ndarray) -> np.ndarray:
    """(k, k, k) uint8 style labels -> (k, k, k, 3) float32 tints (``STYLE_TINTS``)."""
    return STYLE_TINTS[labels % len(STYLE_TINTS)]


def exposed_faces(grid: np.ndarray, tints: np.ndarray | None = None) -> np.ndarray:
    """Triangles of every voxel face that borders empty space (or the grid's outside).

    grid : (k, k, k) bool; tints : (k, k, k, 3) float colour factor per voxel (default 1)
    returns : (6 * n_faces, 11) float32 rows ``x y z nx ny nz u v r g b``
    """
    padded = np.pad(grid, 1)
    inner = padded[1:-1, 1:-1, 1:-1]
    parts = []
    for normal, corners in _FACES.items():
        shifted = np.roll(padded, shift=[-n for n in normal], axis=(0, 1, 2))[1:-1, 1:-1, 1:-1]
        index = np.argwhere(inner & ~shifted)  # (n, 3)
        cells = index.astype(np.float32)
        if not len(cells):
            continue
        quad = np.asarray(corners, np.float32)[list(_TRIANGLES)]  # (6, 3)
        uv = _SQUARE_UV[list(_TRIANGLES)]  # (6, 2)
        pos = cells[:, None, :] + quad[None]  # (n, 6, 3)
        rows = np.empty((len(cells), 6, VOXEL_FLOATS), np.float32)
        rows[..., 0:3] = pos
        rows[..., 3:6] = normal
        rows[..., 6:8] = uv
        rows[..., 8:11] = 1.0 if tints is None else tints[tuple(index.T)][:, None, :]
        parts.append(rows.reshape(-1, VOXEL_FLOATS))
    if not parts:
        return np.zeros((0, VOXEL_FLOATS), np.float32)
    return np.concatenate(parts)


def box_triangles(boxes: list[Box], inset: float = -0.02) -> np.ndarray:
    """Solid triangles of boxes (the brush highlight), grown by ``-inset`` against z-fighting.

    returns : (36 * len(boxes), 11) float32 rows ``x y z nx ny nz u v r g b`` (tint 1)
    """
    parts = []
    for lo, hi in boxes:
        lo_, hi_ = np.asarray(lo, np.float32) + inset, np.asarray(hi, np.float32) - inset
        for normal, corners in _FACES.items():
            c = np.asarray(corners, np.float32)[list(_TRIANGLES)]  # (6, 3) in {0, 1}
            rows = np.empty((6, VOXEL_FLOATS), np.float32)
            rows[:, 0:3] = lo_ + c * (hi_ - lo_)
            rows[:, 3:6] = normal
            rows[:, 6:8] = _SQUARE_UV[list(_TRIANGLES)]
            rows[:, 8:11] = 1.0
            parts.append(rows)
    if not parts:
        return np.zeros((0, VOXEL_FLOATS), np.float32)
    return np.concatenate(parts)


def box_edges(boxes: list[Box], inset: float = -0.03) -> np.ndarray:
    """The 12 edges of each box as line segments.

    returns : (24 * len(boxes), 3) float32 positions, two per segment
    """
    corners = np.array([(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32)
    pairs = [(a, b) for a in range(8) for b in range(a + 1, 8)
             if np.abs(corners[a] - corners[b]).sum() == 1]
    out = []
    for lo, hi in boxes:
        lo_, hi_ = np.asarray(lo, np.float32) + inset, np.asarray(hi, np.float32) - inset
        pts = lo_ + corners * (hi_ - lo_)
        out.extend(pts[[i for pair in pairs for i in pair]])
    return np.asarray(out, np.float32).reshape(-1, 3)


def ground_grid(k: int, step: int = 1) -> np.ndarray:
    """Lines of the ground grid under a ``k^3`` grid, at y = 0, every ``step`` voxels.

    returns : (4 * (k // step + 1), 3) float32 positions, two per segment
    """
    ticks = np.arange(0, k + 1, step, dtype=np.float32)
    zeros, ends = np.zeros_like(ticks), np.full_like(ticks, k)
    along_z = np.stack([np.stack([ticks, zeros, zeros], 1), np.stack([ticks, zeros, ends], 1)], 1)
    along_x = np.stack([np.stack([zeros, zeros, ticks], 1), np.stack([ends, zeros, ticks], 1)], 1)
    return np.concatenate([along_z, along_x]).reshape(-1, 3)
