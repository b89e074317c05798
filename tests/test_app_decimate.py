"""The lighter mesh drawn while the camera moves: fewer triangles, same place and colours."""

import numpy as np

from app.decimate import cluster_vertices, preview_mesh
from shaddr_core.surface import extract_mesh


def _sphere_mesh(n=64):
    idx = np.indices((n, n, n)).transpose(1, 2, 3, 0) + 0.5
    occ = np.linalg.norm(idx - n / 2, axis=-1) < n * 0.4
    colors = np.zeros((n, n, n, 3), np.uint8)
    colors[..., 0] = 200
    colors[n // 2:, ..., 2] = 180  # two colour halves along x
    return extract_mesh(occ, colors)


def test_clustering_cuts_triangles_but_keeps_the_shape_and_colours():
    mesh = _sphere_mesh()
    light = cluster_vertices(mesh, 4.0)
    assert len(light.faces) < len(mesh.faces) / 8
    assert light.faces.max() < len(light.vertices)
    # same extent within a cell
    assert np.allclose(light.vertices.min(0), mesh.vertices.min(0), atol=4.0)
    assert np.allclose(light.vertices.max(0), mesh.vertices.max(0), atol=4.0)
    # vertices stay near the sphere's surface
    r = np.linalg.norm(light.vertices[np.unique(light.faces)] - 32, axis=1)
    assert np.abs(r - 64 * 0.4).max() < 4.0
    # the colour halves survive
    left = light.vertices[:, 0] < 24
    right = light.vertices[:, 0] > 40
    assert light.colors[left, 2].mean() < 30 and light.colors[right, 2].mean() > 150
    # no degenerate triangles are kept
    f = light.faces
    assert np.all((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))


def test_preview_only_for_heavy_meshes_and_near_the_target():
    mesh = _sphere_mesh()
    m = len(mesh.faces)
    assert preview_mesh(mesh, above=m) is None
    light = preview_mesh(mesh, above=m // 2, target=m // 10)
    assert m // 40 < len(light.faces) < m // 3
