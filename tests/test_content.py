"""Content shapes: deterministic, varied, turned, split, paired ground truth, and `prepare`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shaddr_core import cli, content, prepare
from shaddr_core.errors import ShaddrError, VoxelFileError
from shaddr_core.formats.npz import load_coarse_npz
from shaddr_core.voxels import downsample_max


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def test_content_is_deterministic_for_a_seed():
    for i in (0, 5, 37):
        a, b = content.content_item(7, i), content.content_item(7, i)
        assert a == b
        assert np.array_equal(content.coarse_shape(a), content.coarse_shape(b))
    assert content.content_item(7, 0).massing != content.content_item(8, 0).massing


def test_first_100_content_shapes_are_all_different():
    grids = [content.coarse_shape(content.content_item(0, i)) for i in range(100)]
    assert len({g.tobytes() for g in grids}) == 100
    for g in grids:
        assert g.shape == (32, 32, 32) and g.dtype == bool
        assert g[:, 0, :].any()  # standing on the ground
        xs, ys, zs = (np.flatnonzero(g.any(axis=a)) for a in ((1, 2), (0, 2), (0, 1)))
        sides = sorted([xs[-1] - xs[0] + 1, zs[-1] - zs[0] + 1])
        assert sides[0] >= 9 and sides[1] >= 10 and ys[-1] >= 2  # a good part of the grid


def test_content_shapes_are_turns_of_their_massing():
    base = content.coarse_shape(content.content_item(0, 8))
    for r in range(1, 4):
        turned = content.coarse_shape(content.content_item(0, 8 + r))
        assert np.array_equal(turned, np.rot90(base, r, axes=(0, 2)))
        assert not np.array_equal(turned, base)


def test_coarse_shape_is_the_max_pooled_fine_solid():
    from shaddr_core.procedural.massing import envelope

    item = content.content_item(0, 12)
    fine = envelope(item.massing, 256)
    assert np.array_equal(content.coarse_shape(item), downsample_max(fine, 8))


def test_split_is_fixed_per_massing_and_about_a_fifth():
    splits = [content.content_item(0, i).split for i in range(400)]
    for m in range(100):
        assert len(set(splits[4 * m:4 * m + 4])) == 1  # all four turns on one side
    share = np.mean([content.split_of(0, m) == "test" for m in range(1000)])
    assert 0.16 < share < 0.24


def test_ground_truth_is_the_content_in_every_style():
    from shaddr_core.procedural.catalog import STYLES
    from shaddr_core.voxels import dilate

    item = content.content_item(0, 6)  # two quarter turns
    assert item.rotation == 2
    coarse = content.coarse_shape(item)
    unturned = content.rotate_y(coarse, -2)
    mask = dilate(coarse, 1)  # where a generator may put voxels for this content shape
    for style in STYLES:
        gt = content.ground_truth(item, style, 64)
        assert gt.occupancy.shape == (64, 64, 64) and gt.meta["rotation"] == 2
        pooled = downsample_max(gt.occupancy, 2)
        assert (pooled & coarse).sum() / coarse.sum() > 0.95, style  # covers the content
        assert (pooled & ~mask).sum() / pooled.sum() < 0.01, style  # and stays in its mask
        assert iou(pooled, coarse) > iou(pooled, unturned) + 0.05, style


def test_prepare_writes_content_and_regenerates_ground_truth(tmp_path):
    out = prepare.prepare("building", tmp_path / "data", count=10, seed=3, progress=False)
    index = prepare.load_index(out)
    assert index["count"] == 10 and index["seed"] == 3 and len(index["items"]) == 10
    for e in index["items"]:
        shape = load_coarse_npz(out / e["file"], "building")
        expected = content.coarse_shape(content.content_item(3, e["index"]))
        assert np.array_equal(shape.occupancy, expected)
        assert e["file"].startswith(e["split"] + "/")
    train, test = prepare.content_files(out, "train"), prepare.content_files(out, "test")
    assert len(train) + len(test) == 10 and all(p.is_file() for p in train + test)
    assert len(prepare.load_content(out, "train")) == len(train)
    item = prepare.content_item(out, 5)
    assert item == content.content_item(3, 5)  # massing rebuilt from the stored parameters
    a = prepare.ground_truth(out, 5, "cabin", 64)
    b = content.ground_truth(content.content_item(3, 5), "cabin", 64)
    assert np.array_equal(a.occupancy, b.occupancy) and np.array_equal(a.colors, b.colors)


def test_prepare_command_line(tmp_path, capsys):
    out = tmp_path / "cli"
    code = cli.main(["prepare", "--category", "building", "--out", str(out), "--count", "4",
                     "--seed", "1"])
    assert code == 0
    assert len(list(out.rglob("*.npz"))) == 4 and (out / "index.json").is_file()
    assert cli.main(["prepare", "--category", "chair", "--out", str(out), "--count", "1"]) == 1
    assert "no content generator" in capsys.readouterr().err


def test_prepare_refuses_bad_requests(tmp_path):
    with pytest.raises(ShaddrError, match="count"):
        prepare.prepare("building", tmp_path, count=0, progress=False)
    (tmp_path / "index.json").write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(VoxelFileError, match="not a content index"):
        prepare.load_index(tmp_path)
    (tmp_path / "index.json").write_text("{ not json")
    with pytest.raises(VoxelFileError, match="corrupt index"):
        prepare.content_files(tmp_path, "train")
