import logging
import struct

import numpy as np
import pytest
from pyvox.models import Color, Model, Size, Vox, Voxel, get_default_palette
from pyvox.parser import VoxParser
from pyvox.writer import VoxWriter

from shaddr_core.errors import GridError, VoxelFileError
from shaddr_core.formats import vox


def _chunk(cid: bytes, content: bytes = b"", children: bytes = b"") -> bytes:
    return struct.pack("<4sii", cid, len(content), len(children)) + content + children


def _model_chunks(size, voxels) -> bytes:
    xyzi = struct.pack("<i", len(voxels)) + b"".join(struct.pack("4B", *v) for v in voxels)
    return _chunk(b"SIZE", struct.pack("<3i", *size)) + _chunk(b"XYZI", xyzi)


def test_round_trip_keeps_occupancy_and_labels(tmp_path, random_grid, rng):
    occupancy = random_grid((5, 7, 9))
    labels = np.where(occupancy, rng.integers(0, 12, occupancy.shape), 0).astype(np.uint8)
    path = tmp_path / "shape.vox"
    vox.write_vox(path, occupancy, labels)
    model = vox.read_vox(path)
    np.testing.assert_array_equal(model.occupancy, occupancy)
    np.testing.assert_array_equal(model.labels, labels)
    np.testing.assert_array_equal(model.palette_index[occupancy], labels[occupancy] + 1)
    expected_colors = vox.style_palette()[labels + 1, :3]
    np.testing.assert_array_equal(model.colors[occupancy], expected_colors[occupancy])


def test_a_file_written_by_py_vox_io_loads_z_up_as_y_up(tmp_path):
    # .vox axes: x, y on the ground, z up. One voxel per arm from a corner of a (5, 5, 6) model:
    # 3 along x, 2 along y, 4 up z, each arm with its own colour index.
    corner = (1, 1, 0)
    voxels = [Voxel(*corner, 9)]
    voxels += [Voxel(1 + i, 1, 0, 10) for i in range(1, 4)]
    voxels += [Voxel(1, 1 + i, 0, 20) for i in range(1, 3)]
    voxels += [Voxel(1, 1, i, 30) for i in range(1, 5)]
    path = tmp_path / "pyvox.vox"
    VoxWriter(str(path), Vox([Model(Size(5, 5, 6), voxels)])).write()

    model = vox.read_vox(path)
    assert model.occupancy.shape == (5, 6, 5)  # ours: (x, up, depth)
    ours = {tuple(p): model.palette_index[tuple(p)] for p in np.argwhere(model.occupancy)}
    expected = {(v.x, v.z, 5 - 1 - v.y): v.c for v in voxels}
    assert ours == expected
    # the z-up arm stands along our y; the rotation keeps handedness (det +1)
    origin = np.array([1, 0, 3])
    arm = {c: np.sign(np.argwhere(model.palette_index == c).mean(0) - origin) for c in (10, 20, 30)}
    np.testing.assert_array_equal(arm[30], [0, 1, 0])
    axes = np.stack([arm[10], arm[20], arm[30]])
    assert round(np.linalg.det(axes)) == 1
    # no RGBA chunk: colours come from MagicaVoxel's default palette (py-vox-io's table)
    for c in (9, 10, 20, 30):
        point = tuple(np.argwhere(model.palette_index == c)[0])
        assert tuple(model.colors[point]) == tuple(get_default_palette()[c])[:3]


def test_default_palette_equals_magicavoxels_table():
    table = np.array([tuple(c) for c in get_default_palette()], np.uint8)
    np.testing.assert_array_equal(vox.default_palette(), table)


def test_rgba_entry_i_is_the_colour_of_index_i_plus_1(tmp_path):
    entries = [Color(i, 255 - i, (7 * i) % 256, 255) for i in range(256)]
    path = tmp_path / "palette.vox"
    VoxWriter(str(path), Vox([Model(Size(2, 2, 2), [Voxel(0, 0, 0, 5)])], entries)).write()
    model = vox.read_vox(path)
    assert tuple(model.colors[0, 0, 1]) == tuple(entries[4])[:3]


def test_our_file_loads_in_py_vox_io(tmp_path, random_grid):
    occupancy = random_grid((4, 6, 3))
    labels = np.full(occupancy.shape, 2, np.uint8)
    path = tmp_path / "ours.vox"
    vox.write_vox(path, occupancy, labels)
    parsed = VoxParser(str(path)).parse()
    (model,) = parsed.models
    assert tuple(model.size) == (4, 3, 6)
    in_vox = np.zeros(tuple(model.size), bool)
    for v in parsed.models[0].voxels:
        in_vox[v.x, v.y, v.z] = True
        assert v.c == 3
    np.testing.assert_array_equal(in_vox, vox.grid_to_vox(occupancy))
    np.testing.assert_array_equal(vox.vox_to_grid(in_vox), occupancy)


def test_version_200_scene_chunks_are_skipped_and_the_first_model_used(tmp_path, caplog):
    first = _model_chunks((3, 3, 3), [(0, 0, 0, 1), (2, 1, 0, 2)])
    second = _model_chunks((2, 2, 2), [(1, 1, 1, 1)])
    scene = b"".join([
        _chunk(b"nTRN", b"\x00" * 28), _chunk(b"nGRP", b"\x00" * 16),
        _chunk(b"nSHP", b"\x00" * 20), _chunk(b"LAYR", b"\x00" * 12),
        _chunk(b"MATL", b"\x00" * 8), _chunk(b"rOBJ", b"\x00" * 4, _chunk(b"NOTE", b"x")),
    ])
    children = _chunk(b"PACK", struct.pack("<i", 2)) + first + second + scene
    path = tmp_path / "scene.vox"
    path.write_bytes(b"VOX " + struct.pack("<i", 200) + _chunk(b"MAIN", b"", children))
    with caplog.at_level(logging.WARNING):
        model = vox.read_vox(path)
    assert "2 models; using the first" in caplog.text
    assert model.occupancy.shape == (3, 3, 3)
    np.testing.assert_array_equal(np.argwhere(model.occupancy), [[0, 0, 2], [2, 0, 1]])


@pytest.mark.parametrize(
    "content, problem",
    [
        (b"PK\x03\x04" + b"\x00" * 40, "not a MagicaVoxel file"),
        (b"", "not a MagicaVoxel file"),
        (b"VOX ", "truncated: 4 bytes"),
        (b"VOX " + struct.pack("<i", 150) + _chunk(b"SIZE", b"\x00" * 12), "MAIN"),
        (b"VOX " + struct.pack("<i", 150) + _chunk(b"MAIN", b"", _chunk(b"RGBA", b"\0" * 1024)),
         "no SIZE \\+ XYZI model"),
        (b"VOX " + struct.pack("<i", 150)
         + _chunk(b"MAIN", b"", _model_chunks((2, 2, 2), [(0, 3, 0, 1)])), "outside the model"),
        (b"VOX " + struct.pack("<i", 150)
         + _chunk(b"MAIN", b"", _model_chunks((2, 2, 2), [])), "empty"),
    ],
)
def test_bad_files_raise_one_clear_error(tmp_path, content, problem):
    path = tmp_path / "bad.vox"
    path.write_bytes(content)
    with pytest.raises(VoxelFileError, match=problem) as info:
        vox.read_vox(path)
    assert str(info.value).startswith(str(path))


def test_truncated_file_raises(tmp_path, random_grid):
    data = vox.vox_bytes(random_grid((4, 4, 4)))
    for cut in (10, 30, len(data) - 1):
        path = tmp_path / f"cut{cut}.vox"
        path.write_bytes(data[:cut])
        with pytest.raises(VoxelFileError, match="truncated"):
            vox.read_vox(path)


def test_missing_file_raises(tmp_path):
    with pytest.raises(VoxelFileError, match="no such file"):
        vox.read_vox(tmp_path / "nowhere.vox")


def test_write_rejects_grids_vox_cannot_hold(tmp_path):
    with pytest.raises(GridError, match="sides <= 256"):
        vox.vox_bytes(np.zeros((257, 1, 1), bool))
    with pytest.raises(GridError, match="bool"):
        vox.vox_bytes(np.zeros((4, 4, 4), np.uint8))
    with pytest.raises(GridError, match="<= 254"):
        vox.vox_bytes(np.ones((2, 2, 2), bool), np.full((2, 2, 2), 255, np.uint8))
