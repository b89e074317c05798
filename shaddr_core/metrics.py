"""Evaluation metrics on voxel grids (numpy): coverage, local patches, diversity, ground truth,
texture.

Coverage (DECOR-GAN, reused by ShaDDR), with the output max-pooled to the coarse resolution:
Strict-IoU = IoU with the coarse input; Loose-IoU = intersection / the input's volume.

Local patches: ``PATCH``^3 patches centred on random surface voxels of an output are compared
with patches of the style shapes (``StylePatchBank``). IoU is taken against every distinct patch
centred on a style's surface, as DECOR-GAN does, exactly wherever it reaches the 0.95 threshold
(``best_iou_above``: IoU >= t needs voxel counts within a factor t and few differing voxels on a
sparse lattice, so each query is counted exactly against only the few candidates that pass
both tests). The F-score is taken against a fixed-seed sample of patches
centred on each style's surface and walls, so it is a lower bound that rises with the sample
size. A patch *matches* a style when its best score against that style exceeds a threshold.
LP-IoU / LP-F-score = the share of an output's patches that match any style (threshold 0.95).
The F-score compares edges (the grid minus its 3^3 erosion): P = |edge_out & dilate(edge_style)|
/ |edge_out|, R = |edge_style & dilate(edge_out)| / |edge_style|. Edges and their dilation are
computed over the whole grid, then cut into patches. Identical patches are scored once, every
score is a matrix product.

Facade patches: centred on surface voxels of vertical walls, i.e. whose normal is horizontal.
The normal is the gradient of the occupancy smoothed by a Gaussian of ``FACADE_SIGMA`` fine
voxels (half a coarse voxel, so window reveals and sills do not turn it); a voxel is on a wall
when the normal's vertical component is at most ``FACADE_MAX_VERTICAL`` of its length (within
about 17 degrees of horizontal). At 0.95 a ribbed wall matches a flat one (thin detail is a few
percent of a patch), hence LP over facade patches at 0.98. Where the styles have plain wall
between their windows, a flat wall still matches at 0.98, so the facade *detail* score counts
only facade patches that carry detail, i.e. match no plain patch (a wall patch of a style's
coarse form, nearest-upsampled) at 0.98, and match a style patch at 0.98.

Diversity (Div-IoU / Div-F): for one content shape detailized in every style, count each
output's matches per style, subtract the mean count over the outputs; an output scores 1 when
its own style's count is strictly above every other style's.

Paired with ground truth: IoU, and detail precision / recall, where detail voxels are those
that differ from the nearest upsampling of the coarse input. Much of that detail is fixed by
the coarse grid whatever the style, so style precision / recall take as the reference the
other styles' truths of the same massing instead (their majority).

Texture: colour histograms of the visible pixels of rendered views, compared by total
variation distance (0 = the same colour distribution, 1 = disjoint). Paired with the ground
truth, on its surface voxels that the output fills too: the colour error, and the contrast (the
output's colour spread over the truth's), which tells a washed-out texture from a wrong one.
Palette recall: the truth's surface colours clustered into a few palette colours, each weighted
by its share and credited by how much of it the output has (full credit from half the truth's
amount). Histogram distances average a lost colour into the rest; this one shows it (a brick
that comes out cream costs the brick's share).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import ndimage

from shaddr_core.errors import GridError
from shaddr_core.voxels import (
    bounding_box,
    crop_box,
    dilate,
    downsample_max,
    gaussian_smooth,
    surface_voxels,
    upsample_nearest,
)

log = logging.getLogger(__name__)

PATCH = 12
"""Side of a local patch, fine voxels."""
LP_THRESHOLD = 0.95
"""A patch matches when its best IoU / F-score is above this (DECOR-GAN's value)."""
FACADE_THRESHOLD = 0.98
"""The stricter threshold for facade patches."""
FACADE_SIGMA = 4.0
"""Gaussian sigma (fine voxels) of the smoothed occupancy whose gradient gives the normal."""
FACADE_MAX_VERTICAL = 0.3
"""Largest |n_y| / |n| of a wall voxel's normal."""
HISTOGRAM_BINS = 8
"""Bins per colour channel of the texture histograms."""
PALETTE_SIZE = 8
"""Colours of a truth's palette (k-means clusters of its surface colours)."""
PALETTE_RADIUS = 48.0
"""RGB distance (0-255 units) within which a colour counts as a palette colour."""


def _bool_grid(grid: np.ndarray, name: str) -> np.ndarray:
    grid = np.asarray(grid)
    if grid.ndim != 3:
        raise GridError(f"{name}: expected a 3-d array, got shape {grid.shape}")
    return grid != 0


def _same_shape(a: np.ndarray, b: np.ndarray, names: str) -> None:
    if a.shape != b.shape:
        raise GridError(f"{names}: expected the same shape, got {a.shape} and {b.shape}")


def _ratio(num: float, den: float, empty: float) -> float:
    return float(num) / float(den) if den else empty


# ----- coverage -------------------------------------------------------------------------------


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two grids (1 when both are empty).

    a, b : (X, Y, Z) bool (nonzero = occupied), the same shape
    """
    a, b = _bool_grid(a, "a"), _bool_grid(b, "b")
    _same_shape(a, b, "iou")
    return _ratio(np.count_nonzero(a & b), np.count_nonzero(a | b), 1.0)


def _pooled(fine: np.ndarray, coarse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    fine, coarse = _bool_grid(fine, "fine"), _bool_grid(coarse, "coarse")
    factor = fine.shape[0] // coarse.shape[0]
    if factor < 1 or fine.shape != tuple(factor * s for s in coarse.shape):
        raise GridError(f"fine {fine.shape}: expected an integer multiple of coarse "
                        f"{coarse.shape}")
    return downsample_max(fine, factor), coarse


def strict_iou(fine: np.ndarray, coarse: np.ndarray) -> float:
    """Strict-IoU: ``fine`` max-pooled to the coarse resolution vs. the coarse input.

    fine : (f X, f Y, f Z) bool; coarse : (X, Y, Z) bool
    """
    pooled, coarse = _pooled(fine, coarse)
    return iou(pooled, coarse)


def loose_iou(fine: np.ndarray, coarse: np.ndarray) -> float:
    """Loose-IoU: |pooled fine & coarse| / |coarse| (1 for an empty input).

    fine : (f X, f Y, f Z) bool; coarse : (X, Y, Z) bool
    """
    pooled, coarse = _pooled(fine, coarse)
    return _ratio(np.count_nonzero(pooled & coarse), np.count_nonzero(coarse), 1.0)


# ----- patches --------------------------------------------------------------------------------


def edges(occ: np.ndarray) -> np.ndarray:
    """The grid minus its 3^3 erosion (outside the grid counts as empty).

    occ : (X, Y, Z) bool -> (X, Y, Z) bool
    """
    occ = _bool_grid(occ, "occ")
    return occ & ~ndimage.minimum_filter(occ, size=3, mode="constant", cval=False)


def wall_normals(occ: np.ndarray, points: np.ndarray, sigma: float = FACADE_SIGMA,
                 max_vertical: float = FACADE_MAX_VERTICAL) -> np.ndarray:
    """Which of ``points`` have a horizontal normal (lie on a vertical wall).

    occ : (X, Y, Z) bool; points : (n, 3) int, voxel indices
    returns : (n,) bool; a point where the smoothed occupancy is flat counts as no wall
    """
    occ = _bool_grid(occ, "occ")
    points = np.asarray(points, np.int64).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros(0, bool)
    if not occ.any():
        return np.zeros(len(points), bool)
    # outside the occupied box everything is empty, so smoothing the box alone is exact
    lo, hi = bounding_box(occ)
    box, offset = crop_box(occ, lo, hi, pad=1)
    smooth = np.pad(gaussian_smooth(box, sigma), 1)  # (x + 2, y + 2, z + 2) float32
    p = np.clip(points - offset, 0, np.array(box.shape) - 1) + 1
    grad = np.empty((len(points), 3), np.float32)
    for axis in range(3):
        step = np.zeros(3, np.int64)
        step[axis] = 1
        up, down = p + step, p - step
        grad[:, axis] = (smooth[up[:, 0], up[:, 1], up[:, 2]]
                         - smooth[down[:, 0], down[:, 1], down[:, 2]])
    norm = np.linalg.norm(grad, axis=1)
    return (norm > 1e-6) & (np.abs(grad[:, 1]) <= max_vertical * norm)


@dataclass
class Patches:
    """Patches of one grid around the same centres, each flattened to ``size``^3.

    occupancy, edges, near_edges : (n, size^3) bool; near_edges = edges dilated by one voxel
    """

    occupancy: np.ndarray
    edges: np.ndarray
    near_edges: np.ndarray

    def __len__(self) -> int:
        return len(self.occupancy)

    def take(self, index: np.ndarray) -> Patches:
        return Patches(self.occupancy[index], self.edges[index], self.near_edges[index])


def cut_patches(occ: np.ndarray, centres: np.ndarray, size: int = PATCH) -> Patches:
    """The ``size``^3 patches of ``occ`` whose centres are ``centres``.

    A patch centred on voxel c covers ``[c - size // 2, c - size // 2 + size)``; outside the
    grid counts as empty. occ : (X, Y, Z) bool; centres : (n, 3) int
    """
    occ = _bool_grid(occ, "occ")
    centres = np.asarray(centres, np.int64).reshape(-1, 3)
    half = size // 2
    if len(centres) == 0 or not occ.any():
        empty = np.zeros((len(centres), size**3), bool)
        return Patches(empty, empty.copy(), empty.copy())
    # work in the box of the occupied voxels and the centres, padded by half a patch (and the
    # dilation's voxel): outside it all is empty, so the results equal the whole grid's
    lo, hi = bounding_box(occ)
    lo = np.minimum(lo, centres.min(0))
    hi = np.maximum(hi, centres.max(0) + 1)
    box, offset = crop_box(occ, lo, hi, pad=half + 1)
    edge = edges(box)
    near = np.zeros_like(edge)  # the dilation, cut to the grid as the whole grid's would be
    inside = tuple(slice(max(-o, 0), min(s - o, b))
                   for o, s, b in zip(offset, occ.shape, box.shape, strict=True))
    near[inside] = dilate(edge, 1)[inside]
    start = centres - offset - half  # (n, 3) window corner in box indices, all >= 1
    return Patches(*(_windows(grid, start, size) for grid in (box, edge, near)))


def _windows(grid: np.ndarray, start: np.ndarray, size: int) -> np.ndarray:
    """The ``size``^3 windows of ``grid`` at corners ``start`` (n, 3), inside the grid, as
    (n, size^3) rows."""
    windows = sliding_window_view(grid, (size, size, size))  # (., ., ., s, s, s) view
    return windows[start[:, 0], start[:, 1], start[:, 2]].reshape(len(start), size**3)


def sample_points(mask: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Up to ``n`` distinct random voxels of ``mask`` (all of them when it has fewer).

    mask : (X, Y, Z) bool -> (m, 3) int64, m = min(n, mask.sum())
    """
    points = np.argwhere(mask)
    if len(points) > n:
        points = points[np.sort(rng.choice(len(points), size=n, replace=False))]
    return points


def _pack_words(rows: np.ndarray) -> np.ndarray:
    """(n, P) bool -> (n, ceil(P / 64)) uint64 bit rows (zero-padded)."""
    packed = np.packbits(rows, axis=1)
    packed = np.pad(packed, ((0, 0), (0, -packed.shape[1] % 8)))
    return np.ascontiguousarray(packed).view(np.uint64)


def _distinct_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One index per distinct row of a bool matrix, and for every row its distinct row's place.

    rows : (n, P) bool -> first : (u,) int64, inverse : (n,) int64 with
    ``rows[first][inverse] == rows``
    """
    n = len(rows)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    words = _pack_words(rows)  # (n, w)
    order = np.lexsort(words.T[::-1])
    ordered = words[order]
    new = np.ones(n, bool)
    new[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    inverse = np.empty(n, np.int64)
    inverse[order] = np.cumsum(new) - 1
    return order[new], inverse


class PatchSet:
    """Patches ready for matching: their distinct occupancy rows and distinct (edges, near
    edges) rows as 0/1 float32, so identical patches (plain walls, repeated windows) are scored
    once and every score is a matrix product. ``occupancy=False`` keeps the edges only (the
    F-score candidates: their IoU goes through ``SizeSortedPatches``), two thirds of the memory.
    """

    def __init__(self, patches: Patches, occupancy: bool = True) -> None:
        self.occupancy: np.ndarray | None = None
        self.occupancy_size: np.ndarray | None = None
        self.occupancy_index: np.ndarray | None = None
        if occupancy:
            first, self.occupancy_index = _distinct_rows(patches.occupancy)
            self.occupancy = patches.occupancy[first].astype(np.float32)  # (u, P)
            self.occupancy_size = self.occupancy.sum(1)  # (u,)
        first, self.edge_index = _distinct_rows(
            np.concatenate([patches.edges, patches.near_edges], axis=1))
        self.edges = patches.edges[first].astype(np.float32)  # (w, P)
        self.near_edges = patches.near_edges[first].astype(np.float32)
        self.edge_size = self.edges.sum(1)  # (w,)


def best_iou(query: PatchSet, candidates: PatchSet, chunk: int = 4096) -> np.ndarray:
    """For every query patch, its best IoU against the candidate patches.

    returns : (n,) float32 (0 without candidates)
    """
    best = np.zeros(len(query.occupancy), np.float32)
    for s in range(0, len(candidates.occupancy), chunk):
        c = candidates.occupancy[s:s + chunk]  # (v, P)
        inter = query.occupancy @ c.T  # (u, v)
        union = query.occupancy_size[:, None] + candidates.occupancy_size[None, s:s + chunk]
        union -= inter
        score = np.where(union > 0, inter / np.maximum(union, 1), 1.0)
        best = np.maximum(best, score.max(1))
    return best[query.occupancy_index]


def best_fscore(query: PatchSet, candidates: PatchSet, chunk: int = 4096) -> np.ndarray:
    """For every query patch, its best edge F-score against the candidate patches.

    P = |edge_q & near_c| / |edge_q|, R = |edge_c & near_q| / |edge_c|, F = 2PR / (P + R)
    (0 when P + R = 0). returns (n,) float32 (0 without candidates)
    """
    best = np.zeros(len(query.edges), np.float32)
    q_count = np.maximum(query.edge_size, 1)[:, None]  # (u, 1)
    for s in range(0, len(candidates.edges), chunk):
        c_edge = candidates.edges[s:s + chunk]  # (v, P)
        c_count = np.maximum(candidates.edge_size[s:s + chunk], 1)[None, :]  # (1, v)
        precision = (query.edges @ candidates.near_edges[s:s + chunk].T) / q_count  # (u, v)
        recall = (query.near_edges @ c_edge.T) / c_count
        total = precision + recall
        f = np.where(total > 0, 2 * precision * recall / np.maximum(total, 1e-12), 0.0)
        best = np.maximum(best, f.max(1))
    return best[query.edge_index]


def surface_patch_rows(occ: np.ndarray, size: int = PATCH, chunk: int = 20_000) -> np.ndarray:
    """Every distinct ``size``^3 patch of ``occ`` centred on one of its surface voxels.

    occ : (X, Y, Z) bool -> (u, size^3) bool
    """
    occ = _bool_grid(occ, "occ")
    points = np.argwhere(surface_voxels(occ))
    if len(points) == 0:
        return np.zeros((0, size**3), bool)
    half = size // 2
    lo, hi = bounding_box(occ)
    box, offset = crop_box(occ, lo, hi, pad=half)
    start = points - offset - half
    rows = []
    for s in range(0, len(start), chunk):
        block = _windows(box, start[s:s + chunk], size)
        rows.append(block[_distinct_rows(block)[0]])
    rows = np.concatenate(rows)
    return rows[np.sort(_distinct_rows(rows)[0])]


def _sample_columns(n_columns: int) -> np.ndarray:
    """The columns of a flattened cubic patch on its stride-2 lattice (an eighth of its voxels,
    spread evenly, so a difference anywhere in the patch shows in about an eighth)."""
    side = round(n_columns ** (1 / 3))
    if side**3 != n_columns:
        raise ValueError(f"patch rows: expected size^3 columns, got {n_columns}")
    return np.arange(n_columns).reshape(side, side, side)[::2, ::2, ::2].ravel()


class SizeSortedPatches:
    """Distinct patches sorted by voxel count, for ``best_iou_above``: packed into bits, with
    their voxels on the stride-2 lattice (``_sample_columns``) apart.

    rows : (v, P) bool, distinct occupancy rows, P = size^3
    """

    def __init__(self, rows: np.ndarray) -> None:
        sizes = rows.sum(1)
        order = np.argsort(sizes, kind="stable")
        rows = rows[order]
        self.sizes = sizes[order].astype(np.float32)
        self.bits = _pack_words(rows)  # (v, w) uint64
        self.sample = rows[:, _sample_columns(rows.shape[1])]  # (v, m) bool
        self.sample_sizes = self.sample.sum(1).astype(np.float32)

    def __len__(self) -> int:
        return len(self.sizes)


def best_iou_above(query: PatchSet, candidates: SizeSortedPatches,
                   threshold: float = LP_THRESHOLD, block: int = 2048,
                   pairs: int = 200_000) -> np.ndarray:
    """For every query patch, its best IoU against the candidates: exact where it is at least
    ``threshold``, a lower bound (possibly 0) below.

    With S = |A| + |B| and D = |A xor B|, IoU = (S - D) / (S + D), so IoU >= t needs
    D <= r S, r = (1 - t) / (1 + t). Two cheap bounds rule out most pairs before any exact
    count. IoU <= min / max of the voxel counts, so a block of candidates of similar size (they
    are sorted by it) meets only the queries whose counts lie within a factor t of the block's.
    And D >= D' + |n_A - n_B|, with D' the xor on the stride-2 lattice (an eighth of the voxels)
    and n the counts off it: written as two sums of per-row terms and twice the lattice
    intersection, the first half of that test is one matrix product. The pairs left are counted
    exactly on packed bits, ``pairs`` at a time.
    returns : (n,) float32
    """
    order = np.argsort(query.occupancy_size, kind="stable")
    q, q_size = query.occupancy[order] > 0, query.occupancy_size[order]
    best = np.zeros(len(q), np.float32)
    if len(candidates) == 0 or len(q) == 0:
        return best[query.occupancy_index]
    ratio = (1 - threshold) / (1 + threshold)
    margin = 1e-2  # keep every test inclusive under float rounding (counts are integers)
    q_bits = _pack_words(q)
    q_sample = q[:, _sample_columns(q.shape[1])]
    q_rest = q_size - q_sample.sum(1)
    m = q_sample.shape[1]
    # rows [2 a', -P, -1] against [b', 1, Q]: 2 |a' & b'| - P_i - Q_j, where the test's half
    # with +(n_A - n_B) reads 2 |a' & b'| - P_i - Q_j >= 0
    q_aug = np.empty((len(q), m + 2), np.float32)
    q_aug[:, :m] = 2 * q_sample
    q_aug[:, m] = -(q_sample.sum(1) + q_rest - ratio * q_size)
    q_aug[:, m + 1] = -1
    c_rest_all = candidates.sizes - candidates.sample_sizes
    c_aug = np.empty((block, m + 2), np.float32)
    for b in range(0, len(candidates), block):
        sizes = candidates.sizes[b:b + block]
        lo = np.searchsorted(q_size, float(sizes[0]) * threshold - margin, "left")
        hi = np.searchsorted(q_size, float(sizes[-1]) / threshold + margin, "right")
        if lo >= hi:
            continue
        n = len(sizes)
        c_rest = c_rest_all[b:b + n]
        c_aug[:n, :m] = candidates.sample[b:b + n]
        c_aug[:n, m] = 1
        c_aug[:n, m + 1] = candidates.sample_sizes[b:b + n] - c_rest - ratio * sizes
        first = q_aug[lo:hi] @ c_aug[:n].T  # (hi - lo, n)
        qi, ci = np.nonzero(first >= -margin)
        # the other half, -(n_A - n_B): 2 |a' & b'| - R_i - T_j = first + 2 n_A - 2 n_B
        keep = first[qi, ci] + 2 * (q_rest[lo + qi] - c_rest[ci]) >= -margin
        qi, ci = qi[keep] + lo, ci[keep] + b
        for s in range(0, len(qi), pairs):
            i, c = qi[s:s + pairs], ci[s:s + pairs]
            inter = np.bitwise_count(q_bits[i] & candidates.bits[c]).sum(1, dtype=np.int64)
            inter = inter.astype(np.float32)
            union = q_size[i] + candidates.sizes[c] - inter
            score = np.where(union > 0, inter / np.maximum(union, 1), np.float32(1.0))
            np.maximum.at(best, i, score)
    unsorted = np.empty_like(best)
    unsorted[order] = best
    return unsorted[query.occupancy_index]


def wall_points(occ: np.ndarray) -> np.ndarray:
    """The surface voxels of vertical walls (see the module docstring).

    occ : (X, Y, Z) bool -> (X, Y, Z) bool
    """
    points = np.argwhere(surface_voxels(occ))
    walls = np.zeros(np.shape(occ), bool)
    walls[tuple(points[wall_normals(occ, points)].T)] = True
    return walls


class StylePatchBank:
    """Patches of the style shapes: per style, every distinct patch centred on its surface
    (``dense``, for IoU), and a sample for the F-score of ``n_candidates`` patches centred on
    random surface voxels and as many on random wall voxels (so that facade patches find their
    like), seeded by ``seed`` and the style's index. Also ``plain``: wall patches of the styles'
    coarse forms (each style max-pooled and nearest-upsampled by ``factor``), the patches that
    carry no detail.

    styles : the styles' fine occupancies, (X, Y, Z) bool each, sides divisible by ``factor``
    """

    def __init__(self, styles: list[np.ndarray], n_candidates: int = 2000, size: int = PATCH,
                 seed: int = 0, factor: int = 8) -> None:
        if not styles:
            raise GridError("StylePatchBank: expected at least one style shape")
        self.size = size
        self.styles: list[PatchSet] = []
        self.dense: list[SizeSortedPatches] = []
        plain = []
        for i, occ in enumerate(styles):
            occ = _bool_grid(occ, f"style {i}")
            self.dense.append(SizeSortedPatches(surface_patch_rows(occ, size)))
            rng = np.random.default_rng([seed, i])
            centres = np.concatenate([sample_points(surface_voxels(occ), n_candidates, rng),
                                      sample_points(wall_points(occ), n_candidates, rng)])
            self.styles.append(PatchSet(cut_patches(occ, centres, size), occupancy=False))
            form = upsample_nearest(downsample_max(occ, factor), factor)
            plain.append(cut_patches(form, sample_points(wall_points(form), n_candidates, rng),
                                     size))
        self.plain = PatchSet(Patches(*(np.concatenate([getattr(p, f) for p in plain])
                                        for f in ("occupancy", "edges", "near_edges"))))
        log.debug("patch bank: distinct surface patches per style %s, sampled %s, plain %d",
                  [len(p) for p in self.dense], [len(p.edges) for p in self.styles],
                  len(self.plain.occupancy))

    def best_iou(self, query: PatchSet) -> np.ndarray:
        """(n, S) float32: each query patch's best IoU against each style (exact where it is
        at least ``LP_THRESHOLD``; every threshold used here is)."""
        return np.stack([best_iou_above(query, c) for c in self.dense], axis=1)

    def best_fscore(self, query: PatchSet) -> np.ndarray:
        """(n, S) float32: each query patch's best edge F-score against each style."""
        return np.stack([best_fscore(query, c) for c in self.styles], axis=1)


@dataclass
class PatchScores:
    """One output's patches scored against every style.

    iou, fscore : (n, S) float32, best IoU / F-score of each surface patch against style s
        (IoU exact from ``LP_THRESHOLD`` up, a lower bound below)
    facade_iou : (m, S) float32, the best IoU of each facade patch against style s (the same)
    facade_plain : (m,) float32, each facade patch's best IoU against the bank's plain
        patches (near 1: a patch without detail)
    """

    iou: np.ndarray
    fscore: np.ndarray
    facade_iou: np.ndarray
    facade_plain: np.ndarray


def score_patches(occ: np.ndarray, bank: StylePatchBank, n_patches: int = 1000,
                  n_facade: int = 1000, seed: int = 0) -> PatchScores:
    """Sample an output's surface and facade patches (fixed ``seed``) and score them.

    occ : (X, Y, Z) bool, the output (an empty one gives no patches)
    """
    occ = _bool_grid(occ, "occ")
    rng = np.random.default_rng(seed)
    centres = sample_points(surface_voxels(occ), n_patches, rng)
    walls = sample_points(wall_points(occ), n_facade, rng)
    both = cut_patches(occ, np.concatenate([centres, walls]), bank.size)
    surface = PatchSet(both.take(np.arange(len(centres))))
    facade = PatchSet(both.take(np.arange(len(centres), len(both))))
    return PatchScores(bank.best_iou(surface), bank.best_fscore(surface), bank.best_iou(facade),
                       best_iou(facade, bank.plain))


def lp_score(best: np.ndarray, threshold: float = LP_THRESHOLD) -> float:
    """Share of patches whose best score against any style is above ``threshold``.

    best : (n, S) -> float (0 for no patches)
    """
    if best.size == 0:
        return 0.0
    return float(np.mean(best.max(axis=1) > threshold))


def facade_detail_score(scores: PatchScores, threshold: float = FACADE_THRESHOLD) -> float:
    """Share of facade patches that carry detail (no plain patch within ``threshold``) and
    match a style above ``threshold`` (0 for no patches)."""
    if scores.facade_iou.size == 0:
        return 0.0
    detailed = scores.facade_plain <= threshold
    return float(np.mean(detailed & (scores.facade_iou.max(axis=1) > threshold)))


def match_counts(best: np.ndarray, threshold: float = LP_THRESHOLD) -> np.ndarray:
    """Matches per style: (n, S) best scores -> (S,) int64."""
    return np.count_nonzero(best > threshold, axis=0).astype(np.int64)


def _centred(counts: np.ndarray) -> np.ndarray:
    """Match counts less their mean over the outputs (the style bias removed)."""
    counts = np.asarray(counts, np.float64)
    if counts.ndim != 2 or counts.shape[0] != counts.shape[1]:
        raise GridError(f"diversity: expected a square (S, S) array, got {counts.shape}")
    return counts - counts.mean(axis=0, keepdims=True)


def diversity_nearest(counts: np.ndarray) -> np.ndarray:
    """The style each output of one content shape looks most like, after ``diversity``'s
    bias removal: (S, S) counts -> (S,) int (the first of a tie)."""
    return np.argmax(_centred(counts), axis=1)


def diversity(counts: np.ndarray) -> np.ndarray:
    """Div of the outputs of one content shape, one per style.

    counts : (S, S) int, counts[t, s] = matches of the output in style t against style s
    returns : (S,) bool, whether t's own count, less the mean over the outputs, is strictly
    above every other style's
    """
    centred = _centred(counts)
    own = np.diag(centred)
    others = np.where(np.eye(len(counts), dtype=bool), -np.inf, centred)
    return own > others.max(axis=1)


# ----- paired with ground truth ---------------------------------------------------------------


@dataclass
class DetailVoxels:
    """The detail of an output and of its ground truth: voxels that differ from the nearest
    upsampling of the coarse input, split by kind (all (K, K, K) bool).

    gt_added / gt_carved : matter the truth adds outside the coarse shape / carves from inside
    out_added / out_carved : the same for the output
    """

    gt_added: np.ndarray
    gt_carved: np.ndarray
    out_added: np.ndarray
    out_carved: np.ndarray


def detail_voxels(out: np.ndarray, gt: np.ndarray, coarse: np.ndarray) -> DetailVoxels:
    """Split ``out``'s and ``gt``'s detail by kind around the nearest upsampling of ``coarse``.

    out, gt : (f X, f Y, f Z) bool; coarse : (X, Y, Z) bool
    """
    out, gt = _bool_grid(out, "out"), _bool_grid(gt, "gt")
    _same_shape(out, gt, "detail out, gt")
    coarse = _bool_grid(coarse, "coarse")
    up = upsample_nearest(coarse, max(out.shape[0] // coarse.shape[0], 1))
    _same_shape(out, up, "detail out, upsampled coarse")
    return DetailVoxels(gt & ~up, up & ~gt, out & ~up, up & ~out)


@dataclass
class DetailScores:
    """An output against its ground truth; detail = voxels differing from nearest upsampling.

    iou : IoU with the ground truth
    precision : share of the output's own detail voxels that agree with the ground truth
        (0 when the output adds no detail)
    recall : share of the ground truth's detail voxels that the output reproduces
        (0 when the ground truth has none)
    added_precision, added_recall, carved_precision, carved_recall : the same for matter added
        outside the coarse shape and carved from inside it, apart
    """

    iou: float
    precision: float
    recall: float
    added_precision: float
    added_recall: float
    carved_precision: float
    carved_recall: float


def detail_scores(out: np.ndarray, gt: np.ndarray, coarse: np.ndarray) -> DetailScores:
    """Compare ``out`` with ``gt`` around the nearest upsampling of ``coarse``.

    out, gt : (f X, f Y, f Z) bool; coarse : (X, Y, Z) bool
    """
    d = detail_voxels(out, gt, coarse)
    n = {k: np.count_nonzero(v) for k, v in vars(d).items()}
    added = np.count_nonzero(d.out_added & d.gt_added)
    carved = np.count_nonzero(d.out_carved & d.gt_carved)
    return DetailScores(
        iou=iou(out, gt),
        precision=_ratio(added + carved, n["out_added"] + n["out_carved"], 0.0),
        recall=_ratio(added + carved, n["gt_added"] + n["gt_carved"], 0.0),
        added_precision=_ratio(added, n["out_added"], 0.0),
        added_recall=_ratio(added, n["gt_added"], 0.0),
        carved_precision=_ratio(carved, n["out_carved"], 0.0),
        carved_recall=_ratio(carved, n["gt_carved"], 0.0),
    )


def style_detail_scores(out: np.ndarray, gt: np.ndarray, others: np.ndarray,
                        n_others: int) -> tuple[float, float]:
    """Precision and recall of ``out`` on the detail that belongs to ``gt``'s style alone.

    The reference is the majority of the same massing's truths in the other styles (a tie
    counts as empty), so detail that the coarse grid fixes whatever the style (roof slopes,
    storey lines) is left out; on ``detail_scores`` a truth in another style scores as
    well as most models do.

    out, gt : (K, K, K) bool; others : (K, K, K) how many of the other truths fill each voxel
    n_others : how many truths ``others`` counts (>= 1)
    returns : (precision, recall), each 0 when its denominator is empty
    """
    out, gt = _bool_grid(out, "out"), _bool_grid(gt, "gt")
    _same_shape(out, gt, "style detail out, gt")
    _same_shape(out, others, "style detail out, others")
    if n_others < 1:
        raise ValueError("style detail needs at least one other style's truth")
    reference = np.asarray(others) * 2 > n_others
    out_own, gt_own = out != reference, gt != reference
    hits = np.count_nonzero(out_own & gt_own)  # both differ from a boolean: they agree
    return (_ratio(hits, np.count_nonzero(out_own), 0.0),
            _ratio(hits, np.count_nonzero(gt_own), 0.0))


# ----- texture --------------------------------------------------------------------------------


def color_histogram(colors: np.ndarray, bins: int = HISTOGRAM_BINS) -> np.ndarray:
    """Normalised RGB histogram of some pixels.

    colors : (n, 3) uint8, e.g. the visible pixels of rendered views
    returns : (bins^3,) float64 summing to 1 (all zeros for no pixels)
    """
    colors = np.asarray(colors)
    if colors.ndim != 2 or colors.shape[1] != 3:
        raise GridError(f"color_histogram: expected (n, 3) colours, got {colors.shape}")
    q = colors.astype(np.int64) * bins // 256  # (n, 3) bin per channel
    flat = (q[:, 0] * bins + q[:, 1]) * bins + q[:, 2]
    hist = np.bincount(flat, minlength=bins**3).astype(np.float64)
    total = hist.sum()
    return hist / total if total else hist


@dataclass
class ColorScores:
    """An output's colours against its ground truth's, on the ground truth's surface voxels that
    the output also fills (so that geometry errors do not count twice).

    error : mean absolute RGB difference, 0 .. 1 (1 = 255 apart; 1 when no voxel is shared)
    contrast : the output's colour spread there over the truth's (mean per-channel standard
        deviation): 1 = as varied as the truth, 0 = one flat colour, above 1 = harsher; 1 when
        the truth is one flat colour there
    """

    error: float
    contrast: float


def color_scores(out: np.ndarray, out_colors: np.ndarray, gt: np.ndarray,
                 gt_colors: np.ndarray) -> ColorScores:
    """Compare the colours of ``out`` with those of ``gt`` where both have surface.

    out, gt : (X, Y, Z) bool; out_colors, gt_colors : (X, Y, Z, 3) uint8
    """
    out, gt = _bool_grid(out, "out"), _bool_grid(gt, "gt")
    _same_shape(out, gt, "color_scores out, gt")
    for name, c in (("out_colors", out_colors), ("gt_colors", gt_colors)):
        if c.shape != (*gt.shape, 3):
            raise GridError(f"color_scores {name}: expected {(*gt.shape, 3)}, got {c.shape}")
    shared = surface_voxels(gt) & out
    if not shared.any():
        return ColorScores(error=1.0, contrast=0.0)
    o = out_colors[shared].astype(np.float64)  # (n, 3)
    t = gt_colors[shared].astype(np.float64)
    return ColorScores(error=float(np.abs(o - t).mean() / 255.0),
                       contrast=_ratio(o.std(axis=0).mean(), t.std(axis=0).mean(), 1.0))


def histogram_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Total variation distance between every histogram of ``a`` and every one of ``b``.

    a : (n, B), b : (m, B), each row summing to 1 -> (n, m) float64 in [0, 1]
    """
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    return 0.5 * np.abs(a[:, None, :] - b[None, :, :]).sum(axis=2)


@dataclass
class Palette:
    """A few colours and how much of a surface each one covers.

    colors : (k, 3) float64 RGB, 0-255
    shares : (k,) float64 summing to 1: the surface nearest each colour (k-means clusters)
    """

    colors: np.ndarray
    shares: np.ndarray


@dataclass
class MissingColors:
    """What an output lacks of its truth's palette.

    colors : (k, 3) float64 RGB, the truth's palette colours that can be measured (a truth
        voxel lies within the radius of each)
    lost : (k,) float64: each colour's share of those colours' surface times the part of it the
        output misses; ``recall`` = 1 - their sum
    """

    colors: np.ndarray
    lost: np.ndarray

    @property
    def recall(self) -> float:
        return 1.0 - float(self.lost.sum())


def _check_colors(colors: np.ndarray, name: str) -> np.ndarray:
    colors = np.asarray(colors)
    if colors.ndim != 2 or colors.shape[1] != 3:
        raise GridError(f"{name}: expected (n, 3) colours, got {colors.shape}")
    if colors.dtype != np.uint8:
        raise GridError(f"{name}: expected uint8 colours (0-255), got {colors.dtype}")
    return colors.astype(np.float64)


def color_palette(colors: np.ndarray, size: int = PALETTE_SIZE, iterations: int = 10) -> Palette:
    """The k-means palette of some colours (e.g. a truth's surface voxels), deterministic: the
    clusters start at the mean colours of the ``size`` fullest histogram bins.

    colors : (n, 3) uint8 -> at most ``size`` colours (fewer when fewer bins are filled or a
    cluster empties; none for no colours)
    """
    x = _check_colors(colors, "color_palette")
    if size < 1:
        raise GridError(f"color_palette: size must be at least 1, got {size}")
    if not len(x):
        return Palette(np.zeros((0, 3)), np.zeros(0))
    q = x.astype(np.int64) * HISTOGRAM_BINS // 256
    bins = (q[:, 0] * HISTOGRAM_BINS + q[:, 1]) * HISTOGRAM_BINS + q[:, 2]
    _, label = np.unique(bins, return_inverse=True)
    counts = np.bincount(label)
    start = np.argsort(-counts, kind="stable")[:size]
    centres = np.stack([x[label == b].mean(axis=0) for b in start])
    for _ in range(iterations):
        nearest = _sq_distances(x, centres).argmin(axis=1)
        for j in range(len(centres)):
            members = x[nearest == j]
            if len(members):  # an emptied cluster keeps its colour
                centres[j] = members.mean(axis=0)
    nearest = _sq_distances(x, centres).argmin(axis=1)
    shares = np.bincount(nearest, minlength=len(centres)) / len(x)
    keep = shares > 0
    return Palette(centres[keep], shares[keep])


def _sq_distances(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(n, k) squared RGB distances."""
    return ((x[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)


def palette_presence(colors: np.ndarray, palette: Palette,
                     radius: float = PALETTE_RADIUS) -> np.ndarray:
    """(k,) share of ``colors`` within ``radius`` of each palette colour (a colour may count
    for two close palette colours, so that a cluster split in two is not half missing)."""
    x = _check_colors(colors, "palette_presence")
    if not len(x) or not len(palette.colors):
        return np.zeros(len(palette.colors))
    return (_sq_distances(x, palette.colors) <= radius**2).mean(axis=0)


def palette_missing(out_colors: np.ndarray, gt_colors: np.ndarray,
                    palette: Palette | None = None, radius: float = PALETTE_RADIUS
                    ) -> MissingColors:
    """What the output lacks of the truth's palette. Each palette colour weighs its share of
    the truth; the output earns full credit for it with half the truth's amount of it and its
    part below (both amounts counted within ``radius``), so recall 1 = no colour missing or
    scarce, and a colour the output lacks costs its whole share. A diffuse cluster, whose
    colour no truth voxel lies within ``radius`` of, cannot be measured: the other colours'
    shares are taken over their own sum.

    out_colors, gt_colors : (n, 3) / (m, 3) uint8 surface colours; palette : the truth's
    ``color_palette`` when already made
    Raises GridError when no palette colour can be measured (e.g. an empty truth surface).
    """
    palette = palette if palette is not None else color_palette(gt_colors)
    out = palette_presence(out_colors, palette, radius)
    gt = palette_presence(gt_colors, palette, radius)
    measured = gt > 0
    if not measured.any():
        raise GridError("palette_missing: no colour of the truth's palette has truth colours "
                        f"within {radius:g} RGB units (an empty or scattered truth surface)")
    shares = palette.shares[measured] / palette.shares[measured].sum()
    credit = np.minimum(1.0, 2 * out[measured] / gt[measured])
    return MissingColors(palette.colors[measured], shares * (1.0 - credit))
