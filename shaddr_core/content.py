"""Content shapes: deterministic coarse 32^3 buildings, each with a ground truth in every style.

Content shape ``index`` of a seed is massing ``index // 4`` (``footprints.random_massing`` from
``numpy.random.default_rng([seed, index // 4])``) turned ``index % 4`` quarter turns about the
vertical y axis, as the paper augments its 600 Houses3K buildings into 2400. Its coarse grid is
the massing's plain solid made at the fine resolution and max-pooled by 8. The split is fixed
per massing (all four turns of a building fall on the same side), about ``TEST_SHARE`` test.

Because massing and style are kept apart, ``ground_truth`` rebuilds what any content shape
looks like in any style, turned the same way: paired ground truth for evaluation, regenerated
on demand instead of stored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shaddr_core.procedural.build import build
from shaddr_core.procedural.catalog import STYLES
from shaddr_core.procedural.footprints import random_massing
from shaddr_core.procedural.massing import COARSE, Massing, envelope
from shaddr_core.procedural.style import StyleSpec
from shaddr_core.shapes import StyleShape
from shaddr_core.voxels import downsample_max

ROTATIONS = 4
"""Quarter turns per massing."""
TEST_SHARE = 0.2
FINE = 256
"""Resolution the coarse grids are made at (8 x 32)."""


@dataclass(frozen=True)
class ContentItem:
    """One content shape: which massing, how it is turned, and its split."""

    seed: int
    index: int
    massing_index: int
    rotation: int
    """Quarter turns about +y (numpy.rot90 over the x and z axes)."""
    split: str
    massing: Massing


def split_of(seed: int, massing_index: int) -> str:
    """'test' for about TEST_SHARE of the massings of a seed, else 'train' (fixed per seed)."""
    draw = np.random.default_rng([seed, massing_index, 1]).random()
    return "test" if draw < TEST_SHARE else "train"


def content_item(seed: int, index: int) -> ContentItem:
    """Content shape ``index`` of ``seed``."""
    if index < 0:
        raise ValueError(f"index: expected >= 0, got {index}")
    m = index // ROTATIONS
    massing = random_massing(np.random.default_rng([seed, m]))
    return ContentItem(seed, index, m, index % ROTATIONS, split_of(seed, m), massing)


def rotate_y(grid: np.ndarray, quarter_turns: int) -> np.ndarray:
    """``grid`` (X, Y, Z, ...) turned about the vertical y axis by quarter turns."""
    return np.ascontiguousarray(np.rot90(grid, quarter_turns % 4, axes=(0, 2)))


def massing_coarse(massing: Massing, fine: int = FINE) -> np.ndarray:
    """The massing's solid made at ``fine`` and max-pooled to (32, 32, 32) bool (unturned)."""
    return downsample_max(envelope(massing, fine), fine // COARSE)


def coarse_shape(item: ContentItem, fine: int = FINE) -> np.ndarray:
    """The content shape: (32, 32, 32) bool, [x, y, z] with y up, standing on y = 0."""
    return rotate_y(massing_coarse(item.massing, fine), item.rotation)


def ground_truth(item: ContentItem, style: StyleSpec | str,
                 resolution: int = FINE) -> StyleShape:
    """What the content shape looks like built in ``style`` (a StyleSpec or a bundled name)."""
    spec = STYLES[style] if isinstance(style, str) else style
    shape = build(item.massing, spec, resolution)
    return StyleShape(
        f"{spec.name}-{item.seed}-{item.index}",
        rotate_y(shape.occupancy, item.rotation),
        rotate_y(shape.colors, item.rotation),
        {**shape.meta, "seed": item.seed, "index": item.index, "rotation": item.rotation},
    )
