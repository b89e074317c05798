"""Triangle meshes with per-vertex colour: export to .glb / .ply / .obj, and load back.

All three go through trimesh. Colours are stored per vertex: glTF ``COLOR_0``, PLY ``red green
blue alpha`` vertex properties, OBJ ``v x y z r g b`` lines (floats, exact to the byte on
reload). Vertices are in fine-voxel units, y up, which is glTF's convention as well.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from shaddr_core.errors import VoxelFileError
from shaddr_core.formats.files import check_suffix, read_bytes, write_bytes
from shaddr_core.shapes import Mesh

MESH_SUFFIXES = (".glb", ".ply", ".obj")


def mesh_bytes(mesh: Mesh, file_type: str) -> bytes:
    """Serialise ``mesh`` as ``file_type`` ("glb", "ply" or "obj")."""
    import trimesh

    n = len(mesh.vertices)
    rgba = np.concatenate([np.asarray(mesh.colors, np.uint8), np.full((n, 1), 255, np.uint8)],
                          axis=1)
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, vertex_colors=rgba, process=False)
    data = tm.export(file_type=file_type)
    return data.encode("utf-8") if isinstance(data, str) else data


def export_mesh(path: str | Path, mesh: Mesh) -> None:
    """Write ``mesh`` with its vertex colours; the suffix picks the format."""
    path = Path(path)
    check_suffix(path, MESH_SUFFIXES)
    if len(mesh.faces) == 0:
        raise VoxelFileError(path, "nothing to export: the mesh has no faces")
    write_bytes(path, mesh_bytes(mesh, path.suffix.lower()[1:]))


def load_mesh(path: str | Path) -> Mesh:
    """Read a mesh file trimesh understands as one Mesh (scenes are merged).

    Vertex colours come from the file; textured meshes are sampled at the vertices, and
    meshes without colour get trimesh's default grey.
    """
    import trimesh

    path = Path(path)
    data = read_bytes(path)
    file_type = path.suffix.lower()[1:]
    try:
        tm = trimesh.load(io.BytesIO(data), file_type=file_type, force="mesh", process=False)
        visual = tm.visual.to_color() if tm.visual.kind == "texture" else tm.visual
        colors = visual.vertex_colors[:, :3]
    except Exception as exc:  # trimesh raises many types on bad input
        raise VoxelFileError(path, f"cannot read as a {file_type} mesh: {exc}") from None
    if not isinstance(tm, trimesh.Trimesh) or len(tm.faces) == 0:
        raise VoxelFileError(path, "no triangles in the file")
    return Mesh(
        vertices=np.asarray(tm.vertices, np.float32),
        faces=np.asarray(tm.faces, np.int64),
        colors=np.asarray(colors, np.uint8),
    )
