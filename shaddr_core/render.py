"""Differentiable orthographic first-hit voxel renderer along the grid axes (torch).

Per pixel, the first voxel along the view axis whose occupancy exceeds the threshold (0.4) is
found with a max/argmax over the thresholded grid, and its colour is read from the colour grid
with a gather: gradients reach the colour grid (at the visible voxels only), never the
geometry. ``alpha`` is 1 where a ray hits something.

Grids are ``(B, C, X, Y, Z)``, y up (docs/architecture.md). Views, and how their images lie
(rows from the top of the picture, columns from its left, as a viewer sees them):

    back   looking along +x: rows = -y, columns = +z
    front  looking along -x: rows = -y, columns = -z
    top    looking along -y: rows = -x, columns = +z
    left   looking along -z: rows = -y, columns = +x
    right  looking along +z: rows = -y, columns = -x   (only for non-symmetric categories)
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from shaddr_core.surface import LEVEL

# view -> ((axis, flipped) for depth, rows, columns); axes 0, 1, 2 = x, y, z
_VIEWS: dict[str, tuple[tuple[int, bool], tuple[int, bool], tuple[int, bool]]] = {
    "back": ((0, False), (1, True), (2, False)),
    "front": ((0, True), (1, True), (2, True)),
    "top": ((1, True), (0, True), (2, False)),
    "left": ((2, True), (1, True), (0, False)),
    "right": ((2, False), (1, True), (0, True)),
}
VIEWS = tuple(_VIEWS)


def views_for(symmetric: bool) -> tuple[str, ...]:
    """The training views: all five, or four without "right" for a mirrored category."""
    return tuple(v for v in VIEWS if not (symmetric and v == "right"))


def to_view(grid: torch.Tensor, view: str) -> torch.Tensor:
    """Reorder (B, C, X, Y, Z) to (B, C, depth, rows, columns) of ``view``, flips applied."""
    if view not in _VIEWS:
        raise ValueError(f"unknown view {view!r}; known: {', '.join(VIEWS)}")
    if grid.dim() != 5:
        raise ValueError(f"expected a (B, C, X, Y, Z) grid, got {tuple(grid.shape)}")
    axes = _VIEWS[view]
    out = grid.permute(0, 1, *(2 + a for a, _ in axes))
    flips = [2 + i for i, (_, f) in enumerate(axes) if f]
    return out.flip(flips) if flips else out


class Rendered(NamedTuple):
    """One view: rgb (B, 3, R, C) (0 where nothing is hit), alpha (B, 1, R, C) in {0, 1},
    depth (B, 1, R, C) long, the index of the first hit along the view (0 where none)."""

    rgb: torch.Tensor
    alpha: torch.Tensor
    depth: torch.Tensor


def render(
    geometry: torch.Tensor, colors: torch.Tensor | None, view: str, threshold: float = LEVEL
) -> Rendered:
    """Render one view of a voxel grid.

    geometry : (B, 1, X, Y, Z) occupancy (float, or bool)
    colors : (B, 3, X, Y, Z) float, or None for alpha and depth only (rgb is then zeros)
    """
    solid = to_view(geometry.detach() > threshold, view)  # (B, 1, D, R, C) bool
    alpha, depth = solid.to(torch.uint8).max(dim=2)  # first hit: argmax takes the first max
    alpha = alpha.to(torch.float32)
    if colors is None:
        rgb = alpha.new_zeros((alpha.shape[0], 3, *alpha.shape[2:]))
        return Rendered(rgb, alpha, depth)
    if colors.shape[2:] != geometry.shape[2:] or colors.shape[1] != 3:
        raise ValueError(
            f"colors: expected (B, 3, {tuple(geometry.shape[2:])}), got {tuple(colors.shape)}"
        )
    cols = to_view(colors, view)  # (B, 3, D, R, C)
    index = depth.unsqueeze(2).expand(-1, 3, 1, -1, -1)  # (B, 3, 1, R, C)
    rgb = cols.gather(2, index).squeeze(2) * alpha.to(cols.dtype)  # (B, 3, R, C)
    return Rendered(rgb, alpha, depth)


def render_views(
    geometry: torch.Tensor, colors: torch.Tensor | None, views: tuple[str, ...]
) -> dict[str, Rendered]:
    """``render`` for several views."""
    return {v: render(geometry, colors, v) for v in views}
