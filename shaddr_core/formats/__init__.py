"""Coarse shapes from and to files, whatever the format: the suffix picks the module.

``.vox`` (MagicaVoxel; labels = palette index - 1), ``.binvox`` (occupancy only) and ``.npz``
(the project's own, occupancy + optional labels + category). Style shapes and meshes have their
own functions in ``formats.npz`` and ``formats.mesh``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from shaddr_core.categories import get_category
from shaddr_core.errors import VoxelFileError
from shaddr_core.formats.binvox import read_binvox, write_binvox
from shaddr_core.formats.files import check_suffix
from shaddr_core.formats.npz import load_coarse_npz, save_coarse_npz
from shaddr_core.formats.vox import read_vox, write_vox
from shaddr_core.shapes import CoarseShape
from shaddr_core.voxels import downsample_max, paste

log = logging.getLogger(__name__)

COARSE_SUFFIXES = (".vox", ".binvox", ".npz")


def load_coarse(
    path: str | Path, category: str | None = None, allow_empty: bool = False
) -> CoarseShape:
    """Read a coarse shape from .vox, .binvox or .npz.

    Without ``category`` the grid comes as stored (a non-cubic .vox model is padded to a cube,
    see ``fit_to_side``). With it, the grid must fit the category's coarse side k: a k^3 grid
    is taken as is, a smaller one is padded, and an (n k)^3 grid (a fine binvox, say) is
    max-pooled by n; anything else is a VoxelFileError naming the file. So is an empty grid,
    unless ``allow_empty`` (the app's autosave of a fresh sculpt, say).
    """
    path = Path(path)
    check_suffix(path, COARSE_SUFFIXES)
    suffix = path.suffix.lower()
    if suffix == ".vox":
        model = read_vox(path, allow_empty)
        occupancy, labels = model.occupancy, model.labels
    elif suffix == ".binvox":
        occupancy, labels = read_binvox(path, allow_empty).occupancy, None
    else:
        shape = load_coarse_npz(path, category, allow_empty)
        occupancy, labels = shape.occupancy, shape.labels
    side = get_category(category).coarse if category else max(occupancy.shape)
    occupancy, labels = fit_to_side(path, occupancy, labels, side, category)
    return CoarseShape(occupancy, labels)


def fit_to_side(
    path: Path,
    occupancy: np.ndarray,
    labels: np.ndarray | None,
    side: int,
    category: str | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Bring a grid read from ``path`` to ``side``^3.

    occupancy : (X, Y, Z) bool; labels : (X, Y, Z) uint8 or None
    A cube of side n * side is max-pooled by n (labels too: the largest label in each block);
    a grid no larger than ``side`` is centred in x and z and stands on y = 0. Anything else
    raises VoxelFileError.
    """
    shape = occupancy.shape
    if shape == (side,) * 3:
        return occupancy, labels
    if len(set(shape)) == 1 and shape[0] % side == 0:
        factor = shape[0] // side
        log.info("%s: max-pooling the %d^3 grid by %d to %d^3", path, shape[0], factor, side)
        pooled = None if labels is None else downsample_max(labels, factor)
        return downsample_max(occupancy, factor), pooled
    if max(shape) <= side:
        offset = np.array([(side - shape[0]) // 2, 0, (side - shape[2]) // 2])
        log.info("%s: padding the %s grid to %d^3", path, "x".join(map(str, shape)), side)
        padded = paste(np.zeros((side,) * 3, bool), occupancy, offset)
        if labels is not None:
            labels = paste(np.zeros((side,) * 3, np.uint8), labels, offset)
        return padded, labels
    wanted = f"{side}^3" + (f" for category {category!r}" if category else "")
    raise VoxelFileError(
        path, f"grid is {'x'.join(map(str, shape))}, expected {wanted} (or smaller, or a "
        f"multiple of {side} on every side)"
    )


def drops_labels(path: str | Path, shape: CoarseShape) -> bool:
    """Whether saving ``shape`` to ``path`` loses style labels (.binvox has none; a shape
    whose voxels are all style 0 loses nothing)."""
    return Path(path).suffix.lower() == ".binvox" and shape.labels is not None \
        and bool(shape.labels[shape.occupancy].any())


def save_coarse(path: str | Path, shape: CoarseShape, category: str | None = None) -> None:
    """Write a coarse shape as .vox, .binvox (labels dropped) or .npz, by suffix (an empty
    grid too: read it back with ``load_coarse(..., allow_empty=True)``)."""
    path = Path(path)
    check_suffix(path, COARSE_SUFFIXES)
    suffix = path.suffix.lower()
    if suffix == ".vox":
        write_vox(path, shape.occupancy, shape.labels)
    elif suffix == ".binvox":
        if drops_labels(path, shape):
            log.warning("%s: .binvox has no labels; the style labels are not saved", path)
        write_binvox(path, shape.occupancy)
    else:
        save_coarse_npz(path, shape, category)
