"""Paired differences between evaluated methods (tests/test_compare.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from shaddr_core import cli
from shaddr_core import compare as C
from shaddr_core.errors import ShaddrError, VoxelFileError


def _result(figures: dict[str, dict[tuple[int, str], float]], **settings) -> dict:
    """A result as `evaluate --out` writes it: figures[method][(content, style)] = the
    detail_recall of that output (gt_iou 1 - it, so two metrics move apart)."""
    outputs = [{"method": m, "content": c, "style": s, "detail_recall": v, "gt_iou": 1.0 - v}
               for m, rows in figures.items() for (c, s), v in rows.items()]
    styles = sorted({s for rows in figures.values() for _, s in rows})
    methods = {m: {"detail_recall": float(np.mean(list(rows.values())))}
               for m, rows in figures.items()}
    return {"category": "building", "test_shapes": 2, "styles": styles, "seconds": 1.0,
            "methods": methods, "outputs": outputs,
            "settings": {"seed": 0, "level": 0.4, **settings}}


def _write(path: Path, result: dict) -> str:
    path.write_text(json.dumps(result))
    return str(path)


BASE = {(1, "a"): 0.5, (1, "b"): 0.4, (2, "a"): 0.6, (2, "b"): 0.3}


def test_differences_pair_outputs_by_shape_and_style_not_by_order(tmp_path):
    other = {(2, "b"): 0.35, (1, "b"): 0.5, (2, "a"): 0.6, (1, "a"): 0.7}  # another order
    a = C.load_side(_write(tmp_path / "a.json", _result({"model": BASE})), "building")
    b = C.load_side(_write(tmp_path / "b.json", _result({"model": other})), "building")
    recall, gt = C.paired_differences(a, b, ("detail_recall", "gt_iou"))
    d = np.array([other[k] - BASE[k] for k in sorted(BASE)])
    assert recall.outputs == 4 and recall.metric == "detail_recall"
    assert recall.diff == pytest.approx(d.mean())
    assert recall.stderr == pytest.approx(d.std(ddof=1) / 2)
    assert (recall.higher, recall.lower) == (3, 0)  # one output unchanged
    assert recall.base == pytest.approx(np.mean(list(BASE.values())))
    assert gt.diff == pytest.approx(-d.mean()) and (gt.higher, gt.lower) == (0, 3)


def test_two_methods_of_one_result_compare_and_unshared_outputs_are_left_out(tmp_path):
    ablation = {(1, "a"): 0.2, (1, "b"): 0.2, (2, "a"): 0.2, (3, "a"): 0.9}
    path = _write(tmp_path / "r.json", _result({"model": BASE, "ablation": ablation}))
    model, abl = C.load_side(path, "building"), C.load_side(path + ":ablation", "building")
    assert model.label.endswith("r.json:model") and abl.label.endswith("r.json:ablation")
    (recall,) = C.paired_differences(model, abl, ("detail_recall",))
    assert recall.outputs == 3
    assert recall.diff == pytest.approx(((0.2 - 0.5) + (0.2 - 0.4) + (0.2 - 0.6)) / 3)
    assert C.unpaired(model, abl) == (1, 1)
    text = C.format_paired([recall], model, abl)
    assert "paired over 3 outputs" in text and "left out: 1 outputs only in" in text
    row = text.splitlines()[-1].split()
    assert row[0] == "detail_recall" and row[-2:] == ["0", "3"]


def test_a_single_output_has_no_standard_error(tmp_path):
    one = {(1, "a"): 0.5}
    a = C.load_side(_write(tmp_path / "a.json", _result({"model": one})), "building")
    b = C.load_side(_write(tmp_path / "b.json", _result({"model": {(1, "a"): 0.8}})),
                    "building")
    (p,) = C.paired_differences(a, b, ("detail_recall",))
    assert math.isnan(p.stderr) and p.diff == pytest.approx(0.3)
    assert C.paired_json([p], a, b)["metrics"]["detail_recall"]["stderr"] is None
    assert " - " in C.format_paired([p], a, b).splitlines()[-1]


def test_a_result_from_before_the_levels_were_settings_was_read_at_one_level(tmp_path):
    old = _result({"model": BASE})
    del old["settings"]
    new = _result({"model": BASE}, carve_level=0.6)
    a = C.load_side(_write(tmp_path / "old.json", old), "building")
    b = C.load_side(_write(tmp_path / "new.json", new), "building")
    assert C.setting_changes(a, b) == {"carve_level": [0.4, 0.6], "seed": [None, 0]}


def test_a_non_finite_figure_is_an_error_naming_the_output(tmp_path):
    a = C.load_side(_write(tmp_path / "a.json", _result({"model": BASE})), "building")
    nan = {**BASE, (2, "a"): float("nan")}
    b = C.load_side(_write(tmp_path / "b.json", _result({"model": nan})), "building")
    with pytest.raises(ShaddrError, match=r"b.json:model: output \(2, 'a'\) has detail_recall "
                                          r"nan, not a finite number"):
        C.paired_differences(a, b, ("detail_recall",))


def test_a_colon_in_the_path_is_not_taken_for_a_method():
    assert C.parse_side("runs/a:b/eval.json") == (Path("runs/a:b/eval.json"), "model")
    assert C.parse_side("x:y.json:nearest") == (Path("x:y.json"), "nearest")


def test_missing_methods_and_unshared_shapes_are_one_line_errors(tmp_path):
    path = _write(tmp_path / "r.json", _result({"model": BASE}))
    with pytest.raises(VoxelFileError, match=r"r.json: no outputs of method 'ablation' \(it "
                                             r"has model\)"):
        C.load_side(path + ":ablation", "building")
    other = C.load_side(_write(tmp_path / "o.json", _result({"model": {(7, "a"): 0.1}})),
                        "building")
    with pytest.raises(ShaddrError, match="share no output"):
        C.paired_differences(C.load_side(path, "building"), other)


def test_cli_compare_prints_a_table_or_json_and_names_a_bad_file(tmp_path, capsys):
    a = _write(tmp_path / "a.json", _result({"model": BASE}))
    b = _write(tmp_path / "b.json", _result({"model": {k: v + 0.1 for k, v in BASE.items()}},
                                            level=0.5))
    assert cli.main(["compare", "--category", "building", a, b]) == 0
    out = capsys.readouterr().out
    assert "settings differ: level 0.4 -> 0.5" in out
    recall = next(line.split() for line in out.splitlines() if line.startswith("detail_recall"))
    assert recall[3] == "+0.1000" and recall[-2:] == ["4", "0"]
    assert cli.main(["compare", "--category", "building", a, b, "--metrics", "gt_iou",
                     "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert list(printed["metrics"]) == ["gt_iou"]
    assert printed["metrics"]["gt_iou"]["diff"] == pytest.approx(-0.1)
    assert printed["settings_differ"] == {"level": [0.4, 0.5]}
    assert cli.main(["compare", "--category", "building", a, b, "--metrics", "div_iou"]) == 1
    assert "do not both report div_iou" in capsys.readouterr().err
    broken = tmp_path / "broken.json"
    broken.write_text(Path(a).read_text()[:40])
    assert cli.main(["compare", "--category", "building", a, str(broken)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "broken.json" in err
