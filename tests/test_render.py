"""The differentiable first-hit renderer: known images of a hand-made grid, gradients."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from shaddr_core.render import VIEWS, render, render_views, to_view, views_for

RED, GREEN, BLUE, GREY, YELLOW = (1, 0, 0), (0, 1, 0), (0, 0, 1), (0.5, 0.5, 0.5), (1, 1, 0)

# [x, y, z] -> colour; y is up
VOXELS = {(0, 1, 1): RED, (2, 1, 1): GREEN, (1, 2, 0): BLUE, (1, 1, 1): GREY, (0, 2, 0): YELLOW}

# view -> {(row, column): colour}, worked out by hand from the view table in render.py
EXPECTED = {
    "back": {(1, 1): RED, (0, 0): YELLOW},  # along +x; rows -y, columns +z
    "front": {(1, 1): GREEN, (0, 2): BLUE},  # along -x; rows -y, columns -z
    "top": {(1, 0): BLUE, (2, 1): RED, (0, 1): GREEN, (1, 1): GREY, (2, 0): YELLOW},
    "left": {(1, 0): RED, (1, 2): GREEN, (1, 1): GREY, (0, 1): BLUE, (0, 0): YELLOW},
    "right": {(1, 2): RED, (1, 0): GREEN, (1, 1): GREY, (0, 1): BLUE, (0, 2): YELLOW},
}


def _scene() -> tuple[torch.Tensor, torch.Tensor]:
    geo = torch.full((1, 1, 3, 3, 3), 0.1)
    colors = torch.rand(1, 3, 3, 3, 3)  # empty voxels carry junk colours that must not show
    for (x, y, z), c in VOXELS.items():
        geo[0, 0, x, y, z] = 0.9
        colors[0, :, x, y, z] = torch.tensor(c)
    geo[0, 0, 2, 2, 0] = 0.4  # exactly the threshold: not solid
    return geo, colors


@pytest.mark.parametrize("view", VIEWS)
def test_first_hit_colours_of_a_hand_made_grid(view):
    geo, colors = _scene()
    r = render(geo, colors, view)
    assert r.rgb.shape == (1, 3, 3, 3) and r.alpha.shape == (1, 1, 3, 3)
    for row, col in itertools.product(range(3), range(3)):
        want = EXPECTED[view].get((row, col))
        if want is None:
            assert r.alpha[0, 0, row, col] == 0
            assert torch.all(r.rgb[0, :, row, col] == 0)
        else:
            assert r.alpha[0, 0, row, col] == 1
            assert torch.allclose(r.rgb[0, :, row, col], torch.tensor(want, dtype=torch.float32))


def test_depth_is_the_index_of_the_first_hit():
    geo, colors = _scene()
    assert render(geo, colors, "back").depth[0, 0, 1, 1] == 0  # red at x = 0
    assert render(geo, colors, "front").depth[0, 0, 0, 2] == 1  # blue at x = 1, seen from x = 2
    assert render(geo, colors, "top").depth[0, 0, 1, 1] == 1  # grey at y = 1, from y = 2


def _visible_by_brute_force(solid: np.ndarray) -> np.ndarray:
    """Voxels that are the first solid one along a ray of the five views (every axis, both
    ways, except looking up from below)."""
    vis = np.zeros_like(solid)
    for axis, direction in ((0, 1), (0, -1), (1, -1), (2, 1), (2, -1)):
        s = np.moveaxis(solid, axis, 0)[::direction]
        v = np.moveaxis(vis, axis, 0)[::direction]  # a view: writes go to vis
        for i, j in itertools.product(range(s.shape[1]), range(s.shape[2])):
            hits = np.flatnonzero(s[:, i, j])
            if hits.size:
                v[hits[0], i, j] = True
    return vis


def test_gradient_reaches_only_the_visible_colours_and_never_the_geometry():
    rng = np.random.default_rng(0)
    solid = rng.random((5, 6, 4)) < 0.5
    solid[1:4, 1:5, 1:3] = True  # a solid core hides its middle
    geo = torch.from_numpy(np.where(solid, 0.8, 0.2)).float()[None, None].requires_grad_()
    colors = torch.rand(1, 3, 5, 6, 4, requires_grad=True)
    images = render_views(geo, colors, VIEWS)
    sum(r.rgb.sum() for r in images.values()).backward()
    visible = _visible_by_brute_force(solid)
    assert (~visible & solid).any()  # some solid voxels are hidden
    got = (colors.grad[0].abs().sum(0) > 0).numpy()
    assert np.array_equal(got, visible)
    assert geo.grad is None


def test_views_and_symmetry():
    assert views_for(False) == ("back", "front", "top", "left", "right")
    assert views_for(True) == ("back", "front", "top", "left")
    grid = torch.arange(2 * 3 * 4).view(1, 1, 2, 3, 4)
    assert to_view(grid, "top").shape == (1, 1, 3, 2, 4)  # depth y, rows x, columns z
    with pytest.raises(ValueError, match="unknown view"):
        render(grid.float(), None, "below")


def test_batches_render_independently():
    geo, colors = _scene()
    geo2 = torch.cat([geo, torch.zeros_like(geo)])
    r = render(geo2, torch.cat([colors, colors]), "left")
    assert torch.equal(r.rgb[0], render(geo, colors, "left").rgb[0])
    assert r.alpha[1].sum() == 0
