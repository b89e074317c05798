"""Marching cubes with per-vertex colour: for a whole grid, or per block with a cache.

Conventions: a fine grid is indexed ``[x, y, z]``; voxel ``i`` has its centre at ``i + 0.5`` in
mesh units, so a shape of ``K^3`` voxels spans ``[0, K]^3``. The occupancy is padded with one
empty voxel on every side, so every surface closes at the grid border.

Every vertex lies on one edge between two neighbouring samples of the padded occupancy (or,
in the ambiguous cases of Lewiner's marching cubes, inside one cell). Its position is computed
here from the sample values (not taken from scikit-image), the same way in both extractions,
and the edge's (cell's) index is its key. So a mesh stitched from blocks has bit-for-bit the
vertices of a whole-grid extraction, and vertices on block seams merge by key. Samples within
``TIE`` of the level are moved just off it, so no vertex sits on a sample.

Vertex colour: the colour of the edge's inside sample (the occupied voxel next to the vertex),
read from a colour grid at the fine resolution or at ``K / f`` (a texture generated at K/2, say:
the colour voxel that holds the sample, as a renderer upsampling the colours would show it).
Colours are only read at occupied voxels, so what a colour grid holds elsewhere never matters.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from skimage.measure import marching_cubes

from shaddr_core.errors import GridError
from shaddr_core.shapes import Mesh, check_grid
from shaddr_core.voxels import upsample_nearest

log = logging.getLogger(__name__)

LEVEL = 0.4
"""The paper's iso level on the generator's occupancy: the mesh surface, and the level above
which a voxel counts as solid wherever occupancy is thresholded (rendering, evaluation)."""
TIE = 1e-3
"""Samples closer than this to the level are moved to ``level +- TIE``."""
BLOCK = 32
"""Default block side in cells."""

Box = tuple[tuple[int, int, int], tuple[int, int, int]]
"""``(lo, hi)``: a half-open box of voxels."""


def union_box(a: Box, b: Box) -> Box:
    """The smallest box holding both (an empty box counts as nothing)."""
    if any(h <= lo for lo, h in zip(*a, strict=True)):
        return b
    if any(h <= lo for lo, h in zip(*b, strict=True)):
        return a
    lo = tuple(int(v) for v in np.minimum(a[0], b[0]))
    hi = tuple(int(v) for v in np.maximum(a[1], b[1]))
    return lo, hi  # type: ignore[return-value]


def _empty_mesh() -> Mesh:
    return Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32),
                np.zeros((0, 3), np.uint8))


FILL_ROWS = 4
"""Rows (along x) that ``_fill`` handles at a time: its temporaries then stay in the cache
(a 256^3 grid fills 2x as fast as in one go)."""


def _fill(dst: np.ndarray, src: np.ndarray, level: float,
          changed: np.ndarray | None = None) -> None:
    """Copy ``src`` into the float32 view ``dst``, clipped to [-1, 2] and untied from ``level``;
    ``changed`` (bool, ``dst``'s shape), when given, is set where a value of ``dst`` changed."""
    for i in range(0, dst.shape[0], FILL_ROWS):
        rows = slice(i, i + FILL_ROWS)
        d = dst[rows]
        old = d.copy() if changed is not None else None
        d[...] = src[rows]
        np.clip(d, -1.0, 2.0, out=d)
        near = np.abs(d - np.float32(level)) < TIE
        if near.any():
            d[near] = np.where(d[near] < level, level - TIE, level + TIE)
        if changed is not None:
            np.not_equal(old, d, out=changed[rows])


def _color_factor(occ_shape: tuple[int, ...], colors: np.ndarray) -> int:
    """The integer f with ``colors`` at ``occupancy / f``; GridError if there is none."""
    check_grid(colors, "colors", ndim=4)
    if colors.shape[3] != 3 or colors.dtype != np.uint8:
        raise GridError(f"colors: expected uint8 (..., 3), got {colors.dtype} {colors.shape}")
    f = occ_shape[0] // colors.shape[0]
    if f < 1 or any(s != c * f for s, c in zip(occ_shape, colors.shape[:3], strict=True)):
        raise GridError(f"colors {colors.shape[:3]} is not occupancy {occ_shape} / an integer")
    return f


_CORNERS = np.array([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)])  # (8, 3)


@dataclass
class _Patch:
    """Vertices, faces and colours of one block, before stitching.

    keys : (n,) int64, the global index of each vertex's edge (or cell, for a cell-centre
    vertex of the ambiguous cases); seam : (n,) bool, the vertex may also be in another block
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    keys: np.ndarray
    seam: np.ndarray


def _on_edges(vol: np.ndarray, local: np.ndarray, axis: np.ndarray, start: np.ndarray,
              level: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Vertices on cell edges: exact integers in two coordinates.

    local : (n, 3) block coordinates; axis : (n,) the one fractional coordinate of each ->
    lo : (n, 3) padded index of the edge's lower sample, base : (n,) its flat (C order) index,
    positions : (n, 3) float32 padded coordinates, inside : (n, 3) the inside sample
    """
    rows = np.arange(len(local))
    lo = np.floor(local).astype(np.int64) + start
    step = np.array([vol.shape[1] * vol.shape[2], vol.shape[2], 1], np.int64)
    base = lo @ step
    flat = vol.reshape(-1)
    v0 = flat[base]
    v1 = flat[base + step[axis]]
    positions = lo.astype(np.float32)
    positions[rows, axis] += (np.float32(level) - v0) / (v1 - v0)
    inside = lo.copy()
    inside[rows, axis] += v0 <= v1  # the upper sample where it is the inside one
    return lo, base, positions, inside


def _in_cells(vol: np.ndarray, local: np.ndarray, start: np.ndarray,
              level: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell-centre vertices (Lewiner's ambiguous cases), placed as scikit-image places them.

    local : (n, 3) block coordinates -> cell : (n, 3) padded index, positions : (n, 3) float32,
    inside : (n, 3) the cell's highest corner
    """
    cell = np.floor(local).astype(np.int64) + start
    corners = cell[:, None, :] + _CORNERS  # (n, 8, 3)
    v = vol[corners[..., 0], corners[..., 1], corners[..., 2]].astype(np.float64) - level
    w = 1.0 / (np.spacing(1.0) + np.abs(v))  # (n, 8) weight of each corner
    positions = (cell + (w @ _CORNERS) / w.sum(axis=1, keepdims=True)).astype(np.float32)
    inside = corners[np.arange(len(cell)), np.argmax(v, axis=1)]
    return cell, positions, inside


def _vertex_colors(colors: np.ndarray, f: int, inside: np.ndarray) -> np.ndarray:
    """colors : (K/f, K/f, K/f, 3) uint8; inside : (n, 3) padded index of the occupied sample
    next to each vertex -> (n, 3) uint8, the colour of the colour voxel holding that sample."""
    voxel = (inside - 1) // f
    return colors[voxel[:, 0], voxel[:, 1], voxel[:, 2]]


def _patch(vol: np.ndarray, colors: np.ndarray, f: int, start: np.ndarray, stop: np.ndarray,
           level: float, block: int) -> _Patch | None:
    """Mesh the cells ``[start, stop)`` of the padded occupancy ``vol`` (None if no surface)."""
    sub = vol[start[0]:stop[0] + 1, start[1]:stop[1] + 1, start[2]:stop[2] + 1]
    if not (sub.min() < level < sub.max()):
        return None
    # 'ascent' winds the faces counter-clockwise seen from outside in [x, y, z] index order
    local, faces, _, _ = marching_cubes(sub, level, gradient_direction="ascent",
                                        allow_degenerate=True)
    n = len(local)
    integral = local == np.rint(local)
    centre = np.count_nonzero(integral, axis=1) < 2
    positions = np.empty((n, 3), np.float32)
    inside = np.empty((n, 3), np.int64)
    keys = np.empty(n, np.int64)
    seam = np.zeros(n, bool)
    edge = ~centre
    axis = np.argmin(integral[edge], axis=1)  # the one fractional coordinate
    lo, base, positions[edge], inside[edge] = _on_edges(vol, local[edge], axis, start, level)
    # an edge's key: its axis, then its lower sample's flat index; a cell's: 3, then its corner
    keys[edge] = axis * vol.size + base
    on_plane = lo % block == 0
    on_plane[np.arange(len(axis)), axis] = False  # the edge runs along its axis, in one block
    seam[edge] = on_plane.any(axis=1)
    if centre.any():
        cell, positions[centre], inside[centre] = _in_cells(vol, local[centre], start, level)
        keys[centre] = 3 * vol.size + np.ravel_multi_index(cell.T, vol.shape)
    positions -= np.float32(0.5)  # padded sample index -> mesh units (voxel centre at i + 0.5)
    return _Patch(positions, faces.astype(np.int64), _vertex_colors(colors, f, inside),
                  keys, seam)


def _stitch(patches: list[_Patch]) -> Mesh:
    """Concatenate block patches, merging the seam vertices that share an edge key."""
    if not patches:
        return _empty_mesh()
    counts = np.array([len(p.vertices) for p in patches])
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
    vertices = np.concatenate([p.vertices for p in patches])
    colors = np.concatenate([p.colors for p in patches])
    faces = np.concatenate([p.faces + o for p, o in zip(patches, offsets, strict=True)])
    seam = np.flatnonzero(np.concatenate([p.seam for p in patches]))
    keys = np.concatenate([p.keys for p in patches])[seam]
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    remap = np.arange(len(vertices))
    remap[seam] = seam[first][inverse]  # every seam copy -> its first copy
    keep = remap == np.arange(len(vertices))
    new_index = np.cumsum(keep) - 1
    faces = new_index[remap[faces]].astype(np.int32)
    return Mesh(vertices[keep], faces, colors[keep])


def extract_mesh(occupancy: np.ndarray, colors: np.ndarray, level: float = LEVEL) -> Mesh:
    """Marching cubes over the whole grid in one pass.

    occupancy : (K, K, K) float or bool; colors : (K/f, K/f, K/f, 3) uint8 -> Mesh in mesh units
    """
    check_grid(occupancy, "occupancy")
    f = _color_factor(occupancy.shape, colors)
    vol = np.zeros(tuple(s + 2 for s in occupancy.shape), np.float32)
    _fill(vol[1:-1, 1:-1, 1:-1], occupancy, level)
    cells = np.array(vol.shape) - 1
    patch = _patch(vol, colors, f, np.zeros(3, np.int64), cells, level, block=int(cells.max()))
    return _empty_mesh() if patch is None else Mesh(patch.vertices, patch.faces.astype(np.int32),
                                                    patch.colors)


class BlockMesher:
    """Marching cubes per block, with a cache: after a local change only its blocks are redone.

    The mesher keeps its own padded copy of the occupancy and colours. ``update`` takes the full
    grids and the box of fine voxels where they may differ from the previous call (None: all),
    copies that box, re-extracts the blocks with a changed sample and stitches all blocks.
    Cells are split so each belongs to exactly one block: no duplicate faces; seam vertices are
    merged by edge key: no cracks.
    """

    def __init__(self, shape: tuple[int, int, int], color_factor: int = 1,
                 level: float = LEVEL, block: int = BLOCK) -> None:
        self.shape = tuple(int(s) for s in shape)
        self.level = float(level)
        self.block = int(block)
        self.color_factor = int(color_factor)
        self._vol = np.zeros(tuple(s + 2 for s in self.shape), np.float32)
        self._colors = np.zeros((*(s // self.color_factor for s in self.shape), 3), np.uint8)
        cells = np.array(self._vol.shape) - 1
        n = np.maximum(cells // self.block, 1)
        # block starts per axis; the last block of an axis takes the remainder
        self._edges = [np.append(np.arange(m) * self.block, c) for m, c in zip(n, cells,
                                                                                 strict=True)]
        self._patches: dict[tuple[int, int, int], _Patch] = {}

    def _blocks_touching(self, lo: np.ndarray, hi: np.ndarray) -> list[tuple[int, int, int]]:
        """Blocks whose cells have a corner among padded samples ``[lo, hi)``."""
        ranges = []
        for e, a, b in zip(self._edges, lo - 1, hi, strict=True):  # cells [a, b) touch them
            first = max(int(np.searchsorted(e, a, side="right")) - 1, 0)
            last = min(int(np.searchsorted(e, b, side="left")), len(e) - 1)
            ranges.append(range(first, last))
        return [(i, j, k) for i in ranges[0] for j in ranges[1] for k in ranges[2]]

    def update(self, occupancy: np.ndarray, colors: np.ndarray, box: Box | None = None,
               compare: bool = True) -> Mesh:
        """Take the grids' changes inside ``box`` and return the whole stitched mesh.

        occupancy : (K, K, K) float or bool; colors : (K/f, K/f, K/f, 3) uint8;
        box : fine voxels ``(lo, hi)`` outside which nothing changed since the last update;
        compare : find the blocks to redo by comparing the samples (an edit); False redoes
            every block the box touches, which is faster when nearly all of them changed (a
            new shape or style) and gives the same mesh
        """
        if tuple(occupancy.shape) != self.shape:
            raise GridError(f"occupancy: expected {self.shape}, got {occupancy.shape}")
        f = self.color_factor
        if _color_factor(self.shape, colors) != f:
            raise GridError(f"colors: expected {self._colors.shape}, got {colors.shape}")
        if box is None:
            box = ((0, 0, 0), self.shape)
        lo = np.clip(np.asarray(box[0], np.int64), 0, self.shape)
        hi = np.clip(np.asarray(box[1], np.int64), lo, self.shape)
        if np.any(hi <= lo):
            return self.mesh()
        if f > 1:  # whole colour voxels
            lo, hi = lo // f * f, np.minimum(-(-hi // f) * f, self.shape)
        sl = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
        dst = self._vol[tuple(slice(a + 1, b + 1) for a, b in zip(lo, hi, strict=True))]
        changed = np.empty(dst.shape, bool) if compare else None  # (region) samples changed
        _fill(dst, occupancy[sl], self.level, changed)
        csl = tuple(slice(a // f, b // f) for a, b in zip(lo, hi, strict=True))
        if compare:
            recolored = np.any(self._colors[csl] != colors[csl], axis=3)
            changed |= recolored if f == 1 else upsample_nearest(recolored, f)
        self._colors[csl] = colors[csl]
        touched = 0
        for b in self._blocks_touching(lo + 1, hi + 1):
            start = np.array([e[i] for e, i in zip(self._edges, b, strict=True)])
            stop = np.array([e[i + 1] for e, i in zip(self._edges, b, strict=True)])
            # the block's samples [start, stop] (padded), in region coordinates
            a = np.maximum(start - lo - 1, 0)
            z = np.minimum(stop - lo, dst.shape)
            if compare and not changed[a[0]:z[0], a[1]:z[1], a[2]:z[2]].any():
                continue
            touched += 1
            patch = _patch(self._vol, self._colors, f, start, stop, self.level, self.block)
            if patch is None:
                self._patches.pop(b, None)
            else:
                self._patches[b] = patch
        log.debug("re-meshed %d blocks, %d hold surface", touched, len(self._patches))
        return self.mesh()

    def mesh(self) -> Mesh:
        """The stitched mesh of the current grids."""
        return _stitch([self._patches[b] for b in sorted(self._patches)])
