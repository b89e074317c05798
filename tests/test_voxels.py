import itertools

import numpy as np
import pytest
from scipy import ndimage

from shaddr_core import voxels
from shaddr_core.errors import GridError


def test_downsample_max_matches_blockwise_max(rng):
    grid = rng.integers(0, 255, (4, 6, 8), dtype=np.uint8)
    out = voxels.downsample_max(grid, 2)
    assert out.shape == (2, 3, 4) and out.dtype == np.uint8
    for i, j, k in itertools.product(range(2), range(3), range(4)):
        assert out[i, j, k] == grid[2 * i : 2 * i + 2, 2 * j : 2 * j + 2, 2 * k : 2 * k + 2].max()


def test_downsample_max_pools_colour_grids_per_channel(rng):
    colors = rng.integers(0, 255, (8, 8, 8, 3), dtype=np.uint8)
    out = voxels.downsample_max(colors, 8)
    assert out.shape == (1, 1, 1, 3)
    np.testing.assert_array_equal(out[0, 0, 0], colors.reshape(-1, 3).max(axis=0))


def test_downsample_max_rejects_indivisible_sides():
    with pytest.raises(GridError, match=r"divisible by 8, got shape \(16, 16, 12\)"):
        voxels.downsample_max(np.zeros((16, 16, 12), bool), 8)
    with pytest.raises(GridError, match="positive integer"):
        voxels.downsample_max(np.zeros((4, 4, 4)), 0)
    with pytest.raises(GridError, match=r"3 or more dimensions, got shape \(4, 4\)"):
        voxels.downsample_max(np.zeros((4, 4)), 2)


def test_upsample_nearest_repeats_and_inverts_downsample(random_grid):
    grid = random_grid((3, 4, 5))
    up = voxels.upsample_nearest(grid, 4)
    assert up.shape == (12, 16, 20) and up.dtype == np.bool_
    idx = np.indices(up.shape) // 4
    np.testing.assert_array_equal(up, grid[idx[0], idx[1], idx[2]])
    np.testing.assert_array_equal(voxels.downsample_max(up, 4), grid)


def test_upsample_nearest_returns_a_new_writable_array(random_grid):
    grid = random_grid((2, 3, 4))
    for factor in (1, 2):
        up = voxels.upsample_nearest(grid, factor)
        assert up.flags.writeable and not np.shares_memory(up, grid)


def test_upsample_nearest_keeps_trailing_channels(rng):
    colors = rng.integers(0, 255, (2, 2, 2, 3), dtype=np.uint8)
    up = voxels.upsample_nearest(colors, 2)
    assert up.shape == (4, 4, 4, 3)
    np.testing.assert_array_equal(up[3, 2, 1], colors[1, 1, 0])


@pytest.mark.parametrize("radius", [1, 2])
def test_dilate_grows_a_voxel_into_a_cube(radius):
    grid = np.zeros((9, 9, 9), bool)
    grid[4, 4, 4] = True
    out = voxels.dilate(grid, radius)
    assert out.dtype == np.bool_
    lo, hi = 4 - radius, 5 + radius
    assert out[lo:hi, lo:hi, lo:hi].all()
    assert out.sum() == (2 * radius + 1) ** 3


def test_dilate_clips_at_the_border_and_radius_zero_copies():
    grid = np.zeros((5, 5, 5), bool)
    grid[0, 0, 0] = True
    assert voxels.dilate(grid, 1).sum() == 8
    same = voxels.dilate(grid, 0)
    assert same is not grid and np.array_equal(same, grid)
    with pytest.raises(GridError, match="radius"):
        voxels.dilate(grid, -1)


def test_bounding_box_is_tight(random_grid):
    grid = np.zeros((10, 11, 12), bool)
    grid[2:5, 3:9, 7:8] = random_grid((3, 6, 1), density=0.9)
    grid[2, 3, 7] = grid[4, 8, 7] = True
    lo, hi = voxels.bounding_box(grid)
    points = np.argwhere(grid)
    np.testing.assert_array_equal(lo, points.min(axis=0))
    np.testing.assert_array_equal(hi, points.max(axis=0) + 1)


def test_bounding_box_of_empty_grid_raises():
    with pytest.raises(GridError, match=r"empty \(3, 3, 3\) grid"):
        voxels.bounding_box(np.zeros((3, 3, 3), bool))


def test_ground_row_is_the_lowest_occupied_row_along_y(random_grid):
    grid = np.zeros((6, 7, 8), bool)
    assert voxels.ground_row(grid) == 0  # nothing stands anywhere
    grid[5, 4, 7] = True
    grid[0, 6, 0] = True
    assert voxels.ground_row(grid) == 4
    sparse = random_grid((5, 9, 4), density=0.02, seed=3)
    assert voxels.ground_row(sparse) == voxels.bounding_box(sparse)[0][1] > 0


def test_crop_box_pads_with_zeros_outside_and_paste_inverts(random_grid):
    grid = random_grid((6, 7, 8), density=0.6)
    lo, hi = np.array([0, 2, 5]), np.array([3, 7, 8])
    block, offset = voxels.crop_box(grid, lo, hi, pad=2)
    assert block.shape == (7, 9, 7)
    np.testing.assert_array_equal(offset, lo - 2)
    for b in np.ndindex(block.shape):
        g = np.array(b) + offset
        inside = np.all(g >= 0) and np.all(g < grid.shape)
        assert block[b] == (grid[tuple(g)] if inside else False)
    back = voxels.paste(np.zeros_like(grid), block, offset)
    box = tuple(slice(max(a - 2, 0), b + 2) for a, b in zip(lo, hi, strict=True))
    np.testing.assert_array_equal(back[box], grid[box])
    assert not back[:, :, :3].any()  # z below lo - pad stays empty


def test_crop_box_keeps_colour_channels(rng):
    colors = rng.integers(1, 255, (4, 4, 4, 3), dtype=np.uint8)
    block, offset = voxels.crop_box(colors, [1, 1, 1], [3, 3, 3], pad=1)
    np.testing.assert_array_equal(block, colors)
    np.testing.assert_array_equal(offset, [0, 0, 0])


def test_paste_clips_to_the_target():
    target = np.zeros((4, 4, 4), np.uint8)
    block = np.full((3, 3, 3), 7, np.uint8)
    voxels.paste(target, block, [-1, 2, 3])
    assert target.sum() == 7 * 2 * 2 * 1
    assert target[0:2, 2:4, 3].min() == 7
    voxels.paste(target, block, [10, 0, 0])  # entirely outside: no change, no error
    assert target.sum() == 28


def _volume_cost(sizes: np.ndarray) -> np.ndarray:
    """A box's voxels plus a fixed price per box."""
    return np.prod(sizes, axis=-1) + 20.0


def _coverage(shape, boxes) -> np.ndarray:
    """How many of ``boxes`` hold each voxel."""
    count = np.zeros(shape, int)
    for lo, hi in boxes:
        count[tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))] += 1
    return count


def test_split_boxes_cuts_the_space_between_two_blocks_and_keeps_a_solid_one():
    grid = np.zeros((20, 12, 16), bool)
    grid[1:4, 2:5, 3:6] = True
    grid[15:19, 6:10, 10:15] = True
    boxes = voxels.split_boxes(grid, _volume_cost)
    assert sorted((lo.tolist(), hi.tolist()) for lo, hi in boxes) == [
        ([1, 2, 3], [4, 5, 6]), ([15, 6, 10], [19, 10, 15])]
    solid = np.zeros((8, 8, 8), bool)
    solid[2:7, 1:5, 0:8] = True
    [(lo, hi)] = voxels.split_boxes(solid, _volume_cost)
    assert lo.tolist() == [2, 1, 0] and hi.tolist() == [7, 5, 8]
    assert voxels.split_boxes(np.zeros((4, 4, 4)), _volume_cost) == []


def test_split_boxes_weighs_each_half_shrunk_across_the_cut():
    # an L: a cut pays only because each half then loses the other arm's width
    grid = np.zeros((12, 12, 2), bool)
    grid[0:10, 0:2] = True
    grid[10:12, :] = True
    boxes = voxels.split_boxes(grid, _volume_cost)
    assert len(boxes) == 2
    assert sum(np.prod(hi - lo) for lo, hi in boxes) == grid.sum()  # no empty voxel in a box


def test_split_boxes_covers_every_voxel_once_at_no_more_than_the_bounding_box(rng):
    for trial in range(20):
        grid = ndimage.binary_dilation(rng.random((14, 10, 12)) < 0.01, iterations=trial % 3)
        if not grid.any():
            continue
        boxes = voxels.split_boxes(grid, _volume_cost)
        count = _coverage(grid.shape, boxes)
        assert count.max() == 1 and (count[grid] == 1).all()
        for lo, hi in boxes:  # each box is tight around voxels of its own
            box = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
            inner = voxels.bounding_box(grid[box])
            assert inner[0].tolist() == [0, 0, 0] and inner[1].tolist() == (hi - lo).tolist()
        lo, hi = voxels.bounding_box(grid)
        total = sum(_volume_cost(np.asarray(h - lo_)) for lo_, h in boxes)
        assert total <= _volume_cost(hi - lo)


def test_gaussian_smooth_float32_mass_and_zero_outside():
    grid = np.zeros((15, 15, 15), bool)
    grid[7, 7, 7] = True
    out = voxels.gaussian_smooth(grid, 1.0)
    assert out.dtype == np.float32
    assert out.sum() == pytest.approx(1.0, abs=1e-4)
    assert out[7, 7, 7] == out.max() and out[6, 7, 7] == pytest.approx(out[8, 7, 7])
    edge = np.zeros((15, 15, 15), bool)
    edge[0, 7, 7] = True
    assert voxels.gaussian_smooth(edge, 1.0).sum() < 0.75  # mass leaves: outside is empty


def test_take_half_and_mirror_half_are_inverse_on_symmetric_grids(random_grid):
    half = random_grid((4, 5, 3))
    full = voxels.mirror_half(half)
    assert full.shape == (4, 5, 6)
    np.testing.assert_array_equal(full, full[:, :, ::-1])
    np.testing.assert_array_equal(voxels.take_half(full), half)
    np.testing.assert_array_equal(full[:, :, 3:], half)  # the kept half is the upper one


def test_mirror_half_on_other_axes_and_colour_grids(rng):
    colors = rng.integers(0, 255, (2, 3, 4, 3), dtype=np.uint8)
    full = voxels.mirror_half(colors, axis=0)
    assert full.shape == (4, 3, 4, 3)
    np.testing.assert_array_equal(full[0], colors[1])
    with pytest.raises(GridError, match="even side along axis 2"):
        voxels.take_half(np.zeros((4, 4, 5)))
    with pytest.raises(GridError, match="axis"):
        voxels.mirror_half(colors, axis=3)


def test_surface_voxels_of_a_cube_and_a_full_grid():
    grid = np.zeros((7, 7, 7), bool)
    grid[1:6, 1:6, 1:6] = True
    surface = voxels.surface_voxels(grid)
    assert surface.sum() == 5**3 - 3**3
    assert not surface[2:5, 2:5, 2:5].any()
    full = np.ones((4, 4, 4), bool)
    assert voxels.surface_voxels(full).sum() == 4**3 - 2**3  # outside the grid is empty


def test_surface_voxels_match_erosion_with_a_6_neighbourhood(random_grid):
    grid = random_grid((9, 10, 11), density=0.7)
    cross = ndimage.generate_binary_structure(3, 1)
    expected = grid & ~ndimage.binary_erosion(grid, cross, border_value=0)
    np.testing.assert_array_equal(voxels.surface_voxels(grid), expected)


def test_fill_nearest_colors_takes_a_nearest_surface_colour(random_grid):
    surface = np.zeros((9, 10, 11), bool)
    surface[2:7, 3:8, 1:9] = random_grid((5, 5, 8), density=0.1, seed=3)
    surface[2, 3, 1] = surface[6, 7, 8] = True  # the box is [2:7, 3:8, 1:9]
    points = np.argwhere(surface)
    colors = np.zeros((9, 10, 11, 3), np.int32)
    colors[surface] = np.arange(len(points))[:, None] * [1, 2, 3]  # a unique colour each
    out = voxels.fill_nearest_colors(surface, colors)
    assert out.dtype == colors.dtype
    np.testing.assert_array_equal(out[surface], colors[surface])
    lo, hi = np.array([2, 3, 1]), np.array([7, 8, 9])
    for v in np.ndindex(surface.shape):
        inside = np.clip(v, lo, hi - 1)  # outside the box: the colour of the nearest box voxel
        dist = np.linalg.norm(points - inside, axis=1)
        chosen = out[v][0]
        assert dist[chosen] == pytest.approx(dist.min())
        if tuple(inside) != v:
            np.testing.assert_array_equal(out[v], out[tuple(inside)])


def test_fill_nearest_colors_rejects_bad_input():
    with pytest.raises(GridError, match="at least one surface voxel"):
        voxels.fill_nearest_colors(np.zeros((3, 3, 3), bool), np.zeros((3, 3, 3, 3)))
    with pytest.raises(GridError, match=r"got \(3, 3, 2, 3\)"):
        voxels.fill_nearest_colors(np.ones((3, 3, 3), bool), np.zeros((3, 3, 2, 3)))


def test_dilate_works_on_2d_image_masks():
    image = np.zeros((5, 6), bool)
    image[2, 3] = True
    out = voxels.dilate(image, 1)
    assert out.sum() == 9 and out[1:4, 2:5].all()
    with pytest.raises(GridError, match="2-d or 3-d"):
        voxels.dilate(np.zeros(4), 1)
