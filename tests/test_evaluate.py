"""The evaluation driver on tiny grids: methods, baselines, ground truth, inputs and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from shaddr_core import cli, content
from shaddr_core import evaluate as E
from shaddr_core.categories import Category
from shaddr_core.detailize import CARVE_LEVEL, Detailizer
from shaddr_core.errors import CheckpointError, VoxelFileError
from shaddr_core.formats.npz import save_style
from shaddr_core.metrics import detail_scores, edges
from shaddr_core.nets import GeometryGenerator, TextureGenerator
from shaddr_core.prepare import prepare
from shaddr_core.shapes import StyleShape
from shaddr_core.style_library import StyleEntry
from shaddr_core.train.checkpoint import atomic_save, model_from_checkpoint, new_checkpoint
from shaddr_core.train.presets import SMOKE
from shaddr_core.voxels import upsample_nearest

TINY = Category("tiny", coarse=4, n_styles=2)
COLORS = {"a": ((200, 40, 40), (120, 20, 20)), "b": ((40, 40, 200), (230, 230, 230)),
          "c": ((40, 160, 40), (20, 60, 20))}
GROOVES = {"a": lambda x, y, z: y % 4 == 1, "b": lambda x, y, z: (x + z) % 4 == 1,
           "c": lambda x, y, z: (x % 4 == 1) & (y % 8 < 4)}
SETTINGS = E.EvalSettings(n_patches=150, n_facade=100, n_candidates=400, seed=0)
RUN = {"category": "building", "test_shapes": 2, "styles": ["a", "b"], "seconds": 3.0}
"""What ``evaluate`` adds to ``run_evaluation``'s result that the tables show."""


def _box(lo, hi, side: int = 4) -> np.ndarray:
    grid = np.zeros((side,) * 3, bool)
    grid[tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))] = True
    return grid


def _styled(coarse: np.ndarray, name: str) -> StyleShape:
    """``coarse`` built in style "a" (horizontal grooves), "b" (vertical grooves) or "c" (short
    vertical grooves), the grooves in the style's second colour."""
    fine = upsample_nearest(coarse, 8)
    groove = edges(fine) & GROOVES[name](*np.indices(fine.shape))
    colors = np.empty((*fine.shape, 3), np.uint8)
    colors[:] = COLORS[name][0]
    colors[np.roll(groove, 1, axis=0) | np.roll(groove, -1, axis=0)] = COLORS[name][1]
    return StyleShape(name, fine & ~groove, colors)


@pytest.fixture(scope="module")
def result():
    styles = [_styled(_box((1, 0, 1), (3, 3, 3)), n) for n in ("a", "b")]
    shapes = [E.EvalShape(i, c, lambda name, c=c: _styled(c, name))
              for i, c in enumerate([_box((0, 0, 1), (3, 2, 3)), _box((1, 0, 0), (4, 3, 2))])]
    names = [s.name for s in styles]

    def perfect(coarse, t):
        gt = _styled(coarse, names[t])
        return E.Output(gt.occupancy, gt.colors)

    def swapped(coarse, t):
        return perfect(coarse, 1 - t)

    return E.run_evaluation(TINY, shapes, styles, {"model": perfect, "ablation": swapped},
                            SETTINGS, progress=False)


def test_every_method_scores_every_shape_in_every_style(result):
    assert list(result["methods"]) == ["model", "ablation", "nearest", "wrong_style",
                                       "ground_truth"]
    assert len(result["outputs"]) == 5 * 2 * 2
    for figures in result["methods"].values():
        assert list(figures) == list(E.METRICS)
        assert all(0.0 <= v <= 1.0 for k, v in figures.items() if k != "texture_contrast")
        assert figures["texture_contrast"] >= 0.0  # above 1: harsher than the truth


def test_the_ground_truth_is_the_ceiling_and_a_perfect_model_reaches_it(result):
    gt = result["methods"]["ground_truth"]
    assert result["methods"]["model"] == gt
    for key in ("strict_iou", "loose_iou", "gt_iou", "detail_precision", "detail_recall",
                "carved_precision", "carved_recall", "style_precision", "style_recall",
                "div_iou", "texture_nearest_own", "palette_recall"):
        assert gt[key] == 1.0, key
    assert gt["added_precision"] == gt["added_recall"] == 0.0  # grooves only: nothing added
    assert gt["texture_distance"] < 0.1  # the style's colours, in other proportions
    assert gt["texture_error"] == 0.0 and gt["texture_contrast"] == 1.0
    assert gt["facade_detail"] > 0.5  # grooved walls: detail that is matched


def test_nearest_upsampling_keeps_the_input_and_adds_nothing(result):
    near = result["methods"]["nearest"]
    assert near["strict_iou"] == 1.0 and near["loose_iou"] == 1.0
    assert near["detail_precision"] == 0.0 and near["detail_recall"] == 0.0
    assert near["carved_precision"] == near["carved_recall"] == 0.0
    assert near["div_iou"] == 0.0 and near["div_fscore"] == 0.0  # one geometry for all styles
    assert near["facade_detail"] == 0.0
    assert near["gt_iou"] < 1.0
    assert near["texture_distance"] > 5 * result["methods"]["ground_truth"]["texture_distance"]
    assert near["texture_contrast"] == 0.0 and near["texture_error"] > 0.0  # one flat colour
    # the mean colour is a's red (most of its surface), not its grooves; of b's half blue and
    # half white it is neither
    palette = {s: f["palette_recall"] for s, f in result["by_style"]["nearest"].items()}
    assert 0.9 < palette["a"] < 1.0 and palette["b"] == 0.0


def test_swapped_styles_lose_diversity_and_texture(result):
    swapped = result["methods"]["ablation"]
    assert swapped["div_iou"] == 0.0 and swapped["texture_nearest_own"] == 0.0
    assert swapped["style_precision"] == swapped["style_recall"] == 0.0  # the other's detail
    assert swapped["detail_recall"] > 0.0  # which the plain detail figures still credit
    assert swapped["gt_iou"] < 1.0 and swapped["texture_distance"] > 0.5
    assert swapped["palette_recall"] == 0.0  # none of the truth's colours
    rows = [r for r in result["outputs"] if r["method"] == "ablation"]
    assert {(r["content"], r["style"]) for r in rows} == {(0, "a"), (0, "b"), (1, "a"), (1, "b")}
    assert all(r["div_iou_nearest"] != r["style"] for r in rows)  # each looks like the other
    model = [r for r in result["outputs"] if r["method"] == "model"]
    assert all(r["div_iou_nearest"] == r["style"] for r in model)
    assert result["confusions"]["ablation"] in ([["a", "b", 2], ["b", "a", 2]],
                                                [["b", "a", 2], ["a", "b", 2]])
    assert result["confusions"]["model"] == result["confusions"]["ground_truth"] == []
    assert all(r["texture_nearest"] != r["style"] for r in rows)  # the other's colours
    assert all(r["texture_nearest"] == r["style"] for r in model)
    assert result["texture_confusions"]["ablation"] in ([["a", "b", 2], ["b", "a", 2]],
                                                        [["b", "a", 2], ["a", "b", 2]])
    assert result["texture_confusions"]["model"] == []
    assert result["missing_colors"]["model"] == []
    assert all(r["palette_missing"] is None for r in model)


def test_the_wrong_style_control_is_the_previous_styles_truth(result):
    # with two styles the previous one is the other: the swapped "ablation" of the fixture
    assert result["methods"]["wrong_style"] == result["methods"]["ablation"]
    assert result["confusions"]["wrong_style"] == result["confusions"]["ablation"]


def test_the_wrong_style_control_takes_the_previous_styles_truth():
    names = ("a", "b", "c")
    styles = [_styled(_box((1, 0, 1), (3, 3, 3)), n) for n in names]
    coarse = _box((0, 0, 1), (3, 2, 3))
    shape = E.EvalShape(0, coarse, lambda name: _styled(coarse, name))
    result = E.run_evaluation(Category("tiny3", coarse=4, n_styles=3), [shape], styles, {},
                              SETTINGS, progress=False)
    rows = {r["style"]: r for r in result["outputs"] if r["method"] == "wrong_style"}
    truth = {n: _styled(coarse, n).occupancy for n in names}
    for t, name in enumerate(names):
        previous, following = truth[names[t - 1]], truth[names[(t + 1) % 3]]
        assert rows[name]["gt_iou"] == detail_scores(previous, truth[name], coarse).iou
        assert rows[name]["gt_iou"] != detail_scores(following, truth[name], coarse).iou
    assert result["methods"]["wrong_style"]["texture_nearest_own"] == 0.0


def test_by_style_takes_each_methods_means_apart_by_the_outputs_style(result):
    split = result["by_style"]
    assert list(split) == list(result["methods"])
    assert split["ablation"]["a"] != split["ablation"]["b"]  # so a mix-up of styles shows
    for method, styles in split.items():
        assert list(styles) == ["a", "b"]
        for style, figures in styles.items():
            rows = [r for r in result["outputs"] if (r["method"], r["style"]) == (method, style)]
            assert len(rows) == 2 and list(figures) == list(E.METRICS)
            assert figures["gt_iou"] == pytest.approx(np.mean([r["gt_iou"] for r in rows]),
                                                      abs=1e-4)
        for metric, mean in result["methods"][method].items():
            assert np.mean([f[metric] for f in styles.values()]) == pytest.approx(mean, abs=1e-4)
    # style "a" of the control is "b"'s truth, as the swapped model's output for "a" is
    assert split["wrong_style"] == split["ablation"]
    assert all(split["model"][s]["detail_recall"] == 1.0 for s in ("a", "b"))


def test_format_table_adds_a_table_by_style_per_chosen_metric(result):
    table = E.format_table({**result, **RUN}, ("gt_iou", "div_iou"))
    blocks = table.split("\n\n")
    assert len(blocks) == 3 and blocks[0] == E.format_table({**result, **RUN})
    lines = blocks[1].splitlines()
    assert lines[0].split() == ["gt_iou", "model", "ablation", "nearest", "wrong_style",
                                "ground_truth"]
    assert [ln.split()[0] for ln in lines[1:]] == ["a", "b", "all"]
    gt_iou = {s: result["by_style"]["ablation"][s]["gt_iou"] for s in ("a", "b")}
    assert lines[1].split()[2] == f"{gt_iou['a']:.3f}"
    assert lines[2].split()[1:] == [f"{result['by_style'][m]['b']['gt_iou']:.3f}"
                                    for m in result["methods"]]
    assert lines[3].split()[1:] == [f"{f['gt_iou']:.3f}" for f in result["methods"].values()]
    assert blocks[2].splitlines()[0].split()[0] == "div_iou"


def test_format_table_shows_each_metric_for_each_method(result):
    table = E.format_table({**result, **RUN})
    lines = table.splitlines()
    assert lines[0].split() == ["metric", "model", "ablation", "nearest", "wrong_style",
                                "ground_truth"]
    assert [ln.split()[0] for ln in lines[1:-4]] == list(E.METRICS)
    recall = lines[1 + E.METRICS.index("detail_recall")].split()
    swapped = f"{result['methods']['ablation']['detail_recall']:.3f}"
    assert recall[1:] == ["1.000", swapped, "0.000", swapped, "1.000"]
    # a result without the levels among its settings was read at one level, before they were
    assert ("2 test shapes x 2 styles, models solid above occupancy 0.4 (0.4 inside the "
            "coarse shape)") in lines[-4]
    read = {**result, **RUN, "settings": {"level": 0.45, "carve_level": CARVE_LEVEL}}
    assert (f"models solid above occupancy 0.45 ({CARVE_LEVEL + 0.05:g} inside the coarse "
            "shape)") in E.format_table(read)
    assert lines[-3].startswith("ablation: looks most like another style (Div-IoU): ")
    assert lines[-2].startswith("ablation: colours nearest another style's: ")
    assert all("a -> b x2" in ln and "b -> a x2" in ln for ln in lines[-3:-1])
    # each swapped output lacks its truth's main colour: a's red, b's blue
    assert lines[-1].startswith("ablation: lacks a colour of its truth (>= 5% of the truth's "
                                "surface): ")
    assert "a -> #c82828 x2" in lines[-1] and "b -> #2828c8 x2" in lines[-1]


def test_missing_colours_are_grouped_by_colour_within_a_style():
    rows = [{"style": "a", "palette_missing": c}
            for c in ("#c82828", "#2828c8", "#ca2a26", "#c62826", None)]
    rows.append({"style": "b", "palette_missing": "#c82828"})
    assert E.missing_colors(rows) == [["a", "#c82927", 3], ["a", "#2828c8", 1],
                                      ["b", "#c82828", 1]]
    assert E.missing_colors([{"style": "a", "palette_missing": None}]) == []


def test_exemplar_scores_are_the_paired_figures_on_the_styles_own_shapes():
    styles = [_styled(_box((1, 0, 1), (3, 3, 3)), n) for n in ("a", "b")]
    names = [s.name for s in styles]

    def perfect(coarse, t):
        return E.Output(_styled(coarse, names[t]).occupancy, None)

    def swapped(coarse, t):
        return perfect(coarse, 1 - t)

    def plain(coarse, t):
        return E.Output(upsample_nearest(coarse, 8), None)

    scores = E.exemplar_scores(styles, {"model": perfect, "ablation": swapped, "plain": plain},
                               progress=False)
    assert list(scores["model"]) == list(E.PAIRED)
    assert scores["model"]["gt_iou"] == scores["model"]["carved_recall"] == 1.0
    assert scores["ablation"]["gt_iou"] < 1.0 and scores["ablation"]["detail_recall"] < 1.0
    assert scores["plain"]["detail_precision"] == scores["plain"]["detail_recall"] == 0.0
    table = E.format_table({"methods": {"nearest": {"strict_iou": 1.0}}, "test_shapes": 1,
                            "styles": names, "seconds": 1.0, "exemplars": scores})
    lines = table.splitlines()
    at = lines.index("on the exemplars' own coarse shapes (self-reconstruction):")
    assert lines[at + 1].split() == ["metric", "model", "ablation", "plain"]
    assert lines[at + 2].split() == ["gt_iou", "1.000", f"{scores['ablation']['gt_iou']:.3f}",
                                     f"{scores['plain']['gt_iou']:.3f}"]
    assert len(lines) == at + 2 + len(E.PAIRED)


def _write_model(path, style_names: list[str]) -> None:
    category = Category("tiny10", coarse=10, n_styles=len(style_names))
    torch.manual_seed(0)
    geometry, texture = GeometryGenerator(SMOKE.geometry), TextureGenerator(SMOKE.texture)
    with torch.no_grad():
        geometry.outputs["to_fine"].bias.fill_(0.45)
    ckpt = new_checkpoint(category, SMOKE, style_names, 1)
    codes = {"table": torch.randn(len(style_names), 8)}
    ckpt["phases"]["geometry"] = {"step": 5, "models": {
        "geometry_generator": geometry.state_dict(), "geometry_codes": codes}}
    ckpt["phases"]["texture"] = {"step": 3, "models": {
        "texture_generator": texture.state_dict(), "texture_codes": {"table": -codes["table"]}}}
    atomic_save(model_from_checkpoint(ckpt), path)


def test_model_method_maps_styles_by_name(tmp_path):
    _write_model(tmp_path / "model.pt", ["b", "a"])
    run = E.model_method("tiny10", tmp_path, "cpu", ["a", "b"])
    coarse = np.zeros((10, 10, 10), bool)
    coarse[3:7, 0:5, 3:7] = True
    out = run(coarse, 0)  # evaluated style "a" is the model's code 1
    want = Detailizer.from_checkpoint(tmp_path, category="tiny10", device="cpu").detailize(
        coarse, 1, 1)
    assert out.occupancy.dtype == bool and out.occupancy.shape == (80, 80, 80)
    np.testing.assert_array_equal(out.occupancy, want.occupancy > 0.4)
    assert out.colors.shape == (80, 80, 80, 3) and out.colors.dtype == np.uint8
    with pytest.raises(CheckpointError, match="no style c"):
        E.model_method("tiny10", tmp_path, "cpu", ["a", "c"])
    level = float(np.median(want.occupancy[want.occupancy > 0.4]))  # half of the solid
    high = E.model_method("tiny10", tmp_path, "cpu", ["a", "b"], level=level)(coarse, 0)
    np.testing.assert_array_equal(high.occupancy, want.occupancy > level)
    assert 0 < high.occupancy.sum() < out.occupancy.sum()
    paper = E.model_method("tiny10", tmp_path, "cpu", ["a", "b"], carve_level=0.4)(coarse, 0)
    want = Detailizer.from_checkpoint(tmp_path, category="tiny10", device="cpu",
                                      carve_level=0.4).detailize(coarse, 1, 1)
    np.testing.assert_array_equal(paper.occupancy, want.occupancy > 0.4)
    assert (paper.occupancy & ~out.occupancy).any()  # the default carves more inside


def test_load_test_shapes_spans_massings_before_turns(tmp_path):
    prepare("building", tmp_path, count=60, seed=0, progress=False)
    everything = E.load_test_shapes(tmp_path, "building")
    items = [content.content_item(0, s.index) for s in everything]
    assert items and all(i.split == "test" for i in items)
    assert [i.rotation for i in items] == sorted(i.rotation for i in items)
    first = E.load_test_shapes(tmp_path, "building", limit=3)
    assert [s.index for s in first] == [s.index for s in everything[:3]]
    np.testing.assert_array_equal(first[0].coarse, content.coarse_shape(items[0]))
    with pytest.raises(VoxelFileError, match="prepare"):
        E.load_test_shapes(tmp_path / "nowhere", "building")


def test_eval_styles_keeps_the_styles_with_a_ground_truth(tmp_path, monkeypatch):
    shape = _styled(_box((1, 0, 1), (3, 3, 3)), "a")
    for name in ("georgian", "custom"):
        save_style(tmp_path / f"{name}.npz", StyleShape(name, shape.occupancy, shape.colors))
    monkeypatch.setattr(E, "list_styles", lambda category: [
        StyleEntry(n, tmp_path / f"{n}.npz", True) for n in ("custom", "georgian")])
    styles = E.eval_styles("building")
    assert [s.name for s in styles] == ["georgian"]
    np.testing.assert_array_equal(styles[0].occupancy, shape.occupancy)
    monkeypatch.setattr(E, "list_styles", lambda category: [])
    with pytest.raises(VoxelFileError, match="build-styles"):
        E.eval_styles("building")


def test_cli_evaluate_passes_its_options_and_writes_json(tmp_path, monkeypatch, capsys):
    seen = {}

    def fake(category, checkpoint, ablation, content_dir, limit, settings, device):
        seen.update(category=category, checkpoint=checkpoint, ablation=ablation,
                    content=content_dir, limit=limit, settings=settings)
        return {"category": category, "test_shapes": 1, "styles": ["a"], "seconds": 1.0,
                "methods": {"nearest": {"strict_iou": 1.0}}, "outputs": [{"method": "nearest"}]}

    monkeypatch.setattr(E, "evaluate", fake)
    out = tmp_path / "r" / "eval.json"
    code = cli.main(["evaluate", "--category", "building", "--content", str(tmp_path),
                     "--limit", "3", "--patches", "50", "--candidates", "70", "--json",
                     "--out", str(out), "--ablation", str(tmp_path / "abl.pt")])
    assert code == 0
    assert seen["limit"] == 3 and seen["content"] == tmp_path and seen["checkpoint"] is None
    assert seen["ablation"] == tmp_path / "abl.pt"
    assert seen["settings"] == E.EvalSettings(50, 50, 70, 0, level=0.4)
    printed = json.loads(capsys.readouterr().out)
    assert printed["methods"]["nearest"]["strict_iou"] == 1.0 and "outputs" not in printed
    assert json.loads(out.read_text())["outputs"] == [{"method": "nearest"}]
    cli.main(["evaluate", "--category", "building"])
    assert "strict_iou" in capsys.readouterr().out
    cli.main(["evaluate", "--category", "building", "--level", "0.55", "--json"])
    assert seen["settings"].level == 0.55 and seen["settings"].carve_level is None
    cli.main(["evaluate", "--category", "building", "--carve-level", "0.4", "--json"])
    assert seen["settings"] == E.EvalSettings(1000, 1000, 2000, 0, 0.4, 0.4)


def _saved(tmp_path, result, **changes) -> str:
    path = tmp_path / "saved.json"
    saved = {**result, **RUN, **changes}
    path.write_text(json.dumps({k: v for k, v in saved.items() if v is not None}))
    return str(path)


def test_cli_evaluate_from_shows_a_saved_result_by_style(result, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(E, "evaluate", None)  # nothing is scored again
    saved = _saved(tmp_path, result, by_style=None)  # as written before by_style was kept
    assert cli.main(["evaluate", "--category", "building", "--from", saved,
                     "--by-style", "gt_iou"]) == 0
    shown = capsys.readouterr().out
    assert shown.strip() == E.format_table({**result, **RUN}, ("gt_iou",))
    assert cli.main(["evaluate", "--category", "building", "--from", saved, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["by_style"] == result["by_style"]


@pytest.mark.parametrize("content, problem", [
    ('{"methods": {', "cannot read an evaluation result"),
    ("[1, 2]", "not an evaluation result"),
    ('{"category": "building", "methods": {}}', "(no test_shapes, styles, seconds, outputs)"),
    ('{"category": "building", "test_shapes": 1, "styles": [], "seconds": "1", "methods": [], '
     '"outputs": []}', "an evaluation result with malformed seconds, methods"),
    ('{"category": "building", "test_shapes": 1, "styles": [], "seconds": 1, "methods": {}, '
     '"outputs": [{"method": "model"}]}', "an output's figures are malformed (KeyError('style'))"),
    ('{"category": "building", "test_shapes": 1, "styles": [], "seconds": 1, "methods": {}, '
     '"outputs": [], "settings": {"level": "high"}}',
     "an evaluation result with malformed settings"),
    (None, "a result of category 'chair', not 'building'"),
])
def test_cli_evaluate_from_names_the_file_and_its_problem(result, tmp_path, capsys, content,
                                                          problem):
    path = _saved(tmp_path, result, category="chair")
    if content is not None:
        (tmp_path / "saved.json").write_text(content)
    assert cli.main(["evaluate", "--category", "building", "--from", path]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and path in err and problem in err


def test_cli_evaluate_refuses_scoring_options_with_from_and_unknown_metrics(tmp_path, capsys):
    for argv, problem in ((["--from", "r.json", "--limit", "2"], "--limit would score anew"),
                          (["--from", "r.json", "--seed", "0", "--patches", "9"],
                           "--patches would score anew"),
                          (["--from", "r.json", "--level", "0.5"], "--level would score anew"),
                          (["--from", "r.json", "--carve-level", "0.5"],
                           "--carve-level would score anew"),
                          (["--level", "0.9", "--carve-level", "0.9"],
                           "shape at 1.4: nothing is solid there"),
                          (["--level", "1.2"], "1.2 is not between 0 and 1"),
                          (["--by-style", "div_iou,recall"], "unknown metric recall")):
        with pytest.raises(SystemExit) as exit_:
            cli.main(["evaluate", "--category", "building", *argv])
        assert exit_.value.code == 2 and problem in capsys.readouterr().err
