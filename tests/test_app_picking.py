"""Ray-voxel picking: the first voxel met, the face normal, the ground, misses."""

import numpy as np
import pytest

from app.camera import OrbitCamera
from app.picking import pick, pick_ground, pick_voxel


def _grid(k=8, cells=()):
    g = np.zeros((k, k, k), bool)
    for c in cells:
        g[c] = True
    return g


@pytest.mark.parametrize("direction,normal", [
    ((0, -1, 0), (0, 1, 0)), ((0, 1, 0), (0, -1, 0)),
    ((1, 0, 0), (-1, 0, 0)), ((-1, 0, 0), (1, 0, 0)),
    ((0, 0, 1), (0, 0, -1)), ((0, 0, -1), (0, 0, 1)),
])
def test_axis_rays_hit_the_face_they_enter(direction, normal):
    grid = _grid(cells=[(3, 4, 5)])
    centre = np.array([3.5, 4.5, 5.5])
    origin = centre - np.array(direction) * 20
    hit = pick_voxel(grid, origin, np.array(direction, float))
    assert hit is not None and hit.voxel == (3, 4, 5) and hit.normal == normal
    assert hit.beside == tuple(np.add((3, 4, 5), normal))


def test_first_voxel_along_a_diagonal_ray_wins():
    grid = _grid(cells=[(2, 2, 2), (5, 5, 5)])
    hit = pick_voxel(grid, np.array([-3.0, -3.0, -2.9]), np.array([1.0, 1.0, 1.0]))
    assert hit.voxel == (2, 2, 2)
    grid[2, 2, 2] = False
    hit = pick_voxel(grid, np.array([-3.0, -3.0, -2.9]), np.array([1.0, 1.0, 1.0]))
    assert hit.voxel == (5, 5, 5)


def test_dda_agrees_with_dense_sampling_on_random_rays():
    rng = np.random.default_rng(0)
    grid = rng.random((12, 12, 12)) < 0.04
    for _ in range(200):
        origin = rng.uniform(-10, 22, 3)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        hit = pick_voxel(grid, origin, direction)
        ts = np.arange(0, 60, 0.002)
        pts = origin + ts[:, None] * direction
        cells = np.floor(pts).astype(int)
        inside = np.all((cells >= 0) & (cells < 12), axis=1)
        occupied = np.zeros(len(ts), bool)
        occupied[inside] = grid[tuple(cells[inside].T)]
        if not occupied.any():
            assert hit is None
            continue
        first = int(np.argmax(occupied))
        assert hit is not None and hit.voxel == tuple(cells[first])
        # the sample just before entering lies in the cell beside the hit face
        assert tuple(cells[first - 1]) == hit.beside


def test_ray_missing_the_grid_and_ray_from_inside():
    grid = _grid(cells=[(1, 1, 1)])
    assert pick_voxel(grid, np.array([20.0, 20.0, 20.0]), np.array([1.0, 0.0, 0.0])) is None
    hit = pick_voxel(grid, np.array([1.5, 1.5, 6.5]), np.array([0.0, 0.0, -1.0]))
    assert hit.voxel == (1, 1, 1) and hit.normal == (0, 0, 1)


def test_ground_hit_when_no_voxel_and_only_inside_the_footprint():
    grid = _grid()
    hit = pick(grid, np.array([3.2, 10.0, 4.7]), np.array([0.0, -1.0, 0.0]))
    assert hit.ground and hit.voxel == (3, -1, 4) and hit.beside == (3, 0, 4)
    assert pick(grid, np.array([30.0, 10.0, 4.7]), np.array([0.0, -1.0, 0.0])) is None
    assert pick_ground(8, np.array([3.0, 10.0, 3.0]), np.array([0.0, 1.0, 0.0])) is None
    grid[3, 0, 4] = True
    assert not pick(grid, np.array([3.2, 10.0, 4.7]), np.array([0.0, -1.0, 0.0])).ground


def test_camera_ray_through_projected_face_centre_picks_that_voxel():
    grid = _grid(k=32, cells=[(10, 0, 20)])
    cam = OrbitCamera.framing(32)
    px, py = cam.project(np.array([10.5, 1.0, 20.5]), 640, 480)
    hit = pick(grid, *cam.ray(px, py, 640, 480))
    assert hit.voxel == (10, 0, 20) and hit.normal == (0, 1, 0)
