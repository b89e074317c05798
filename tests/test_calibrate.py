"""The carve level a model is read at: counting, scoring and choosing it, and where it is kept."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from shaddr_core import calibrate as C
from shaddr_core import cli
from shaddr_core import evaluate as E
from shaddr_core import prepare as prepare_
from shaddr_core.categories import CATEGORIES, Category
from shaddr_core.detailize import CARVE_LEVEL, Detailizer, stored_carve_level
from shaddr_core.errors import CheckpointError, ShaddrError, VoxelFileError
from shaddr_core.nets import GeometryGenerator
from shaddr_core.prepare import prepare
from shaddr_core.procedural.catalog import STYLES
from shaddr_core.train.checkpoint import (
    atomic_save,
    load_model,
    model_from_checkpoint,
    new_checkpoint,
    write_carve_level,
)
from shaddr_core.train.presets import SMOKE


def _write_model(path, category: Category, style_names: list[str], preset=SMOKE) -> None:
    torch.manual_seed(0)
    geometry = GeometryGenerator(preset.geometry)
    with torch.no_grad():
        geometry.outputs["to_fine"].bias.fill_(0.3)
    ckpt = new_checkpoint(category, preset, style_names, 1)
    ckpt["phases"]["geometry"] = {"step": 5, "models": {
        "geometry_generator": geometry.state_dict(),
        "geometry_codes": {"table": torch.randn(len(style_names), 8)}}}
    atomic_save(model_from_checkpoint(ckpt), path)


def test_count_levels_splits_the_detail_at_the_coarse_surface():
    coarse = np.zeros((2, 2, 2), bool)
    coarse[0] = True  # fine x < 8 inside
    truth = np.zeros((16, 16, 16), bool)
    truth[:6] = True  # carves x 6, 7
    truth[8, :4] = True  # adds 4 x 16 voxels
    occ = np.zeros((16, 16, 16), np.float32)
    occ[:8] = 0.9
    occ[6:8] = 0.5  # carved from 0.5 up
    occ[7, :8] = 0.3  # half of one carved layer already at 0.4
    occ[8, :4, :8] = 0.45  # half of the added voxels
    occ[9, :2] = 0.6  # added, wrongly
    counts = C.count_levels(occ, coarse, truth, levels=(0.4, 0.5, 0.9))
    assert (counts.truth_added, counts.truth_carved) == (64, 512)
    assert (counts.added, counts.added_right) == (32 + 32, 32)
    np.testing.assert_array_equal(counts.carved, [128, 512, 2048])
    np.testing.assert_array_equal(counts.carved_right, [128, 512, 512])


def _counts(carved, carved_right, truth_carved=100, added=10, added_right=5):
    return C.LevelCounts(20, truth_carved, added, added_right, np.array(carved),
                         np.array(carved_right))


def test_score_levels_takes_means_over_outputs_and_their_f1():
    a = _counts([10, 30, 90], [10, 25, 45])
    b = _counts([0, 0, 0], [0, 0, 0], added=0, added_right=0)  # changes nothing: precision 0
    scores = C.score_levels([a, b], levels=(0.4, 0.5, 0.6))
    assert [s.level for s in scores] == [0.4, 0.5, 0.6]
    assert scores[1].precision == pytest.approx((30 / 40 + 0.0) / 2)
    assert scores[1].recall == pytest.approx((30 / 120 + 0.0) / 2)
    p, r = scores[2].precision, scores[2].recall
    assert scores[2].f1 == pytest.approx(2 * p * r / (p + r))
    empty = _counts([10, 30, 90], [0, 0, 0], truth_carved=0, added_right=0)
    empty.truth_added = 0  # an output whose truth has no detail: left out of recall only
    with_empty = C.score_levels([a, b, empty], levels=(0.4, 0.5, 0.6))
    assert with_empty[1].recall == pytest.approx(scores[1].recall)
    assert with_empty[1].precision == pytest.approx((30 / 40 + 0.0 + 0.0) / 3)
    with pytest.raises(ShaddrError, match="no outputs"):
        C.score_levels([])
    with pytest.raises(ShaddrError, match="no ground truth adds or carves"):
        C.score_levels([empty], levels=(0.4, 0.5, 0.6))


def test_choose_level_takes_the_best_f1_short_of_a_cliff():
    def scores(*f1):
        return [C.LevelScore(0.4 + 0.1 * i, 0.0, 0.0, f) for i, f in enumerate(f1)]

    assert C.choose_level(scores(0.60, 0.65, 0.645, 0.50)) == pytest.approx(0.5)
    # 0.6 is the best, but 0.7 falls 0.04 below it: a level at a cliff is not taken
    assert C.choose_level(scores(0.60, 0.65, 0.66, 0.62)) == pytest.approx(0.5)
    assert C.choose_level(scores(0.60, 0.65, 0.66, 0.655), cliff=0.01) == pytest.approx(0.6)
    with pytest.raises(ShaddrError, match="cliff"):
        C.choose_level(scores(0.9, 0.5))


def test_calibration_massings_are_unturned_train_ones_no_extra_exemplar_takes(tmp_path):
    prepare("building", tmp_path, count=60, seed=0, progress=False)
    train = prepare_.train_massings(prepare_.load_index(tmp_path))
    assert train and all(e["split"] == "train" and e["rotation"] == 0 for e in train)
    assert [e["massing"] for e in train] == sorted(e["massing"] for e in train)
    chosen = C.calibration_items(tmp_path, 3, extra_exemplars=2)
    assert chosen == train[-3:] and not {e["index"] for e in chosen} & \
        {e["index"] for e in train[:2]}
    every = C.calibration_items(tmp_path, len(train) - 2, extra_exemplars=2)
    assert every == train[2:]
    with pytest.raises(VoxelFileError, match=f"{len(train) - 2} train massings beside the 2"):
        C.calibration_items(tmp_path, len(train) - 1, extra_exemplars=2)


def test_a_stored_carve_level_is_what_the_model_is_read_at(tmp_path, monkeypatch):
    category = Category("tiny10", coarse=10, n_styles=2)
    path = tmp_path / "model.pt"
    _write_model(path, category, ["a", "b"])
    assert load_model(path).carve_level is None
    assert stored_carve_level(tmp_path) == CARVE_LEVEL
    assert Detailizer.from_checkpoint(tmp_path).carve_level == CARVE_LEVEL
    write_carve_level(path, 0.55)
    assert load_model(path).carve_level == 0.55 and stored_carve_level(path) == 0.55
    assert Detailizer.from_checkpoint(path).carve_level == 0.55
    assert Detailizer.from_checkpoint(path, carve_level=0.4).carve_level == 0.4
    coarse = np.zeros((10, 10, 10), bool)
    coarse[3:7, 0:5, 3:7] = True
    want = Detailizer.from_checkpoint(path, carve_level=0.55).detailize(coarse, 0, 0)
    got = E.model_method("tiny10", path, "cpu", ["a", "b"])(coarse, 0)  # as error-maps reads
    np.testing.assert_array_equal(got.occupancy, want.occupancy > 0.4)
    other = tmp_path / "ablation.pt"
    _write_model(other, category, ["a", "b"])  # no level of its own
    read = []
    monkeypatch.setattr(E, "load_test_shapes", lambda *a: [])
    monkeypatch.setattr(E, "eval_styles", lambda category: [])
    monkeypatch.setattr(E, "get_category", lambda name: category)
    monkeypatch.setattr(E, "model_method", lambda cat, path, dev, names, level, carve:
                        read.append((path.name, carve)))
    monkeypatch.setattr(E, "run_evaluation", lambda *a: {"methods": {}, "outputs": []})
    monkeypatch.setattr(E, "exemplar_scores", lambda *a: {})
    own = E.evaluate("tiny10", path, other, tmp_path, progress=False)["settings"]
    assert read == [("model.pt", 0.55), ("ablation.pt", CARVE_LEVEL)]
    assert own["carve_level"] == 0.55 and own["ablation_carve_level"] == CARVE_LEVEL
    assert "the ablation's at 0.6" in E.format_table(
        {"methods": {}, "test_shapes": 0, "styles": [], "seconds": 0, "settings": own})
    given = E.evaluate("tiny10", path, other, tmp_path,
                       settings=E.EvalSettings(carve_level=0.45), progress=False)["settings"]
    assert read[2:] == [("model.pt", 0.45), ("ablation.pt", 0.45)]
    assert given["carve_level"] == 0.45 and "ablation_carve_level" not in given
    with pytest.raises(CheckpointError, match="finds nothing solid there") as err:
        E.evaluate("tiny10", path, None, tmp_path, settings=E.EvalSettings(level=0.9),
                   progress=False)
    assert str(path) in str(err.value)
    with pytest.raises(ValueError, match="between 0 and 1"):
        write_carve_level(path, 1.0)
    obj = torch.load(path, weights_only=True)
    for bad in ("high", 1.5):
        atomic_save({**obj, "carve_level": bad}, path)
        with pytest.raises(CheckpointError, match=f"carve_level {bad!r} is not a level") as err:
            load_model(path)
        assert str(path) in str(err.value) and "\n" not in str(err.value)
    ckpt = new_checkpoint(category, SMOKE, ["a", "b"], 1)
    atomic_save(ckpt, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="training checkpoint"):
        write_carve_level(tmp_path / "checkpoint.pt", 0.5)


def test_cli_calibrate_scores_train_massings_and_writes_the_level(tmp_path, capsys,
                                                                  monkeypatch):
    data = tmp_path / "data"
    prepare("building", data, count=60, seed=0, progress=False)
    names = ["cabin", "tudor"]
    assert all(n in STYLES for n in names)
    monkeypatch.setattr(C, "eval_styles", lambda category: [STYLES[n] for n in names])
    model = tmp_path / "model.pt"
    _write_model(model, CATEGORIES["building"], names, replace(SMOKE, extra_exemplars=2))
    seen, counted, asked = [], [], []
    count, items = C.count_levels, C.calibration_items
    monkeypatch.setattr(C, "count_levels", lambda occ, *a: seen.append(occ.copy()) or
                        counted.append(count(occ, *a)) or counted[-1])
    monkeypatch.setattr(C, "calibration_items", lambda *a: asked.append(a) or items(*a))
    argv = ["calibrate", "--category", "building", "--checkpoint", str(model), "--content",
            str(data), "--shapes", "1"]
    assert cli.main(argv) == 0
    table = capsys.readouterr().out
    assert "1 train massings x 2 styles" in table and table.count("<- chosen") == 1
    chosen = float(next(line for line in table.splitlines() if "chosen" in line).split()[0])
    assert len(counted) == 2 and chosen == C.choose_level(C.score_levels(counted))
    assert load_model(model).carve_level is None
    assert asked == [(data, 1, 2)]  # the model's preset has 2 extra exemplars: not those
    # the counts read the generator's own output (the detailizer at one level)
    want = Detailizer.from_checkpoint(model, carve_level=0.4)
    coarse = E.eval_shapes(data, "building", C.calibration_items(data, 1, 2))[0].coarse
    np.testing.assert_array_equal(seen[0], want.detailize(coarse, 0, 0).occupancy)
    assert cli.main([*argv, "--write", "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["level"] == chosen == load_model(model).carve_level
    assert f"wrote carve level {chosen:g} into {model}" in out.err
    assert cli.main([*argv, "--shapes", "10000"]) == 1
    assert "10000 asked for" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main([*argv, "--shapes", "0"])
    assert "0 is not a positive whole number" in capsys.readouterr().err
    ckpt = tmp_path / "run" / "checkpoint.pt"
    atomic_save(new_checkpoint(CATEGORIES["building"], SMOKE, names, 1), ckpt)
    done = len(counted)
    assert cli.main([*argv[:4], str(ckpt.parent), *argv[5:], "--write"]) == 1
    assert "is a training checkpoint" in capsys.readouterr().err
    assert len(counted) == done  # refused before any work
