import io
import logging

import numpy as np
import pytest

from shaddr_core.errors import GridError, VoxelFileError
from shaddr_core.formats import npz
from shaddr_core.shapes import CoarseShape, StyleShape
from shaddr_core.voxels import fill_nearest_colors, surface_voxels


def test_coarse_round_trip_with_labels(tmp_path, random_grid, rng):
    occupancy = random_grid((8, 8, 8))
    labels = rng.integers(0, 8, (8, 8, 8), dtype=np.uint8)
    path = tmp_path / "coarse.npz"
    npz.save_coarse_npz(path, CoarseShape(occupancy, labels), category="building")
    shape = npz.load_coarse_npz(path, category="building")
    np.testing.assert_array_equal(shape.occupancy, occupancy)
    np.testing.assert_array_equal(shape.labels, labels)


def test_coarse_round_trip_without_labels_and_category_warning(tmp_path, random_grid, caplog):
    occupancy = random_grid((8, 8, 8), seed=4)
    path = tmp_path / "coarse.npz"
    npz.save_coarse_npz(path, CoarseShape(occupancy), category="chair")
    with caplog.at_level(logging.WARNING):
        shape = npz.load_coarse_npz(path, category="building")
    assert shape.labels is None
    np.testing.assert_array_equal(shape.occupancy, occupancy)
    assert "made for category 'chair'" in caplog.text


def _small_style(random_grid, rng) -> StyleShape:
    occupancy = random_grid((16, 16, 16), density=0.6, seed=5)
    surface = surface_voxels(occupancy)
    colors = np.zeros((16, 16, 16, 3), np.uint8)
    colors[surface] = rng.integers(0, 256, (surface.sum(), 3))
    return StyleShape("brick", occupancy, fill_nearest_colors(surface, colors), {"storeys": 3})


def test_style_round_trip_is_exact(tmp_path, random_grid, rng):
    style = _small_style(random_grid, rng)
    path = tmp_path / "style.npz"
    npz.save_style(path, style)
    loaded = npz.load_style(path)
    assert loaded.name == "brick" and loaded.meta == {"storeys": 3}
    np.testing.assert_array_equal(loaded.occupancy, style.occupancy)
    np.testing.assert_array_equal(loaded.colors, style.colors)


def _building(k: int = 256) -> StyleShape:
    """A building-like 256^3 style: block + roof storey, recessed windows, ledges, brick
    courses with per-voxel noise on the surface (so the colours do not compress to nothing)."""
    occ = np.zeros((k, k, k), bool)
    occ[48:208, 0:200, 64:192] = True
    occ[80:176, 200:232, 96:160] = True
    for y in range(8, 192, 16):
        for a in range(56, 200, 16):
            occ[a : a + 8, y : y + 10, 64:66] = occ[a : a + 8, y : y + 10, 190:192] = False
        for b in range(72, 184, 16):
            occ[48:50, y : y + 10, b : b + 8] = occ[206:208, y : y + 10, b : b + 8] = False
        occ[46:48, y - 2 : y, 64:192] = True
    surface = surface_voxels(occ)
    course = np.where((np.argwhere(surface)[:, 1] // 4) % 2 == 0, 150, 130)
    rgb = course[:, None] + np.array([40, -30, -60])
    noise = np.random.default_rng(0).integers(-8, 9, rgb.shape)
    colors = np.zeros((k, k, k, 3), np.uint8)
    colors[surface] = np.clip(rgb + noise, 0, 255)
    return StyleShape("building", occ, colors)


def test_a_256_building_style_takes_well_under_a_few_megabytes(tmp_path):
    style = _building()
    surface = surface_voxels(style.occupancy)
    path = tmp_path / "building.npz"
    npz.save_style(path, style)
    size = path.stat().st_size
    # Before compression the file holds K^3 / 8 bytes of packed occupancy plus 3 bytes per
    # surface voxel (about 2.6 MB here, against 64 MiB for dense occupancy + colours);
    # compression must not make it larger than that, with 4 KiB for zip headers and keys.
    bound = 256**3 // 8 + 3 * int(surface.sum()) + 4096
    assert size < bound
    assert size < 4 * 2**20
    loaded = npz.load_style(path)
    np.testing.assert_array_equal(loaded.occupancy, style.occupancy)
    np.testing.assert_array_equal(loaded.colors[surface], style.colors[surface])


def _write_npz(path, **arrays):
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    path.write_bytes(buffer.getvalue())


def _coarse_arrays(**overrides):
    occupancy = np.zeros((4, 4, 4), bool)
    occupancy[1, 2, 3] = True
    arrays = {
        "format": np.array("shaddr-coarse"), "version": np.array(1),
        "shape": np.array([4, 4, 4]), "occupancy": np.packbits(occupancy.ravel()),
    }
    arrays.update(overrides)
    return {k: v for k, v in arrays.items() if v is not None}


@pytest.mark.parametrize(
    "overrides, problem",
    [
        ({}, None),
        ({"format": np.array("shaddr-style")}, "is a 'shaddr-style' file, expected"),
        ({"format": None}, "no 'format' entry"),
        ({"version": np.array(2)}, "version 2 is not readable"),
        ({"occupancy": np.zeros(8, np.float32)}, "occupancy: expected uint8"),
        ({"occupancy": np.zeros(5, np.uint8)}, r"occupancy: expected uint8 \(8,\)"),
        ({"occupancy": np.zeros(8, np.uint8)}, "empty"),
        ({"shape": np.array([4, 4, 2])}, "positive cube"),
        ({"shape": None}, "missing entry 'shape'"),
        ({"labels": np.zeros((4, 4, 4), np.int32)}, "labels: expected uint8"),
    ],
)
def test_bad_coarse_files_raise_one_clear_error(tmp_path, overrides, problem):
    path = tmp_path / "bad.npz"
    _write_npz(path, **_coarse_arrays(**overrides))
    if problem is None:  # the unmodified arrays are a valid file
        assert npz.load_coarse_npz(path).occupancy[1, 2, 3]
        return
    with pytest.raises(VoxelFileError, match=problem) as info:
        npz.load_coarse_npz(path)
    assert str(info.value).startswith(str(path))


def test_corrupt_and_truncated_archives_raise(tmp_path, random_grid):
    path = tmp_path / "coarse.npz"
    npz.save_coarse_npz(path, CoarseShape(random_grid((8, 8, 8))))
    data = path.read_bytes()
    for name, content, problem in [
            ("garbage", b"\x00" * 100, "not an .npz archive"),
            ("text", b"hello, a text file\n", "not an .npz archive"),
            ("empty", b"", "the file is empty"),
            ("truncated", data[: len(data) // 2], "not a valid .npz"),
            ("flipped", data[:60] + bytes([data[60] ^ 0xFF]) + data[61:], "not a valid .npz")]:
        bad = tmp_path / f"{name}.npz"
        bad.write_bytes(content)
        with pytest.raises(VoxelFileError, match=problem) as err:
            npz.load_coarse_npz(bad)
        assert "pickle" not in str(err.value) and f"{name}.npz" in str(err.value)


def test_style_file_with_wrong_colour_count_or_meta_raises(tmp_path, random_grid, rng):
    style = _small_style(random_grid, rng)
    path = tmp_path / "style.npz"
    npz.save_style(path, style)
    with np.load(path) as archive:
        arrays = dict(archive)
    _write_npz(path, **{**arrays, "surface_colors": arrays["surface_colors"][:-1]})
    with pytest.raises(VoxelFileError, match="surface_colors: expected uint8"):
        npz.load_style(path)
    _write_npz(path, **{**arrays, "meta": np.array("[1, 2]")})
    with pytest.raises(VoxelFileError, match="expected a JSON object"):
        npz.load_style(path)
    with pytest.raises(VoxelFileError, match="expected 'shaddr-coarse'"):
        npz.load_coarse_npz(path)


def test_saving_an_empty_style_or_unserialisable_meta_fails(tmp_path, random_grid, rng):
    empty = np.zeros((4, 4, 4), bool)
    with pytest.raises(GridError, match="style occupancy: expected at least one"):
        npz.save_style(tmp_path / "empty.npz", StyleShape("x", empty, np.zeros((4, 4, 4, 3),
                                                                                np.uint8)))
    style = _small_style(random_grid, rng)
    style.meta = {"when": object()}
    with pytest.raises(VoxelFileError, match="JSON"):
        npz.save_style(tmp_path / "meta.npz", style)
    assert not list(tmp_path.iterdir())  # nothing half-written is left behind
