import numpy as np
import pytest
import trimesh
from skimage import measure

from shaddr_core.errors import VoxelFileError
from shaddr_core.formats import mesh as mesh_io
from shaddr_core.shapes import Mesh


@pytest.fixture
def coloured_mesh(random_grid, rng) -> Mesh:
    """A marching-cubes surface (as the app exports) with a random colour per vertex."""
    grid = np.pad(random_grid((6, 7, 5), density=0.5), 1).astype(np.float32)
    vertices, faces, _, _ = measure.marching_cubes(grid, 0.4)
    colors = rng.integers(0, 256, (len(vertices), 3), dtype=np.uint8)
    return Mesh(vertices.astype(np.float32), faces.astype(np.int64), colors)


def _colour_by_position(vertices: np.ndarray, colors: np.ndarray) -> dict:
    keys = np.round(np.asarray(vertices, np.float64), 4).tolist()
    return {tuple(k): tuple(c) for k, c in zip(keys, np.asarray(colors).tolist(), strict=True)}


@pytest.mark.parametrize("suffix", [".glb", ".ply", ".obj"])
def test_vertex_colours_survive_a_reload_with_trimesh(tmp_path, coloured_mesh, suffix):
    path = tmp_path / f"shape{suffix}"
    mesh_io.export_mesh(path, coloured_mesh)
    loaded = trimesh.load(path, force="mesh", process=False)
    assert len(loaded.faces) == len(coloured_mesh.faces)
    assert _colour_by_position(loaded.vertices, loaded.visual.vertex_colors[:, :3]) == \
        _colour_by_position(coloured_mesh.vertices, coloured_mesh.colors)


@pytest.mark.parametrize("suffix", [".glb", ".ply", ".obj"])
def test_load_mesh_returns_what_was_exported(tmp_path, coloured_mesh, suffix):
    path = tmp_path / f"shape{suffix}"
    mesh_io.export_mesh(path, coloured_mesh)
    loaded = mesh_io.load_mesh(path)
    np.testing.assert_allclose(loaded.vertices, coloured_mesh.vertices, atol=1e-5)
    np.testing.assert_array_equal(loaded.faces, coloured_mesh.faces)
    np.testing.assert_array_equal(loaded.colors, coloured_mesh.colors)


def test_bad_exports_and_imports_raise(tmp_path, coloured_mesh):
    with pytest.raises(VoxelFileError, match="unknown file type '.stl'"):
        mesh_io.export_mesh(tmp_path / "shape.stl", coloured_mesh)
    empty = Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int64), np.zeros((0, 3)))
    with pytest.raises(VoxelFileError, match="no faces"):
        mesh_io.export_mesh(tmp_path / "empty.glb", empty)
    with pytest.raises(VoxelFileError, match="no such file"):
        mesh_io.load_mesh(tmp_path / "missing.ply")
    garbage = tmp_path / "garbage.glb"
    garbage.write_bytes(b"glTF" + b"\xff" * 40)
    with pytest.raises(VoxelFileError, match="garbage.glb: cannot read as a glb mesh"):
        mesh_io.load_mesh(garbage)
    with pytest.raises(VoxelFileError, match="is a folder"):
        mesh_io.load_mesh(tmp_path)
    with pytest.raises(VoxelFileError, match="cannot write"):
        mesh_io.export_mesh(tmp_path / "no" / "such" / "dir.ply", coloured_mesh)
