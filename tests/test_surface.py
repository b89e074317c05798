"""Marching cubes, vertex colours and the block mesher (tests/test_surface.py)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy import ndimage

from shaddr_core.errors import GridError
from shaddr_core.shapes import Mesh
from shaddr_core.surface import LEVEL, BlockMesher, extract_mesh


def _triangles(mesh: Mesh) -> np.ndarray:
    """The mesh's triangles as sorted rows of 9 coordinates, orientation kept.

    Each triangle is rotated to start at its lexicographically smallest vertex, so two meshes
    with the same oriented triangles give the same array whatever their vertex order.
    """
    tri = mesh.vertices[mesh.faces]  # (m, 3, 3)
    start = np.lexsort((tri[:, :, 2], tri[:, :, 1], tri[:, :, 0]), axis=1)[:, 0]
    order = (start[:, None] + np.arange(3)) % 3
    rotated = np.take_along_axis(tri, order[:, :, None], axis=1).reshape(len(tri), 9)
    return rotated[np.lexsort(rotated.T[::-1])]


def _vertex_colors(mesh: Mesh) -> dict[tuple, tuple]:
    return {tuple(v): tuple(c) for v, c in zip(mesh.vertices.tolist(), mesh.colors.tolist(),
                                               strict=True)}


def _blobs(shape: tuple[int, int, int], seed: int, sigma: float = 1.5) -> np.ndarray:
    """A smooth random float occupancy in about [0, 1] with several components."""
    rng = np.random.default_rng(seed)
    noise = ndimage.gaussian_filter(rng.random(shape).astype(np.float32), sigma)
    noise = (noise - noise.mean()) / noise.std()
    return np.clip(0.5 + 0.4 * noise, -0.05, 1.05).astype(np.float32)


def _random_colors(shape: tuple[int, int, int], seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (*shape, 3), dtype=np.uint8)


def _assert_same_mesh(a: Mesh, b: Mesh) -> None:
    assert len(a.faces) == len(b.faces)
    np.testing.assert_array_equal(_triangles(a), _triangles(b))
    assert _vertex_colors(a) == _vertex_colors(b)


def _trimesh(mesh: Mesh) -> trimesh.Trimesh:
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)


def test_box_is_closed_outward_and_in_mesh_units():
    occ = np.zeros((16, 16, 16), bool)
    occ[2:10, 3:12, 4:8] = True
    mesh = extract_mesh(occ, np.full((16, 16, 16, 3), 200, np.uint8))
    tm = _trimesh(mesh)
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume > 0  # faces wound outward
    # binary occupancy, level 0.4: the faces sit 0.1 voxel outside the voxels' boundary
    np.testing.assert_allclose(mesh.vertices.min(0), [1.9, 2.9, 3.9], atol=1e-5)
    np.testing.assert_allclose(mesh.vertices.max(0), [10.1, 12.1, 8.1], atol=1e-5)
    assert np.all(mesh.colors == 200)


def test_shape_touching_the_border_is_closed():
    occ = np.ones((12, 12, 12), bool)  # fills the grid: the padding closes it
    mesh = extract_mesh(occ, np.zeros((12, 12, 12, 3), np.uint8))
    tm = _trimesh(mesh)
    assert tm.is_watertight
    np.testing.assert_allclose(mesh.vertices.min(0), [-0.1] * 3, atol=1e-5)
    np.testing.assert_allclose(mesh.vertices.max(0), [12.1] * 3, atol=1e-5)
    assert 11.8 ** 3 < tm.volume < 12.2 ** 3  # a box with its edges chamfered


def test_empty_grid_gives_empty_mesh():
    mesh = extract_mesh(np.zeros((8, 8, 8), np.float32), np.zeros((8, 8, 8, 3), np.uint8))
    assert mesh.vertices.shape == (0, 3) and mesh.faces.shape == (0, 3)
    assert len(BlockMesher((8, 8, 8), block=4).update(
        np.zeros((8, 8, 8), np.float32), np.zeros((8, 8, 8, 3), np.uint8)).faces) == 0


def _id_colors(shape: tuple[int, int, int]) -> np.ndarray:
    """A colour grid whose colour encodes the voxel index."""
    ids = np.arange(int(np.prod(shape))).reshape(shape)
    return np.stack([ids % 256, (ids // 256) % 256, ids // 65536], axis=-1).astype(np.uint8)


def _color_voxels(mesh: Mesh, shape: tuple[int, int, int]) -> np.ndarray:
    """The colour-grid voxel each vertex colour came from (for ``_id_colors``): (n, 3)."""
    c = mesh.colors.astype(np.int64)
    return np.stack(np.unravel_index(c[:, 0] + 256 * c[:, 1] + 65536 * c[:, 2], shape), 1)


_OFFSETS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])


@pytest.mark.parametrize("factor", [1, 2])
def test_vertex_colour_is_that_of_the_adjacent_occupied_voxel(factor):
    occ = _blobs((20, 20, 20), seed=1) > LEVEL
    cshape = (20 // factor,) * 3
    mesh = extract_mesh(occ, _id_colors(cshape))
    assert len(mesh.vertices) > 100
    voxel = _color_voxels(mesh, cshape)
    # some occupied fine voxel whose centre is within one voxel of the vertex (per axis) lies
    # in the colour voxel the colour came from
    near = np.floor(mesh.vertices[:, None, :] + _OFFSETS).astype(np.int64)  # (n, 8, 3)
    inside = np.clip(near, 0, 19)
    hit = occ[inside[..., 0], inside[..., 1], inside[..., 2]] & np.all(near == inside, axis=2)
    hit &= np.all(inside // factor == voxel[:, None, :], axis=2)
    assert hit.any(axis=1).all()


def test_blocks_equal_a_whole_grid_extraction():
    occ = _blobs((40, 40, 40), seed=2)
    colors = _random_colors((40, 40, 40), seed=3)
    full = extract_mesh(occ, colors)
    stitched = BlockMesher(occ.shape, block=8).update(occ, colors)
    _assert_same_mesh(stitched, full)
    # no duplicate faces and no duplicate vertices: seams were merged, not doubled
    assert len(np.unique(np.sort(stitched.faces, axis=1), axis=0)) == len(stitched.faces)
    assert len(np.unique(stitched.vertices, axis=0)) == len(stitched.vertices)
    assert _trimesh(stitched).is_watertight == _trimesh(full).is_watertight


def test_watertight_blocks_for_a_closed_shape():
    occ = ndimage.binary_dilation(_blobs((36, 36, 36), seed=4) > 0.7, iterations=2)
    occ[:2] = occ[-2:] = False
    colors = _random_colors(occ.shape, seed=5)
    tm = _trimesh(BlockMesher(occ.shape, block=8).update(occ, colors))
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0


@pytest.mark.parametrize("color_factor", [1, 2])
def test_local_updates_equal_a_full_extraction_of_the_new_grid(color_factor):
    rng = np.random.default_rng(6)
    shape = (48, 48, 48)
    occ = _blobs(shape, seed=7)
    cshape = tuple(s // color_factor for s in shape)
    colors = _random_colors(cshape, seed=8)
    mesher = BlockMesher(shape, color_factor=color_factor, block=8)
    mesher.update(occ, colors)
    for _ in range(4):
        lo = rng.integers(0, 40, 3)
        hi = lo + rng.integers(1, 9, 3)
        box = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
        occ = occ.copy()
        occ[box] = rng.random(occ[box].shape) > 0.5
        colors = colors.copy()
        cbox = tuple(slice(a // color_factor, -(-b // color_factor))
                     for a, b in zip(lo, hi, strict=True))
        colors[cbox] = rng.integers(0, 256, colors[cbox].shape, dtype=np.uint8)
        before = dict(mesher._patches)
        stitched = mesher.update(occ, colors, (tuple(lo), tuple(hi)))
        _assert_same_mesh(stitched, extract_mesh(occ, colors))
        kept = [b for b in before if mesher._patches.get(b) is before[b]]
        assert len(kept) > len(before) // 2  # only the blocks near the edit were redone


@pytest.mark.parametrize("color_factor", [1, 2])
def test_a_new_shape_without_comparing_redoes_the_blocks_of_its_box_and_equals_a_full_one(
        color_factor):
    shape = (48, 48, 48)
    cshape = tuple(s // color_factor for s in shape)
    mesher = BlockMesher(shape, color_factor=color_factor, block=8)
    mesher.update(_blobs(shape, seed=11), _random_colors(cshape, seed=12))
    occ, colors = _blobs(shape, seed=13), _random_colors(cshape, seed=14)
    occ[:, 38:] = 0  # the new shape is lower: the old one's top blocks must go
    before = dict(mesher._patches)
    box = ((0, 0, 0), shape)
    _assert_same_mesh(mesher.update(occ, colors, box, compare=False), extract_mesh(occ, colors))
    assert not any(mesher._patches.get(b) is p for b, p in before.items())  # all redone
    assert not any(b[1] == 5 for b in mesher._patches)  # cells 40-49: no surface left
    assert any(b[1] == 5 for b in before)


def test_values_at_the_level_do_not_break_the_seams():
    occ = np.round(_blobs((24, 24, 24), seed=9) * 5) / 5  # many samples exactly 0.4
    occ = occ.astype(np.float32)
    assert np.count_nonzero(occ == np.float32(LEVEL)) > 100
    colors = _random_colors(occ.shape, seed=10)
    _assert_same_mesh(BlockMesher(occ.shape, block=6).update(occ, colors),
                      extract_mesh(occ, colors))


def test_bad_colour_grid_is_a_grid_error():
    with pytest.raises(GridError):
        extract_mesh(np.zeros((8, 8, 8)), np.zeros((3, 3, 3, 3), np.uint8))
    with pytest.raises(GridError):
        BlockMesher((8, 8, 8)).update(np.zeros((8, 8, 8)), np.zeros((4, 4, 4, 3), np.uint8))


def test_an_update_without_changes_redoes_no_block():
    occ = _blobs((32, 32, 32), seed=11)
    colors = _random_colors(occ.shape, seed=12)
    mesher = BlockMesher(occ.shape, block=8)
    first = mesher.update(occ, colors)
    before = dict(mesher._patches)
    again = mesher.update(occ.copy(), colors.copy(), ((4, 4, 4), (28, 28, 28)))
    assert all(mesher._patches[b] is p for b, p in before.items())
    _assert_same_mesh(again, first)
