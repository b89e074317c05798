"""Viewport geometry: exposed voxel faces, brush boxes, the ground grid."""

import numpy as np

from app.meshes import VOXEL_FLOATS, box_edges, box_triangles, exposed_faces, ground_grid


def _faces(rows):
    return rows.reshape(-1, 6, VOXEL_FLOATS)


def test_a_single_voxel_has_six_outward_faces():
    grid = np.zeros((4, 4, 4), bool)
    grid[1, 2, 3] = True
    faces = _faces(exposed_faces(grid))
    assert len(faces) == 6
    normals = faces[:, 0, 3:6]
    assert sorted(map(tuple, normals.astype(int))) == sorted(
        [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)])
    pos = faces[..., 0:3].reshape(-1, 3)
    assert pos.min(axis=0).tolist() == [1, 2, 3] and pos.max(axis=0).tolist() == [2, 3, 4]
    for face in faces:
        # every vertex lies on the face's plane, and the triangles wind outwards
        n = face[0, 3:6]
        centre = np.array([1.5, 2.5, 3.5])
        assert np.allclose((face[:, 0:3] - centre) @ n, 0.5)
        a, b, c = face[0:3, 0:3]
        assert np.dot(np.cross(b - a, c - a), n) > 0


def test_shared_faces_are_hidden_and_the_border_closes():
    grid = np.zeros((3, 3, 3), bool)
    grid[0:2, 0, 0] = True  # two neighbours, touching the grid border
    assert len(_faces(exposed_faces(grid))) == 10
    full = np.ones((3, 3, 3), bool)
    assert len(_faces(exposed_faces(full))) == 6 * 9  # only the outside of the cube
    assert exposed_faces(np.zeros((3, 3, 3), bool)).shape == (0, VOXEL_FLOATS)


def test_box_triangles_and_edges_wrap_each_box():
    boxes = [((0, 0, 0), (2, 3, 4)), ((5, 5, 5), (6, 6, 6))]
    tris = box_triangles(boxes, inset=0.0).reshape(2, 36, VOXEL_FLOATS)
    assert tris[0, :, 0:3].min(axis=0).tolist() == [0, 0, 0]
    assert tris[0, :, 0:3].max(axis=0).tolist() == [2, 3, 4]
    edges = box_edges(boxes, inset=0.0).reshape(2, 12, 2, 3)
    lengths = np.linalg.norm(edges[0, :, 1] - edges[0, :, 0], axis=1)
    assert sorted(lengths.tolist()) == [2.0] * 4 + [3.0] * 4 + [4.0] * 4
    assert box_triangles([]).shape == (0, VOXEL_FLOATS)


def test_ground_grid_lines_cover_the_footprint_at_y0():
    lines = ground_grid(8)
    assert lines.shape == (4 * 9, 3)
    assert np.all(lines[:, 1] == 0)
    assert lines[:, 0].min() == 0 and lines[:, 0].max() == 8
    assert lines[:, 2].min() == 0 and lines[:, 2].max() == 8
