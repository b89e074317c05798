import numpy as np
import pytest
import trimesh
from trimesh.exchange.binvox import export_binvox, load_binvox

from shaddr_core.errors import GridError, VoxelFileError
from shaddr_core.formats import binvox


@pytest.mark.parametrize("shape", [(8, 8, 8), (5, 7, 9)])
def test_round_trip(tmp_path, random_grid, shape):
    occupancy = random_grid(shape)
    path = tmp_path / "shape.binvox"
    binvox.write_binvox(path, occupancy, translate=[1.5, -2.0, 0.25], scale=3.0)
    grid = binvox.read_binvox(path)
    np.testing.assert_array_equal(grid.occupancy, occupancy)
    np.testing.assert_allclose(grid.translate, [1.5, -2.0, 0.25])
    assert grid.scale == 3.0


def test_runs_longer_than_255_are_split(tmp_path):
    occupancy = np.zeros((16, 16, 16), bool)
    occupancy[:, :8] = True  # runs of 8 along y ...
    occupancy[12:] = True  # ... and one run of 4 * 256 = 1024 at the end
    data = binvox.binvox_bytes(occupancy)
    counts = np.frombuffer(data[data.index(b"data\n") + 5 :], np.uint8)[1::2]
    assert counts.max() == 255
    path = tmp_path / "runs.binvox"
    path.write_bytes(data)
    np.testing.assert_array_equal(binvox.read_binvox(path).occupancy, occupancy)


def test_a_file_written_by_trimesh_loads_to_the_same_grid(tmp_path, random_grid):
    matrix = random_grid((7, 7, 7), seed=1)  # trimesh exports cubic grids only
    path = tmp_path / "trimesh.binvox"
    path.write_bytes(export_binvox(trimesh.voxel.VoxelGrid(matrix)))
    np.testing.assert_array_equal(binvox.read_binvox(path).occupancy, matrix)


def test_our_file_loads_in_trimesh(tmp_path, random_grid):
    occupancy = random_grid((7, 5, 6), seed=2)
    path = tmp_path / "ours.binvox"
    binvox.write_binvox(path, occupancy)
    with open(path, "rb") as f:
        loaded = load_binvox(f)
    np.testing.assert_array_equal(loaded.matrix, occupancy)


def _header(dim: str = "dim 2 2 2") -> bytes:
    return f"#binvox 1\n{dim}\ntranslate 0 0 0\nscale 1\ndata\n".encode()


@pytest.mark.parametrize(
    "content, problem",
    [
        (b"VOX \x96\x00\x00\x00", "not a binvox file"),
        (b"#binvox 1\ndim 2 2 2\n", "truncated: the header ends"),
        (b"#binvox 1\n" + b"# comment\n" * 20, "no 'data' line"),
        (_header("dim 2 two 2") + b"\x01\x08", "corrupt header"),
        (_header("dim 0 2 2") + b"\x01\x08", "corrupt header"),
        (_header() + b"\x01\x05", "truncated: the data covers 5 of 8"),
        (_header() + b"\x01\x08\x00", "truncated: the run-length data ends inside a pair"),
        (_header() + b"\x01\x08\x00\x04", "corrupt: the data covers 12 voxels"),
        (_header() + b"\x02\x08", "run values must be 0 or 1"),
        (_header() + b"\x00\x08", "empty"),
    ],
)
def test_bad_files_raise_one_clear_error(tmp_path, content, problem):
    path = tmp_path / "bad.binvox"
    path.write_bytes(content)
    with pytest.raises(VoxelFileError, match=problem) as info:
        binvox.read_binvox(path)
    assert str(info.value).startswith(str(path))


def test_write_rejects_non_bool_grids():
    with pytest.raises(GridError, match="bool"):
        binvox.binvox_bytes(np.zeros((2, 2, 2), np.float32))


def test_header_comments_and_crlf_are_accepted(tmp_path):
    data = b"#binvox 1\r\n# made by hand\r\ndim 1 2 1\r\nscale 2\r\ndata\n\x01\x02"
    path = tmp_path / "crlf.binvox"
    path.write_bytes(data)
    grid = binvox.read_binvox(path)
    assert grid.occupancy.shape == (1, 2, 1) and grid.occupancy.all() and grid.scale == 2.0
