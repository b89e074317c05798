"""Evaluation metrics on tiny hand-checkable grids."""

from __future__ import annotations

import numpy as np
import pytest

from shaddr_core import metrics as M
from shaddr_core.errors import GridError
from shaddr_core.voxels import dilate, surface_voxels, upsample_nearest


def _box(shape, lo, hi) -> np.ndarray:
    grid = np.zeros(shape, bool)
    grid[tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))] = True
    return grid


def _patch_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return np.count_nonzero(a & b) / union if union else 1.0


def _patch_f(qe, qn, ce, cn) -> float:
    p = np.count_nonzero(qe & cn) / max(np.count_nonzero(qe), 1)
    r = np.count_nonzero(ce & qn) / max(np.count_nonzero(ce), 1)
    return 2 * p * r / (p + r) if p + r else 0.0


# ----- coverage -------------------------------------------------------------------------------


def test_iou_of_identical_disjoint_and_shifted_grids():
    a = _box((10, 10, 10), (2, 2, 2), (6, 6, 6))
    assert M.iou(a, a) == 1.0
    assert M.iou(a, _box((10, 10, 10), (7, 7, 7), (9, 9, 9))) == 0.0
    shifted = np.roll(a, 1, axis=0)  # overlap 3x4x4 = 48, union 5x4x4 = 80
    assert M.iou(a, shifted) == pytest.approx(48 / 80)
    assert M.iou(np.zeros((3, 3, 3)), np.zeros((3, 3, 3))) == 1.0
    with pytest.raises(GridError):
        M.iou(a, a[:5])


def test_strict_and_loose_iou_against_the_coarse_input():
    coarse = _box((4, 4, 4), (0, 0, 0), (2, 2, 1))  # 4 cells
    fine = upsample_nearest(coarse, 8)
    assert M.strict_iou(fine, coarse) == 1.0 and M.loose_iou(fine, coarse) == 1.0
    grown = fine.copy()
    grown[31, 31, 31] = True  # one voxel in an empty cell: pooled has 5 cells
    assert M.strict_iou(grown, coarse) == pytest.approx(4 / 5)
    assert M.loose_iou(grown, coarse) == 1.0
    half = fine.copy()
    half[:8] = False  # the cells at x = 0 are gone: 2 of 4 remain
    assert M.strict_iou(half, coarse) == pytest.approx(2 / 4)
    assert M.loose_iou(half, coarse) == pytest.approx(2 / 4)
    with pytest.raises(GridError):
        M.strict_iou(fine[:30], coarse)


# ----- patches --------------------------------------------------------------------------------


def test_edges_are_the_grid_minus_its_erosion():
    cube = _box((7, 7, 7), (1, 1, 1), (6, 6, 6))  # 5^3, erosion 3^3
    e = M.edges(cube)
    assert e.sum() == 125 - 27 and not e[3, 3, 3] and e[1, 3, 3]
    wall = _box((4, 4, 4), (0, 0, 0), (4, 4, 4))  # outside the grid counts as empty
    assert M.edges(wall).sum() == 64 - 8


def test_cut_patches_equal_slices_of_the_zero_padded_grid(random_grid, rng):
    occ = random_grid((20, 18, 16), 0.4, seed=3)
    occ[:, :, :3] = False  # an empty margin, so the cropping shortcut is exercised
    size, half = 6, 3
    centres = np.concatenate([rng.integers(0, occ.shape, size=(30, 3)),
                              [[0, 0, 0], [19, 17, 15]]])
    patches = M.cut_patches(occ, centres, size)
    edge = M.edges(occ)
    near = dilate(edge, 1)
    for grid, got in ((occ, patches.occupancy), (edge, patches.edges),
                      (near, patches.near_edges)):
        padded = np.pad(grid, half)
        for c, row in zip(centres, got, strict=True):
            want = padded[c[0]:c[0] + size, c[1]:c[1] + size, c[2]:c[2] + size]
            np.testing.assert_array_equal(row.reshape(size, size, size), want)


def test_distinct_rows_index_back_to_the_rows(rng):
    rows = rng.random((200, 70)) < 0.5
    rows[100:] = rows[:100]  # every row twice
    first, inverse = M._distinct_rows(rows)
    assert len(first) == len(np.unique(rows, axis=0)) == 100
    np.testing.assert_array_equal(rows[first][inverse], rows)


def _patches(rng, n: int, side: int = 5, density: float = 0.5) -> M.Patches:
    occ = rng.random((n, side, side, side)) < density
    occ[: n // 2] = occ[n - n // 2:]  # some duplicates
    edge = np.stack([M.edges(o) for o in occ])
    near = np.stack([dilate(e, 1) for e in edge])
    flat = [a.reshape(n, -1) for a in (occ, edge, near)]
    return M.Patches(*flat)


def test_best_iou_and_fscore_equal_brute_force(rng):
    query, cand = _patches(rng, 17), _patches(rng, 23)
    iou = M.best_iou(M.PatchSet(query), M.PatchSet(cand), chunk=5)
    f = M.best_fscore(M.PatchSet(query), M.PatchSet(cand), chunk=5)
    for i in range(len(query)):
        want_iou = max(_patch_iou(query.occupancy[i], c) for c in cand.occupancy)
        want_f = max(_patch_f(query.edges[i], query.near_edges[i], cand.edges[j],
                              cand.near_edges[j]) for j in range(len(cand)))
        assert iou[i] == pytest.approx(want_iou, abs=1e-6)
        assert f[i] == pytest.approx(want_f, abs=1e-6)
    edges_only = M.PatchSet(cand, occupancy=False)
    assert edges_only.occupancy is None
    np.testing.assert_array_equal(M.best_fscore(M.PatchSet(query), edges_only, chunk=5), f)


def test_a_patch_among_the_candidates_scores_one_and_none_scores_zero(rng):
    query, cand = _patches(rng, 4), _patches(rng, 9)
    both = M.Patches(*(np.concatenate([a, b]) for a, b in
                       ((cand.occupancy, query.occupancy), (cand.edges, query.edges),
                        (cand.near_edges, query.near_edges))))
    qs = M.PatchSet(query)
    np.testing.assert_allclose(M.best_iou(qs, M.PatchSet(both)), 1.0)
    np.testing.assert_allclose(M.best_fscore(qs, M.PatchSet(both)), 1.0)
    empty = M.PatchSet(query.take(np.zeros(0, int)))
    assert M.best_iou(qs, empty).tolist() == [0.0] * 4


def test_best_iou_above_is_exact_wherever_it_reaches_the_threshold(rng):
    base = rng.random(8**3) < 0.5
    # near copies of one patch (a few voxels flipped), so that many IoUs lie around 0.95
    flips = [np.where(rng.random(8**3) < rate, ~base, base)
             for rate in rng.uniform(0, 0.06, 300)]
    cand = np.array(flips[:200])
    query = M.PatchSet(M.Patches(*(np.array(flips[200:]),) * 3))
    want = M.best_iou(query, M.PatchSet(M.Patches(cand, cand, cand)))
    for t, block in ((0.95, 7), (0.98, 32), (0.95, 1000)):
        got = M.best_iou_above(query, M.SizeSortedPatches(cand), threshold=t, block=block)
        above = want >= t
        assert 10 < above.sum() < len(want)  # both sides are exercised
        np.testing.assert_allclose(got[above], want[above], atol=1e-6)
        assert np.all(got[~above] <= want[~above] + 1e-6) and np.all(got[~above] < t)


def test_best_iou_above_with_sizes_spread_wide_and_odd_rows(rng):
    # nested patches: IoU between two is the ratio of their sizes, so the band decides it all
    order = rng.permutation(8**3)
    nested = np.zeros((120, 8**3), bool)
    for i, k in enumerate(np.linspace(0, 8**3, 120).astype(int)):
        nested[i, order[:k]] = True
    cand = nested[::2]
    rows = np.concatenate([nested[1::2], nested[1::2][:5], nested[:1]])  # duplicates, empty
    query = M.PatchSet(M.Patches(rows, rows, rows))
    want = M.best_iou(query, M.PatchSet(M.Patches(cand, cand, cand)))
    for t, block in ((0.95, 3), (0.98, 1), (0.95, 64)):
        got = M.best_iou_above(query, M.SizeSortedPatches(cand), threshold=t, block=block)
        above = want >= t
        assert 10 < above.sum() < len(want)
        np.testing.assert_allclose(got[above], want[above], atol=1e-6)
        assert np.all(got[~above] <= want[~above] + 1e-6)
    none = M.SizeSortedPatches(np.zeros((0, 8**3), bool))
    assert M.best_iou_above(query, none).tolist() == [0.0] * len(rows)


def test_surface_patch_rows_are_every_distinct_surface_patch(rng):
    occ = np.zeros((20, 20, 20), bool)
    occ[3:17, 0:12, 4:15] = rng.random((14, 12, 11)) < 0.8
    rows = M.surface_patch_rows(occ, size=6, chunk=50)
    every = M.cut_patches(occ, np.argwhere(surface_voxels(occ)), 6).occupancy
    assert {r.tobytes() for r in rows} == {r.tobytes() for r in every}
    assert len(rows) == len({r.tobytes() for r in rows})
    assert M.surface_patch_rows(np.zeros((8, 8, 8), bool), size=6).shape == (0, 216)


def test_wall_normals_tell_walls_from_roofs():
    occ = _box((40, 40, 40), (8, 0, 8), (32, 24, 32))
    points = np.array([[8, 12, 20], [31, 12, 20], [20, 12, 8], [20, 23, 20], [8, 23, 8]])
    # two x walls and a z wall at mid-height; the roof's middle; a roof corner (diagonal)
    assert M.wall_normals(occ, points).tolist() == [True, True, True, False, False]
    walls = M.wall_points(occ)
    assert walls[8, 12, 20] and not walls[20, 23, 20] and not walls[20, 12, 20]


def _grooved(coarse: np.ndarray, vertical: bool) -> np.ndarray:
    """Nearest upsampling with 1-voxel grooves every 4 voxels in its skin: horizontal ones
    (y % 4 == 1), or vertical ones ((x + z) % 4 == 1) on every wall."""
    fine = upsample_nearest(coarse, 8)
    x, y, z = np.indices(fine.shape)
    groove = ((x + z) % 4 == 1) if vertical else (y % 4 == 1)
    return fine & ~(M.edges(fine) & groove)


@pytest.fixture(scope="module")
def grooved_styles():
    coarse = _box((4, 4, 4), (1, 0, 1), (3, 3, 3))
    return coarse, [upsample_nearest(coarse, 8), _grooved(coarse, False),
                    _grooved(coarse, True)]


def test_an_output_equal_to_a_style_matches_it_everywhere(grooved_styles):
    coarse, styles = grooved_styles
    bank = M.StylePatchBank(styles, n_candidates=10_000, size=8)  # every surface voxel
    scores = M.score_patches(styles[1], bank, n_patches=300, n_facade=200)
    assert len(scores.iou) == 300 and len(scores.facade_iou) == 200
    assert M.lp_score(scores.iou) == 1.0 and M.lp_score(scores.fscore) == 1.0
    assert M.match_counts(scores.iou)[1] == 300
    assert M.lp_score(scores.facade_iou, M.FACADE_THRESHOLD) == 1.0
    # every facade patch has a groove, so no plain wall is within 0.98 of it
    assert M.facade_detail_score(scores) == 1.0
    assert M.match_counts(scores.facade_iou, M.FACADE_THRESHOLD).tolist() == [0, 200, 0]
    plain = M.score_patches(styles[0], bank, n_patches=300, n_facade=200)
    assert M.match_counts(plain.iou)[0] == 300
    assert plain.facade_plain.min() == 1.0 and M.facade_detail_score(plain) == 0.0
    # a flat wall is within 0.95 of a horizontally grooved one here and there, never of a
    # vertically grooved one, and never within 0.98
    assert 0 < M.match_counts(plain.iou)[1] < 300 and M.match_counts(plain.iou)[2] == 0
    assert M.match_counts(plain.facade_iou, M.FACADE_THRESHOLD).tolist() == [200, 0, 0]
    # walls that moved are still plain: the coarse input grown by a voxel adds no detail
    grown = upsample_nearest(dilate(coarse, 1), 8)
    assert M.facade_detail_score(M.score_patches(grown, bank, 300, 200)) == 0.0


def test_score_patches_is_seeded_and_handles_an_empty_output(grooved_styles):
    _, styles = grooved_styles
    bank = M.StylePatchBank(styles, n_candidates=50, size=8, seed=1)
    a = M.score_patches(styles[2], bank, n_patches=40, n_facade=40, seed=5)
    b = M.score_patches(styles[2], bank, n_patches=40, n_facade=40, seed=5)
    np.testing.assert_array_equal(a.iou, b.iou)
    empty = M.score_patches(np.zeros_like(styles[0]), bank)
    assert empty.iou.shape == (0, 3) and M.lp_score(empty.iou) == 0.0
    assert M.facade_detail_score(empty) == 0.0


def test_lp_score_and_match_counts_on_given_scores():
    best = np.array([[0.99, 0.2], [0.5, 0.96], [0.9, 0.94], [0.97, 0.97]])
    assert M.lp_score(best) == pytest.approx(3 / 4)
    assert M.lp_score(best, 0.98) == pytest.approx(1 / 4)
    assert M.match_counts(best).tolist() == [2, 2]


def test_diversity_subtracts_the_mean_over_outputs():
    # style 0 matches everything; without the mean, outputs 1 and 2 would pick it
    counts = np.array([[9, 2, 2], [9, 6, 2], [9, 2, 6]])
    assert M.diversity(counts).tolist() == [True, True, True]
    assert M.diversity(np.array([[5, 1], [1, 5]])).tolist() == [True, True]
    assert M.diversity(np.array([[5, 1], [5, 1]])).tolist() == [False, False]  # one pattern
    assert M.diversity(np.array([[1, 5], [5, 1]])).tolist() == [False, False]  # swapped
    assert M.diversity(np.array([[4, 4], [2, 2]])).tolist() == [False, False]  # ties
    with pytest.raises(GridError):
        M.diversity(np.ones((2, 3)))


def test_diversity_nearest_names_the_style_an_output_looks_most_like():
    counts = np.array([[9, 2, 2], [9, 6, 2], [9, 2, 6]])
    assert M.diversity_nearest(counts).tolist() == [0, 1, 2]
    assert M.diversity_nearest(np.array([[1, 5], [5, 1]])).tolist() == [1, 0]  # swapped
    with pytest.raises(GridError):
        M.diversity_nearest(np.ones((2, 3)))


# ----- paired with ground truth ---------------------------------------------------------------


def test_detail_precision_and_recall_with_known_detail_sets():
    coarse = _box((2, 2, 2), (0, 0, 0), (1, 1, 1))
    up = upsample_nearest(coarse, 4)  # a 4^3 cube in an 8^3 grid: 64 voxels
    gt = up.copy()
    added = [(5, 0, 0), (6, 0, 0), (7, 0, 0), (5, 1, 0)]
    carved = [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)]
    for v in added:
        gt[v] = True
    for v in carved:
        gt[v] = False
    out = up.copy()
    out[5, 0, 0] = out[6, 0, 0] = True  # two of the added voxels
    out[0, 3, 3] = False  # a wrong carve
    s = M.detail_scores(out, gt, coarse)
    assert s.recall == pytest.approx(2 / 8)
    assert s.precision == pytest.approx(2 / 3)
    assert s.iou == pytest.approx(M.iou(out, gt))
    assert (s.added_precision, s.added_recall) == (1.0, 0.5)  # both additions are right
    assert (s.carved_precision, s.carved_recall) == (0.0, 0.0)  # the one carve is wrong
    out[1, 0, 0] = False  # one of the truth's carves
    s = M.detail_scores(out, gt, coarse)
    assert (s.carved_precision, s.carved_recall) == (0.5, 0.25)
    assert (s.precision, s.recall) == (pytest.approx(3 / 4), pytest.approx(3 / 8))
    perfect = M.detail_scores(gt, gt, coarse)
    assert (perfect.iou, perfect.precision, perfect.recall) == (1.0, 1.0, 1.0)
    plain = M.detail_scores(up, gt, coarse)
    assert (plain.precision, plain.recall) == (0.0, 0.0)
    assert (plain.added_precision, plain.carved_recall) == (0.0, 0.0)
    d = M.detail_voxels(out, gt, coarse)
    assert d.gt_added.sum() == d.gt_carved.sum() == 4
    assert d.out_added.sum() == d.out_carved.sum() == 2
    assert not (d.out_added & up).any() and (d.out_carved <= up).all()
    assert plain.iou == pytest.approx(60 / 68)


def test_style_detail_scores_count_only_what_sets_the_style_apart():
    gt = np.zeros((4, 4, 4), bool)
    gt[:2] = True  # shared with every other style
    gt[3, 0, 0] = gt[3, 0, 1] = True  # this style's own
    others = np.zeros((4, 4, 4), np.int16)
    others[:2] = 3  # all three other truths fill the shared half
    others[2, 0, 0] = 2  # two of three fill a voxel that this style leaves empty
    others[3, 3, 3] = 1  # one of three: not the majority
    assert M.style_detail_scores(gt, gt, others, 3) == (1.0, 1.0)
    reference = others * 2 > 3
    assert M.style_detail_scores(reference, gt, others, 3) == (0.0, 0.0)  # the others' own
    out = reference.copy()
    out[3, 0, 0] = True  # one of the style's two voxels
    out[1, 1, 1] = False  # a carve no truth has
    assert M.style_detail_scores(out, gt, others, 3) == (pytest.approx(1 / 2),
                                                         pytest.approx(1 / 3))
    out[2, 0, 0] = False  # leaves out what the others have and this style lacks: a hit
    assert M.style_detail_scores(out, gt, others, 3) == (pytest.approx(2 / 3),
                                                         pytest.approx(2 / 3))
    with pytest.raises(ValueError, match="other style"):
        M.style_detail_scores(out, gt, others, 0)


# ----- texture --------------------------------------------------------------------------------


def test_color_histograms_and_their_distances():
    red = np.tile([[250, 10, 10]], (6, 1)).astype(np.uint8)
    blue = np.tile([[10, 10, 250]], (2, 1)).astype(np.uint8)
    h = M.color_histogram(np.concatenate([red, blue]), bins=4)
    assert h.shape == (64,) and h.sum() == pytest.approx(1.0)
    assert h[(3 * 4 + 0) * 4 + 0] == pytest.approx(0.75)  # red: bins (3, 0, 0)
    assert h[(0 * 4 + 0) * 4 + 3] == pytest.approx(0.25)
    hr, hb = M.color_histogram(red, 4), M.color_histogram(blue, 4)
    d = M.histogram_distances(np.stack([hr, hb]), np.stack([hr, hb, h]))
    np.testing.assert_allclose(d, [[0, 1, 0.25], [1, 0, 0.75]])
    assert M.color_histogram(np.zeros((0, 3), np.uint8)).sum() == 0


def test_color_scores_tell_a_washed_out_texture_from_a_faithful_one():
    gt = np.zeros((8, 8, 8), bool)
    gt[2:6, 0:6, 2:6] = True
    x = np.indices(gt.shape)[0]
    truth = np.zeros((*gt.shape, 3), np.uint8)
    truth[x % 2 == 0] = (200, 100, 50)  # stripes along x
    truth[x % 2 == 1] = (100, 100, 150)
    same = M.color_scores(gt, truth, gt, truth)
    assert same.error == 0.0 and same.contrast == 1.0
    flat = np.broadcast_to(np.array([150, 100, 100], np.uint8), truth.shape)
    washed = M.color_scores(gt, flat, gt, truth)
    assert washed.contrast == 0.0
    assert washed.error == pytest.approx((50 + 0 + 50) / 3 / 255)
    half = ((truth.astype(int) + flat) // 2).astype(np.uint8)  # halfway to the flat colour
    assert M.color_scores(gt, half, gt, truth).contrast == pytest.approx(0.5)
    # only the truth's surface voxels that the output fills count: a missing half is not an error
    part = gt.copy()
    part[:, 3:] = False
    assert M.color_scores(part, truth, gt, truth).error == 0.0
    nothing = M.color_scores(np.zeros_like(gt), truth, gt, truth)
    assert nothing.error == 1.0 and nothing.contrast == 0.0
    with pytest.raises(GridError, match="out_colors"):
        M.color_scores(gt, truth[:4], gt, truth)


def test_a_palette_finds_the_main_colours_and_their_shares():
    rng = np.random.default_rng(0)
    brick = np.array([150, 60, 50]) + rng.integers(-8, 9, (300, 3))  # 30%, with noise
    cream = np.array([225, 210, 180]) + rng.integers(-8, 9, (700, 3))
    colors = np.concatenate([brick, cream]).astype(np.uint8)
    palette = M.color_palette(colors, size=2)
    order = np.argsort(palette.shares)
    np.testing.assert_allclose(palette.shares[order], [0.3, 0.7])
    np.testing.assert_allclose(palette.colors[order], [[150, 60, 50], [225, 210, 180]], atol=2)
    again = M.color_palette(colors[::-1], size=2)  # deterministic, whatever the order
    np.testing.assert_allclose(again.shares[np.argsort(again.shares)], palette.shares[order])
    np.testing.assert_allclose(again.colors[np.argsort(again.shares)], palette.colors[order])
    creams = M.color_palette(colors[300:], size=8)  # one colour with noise, split up
    assert creams.shares.sum() == pytest.approx(1.0)
    assert np.abs(creams.colors - [225, 210, 180]).max() <= 8
    empty = M.color_palette(np.zeros((0, 3), np.uint8))
    assert empty.colors.shape == (0, 3) and empty.shares.sum() == 0
    with pytest.raises(GridError, match="color_palette"):
        M.color_palette(colors[:, :2])
    with pytest.raises(GridError, match="uint8"):
        M.color_palette(colors / 255.0)  # colours in [0, 1] would all be one black
    with pytest.raises(GridError, match="size"):
        M.color_palette(colors, size=0)


def _recall(out, gt, palette=None) -> float:
    return M.palette_missing(out, gt, palette).recall


def test_palette_recall_names_a_lost_colour():
    brick, cream = (150, 60, 50), (225, 210, 180)
    truth = np.array([brick] * 30 + [cream] * 70, np.uint8)
    lost = M.palette_missing(np.array([cream] * 50, np.uint8), truth)
    np.testing.assert_allclose(lost.colors[lost.lost.argmax()], brick)
    assert lost.lost.max() == pytest.approx(0.3)
    assert _recall(truth, truth) == 1.0
    assert _recall(np.array([cream] * 50, np.uint8), truth) == pytest.approx(0.7)
    assert _recall(np.array([brick] * 50, np.uint8), truth) == pytest.approx(0.3)
    # half the truth's share earns full credit, less earns its part; a colour within the
    # radius counts as the same
    some = np.array([brick] * 15 + [cream] * 85, np.uint8)
    assert _recall(some, truth) == 1.0
    scarce = np.array([brick] * 6 + [cream] * 94, np.uint8)
    assert _recall(scarce, truth) == pytest.approx(0.7 + 0.3 * (2 * 6 / 30))
    shaded = (truth.astype(int) + [20, -20, 20]).astype(np.uint8)  # 35 apart: within 48
    assert _recall(shaded, truth) == 1.0
    assert _recall((truth.astype(int) // 2).astype(np.uint8), truth) == 0.0
    assert _recall(np.zeros((0, 3), np.uint8), truth) == 0.0
    # a colour split into two close clusters is not half missing
    two = M.Palette(np.array([[215, 210, 180], [235, 210, 180]], float), np.array([0.5, 0.5]))
    assert _recall(np.array([(215, 210, 180)] * 10, np.uint8),
                   np.array([(215, 210, 180), (235, 210, 180)] * 5, np.uint8), two) == 1.0


def test_palette_recall_leaves_out_a_colour_no_truth_voxel_has():
    # half black, half light grey: a cluster at their mean has no truth voxel within 48, so it
    # is left out instead of being recalled for free
    truth = np.array([(0, 0, 0)] * 50 + [(200, 200, 200)] * 50, np.uint8)
    blend = M.Palette(np.array([[0, 0, 0], [100, 100, 100]], float), np.array([0.25, 0.75]))
    black = np.array([(0, 0, 0)] * 10, np.uint8)
    assert _recall(black, truth, blend) == 1.0
    assert _recall(np.array([(200, 200, 200)] * 10, np.uint8), truth, blend) == 0.0
    np.testing.assert_allclose(M.palette_missing(black, truth, blend).colors, [[0, 0, 0]])
    one = M.color_palette(truth, size=1)  # the same blend, k-means' own
    with pytest.raises(GridError, match="no colour of the truth's palette"):
        M.palette_missing(black, truth, one)
    with pytest.raises(GridError, match="empty or scattered"):
        M.palette_missing(black, np.zeros((0, 3), np.uint8))
