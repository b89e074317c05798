"""formats/__init__.py: load_coarse / save_coarse dispatch by suffix and fit the category."""

import numpy as np
import pytest

from shaddr_core.errors import VoxelFileError
from shaddr_core.formats import load_coarse, save_coarse
from shaddr_core.formats.binvox import write_binvox
from shaddr_core.formats.vox import write_vox
from shaddr_core.shapes import CoarseShape
from shaddr_core.voxels import downsample_max


@pytest.mark.parametrize("suffix", [".vox", ".binvox", ".npz", ".VOX"])
def test_round_trip_through_every_format(tmp_path, random_grid, rng, suffix):
    occupancy = random_grid((32, 32, 32))
    labels = np.where(occupancy, rng.integers(0, 8, occupancy.shape), 0).astype(np.uint8)
    path = tmp_path / f"shape{suffix}"
    save_coarse(path, CoarseShape(occupancy, labels), category="building")
    shape = load_coarse(path, category="building")
    np.testing.assert_array_equal(shape.occupancy, occupancy)
    if suffix == ".binvox":
        assert shape.labels is None  # binvox has no labels
    else:
        np.testing.assert_array_equal(shape.labels, labels)


def test_a_fine_binvox_is_max_pooled_to_the_coarse_side(tmp_path, random_grid):
    fine = random_grid((64, 64, 64), density=0.02)
    path = tmp_path / "fine.binvox"
    write_binvox(path, fine)
    shape = load_coarse(path, category="building")
    np.testing.assert_array_equal(shape.occupancy, downsample_max(fine, 2))


def test_a_smaller_vox_model_is_centred_on_the_ground(tmp_path, random_grid):
    model = random_grid((10, 6, 20))
    model[0, 0, 0] = True
    path = tmp_path / "small.vox"
    write_vox(path, model)
    shape = load_coarse(path, category="chair")
    assert shape.occupancy.shape == (32, 32, 32)
    np.testing.assert_array_equal(shape.occupancy[11:21, 0:6, 6:26], model)
    assert shape.occupancy.sum() == model.sum()


def test_non_cubic_grid_without_category_becomes_a_cube(tmp_path, random_grid):
    path = tmp_path / "flat.vox"
    write_vox(path, random_grid((8, 3, 6)))
    assert load_coarse(path).occupancy.shape == (8, 8, 8)


def test_wrong_size_for_the_category_names_the_file(tmp_path, random_grid):
    path = tmp_path / "big.binvox"
    write_binvox(path, random_grid((40, 40, 40)))
    with pytest.raises(VoxelFileError, match=r"big.binvox: grid is 40x40x40, expected 32\^3 for "
                                             r"category 'building'"):
        load_coarse(path, category="building")
    assert load_coarse(path, category="car").occupancy.shape == (64, 64, 64)  # padded
    write_binvox(path, random_grid((70, 70, 70)))
    with pytest.raises(VoxelFileError, match=r"expected 64\^3 for category 'car'"):
        load_coarse(path, category="car")


def test_unknown_suffix_and_missing_file(tmp_path, random_grid):
    with pytest.raises(VoxelFileError, match="unknown file type '.stl'; expected one of .vox"):
        load_coarse(tmp_path / "shape.stl")
    with pytest.raises(VoxelFileError, match="unknown file type 'no suffix'"):
        save_coarse(tmp_path / "shape", CoarseShape(random_grid((4, 4, 4))))
    with pytest.raises(VoxelFileError, match="missing.npz: no such file"):
        load_coarse(tmp_path / "missing.npz")


@pytest.mark.parametrize("suffix", [".vox", ".binvox", ".npz"])
def test_an_empty_grid_saves_but_loads_only_when_allowed(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    save_coarse(path, CoarseShape(np.zeros((32, 32, 32), bool)))
    with pytest.raises(VoxelFileError, match=f"empty{suffix}: the grid is empty"):
        load_coarse(path, category="building")
    shape = load_coarse(path, category="building", allow_empty=True)
    assert shape.occupancy.shape == (32, 32, 32) and not shape.occupancy.any()


def test_a_file_with_the_wrong_content_for_its_suffix(tmp_path, random_grid):
    path = tmp_path / "really_binvox.vox"
    write_binvox(path, random_grid((4, 4, 4)))
    with pytest.raises(VoxelFileError, match="really_binvox.vox: not a MagicaVoxel file"):
        load_coarse(path)
