import numpy as np
import pytest
import torch
from torch import nn

from shaddr_core import masks, voxels
from shaddr_core.errors import GridError


def test_generator_mask_is_the_dilated_coarse_grid_upsampled(random_grid):
    coarse = random_grid((5, 6, 7), density=0.1)
    mask = masks.generator_mask(coarse, 4)
    assert mask.shape == (20, 24, 28) and mask.dtype == np.bool_
    points = np.argwhere(coarse)
    for fine in [(0, 0, 0), (19, 23, 27), (7, 11, 13), (12, 4, 25)]:
        cell = np.array(fine) // 4
        near = np.abs(points - cell).max(axis=1) <= 1  # within the 3^3 cube
        assert mask[fine] == near.any()
    assert mask[np.nonzero(voxels.upsample_nearest(coarse, 4))].all()


@pytest.mark.parametrize("margin, out", [(1, 24), (2, 8), (1, 18)])
def test_discriminator_mask_crops_then_matches_torch_nearest(random_grid, margin, out):
    coarse = random_grid((8, 8, 8), density=0.4)
    mask = masks.discriminator_mask(coarse, (out, out, out), margin=margin)
    cropped = coarse[margin:-margin, margin:-margin, margin:-margin]
    expected = nn.functional.interpolate(
        torch.from_numpy(cropped)[None, None].float(), size=(out, out, out), mode="nearest"
    )[0, 0].numpy() > 0.5
    assert mask.dtype == np.bool_
    np.testing.assert_array_equal(mask, expected)


def test_discriminator_mask_dilation_at_the_large_resolution(random_grid):
    coarse = random_grid((8, 8, 8), density=0.2)
    plain = masks.discriminator_mask(coarse, (24, 24, 24))
    dilated = masks.discriminator_mask(coarse, (24, 24, 24), dilation=1)
    np.testing.assert_array_equal(dilated, voxels.dilate(plain, 1))
    assert dilated.sum() > plain.sum()


def _rf18(x: torch.Tensor) -> torch.Tensor:
    """The paper's rf18 discriminator layout with one channel (only shapes matter here)."""
    layers = [nn.Conv3d(1, 1, 4), nn.Conv3d(1, 1, 3, stride=2)] + [nn.Conv3d(1, 1, 3)] * 3
    for layer in layers:
        x = layer(x)
    return x


@pytest.mark.parametrize("upsample, margin", [(8, 1), (4, 2)])
def test_mask_margins_fit_the_rf18_discriminator(upsample, margin):
    k = 8
    with torch.no_grad():
        out = _rf18(torch.zeros(1, 1, *(k * upsample,) * 3)).shape[2:]
    mask = masks.discriminator_mask(np.ones((k, k, k), bool), tuple(out), margin=margin)
    assert mask.shape == tuple(out)
    scale = upsample // 2  # fine voxels per output step is 2
    assert out[0] == scale * (k - 2 * margin)
    # output j sees fine voxels [2j, 2j + 18); the voxel under its centre lies in coarse cell
    # (2j + 9) // upsample, which is the cell the mask reads for it
    for j in range(out[0]):
        assert (2 * j + 9) // upsample == margin + j // scale


def test_discriminator_mask_rejects_a_margin_that_eats_the_grid():
    with pytest.raises(GridError, match=r"> 2 \* margin = 4, got shape \(4, 8, 8\)"):
        masks.discriminator_mask(np.ones((4, 8, 8), bool), (8, 8, 8), margin=2)


def test_resize_nearest_integer_ratio_equals_upsample(random_grid):
    grid = random_grid((3, 4, 5))
    np.testing.assert_array_equal(
        masks.resize_nearest(grid, (6, 8, 10)), voxels.upsample_nearest(grid, 2)
    )
    with pytest.raises(GridError, match="positive 3-d shape"):
        masks.resize_nearest(grid, (6, 0, 10))


def test_discriminator_mask_of_a_2d_view_alpha(random_grid):
    alpha = random_grid((10, 12), density=0.5)
    mask = masks.discriminator_mask(alpha, (16, 15), margin=1, dilation=1)
    plain = nn.functional.interpolate(
        torch.from_numpy(alpha[1:-1, 1:-1])[None, None].float(), size=(16, 15), mode="nearest"
    )[0, 0].numpy() > 0.5
    grown = nn.functional.max_pool2d(torch.from_numpy(plain)[None].float(), 3, 1, 1)[0] > 0.5
    np.testing.assert_array_equal(mask, grown.numpy())
