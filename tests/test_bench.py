"""``shaddr-core bench``, ``detailize``, ``gallery`` and ``error-maps`` with a small building
model."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from shaddr_core import bench
from shaddr_core.categories import get_category
from shaddr_core.cli import main
from shaddr_core.formats.mesh import load_mesh
from shaddr_core.formats.npz import load_style, save_coarse_npz
from shaddr_core.nets import GeometryGenerator, TextureGenerator
from shaddr_core.shapes import CoarseShape, StyleShape
from shaddr_core.surface import LEVEL
from shaddr_core.train.checkpoint import atomic_save, model_from_checkpoint, new_checkpoint
from shaddr_core.train.presets import SMOKE
from shaddr_core.voxels import upsample_nearest


@pytest.fixture(scope="module")
def building_model(tmp_path_factory):
    """A model file of the smoke preset for buildings, its occupancy ~1 inside the mask; the
    two styles differ in texture only."""
    path = tmp_path_factory.mktemp("model") / "model.pt"
    torch.manual_seed(0)
    geometry, texture = GeometryGenerator(SMOKE.geometry), TextureGenerator(SMOKE.texture)
    with torch.no_grad():
        for out in geometry.outputs.values():
            out.bias.fill_(1.0)
    ckpt = new_checkpoint(get_category("building"), SMOKE, ["a", "b"], 1)
    ckpt["phases"]["geometry"] = {"step": 1, "models": {
        "geometry_generator": geometry.state_dict(),
        "geometry_codes": {"table": torch.zeros(2, 8)}}}
    ckpt["phases"]["texture"] = {"step": 1, "models": {
        "texture_generator": texture.state_dict(),
        "texture_codes": {"table": torch.stack([torch.zeros(8), torch.full((8,), 4.0)])}}}
    atomic_save(model_from_checkpoint(ckpt), path)
    return path


def _house() -> np.ndarray:
    grid = np.zeros((32, 32, 32), bool)
    grid[10:20, 0:8, 12:20] = True
    return grid


def test_brush_stroke_touches_the_shape_from_outside():
    grid = _house()
    edited, (lo, hi) = bench.brush_stroke(grid)
    assert np.subtract(hi, lo).tolist() == [3, 3, 3]
    assert lo[0] == 20  # against the +x wall
    added = edited & ~grid
    assert added.sum() == 27 and not (grid & ~edited).any()
    assert (np.roll(added, -1, axis=0) & grid).any()  # it touches the wall


def test_brush_stroke_carves_when_there_is_no_room():
    grid = np.zeros((32, 32, 32), bool)
    grid[:, 0:10, 10:20] = True
    edited, _ = bench.brush_stroke(grid)
    assert (grid & ~edited).sum() == 27 and not (edited & ~grid).any()


def test_bench_shapes_prefer_templates(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "templates_dir", lambda category: tmp_path)
    shapes = bench.bench_shapes("building", 2)  # no templates: deterministic content shapes
    assert [n for n, _ in shapes] == ["content-0", "content-1"]
    again = bench.bench_shapes("building", 2)
    np.testing.assert_array_equal(shapes[1][1], again[1][1])
    for name in ("b-house", "a-tower", "c-hall"):
        save_coarse_npz(tmp_path / f"{name}.npz", CoarseShape(_house()), "building")
    assert [n for n, _ in bench.bench_shapes("building", 2)] == ["a-tower", "b-house"]


def test_bench_json_has_the_figures(building_model, monkeypatch, capsys):
    monkeypatch.setattr(bench, "bench_shapes",
                        lambda category, count: [("house", _house())][:count])
    assert main(["bench", "--category", "building", "--json", "--checkpoint",
                 str(building_model), "--shapes", "1", "--repeats", "1"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("full_ms", "network_ms", "mesh_ms", "edit_ms", "edit_full_ms", "peak_rss_mb"):
        assert result[key] > 0, key
    assert result["threads"] == torch.get_num_threads()
    assert result["network_ms"] <= result["full_ms"]
    assert result["median_faces"] > 0 and result["shapes"] == ["house"]
    assert result["cpu_bf16"] in ("amx", "avx512_bf16", "none") and result["cpu"]
    house = result["by_shape"]["house"]
    assert house["full_ms"] == result["full_ms"] and house["edit_ms"] == result["edit_ms"]
    assert house["boxes"] >= 1
    # the K/2 result comes first, before the whole shape's mesh
    assert result["progressive"] and 0 < result["half_ms"] < result["full_ms"]
    assert house["half_ms"] == result["half_ms"]
    assert main(["bench", "--category", "building", "--json", "--checkpoint",
                 str(building_model), "--shapes", "1", "--repeats", "1",
                 "--no-progressive"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert not plain["progressive"] and "half_ms" not in plain and plain["full_ms"] > 0


@pytest.mark.parametrize(("flags", "kind"), [
    ("fpu avx2 avx512f avx512_bf16 amx_bf16 amx_tile", "amx"),
    ("fpu avx2 avx512f avx512_bf16", "avx512_bf16"),
    ("fpu avx2 fma", "none"),
])
def test_cpu_description_names_the_bf16_kernels(flags, kind):
    two_cores = "".join(f"processor\t: {i}\nmodel name\t: AMD EPYC 9R14\nflags\t\t: {flags}\n\n"
                        for i in range(2))
    assert bench.cpu_description(two_cores) == {"cpu": "AMD EPYC 9R14", "cpu_bf16": kind}


def test_cpu_description_without_cpuinfo_still_names_a_cpu():
    described = bench.cpu_description("")
    assert described["cpu_bf16"] == "none" and described["cpu"]


def test_detailize_command_writes_a_mesh_and_a_style(building_model, tmp_path):
    source = tmp_path / "house.npz"
    save_coarse_npz(source, CoarseShape(_house()), "building")
    out = tmp_path / "house.ply"
    assert main(["detailize", str(source), "--category", "building", "--style", "1",
                 "-o", str(out), "--checkpoint", str(building_model)]) == 0
    mesh = load_mesh(out)
    assert len(mesh.faces) > 1000
    lo, hi = mesh.vertices.min(0), mesh.vertices.max(0)
    assert lo[0] > 8 * 9 - 1 and hi[0] < 8 * 21 + 1  # inside the house's generator mask
    style_out = tmp_path / "house-detailed.npz"
    assert main(["detailize", str(source), "--category", "building", "--geometry-style", "0",
                 "--texture-style", "1", "-o", str(style_out), "--checkpoint",
                 str(building_model)]) == 0
    style = load_style(style_out)
    assert style.occupancy.shape == (256, 256, 256)
    assert style.meta["texture_styles"] == [1] and style.meta["geometry_styles"] == [0]


def _wall_colors(path) -> tuple[np.ndarray, np.ndarray]:
    """Mean colour of the +z wall's parts far left (x < 9) and far right (x >= 21) of the
    label boundary at x = 15 (farther than the smoke model's halo)."""
    style = load_style(path)
    z = np.flatnonzero(style.occupancy.any(axis=(0, 1))).max()
    wall = style.colors[:, :, z].astype(float)
    solid = style.occupancy[:, :, z]
    left, right = solid.copy(), solid.copy()
    left[8 * 9:], right[:8 * 21] = False, False
    return wall[left].mean(0), wall[right].mean(0)


def test_detailize_command_styles_a_labelled_shape_per_voxel(building_model, tmp_path):
    grid = np.zeros((32, 32, 32), bool)
    grid[2:30, 0:8, 12:20] = True
    labels = np.zeros((32, 32, 32), np.uint8)
    labels[15:] = 1
    source = tmp_path / "painted.npz"
    save_coarse_npz(source, CoarseShape(grid, labels), "building")
    out = tmp_path / "painted-out.npz"
    args = ["detailize", str(source), "--category", "building", "--checkpoint",
            str(building_model), "-o", str(out)]
    assert main(args) == 0
    left, right = _wall_colors(out)
    assert np.abs(left - right).max() > 20  # the two labels' textures
    assert load_style(out).meta["texture_styles"] == [0, 1]
    assert main([*args, "--texture-style", "0"]) == 0
    left0, right0 = _wall_colors(out)
    np.testing.assert_allclose(right0, left0, atol=2)
    np.testing.assert_allclose(left0, left, atol=2)
    assert main([*args, "--blend-style", "1", "--blend", "1"]) == 0  # all fully style 1
    left1, right1 = _wall_colors(out)
    np.testing.assert_allclose(left1, right, atol=2)


def test_labels_that_are_not_styles_are_a_clear_error(building_model, tmp_path, capsys):
    from shaddr_core.formats.vox import write_vox

    source = tmp_path / "colourful.vox"
    write_vox(source, _house(), np.full((32, 32, 32), 78, np.uint8))
    args = ["detailize", str(source), "--category", "building", "--checkpoint",
            str(building_model), "-o", str(tmp_path / "x.glb")]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "colourful.vox" in err and "style label 78" in err and "--style" in err
    assert main([*args, "--style", "1"]) == 0


def test_detailize_command_reports_bad_input_in_one_line(building_model, tmp_path, capsys):
    missing = tmp_path / "none.pt"
    source = tmp_path / "house.npz"
    save_coarse_npz(source, CoarseShape(_house()), "building")
    assert main(["detailize", str(source), "--category", "building", "-o",
                 str(tmp_path / "x.glb"), "--checkpoint", str(missing)]) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert last.startswith("shaddr-core detailize: error:")
    assert last.endswith("none.pt: no such file")
    assert main(["detailize", str(source), "--category", "building", "--style", "7", "-o",
                 str(tmp_path / "x.glb"), "--checkpoint", str(building_model)]) == 1
    assert "geometry style: expected 0 .. 1 (a, b), got 7" in capsys.readouterr().err
    for flags, what in ((["--style", "-1"], "geometry style"),
                        (["--blend-style", "9"], "blend style")):
        assert main(["detailize", str(source), "--category", "building", *flags, "-o",
                     str(tmp_path / "x.glb"), "--checkpoint", str(building_model)]) == 1
        last = capsys.readouterr().err.strip().splitlines()[-1]
        assert last.startswith("shaddr-core detailize: error:") and what in last
    assert main(["detailize", str(source), "--category", "building", "-o",
                 str(tmp_path / "x.stl"), "--checkpoint", str(building_model)]) == 1
    assert "x.stl" in capsys.readouterr().err
    before = source.read_bytes()
    assert main(["detailize", str(source), "--category", "building", "-o",
                 str(tmp_path / "." / "house.npz"), "--checkpoint", str(building_model)]) == 1
    assert "is the input" in capsys.readouterr().err and source.read_bytes() == before
    assert main(["detailize", str(source), "--category", "building", "-o",
                 str(tmp_path / "no" / "x.glb"), "--checkpoint", str(building_model)]) == 1
    assert "no folder" in capsys.readouterr().err
    loop = tmp_path / "loop.npz"
    loop.symlink_to(tmp_path / "back.npz")
    (tmp_path / "back.npz").symlink_to(loop)
    assert main(["detailize", str(loop), "--category", "building", "-o",
                 str(tmp_path / "x.glb"), "--checkpoint", str(building_model)]) == 1
    assert "loop.npz: cannot resolve: a loop of symbolic links" in capsys.readouterr().err


def test_gallery_is_a_grid_of_inputs_by_styles(building_model, tmp_path, monkeypatch):
    from PIL import Image

    from shaddr_core import evaluate
    from shaddr_core.gallery import gallery

    shapes = [evaluate.EvalShape(i, _house(), None) for i in (3, 7)]
    monkeypatch.setattr(evaluate, "load_test_shapes", lambda folder, category, limit: shapes)
    out = gallery("building", tmp_path / "grid.png", building_model, tmp_path, 2, size=96)
    image = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert image.shape == (3 * (96 + 28), 3 * 96, 3)  # a header row + 2 inputs, 1 + 2 styles
    row = slice(96 + 28, 2 * 96 + 28)
    cell_a, cell_b = image[row, 96:192], image[row, 192:288]
    assert np.abs(cell_a - cell_b).sum(axis=2).max() > 60  # the styles' textures differ
    assert (np.abs(cell_a - cell_a[2, 2]).sum(axis=2) > 30).mean() > 0.05  # a shape is drawn


def test_bench_times_an_untrained_model_of_any_preset(monkeypatch, capsys):
    from shaddr_core.nets import GeometryGenerator

    monkeypatch.setattr(bench, "bench_shapes",
                        lambda category, count: [("house", _house())][:count])
    assert main(["bench", "--category", "building", "--json", "--preset", "smoke",
                 "--shapes", "1", "--repeats", "1"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["model"] == "untrained, smoke preset"
    assert result["halo"] == GeometryGenerator(SMOKE.geometry).halo and result["edit_ms"] > 0
    # the untrained model fills the mask at K/2 too: the K/2 result it times has a surface
    half, full = bench._untrained("building", "smoke", "cpu").detailize_progressive(_house(), 0)
    assert (half.occupancy > LEVEL).mean() > 0.5 * (full.occupancy > LEVEL).mean() > 0
    assert main(["bench", "--category", "building", "--preset", "nope"]) == 1
    assert "unknown preset 'nope'" in capsys.readouterr().err


def test_error_colors_paint_each_disagreement_once():
    from shaddr_core import error_maps as EM

    coarse = np.zeros((2, 2, 2), bool)
    coarse[0, 0, 0] = True
    up = upsample_nearest(coarse, 4)  # a 4^3 cube in an 8^3 grid
    gt, out = up.copy(), up.copy()
    gt[4, 0, 0] = gt[5, 0, 0] = True  # the truth adds two voxels ...
    gt[0, 3, 3] = False  # ... and carves one
    out[4, 0, 0] = True  # the output gets one addition right, misses the other
    out[0, 0, 7] = True  # adds one of its own
    out[3, 0, 0] = False  # carves one of its own; keeps the truth's carve
    out_colors, gt_colors = EM.error_colors(out, gt, coarse)
    assert tuple(out_colors[0, 0, 7]) == EM.FALSE_ADDED
    assert tuple(out_colors[0, 3, 3]) == EM.MISSED_CARVE
    assert tuple(gt_colors[5, 0, 0]) == EM.MISSED_ADDED
    assert tuple(gt_colors[3, 0, 0]) == EM.FALSE_CARVE
    painted_out = (out_colors != EM.AGREE).any(axis=-1)
    painted_gt = (gt_colors != EM.AGREE).any(axis=-1)
    assert (painted_out == (out & ~gt)).all() and (painted_gt == (gt & ~out)).all()


def test_error_maps_show_a_bloated_output_in_red(building_model, tmp_path, monkeypatch, capsys):
    from PIL import Image

    from shaddr_core import error_maps as EM
    from shaddr_core import evaluate

    house = _house()
    truth = upsample_nearest(house, 8)
    styles = [StyleShape(n, truth, np.full((*truth.shape, 3), 128, np.uint8)) for n in "ab"]
    monkeypatch.setattr(EM, "eval_styles", lambda category: styles)
    monkeypatch.setattr(EM, "load_test_shapes", lambda folder, category, limit: [
        evaluate.EvalShape(5, house, lambda name: styles["ab".index(name)])])
    paths = EM.error_maps("building", tmp_path / "maps", building_model, tmp_path, size=96)
    assert paths == [tmp_path / "maps" / "test_shape_5.png"]
    image = np.asarray(Image.open(paths[0]).convert("RGB")).astype(int)
    assert image.shape == (96 + 28, 4 * 96, 3)  # style a: output, truth; style b: the same

    def red(cell: np.ndarray) -> float:
        return ((cell[..., 0] > 120) & (cell[..., 1] < 80) & (cell[..., 2] < 80)).mean()

    # The model fills its whole mask: a coarse voxel of false matter around the house.
    assert red(image[:96, :96]) > 0.05 and red(image[:96, 192:288]) > 0.05
    truth = image[:96, 96:192]  # it has everything the truth has: no blue, no orange there
    assert (truth.max(axis=-1) - truth.min(axis=-1)).max() < 40
    assert main(["error-maps", "--category", "building", "-o", str(tmp_path / "m"),
                 "--checkpoint", str(building_model), "--styles", "a,nope"]) == 1
    assert "--styles: no ground truth for nope (known: a, b)" in capsys.readouterr().err
    assert main(["error-maps", "--category", "building", "-o", str(tmp_path / "m"),
                 "--checkpoint", str(building_model), "--shapes", "0"]) == 1
    assert "expected --shapes >= 1" in capsys.readouterr().err
