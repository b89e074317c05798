"""Numpy basics on voxel grids: pooling, upsampling, dilation, boxes, smoothing, mirroring.

Grids are indexed ``[x, y, z]`` with y up. Every function works on the first three axes, so a
colour grid ``(X, Y, Z, 3)`` can go wherever an occupancy ``(X, Y, Z)`` goes unless the
docstring says otherwise.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import ndimage

from shaddr_core.errors import GridError


def _as_grid(grid: np.ndarray, name: str = "grid", exact_ndim: bool = False) -> np.ndarray:
    """``grid`` as an array with at least (exactly, when ``exact_ndim``) three dimensions."""
    grid = np.asanyarray(grid)
    if grid.ndim < 3 or (exact_ndim and grid.ndim != 3):
        want = "a 3-d array" if exact_ndim else "an array of 3 or more dimensions"
        raise GridError(f"{name}: expected {want}, got shape {grid.shape}")
    return grid


def _check_factor(factor: int) -> int:
    if int(factor) != factor or factor < 1:
        raise GridError(f"factor: expected a positive integer, got {factor!r}")
    return int(factor)


def downsample_max(grid: np.ndarray, factor: int) -> np.ndarray:
    """Max-pool the first three axes by ``factor`` (a fine grid to its coarse occupancy).

    grid : (X, Y, Z, ...) any dtype, X, Y, Z divisible by ``factor``
    returns : (X / f, Y / f, Z / f, ...) same dtype
    """
    grid = _as_grid(grid)
    f = _check_factor(factor)
    if any(s % f for s in grid.shape[:3]):
        raise GridError(f"downsample_max: expected sides divisible by {f}, got shape {grid.shape}")
    x, y, z = (s // f for s in grid.shape[:3])
    blocks = grid.reshape(x, f, y, f, z, f, *grid.shape[3:])
    return blocks.max(axis=(1, 3, 5))


def upsample_nearest(grid: np.ndarray, factor: int) -> np.ndarray:
    """Repeat every voxel ``factor`` times along the first three axes.

    grid : (X, Y, Z, ...) any dtype
    returns : (f X, f Y, f Z, ...) same dtype
    """
    grid = _as_grid(grid)
    f = _check_factor(factor)
    if f == 1:
        return grid.copy()
    x, y, z = grid.shape[:3]
    rest = grid.shape[3:]
    spread = grid[:, None, :, None, :, None]  # (x, 1, y, 1, z, 1, ...)
    spread = np.broadcast_to(spread, (x, f, y, f, z, f, *rest))
    return spread.reshape(x * f, y * f, z * f, *rest)


def dilate(grid: np.ndarray, radius: int = 1) -> np.ndarray:
    """Binary dilation by a cube of side ``2 radius + 1``; outside the grid counts as empty.

    grid : (X, Y, Z) bool (nonzero = occupied), or an (H, W) image mask (a square then)
    returns : the same shape, bool
    """
    grid = np.asanyarray(grid)
    if grid.ndim not in (2, 3):
        raise GridError(f"dilate: expected a 2-d or 3-d array, got shape {grid.shape}")
    grid = grid != 0
    if int(radius) != radius or radius < 0:
        raise GridError(f"dilate: expected a radius >= 0, got {radius!r}")
    if radius == 0:
        return grid.copy()
    return ndimage.maximum_filter(grid, size=2 * int(radius) + 1, mode="constant", cval=False)


def bounding_box(grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box of the nonzero voxels.

    grid : (X, Y, Z) any dtype, nonzero = occupied
    returns : lo, hi : (3,) int64, hi exclusive
    """
    grid = _as_grid(grid, exact_ndim=True)
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for axis in range(3):
        others = tuple(a for a in range(3) if a != axis)
        hits = np.flatnonzero(np.any(grid, axis=others))
        if hits.size == 0:
            raise GridError(
                f"bounding_box: expected an occupied voxel, got an empty {grid.shape} grid"
            )
        lo[axis], hi[axis] = hits[0], hits[-1] + 1
    return lo, hi


def ground_row(grid: np.ndarray) -> int:
    """The lowest occupied row along y (axis 1, up), where a shape stands; 0 when empty."""
    grid = _as_grid(grid, exact_ndim=True)
    hits = np.flatnonzero(np.any(grid, axis=(0, 2)))
    return int(hits[0]) if hits.size else 0


def crop_box(
    grid: np.ndarray, lo: np.ndarray, hi: np.ndarray, pad: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Cut the box ``[lo - pad, hi + pad)`` out of ``grid``, zero-filled where it leaves the grid.

    grid : (X, Y, Z, ...) any dtype
    lo, hi : (3,) int, hi exclusive (they may lie outside the grid)
    returns : block (hi - lo + 2 pad, ...) same dtype, and offset (3,) int64 = lo - pad, the
    grid index of block[0, 0, 0]; ``paste(target, block, offset)`` puts it back.
    """
    grid = _as_grid(grid)
    lo = np.asarray(lo, np.int64).reshape(-1)
    hi = np.asarray(hi, np.int64).reshape(-1)
    if lo.shape != (3,) or hi.shape != (3,):
        raise GridError(f"crop_box: expected lo and hi of shape (3,), got {lo.shape}, {hi.shape}")
    offset = lo - pad
    size = hi - lo + 2 * pad
    if np.any(size < 0):
        raise GridError(f"crop_box: expected hi + 2 pad >= lo, got lo {lo}, hi {hi}, pad {pad}")
    block = np.zeros((*size.tolist(), *grid.shape[3:]), grid.dtype)
    paste(block, grid, -offset)
    return block, offset


def paste(target: np.ndarray, block: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Write ``block`` into ``target`` at ``offset`` in place, clipped to the target.

    target : (X, Y, Z, ...)
    block : (x, y, z, ...) with the same trailing dimensions
    offset : (3,) int, the target index of block[0, 0, 0] (may be negative)
    returns : target
    """
    target = _as_grid(target, "target")
    block = _as_grid(block, "block")
    if target.shape[3:] != block.shape[3:]:
        raise GridError(
            f"paste: expected block trailing dims {target.shape[3:]}, got {block.shape[3:]}"
        )
    offset = np.asarray(offset, np.int64).reshape(-1)
    if offset.shape != (3,):
        raise GridError(f"paste: expected an offset of shape (3,), got {offset.shape}")
    t_lo = np.maximum(offset, 0)
    t_hi = np.minimum(offset + block.shape[:3], target.shape[:3])
    if np.any(t_hi <= t_lo):
        return target
    b_lo = t_lo - offset
    b_hi = t_hi - offset
    target_box = tuple(slice(a, b) for a, b in zip(t_lo, t_hi, strict=True))
    block_box = tuple(slice(a, b) for a, b in zip(b_lo, b_hi, strict=True))
    target[target_box] = block[block_box]
    return target


def split_boxes(grid: np.ndarray, cost: Callable[[np.ndarray], np.ndarray]
                ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Disjoint boxes that hold every nonzero voxel of ``grid``, at a small summed ``cost``.

    grid : (X, Y, Z) any dtype, nonzero = to be covered
    cost : (m, 3) box sizes -> (m,) their costs (every cut of a box is weighed in one call)
    returns : [(lo, hi)], each (3,) int64, hi exclusive; [] for an empty grid

    Starts from the bounding box, cuts it in two along the plane that lowers the summed cost
    the most (each half shrunk to the bounding box of its own voxels), and cuts each half the
    same way until no cut lowers it. Greedy: a cut that pays only with a second one behind it
    is not made.
    """
    grid = _as_grid(grid, exact_ndim=True) != 0
    if not grid.any():
        return []
    lo, hi = bounding_box(grid)
    return _split(grid[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]], lo, cost)


def _extent_after_cut(proj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """proj : (n, m) bool, row i = what slice i holds along another axis. Per cut at i = 1 ..
    n - 1: the extent along that axis of slices ``[0, i)`` and of slices ``[i, n)``."""
    m = proj.shape[1]
    below = np.logical_or.accumulate(proj, axis=0)[:-1]
    above = np.logical_or.accumulate(proj[::-1], axis=0)[::-1][1:]
    return tuple(m - h[:, ::-1].argmax(1) - h.argmax(1) for h in (below, above))


def _split(block: np.ndarray, offset: np.ndarray, cost: Callable[[np.ndarray], np.ndarray]
           ) -> list[tuple[np.ndarray, np.ndarray]]:
    """``split_boxes`` of a block whose every face touches a voxel, placed at ``offset``."""
    size = np.array(block.shape)
    best, cut = cost(size[None])[0], None
    for axis in range(3):
        n = size[axis]
        if n < 2:
            continue
        moved = np.moveaxis(block, axis, 0)  # (n, b, c): the other two axes in order
        sizes = np.empty((2, n - 1, 3), np.int64)
        full = moved.any(axis=(1, 2))  # the block is tight: slices 0 and n - 1 hold voxels
        index = np.arange(n)
        sizes[0, :, axis] = np.maximum.accumulate(np.where(full, index + 1, 0))[:-1]
        sizes[1, :, axis] = n - np.minimum.accumulate(np.where(full, index, n)[::-1])[::-1][1:]
        others = [a for a in range(3) if a != axis]
        sizes[:, :, others[0]] = _extent_after_cut(moved.any(axis=2))
        sizes[:, :, others[1]] = _extent_after_cut(moved.any(axis=1))
        total = cost(sizes[0]) + cost(sizes[1])
        i = int(np.argmin(total))
        if total[i] < best:
            best, cut = total[i], (axis, i + 1)
    if cut is None:
        return [(offset, offset + size)]
    axis, at = cut
    boxes = []
    for start, stop in ((0, at), (at, size[axis])):
        part = [slice(None)] * 3
        part[axis] = slice(start, stop)
        half = block[tuple(part)]
        lo, hi = bounding_box(half)
        shift = np.zeros(3, np.int64)
        shift[axis] = start
        boxes += _split(half[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]], offset + shift + lo, cost)
    return boxes


def gaussian_smooth(grid: np.ndarray, sigma: float = 1.0) -> np.ndarray:
    """Gaussian filter over the three spatial axes; outside the grid counts as zero.

    grid : (X, Y, Z) bool or float
    returns : (X, Y, Z) float32
    """
    grid = _as_grid(grid, exact_ndim=True)
    return ndimage.gaussian_filter(grid.astype(np.float32), sigma=sigma, mode="constant")


def _check_axis(axis: int) -> int:
    if axis not in (0, 1, 2):
        raise GridError(f"axis: expected 0, 1 or 2, got {axis!r}")
    return axis


def take_half(grid: np.ndarray, axis: int = 2) -> np.ndarray:
    """The upper half of a symmetric grid along ``axis`` (indices ``>= side / 2``).

    grid : (X, Y, Z, ...) with an even side along ``axis``
    returns : the same with that side halved; ``mirror_half`` is the inverse
    """
    grid = _as_grid(grid)
    side = grid.shape[_check_axis(axis)]
    if side % 2:
        raise GridError(f"take_half: expected an even side along axis {axis}, got {grid.shape}")
    return np.take(grid, np.arange(side // 2, side), axis=axis)


def mirror_half(half: np.ndarray, axis: int = 2) -> np.ndarray:
    """The whole grid from its upper half, mirrored across the mid-plane of ``axis``.

    half : (X, Y, Z / 2, ...) for the default z axis
    returns : (X, Y, Z, ...) with ``out[..., i] == out[..., Z - 1 - i]`` along ``axis``
    """
    half = _as_grid(half, "half")
    return np.concatenate([np.flip(half, axis=_check_axis(axis)), half], axis=axis)


def surface_voxels(occ: np.ndarray) -> np.ndarray:
    """Occupied voxels with at least one empty 6-neighbour (outside the grid counts as empty).

    occ : (X, Y, Z) bool
    returns : (X, Y, Z) bool
    """
    occ = _as_grid(occ, "occ", exact_ndim=True) != 0
    p = np.pad(occ, 1)
    inner = (
        p[:-2, 1:-1, 1:-1] & p[2:, 1:-1, 1:-1]
        & p[1:-1, :-2, 1:-1] & p[1:-1, 2:, 1:-1]
        & p[1:-1, 1:-1, :-2] & p[1:-1, 1:-1, 2:]
    )
    return occ & ~inner


def fill_nearest_colors(surface: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """Give voxels the colour of their nearest surface voxel (Euclidean, ties by scipy).

    Exact inside the bounding box of ``surface``; a voxel outside it takes the colour of the
    nearest voxel of that box. Only colours at or near a shape are ever read, and restricting
    the distance transform to the box makes a 256^3 building several times cheaper.

    surface : (X, Y, Z) bool, the voxels whose colours are kept
    colors : (X, Y, Z, C) any dtype; only the values at ``surface`` are read
    returns : (X, Y, Z, C) same dtype, equal to ``colors`` on ``surface``
    """
    surface = _as_grid(surface, "surface", exact_ndim=True) != 0
    colors = np.asanyarray(colors)
    if colors.ndim != 4 or colors.shape[:3] != surface.shape:
        raise GridError(
            f"fill_nearest_colors: expected colors of shape {(*surface.shape, 'C')}, "
            f"got {colors.shape}"
        )
    if not surface.any():
        raise GridError("fill_nearest_colors: expected at least one surface voxel, got none")
    lo, hi = bounding_box(surface)
    box = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
    # (3, x, y, z) int32: index of the nearest True voxel of `surface` inside the box
    nearest = ndimage.distance_transform_edt(
        ~surface[box], return_distances=False, return_indices=True
    )
    filled = colors[box][nearest[0], nearest[1], nearest[2]]
    # Outside the box: clamp each axis to the box.
    index = [np.clip(np.arange(n) - a, 0, b - a - 1)
             for n, a, b in zip(surface.shape, lo, hi, strict=True)]
    return filled[np.ix_(*index)]
