"""The generator and discriminator masks of ShaDDR (after DECOR-GAN), from a coarse grid.

Both masks come from coarse occupancy: a content shape's own grid, or a style shape's fine grid
max-pooled to the coarse resolution (``voxels.downsample_max``).

- Generator mask: the coarse grid dilated by one voxel (3^3 cube) and nearest-upsampled to the
  output size. The generator's output is multiplied by it, so voxels far from the content stay
  empty while the surface may move by up to one coarse voxel.
- Discriminator mask: which discriminator outputs count in the loss (3-d for the geometry
  discriminators; 2-d, from a rendered alpha image, for the texture discriminators). The
  discriminators are valid (unpadded) convolutions, so their output grid is smaller than their
  input and shifted; cropping the coarse grid by a margin and nearest-upsampling it to the
  output size lines each output up with the coarse voxel under the centre of its receptive
  field. For the paper's "rf18" discriminator (k4 s1, k3 s2, 3 x k3, 1x1; receptive field 18,
  stride 2) on a 32^3 -> 256^3 building: the 256^3 input gives 120^3 outputs = 4 (32 - 2 * 1),
  margin 1; the 128^3 input gives 56^3 = 2 (32 - 2 * 2), margin 2. At the large resolution
  the mask is also dilated by a 3^3 cube, so patches just outside the coarse surface are
  judged too.
"""

from __future__ import annotations

import numpy as np

from shaddr_core.errors import GridError
from shaddr_core.voxels import dilate, upsample_nearest


def _coarse_bool(coarse: np.ndarray, ndims: tuple[int, ...] = (3,)) -> np.ndarray:
    coarse = np.asanyarray(coarse)
    if coarse.ndim not in ndims:
        want = " or ".join(f"{n}-d" for n in ndims)
        raise GridError(f"coarse: expected a {want} array, got shape {coarse.shape}")
    return coarse != 0


def generator_mask(coarse: np.ndarray, factor: int) -> np.ndarray:
    """Where the generator may put matter: ``coarse`` dilated by one voxel, upsampled.

    coarse : (x, y, z) bool
    factor : output side / coarse side (8 for K, 4 for K/2)
    returns : (f x, f y, f z) bool
    """
    return upsample_nearest(dilate(_coarse_bool(coarse), 1), factor)


def resize_nearest(grid: np.ndarray, out_shape: tuple[int, ...]) -> np.ndarray:
    """Nearest-neighbour resize to any shape (``torch``'s ``mode="nearest"``).

    Output index ``i`` reads input index ``floor(i * in / out)``; for an integer ratio this is
    ``voxels.upsample_nearest``.

    grid : (x, y, z) or (h, w), any dtype
    returns : out_shape (as many dimensions as grid), same dtype
    """
    grid = np.asanyarray(grid)
    if len(out_shape) != grid.ndim or min(out_shape) < 1:
        raise GridError(
            f"resize_nearest: expected a positive {grid.ndim}-d shape, "
            f"got {grid.shape} -> {tuple(out_shape)}"
        )
    index = [(np.arange(o) * s) // o for s, o in zip(grid.shape, out_shape, strict=True)]
    return grid[np.ix_(*index)]


def discriminator_mask(
    coarse: np.ndarray,
    out_shape: tuple[int, ...],
    margin: int = 1,
    dilation: int = 0,
) -> np.ndarray:
    """Which discriminator outputs enter the loss (see the module docstring).

    coarse : (x, y, z) bool, the coarse grid of the crop fed (upsampled) to the discriminator;
    or (h, w) bool, a coarse view's alpha, for a texture discriminator
    out_shape : the discriminator's output size, e.g. (120, 120, 120) for a 256^3 input
    margin : coarse voxels cut from every side before upsampling (1 at K, 2 at K/2 for rf18)
    dilation : radius of a cube dilation after upsampling (1 at K for 32^3 -> 256^3, else 0)
    returns : out_shape bool
    """
    coarse = _coarse_bool(coarse, (2, 3))
    if margin < 0 or any(s <= 2 * margin for s in coarse.shape):
        raise GridError(
            f"discriminator_mask: expected every side > 2 * margin = {2 * margin}, "
            f"got shape {coarse.shape}"
        )
    cropped = coarse[tuple(slice(margin, s - margin) for s in coarse.shape)]
    mask = resize_nearest(cropped, tuple(out_shape))
    return dilate(mask, dilation) if dilation else mask
