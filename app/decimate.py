"""A lighter copy of a detailed mesh to draw while the camera moves (software GL is slow).

Vertex clustering: vertices are snapped to cells of ``cell`` mesh units and merged per cell
(mean position and colour); triangles that collapse are dropped. Cheap (numpy, one pass) and
shape-preserving at the scale of a cell, which is what a moving view needs.
"""

from __future__ import annotations

import numpy as np

from shaddr_core.shapes import Mesh

PREVIEW_ABOVE = 60_000
"""Meshes with more triangles than this get a lighter copy for camera motion."""
PREVIEW_TARGET = 40_000


def cluster_vertices(mesh: Mesh, cell: float) -> Mesh:
    """Merge the vertices of each ``cell``-sized cube; drop the triangles that collapse.

    mesh : vertices (n, 3) float32, faces (m, 3), colors (n, 3) uint8 -> a Mesh with fewer of each
    """
    if len(mesh.vertices) == 0:
        return mesh
    q = np.floor(mesh.vertices / cell).astype(np.int64)  # (n, 3)
    q -= q.min(axis=0)
    span = q.max(axis=0) + 1
    keys = (q[:, 0] * span[1] + q[:, 1]) * span[2] + q[:, 2]
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    n = len(counts)
    vertices = np.zeros((n, 3), np.float64)
    colors = np.zeros((n, 3), np.float64)
    for a in range(3):
        vertices[:, a] = np.bincount(inverse, mesh.vertices[:, a], n)
        colors[:, a] = np.bincount(inverse, mesh.colors[:, a], n)
    vertices /= counts[:, None]
    colors /= counts[:, None]
    faces = inverse[mesh.faces]  # (m, 3)
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) \
        & (faces[:, 0] != faces[:, 2])
    return Mesh(vertices.astype(np.float32), faces[keep].astype(np.int32),
                np.clip(np.rint(colors), 0, 255).astype(np.uint8))


def preview_mesh(mesh: Mesh, above: int = PREVIEW_ABOVE,
                 target: int = PREVIEW_TARGET) -> Mesh | None:
    """A copy with about ``target`` triangles for a mesh with more than ``above``, else None."""
    m = len(mesh.faces)
    if m <= above:
        return None
    # triangle count falls with the square of the cell size on a surface
    cell = float(np.sqrt(m / target))
    return cluster_vertices(mesh, cell)
