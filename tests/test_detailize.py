"""The detailizer: checkpoint loading, full and incremental passes, the edit session."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from shaddr_core.categories import Category
from shaddr_core.detailize import CARVE_LEVEL, Detailizer, EditSession, half_mesh
from shaddr_core.errors import CheckpointError, GridError
from shaddr_core.masks import generator_mask
from shaddr_core.nets import GeneratorConfig, GeometryGenerator, TextureGenerator
from shaddr_core.shapes import Mesh
from shaddr_core.surface import LEVEL, extract_mesh
from shaddr_core.train.checkpoint import atomic_save, model_from_checkpoint, new_checkpoint
from shaddr_core.train.presets import SMOKE
from shaddr_core.voxels import bounding_box, downsample_max, upsample_nearest
from shaddr_core.worker import Request

TINY = GeneratorConfig(backbone_channels=(8, 8), dilations=(1, 1),
                       head_channels=((8, 8), (8, 8), (8, 8)))
SIDE = 10
CATEGORY = Category("tiny", coarse=SIDE, n_styles=3)
MIRRORED = Category("tiny-mirrored", coarse=SIDE, symmetric=True, n_styles=3)


def _nets(seed: int = 0, cfg: GeneratorConfig = TINY, texture_cfg: GeneratorConfig | None = None):
    """Untrained small generators whose output crosses the iso level inside the mask."""
    torch.manual_seed(seed)
    geometry, texture = GeometryGenerator(cfg), TextureGenerator(texture_cfg or cfg)
    with torch.no_grad():
        for name, bias in (("to_fine", 0.45), ("to_half", 1.45)):
            geometry.outputs[name].weight.mul_(6)
            geometry.outputs[name].bias.fill_(bias)
    codes = torch.randn(3, 8)
    return geometry, texture, codes, -codes


def _detailizer(category: Category = CATEGORY, precision: str = "bf16",
                cfg: GeneratorConfig = TINY, texture_cfg: GeneratorConfig | None = None
                ) -> Detailizer:
    geometry, texture, gcodes, tcodes = _nets(cfg=cfg, texture_cfg=texture_cfg)
    return Detailizer(category, geometry, texture, gcodes, tcodes, device="cpu",
                      precision=precision)


def _shape() -> np.ndarray:
    coarse = np.zeros((SIDE,) * 3, bool)
    coarse[2:8, 0:6, 3:7] = True
    coarse[4:6, 6:8, 4:6] = True
    return coarse


def _padded(coarse: np.ndarray, h: int) -> torch.Tensor:
    """A whole coarse grid as a generator input, padded by the halo ``h``."""
    return torch.from_numpy(np.pad(coarse, h).astype(np.float32))[None, None]


def _read(occ: np.ndarray, coarse: np.ndarray, carve_level: float = CARVE_LEVEL) -> np.ndarray:
    """A network occupancy as a detailizer holds it: lowered by ``carve_level - LEVEL``
    inside the coarse shape, at the occupancy's own resolution."""
    inside = upsample_nearest(coarse, occ.shape[0] // coarse.shape[0])
    return occ - np.float32(carve_level - LEVEL) * inside


def _assert_dense_colors(state, rgb: torch.Tensor, coarse: np.ndarray) -> None:
    """``state``'s colours are a dense pass's ``rgb`` (3, K, K, K) inside the generator mask."""
    mask = generator_mask(coarse, 8)
    expected = np.round(np.clip(rgb.permute(1, 2, 3, 0).numpy(), 0, 1) * 255)[mask]
    assert np.abs(state.colors[mask].astype(int) - expected).max() <= 1


def _assert_dense_pass(state, coarse: np.ndarray, geometry_style: int, texture_style: int
                       ) -> None:
    """``state`` is what the same networks give on the whole grid padded by the halo, with no
    cropping at all (``_nets``, fp32)."""
    geometry, texture, gcodes, tcodes = _nets()
    x = _padded(coarse, geometry.halo)
    g, t = slice(geometry_style, geometry_style + 1), slice(texture_style, texture_style + 1)
    with torch.no_grad():
        occ = _read(geometry(x, gcodes[g])["fine"][0, 0].numpy(), coarse)
        rgb = texture(x, gcodes[g], tcodes[t])["fine"][0]
    np.testing.assert_allclose(state.occupancy, occ, atol=1e-5, rtol=0)
    _assert_dense_colors(state, rgb, coarse)


def _assert_same(a, b, f: int, atol: float) -> None:
    """Same occupancy, and the same colours wherever a colour is shown (occupied voxels)."""
    np.testing.assert_allclose(a.occupancy, b.occupancy, atol=atol, rtol=0)
    shown = downsample_max(b.occupancy > LEVEL, f) if f > 1 else b.occupancy > LEVEL
    diff = np.abs(a.colors.astype(int) - b.colors.astype(int))[shown]
    assert diff.max(initial=0) <= 2


def _faces(faces: np.ndarray) -> np.ndarray:
    """Faces in a canonical order, each rotated to start at its lowest index (orientation
    kept)."""
    start = np.argmin(faces, axis=1)
    faces = np.take_along_axis(faces, (start[:, None] + np.arange(3)) % 3, axis=1)
    return faces[np.lexsort(faces.T[::-1])]


def _assert_same_mesh(a, b, atol: float = 1e-4) -> None:
    """The same triangles, each vertex within ``atol``, and the same vertex colours."""
    from scipy.spatial import cKDTree

    assert len(a.vertices) == len(b.vertices) and len(a.faces) == len(b.faces) > 0
    dist, match = cKDTree(b.vertices).query(a.vertices)
    assert dist.max() <= atol and len(np.unique(match)) == len(match)
    np.testing.assert_array_equal(a.colors, b.colors[match])
    np.testing.assert_array_equal(_faces(match[a.faces]), _faces(b.faces))


def test_inside_the_coarse_shape_a_voxel_is_solid_above_the_carve_level():
    coarse = _shape()
    nets = _nets()
    with torch.no_grad():
        nets[0].outputs["to_fine"].bias.fill_(0.15)  # 0.4-0.8 inside the shape: both levels
    paper = Detailizer(CATEGORY, *nets, device="cpu", precision="fp32", carve_level=LEVEL)
    ours = Detailizer(CATEGORY, *nets, device="cpu", precision="fp32")
    assert ours.carve_level == CARVE_LEVEL > LEVEL
    raw, read = paper.detailize(coarse, 1, 1).occupancy, ours.detailize(coarse, 1, 1).occupancy
    inside = upsample_nearest(coarse, 8)
    np.testing.assert_array_equal(read[~inside], raw[~inside])
    np.testing.assert_allclose(read[inside], raw[inside] - (CARVE_LEVEL - LEVEL), atol=1e-6)
    clear = (np.abs(raw - LEVEL) > 1e-5) & (np.abs(raw - CARVE_LEVEL) > 1e-5)
    rule = np.where(inside, raw > CARVE_LEVEL, raw > LEVEL)
    np.testing.assert_array_equal((read > LEVEL)[clear], rule[clear])
    assert ((read > LEVEL) != (raw > LEVEL)).any()  # the untrained nets have voxels to carve
    with pytest.raises(ValueError, match="carve_level"):
        Detailizer(CATEGORY, *_nets(), device="cpu", carve_level=1.0)


def test_full_pass_equals_a_dense_pass_over_the_whole_grid():
    d = _detailizer(precision="fp32")
    coarse = _shape()
    state = d.detailize(coarse, 1, 2)
    _assert_dense_pass(state, coarse, 1, 2)
    mask = generator_mask(coarse, 8)
    assert state.occupancy.shape == (8 * SIDE,) * 3 and state.occupancy.dtype == np.float32
    assert (state.occupancy[~mask] == 0).all()
    assert 0.05 < (state.occupancy > 0.4).mean() < 0.5  # the shape has a surface


@pytest.mark.parametrize("category", [CATEGORY, MIRRORED], ids=["whole", "mirrored"])
def test_incremental_updates_equal_full_recomputation(category):
    rng = np.random.default_rng(1)
    d = _detailizer(category)
    coarse = _shape()
    state = d.detailize(coarse, 0, 1)
    for _ in range(4):
        coarse = coarse.copy()
        lo = rng.integers(0, SIDE - 1, 3)
        size = rng.integers(1, 3, 3)
        coarse[tuple(slice(a, a + s) for a, s in zip(lo, size, strict=True))] ^= True
        if not coarse.any():
            coarse[5, 0, 5] = True
        state = d.update(state, coarse)
        full = d.detailize(coarse, 0, 1)
        _assert_same(state, full, d.color_factor, atol=2e-2)
        # the update rewrote only the edit's neighbourhood (the halo around it)
        (flo, fhi) = state.box
        assert np.all(np.asarray(fhi) - flo <= 8 * (size + 2 * d.halo)) or category.symmetric
    if category.symmetric:
        np.testing.assert_array_equal(state.occupancy, state.occupancy[:, :, ::-1])


def test_incremental_update_in_float32_is_exact_to_rounding():
    d = _detailizer(precision="fp32")
    coarse = _shape()
    state = d.detailize(coarse, 2, 0)
    coarse = coarse.copy()
    coarse[7, 5:8, 3:6] = True
    state = d.update(state, coarse)
    _assert_same(state, d.detailize(coarse, 2, 0), 1, atol=1e-5)


def test_a_height_input_is_exact_in_full_and_incremental_passes_and_follows_the_ground():
    tall = replace(TINY, height_period=3)
    wide = replace(tall, dilations=(1, 2))  # a texture halo larger than the geometry's
    d = _detailizer(precision="fp32", cfg=tall, texture_cfg=wide)
    coarse = _shape()  # standing on row 0
    state = d.detailize(coarse, 1, 1)
    geometry, texture, gcodes, tcodes = _nets(cfg=tall, texture_cfg=wide)
    assert texture.halo > geometry.halo
    with torch.no_grad():
        h = geometry.halo
        x = _padded(coarse, h)
        occ = _read(geometry(x, gcodes[1:2], level=-h)["fine"][0, 0].numpy(), coarse)
        # the level changes the features (an untrained head hardly passes them on)
        features = [geometry.backbone(x, gcodes[1:2], lv) for lv in (-h, 1 - h)]
        h = texture.halo
        x = _padded(coarse, h)
        rgb = texture(x, gcodes[1:2], tcodes[1:2], level=-h)["fine"][0]
        for net, codes in ((geometry, (gcodes[1:2],)), (texture, (gcodes[1:2], tcodes[1:2]))):
            with pytest.raises(ValueError, match="height input"):
                net(x, *codes)
    np.testing.assert_allclose(state.occupancy, occ, atol=1e-5, rtol=0)
    assert (features[0] - features[1]).abs().max() > 0.5 * features[0].abs().max()
    _assert_dense_colors(state, rgb, coarse)
    edited = coarse.copy()
    edited[7, 5:8, 3:6] = True
    _assert_same(d.update(d.detailize(coarse, 1, 1), edited), d.detailize(edited, 1, 1), 1,
                 atol=1e-5)
    # levels count from the ground: the shape one row up is the same output one row up
    up = np.roll(coarse, 1, axis=1)
    raised = d.detailize(up, 1, 1)
    np.testing.assert_allclose(raised.occupancy[:, 8:], state.occupancy[:, :-8], atol=1e-5)
    # so an edit that moves the ground redoes every level, far from the edit too
    lowered = up.copy()
    lowered[0, 0, 0] = True
    update = d.update(raised, lowered)
    _assert_same(update, d.detailize(lowered, 1, 1), 1, atol=1e-5)
    lo, hi = bounding_box(lowered)
    assert np.all(np.asarray(update.box[1]) - update.box[0] >= 8 * (hi - lo))
    back = d.update(d.detailize(lowered, 1, 1), up)  # the ground moves up again
    assert np.all(np.asarray(back.box[1]) - back.box[0] >= 8 * (hi - lo - 1))
    # an edit that keeps the ground stays local
    kept = lowered.copy()
    kept[9, 1, 9] = True
    small = d.update(d.detailize(lowered, 1, 1), kept)
    assert np.all(np.asarray(small.box[1]) - small.box[0] <= 8 * (1 + 2 * d.halo))


WIDE = Category("tiny-wide", coarse=20, n_styles=3)


def _two_blocks() -> np.ndarray:
    """Two blocks at opposite corners of the grid: a bounding box that is mostly empty."""
    coarse = np.zeros((20,) * 3, bool)
    coarse[1:5, 0:6, 1:5] = True
    coarse[15:19, 0:3, 14:19] = True
    return coarse


def test_a_shape_with_empty_space_between_its_parts_runs_in_boxes_and_equals_a_dense_pass():
    d = _detailizer(WIDE, precision="fp32")
    coarse = _two_blocks()
    state = d.detailize(coarse, 1, 2)
    # one box around each block (the generator mask reaches one voxel), not the whole grid
    assert state.regions == [((0, 0, 0), (6, 7, 6)), ((14, 0, 13), (20, 4, 20))]
    _assert_dense_pass(state, coarse, 1, 2)
    assert state.box == ((0, 0, 0), (160, 56, 160))  # the two boxes' union, in fine voxels


@pytest.mark.parametrize("symmetric", [False, True], ids=["whole", "mirrored"])
def test_updates_of_a_shape_in_boxes_equal_full_passes(symmetric):
    d = _detailizer(replace(WIDE, symmetric=symmetric))
    coarse = _two_blocks()
    state = d.detailize(coarse, 0, 1)
    for edit in ((slice(15, 19), slice(0, 3), slice(14, 19)),  # one block removed
                 (slice(4, 16), slice(0, 1), slice(4, 15)),  # a slab joining the two
                 (slice(9, 11), slice(1, 2), slice(9, 11))):  # a few voxels on it
        coarse = coarse.copy()
        coarse[edit] ^= True
        state = d.update(state, coarse)
        _assert_same(state, d.detailize(coarse, 0, 1), d.color_factor, atol=2e-2)


@pytest.mark.parametrize("symmetric", [False, True], ids=["whole", "mirrored"])
def test_the_progressive_pass_gives_the_half_output_then_the_full_pass(symmetric):
    d = _detailizer(replace(WIDE, symmetric=symmetric), precision="fp32")
    coarse = _two_blocks()
    if symmetric:
        coarse = coarse | coarse[:, :, ::-1]
    half, state = d.detailize_progressive(coarse, 1, 2)
    full = d.detailize(coarse, 1, 2)
    assert (half.factor, state.factor) == (2, 1) and half.colors is state.colors
    assert half.regions == full.regions and len(full.regions) > 1  # in boxes
    np.testing.assert_array_equal(state.occupancy, full.occupancy)
    np.testing.assert_array_equal(state.colors, full.colors)
    assert half.box == state.box == full.box
    # the K/2 result is the geometry generator's "half" output over the whole grid (over its
    # upper half, mirrored, for a symmetric category)
    with torch.no_grad():
        dense = _read(d.geometry(_padded(coarse, d.halo), d.geometry_codes[1:2])["half"]
                      [0, 0].numpy(), coarse)
    z = 40 if symmetric else 0
    np.testing.assert_allclose(half.occupancy[:, :, z:], dense[:, :, z:], atol=1e-5, rtol=0)
    if symmetric:
        np.testing.assert_array_equal(half.occupancy[:, :, :z], half.occupancy[:, :, z:][..., ::-1])
    assert half.occupancy.shape == (4 * 20,) * 3 and (half.occupancy > LEVEL).any()
    # its mesh, cut to the boxes, is the whole K/2 grid's, in fine units
    whole = extract_mesh(half.occupancy, half.colors[::2, ::2, ::2])
    _assert_same_mesh(half_mesh(half), Mesh(whole.vertices * 2, whole.faces, whole.colors))
    with pytest.raises(ValueError, match="factor 1"):
        half_mesh(state)


def test_a_model_without_the_half_output_gives_the_full_pass_alone():
    geometry, texture, gcodes, tcodes = _nets()
    single = GeometryGenerator(TINY, half_output=False)
    single.load_state_dict(geometry.state_dict(), strict=False)
    d = Detailizer(CATEGORY, single, texture, gcodes, tcodes, device="cpu", precision="fp32")
    assert not d.progressive and not EditSession(d).progressive
    (state,) = d.detailize_progressive(_shape(), 0, 1)
    np.testing.assert_array_equal(state.occupancy, d.detailize(_shape(), 0, 1).occupancy)
    assert [r.final for r in EditSession(d).steps(Request(_shape(), 0, 1))] == [True]


def test_an_unchanged_grid_costs_nothing():
    d = _detailizer()
    state = d.detailize(_shape(), 0, 0)
    before = state.occupancy.copy()
    state = d.update(state, _shape())
    assert state.box == ((0, 0, 0), (0, 0, 0))
    np.testing.assert_array_equal(state.occupancy, before)


def test_bad_grids_and_styles_are_grid_errors():
    d = _detailizer()
    with pytest.raises(GridError):
        d.detailize(np.zeros((SIDE + 1,) * 3, bool), 0, 0)
    with pytest.raises(GridError):
        d.detailize(_shape().astype(np.uint8), 0, 0)
    with pytest.raises(GridError, match="texture style"):
        d.detailize(_shape(), 0, 3)


def test_empty_grid_gives_an_empty_result():
    state = _detailizer().detailize(np.zeros((SIDE,) * 3, bool), 0, 0)
    assert not state.occupancy.any()


def _write_model(path, category: Category, n_styles: int = 3, texture: bool = True):
    preset = SMOKE
    geometry, tex = GeometryGenerator(preset.geometry), TextureGenerator(preset.texture)
    ckpt = new_checkpoint(category, preset, [f"style{i}" for i in range(n_styles)], 1)
    models = {"geometry_generator": geometry.state_dict(),
              "geometry_codes": {"table": torch.randn(3, 8)}}
    ckpt["phases"]["geometry"] = {"step": 5, "models": models}
    if texture:
        ckpt["phases"]["texture"] = {"step": 3, "models": {
            "texture_generator": tex.state_dict(), "texture_codes": {"table": torch.randn(3, 8)}}}
    atomic_save(model_from_checkpoint(ckpt), path)
    return geometry


def test_from_checkpoint_loads_a_model_file(tmp_path):
    geometry = _write_model(tmp_path / "model.pt", CATEGORY)
    d = Detailizer.from_checkpoint(tmp_path, category="tiny", device="cpu")
    assert d.style_names == ["style0", "style1", "style2"] and d.color_factor == 2  # K/2
    for a, b in zip(d.geometry.parameters(), geometry.parameters(), strict=True):
        torch.testing.assert_close(a, b)
    assert d.detailize(_shape(), 2, 1).occupancy.shape == (8 * SIDE,) * 3


def test_a_geometry_only_model_gives_grey_colours(tmp_path):
    _write_model(tmp_path / "model.pt", CATEGORY, texture=False)
    d = Detailizer.from_checkpoint(tmp_path / "model.pt", device="cpu")
    state = d.detailize(_shape(), 0, 0)
    assert d.color_factor == 8 and state.colors.shape == (SIDE, SIDE, SIDE, 3)
    assert (state.colors[_shape()] == 178).all()


def test_from_checkpoint_errors_name_the_file(tmp_path):
    with pytest.raises(CheckpointError, match="no such file") as err:
        Detailizer.from_checkpoint(tmp_path / "missing.pt")
    assert "missing.pt" in str(err.value)
    _write_model(tmp_path / "model.pt", CATEGORY)
    with pytest.raises(CheckpointError, match="not 'building'"):
        Detailizer.from_checkpoint(tmp_path / "model.pt", category="building")
    with pytest.raises(ValueError, match="carve_level") as err:  # the caller's, not the file's
        Detailizer.from_checkpoint(tmp_path / "model.pt", carve_level=0.0)
    assert not isinstance(err.value, CheckpointError)
    _write_model(tmp_path / "odd.pt", CATEGORY, n_styles=4)  # 3 codes for 4 style names
    with pytest.raises(CheckpointError, match=r"odd\.pt.*\(4, 8\)"):
        Detailizer.from_checkpoint(tmp_path / "odd.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="junk.pt"):
        Detailizer.from_checkpoint(tmp_path / "junk.pt")
    building = Category("building", coarse=16)  # a building model with the wrong grid
    _write_model(tmp_path / "small.pt", building)
    with pytest.raises(CheckpointError, match="does not match"):
        Detailizer.from_checkpoint(tmp_path / "small.pt")


def _damaged(tmp_path, name: str, change) -> Path:
    _write_model(tmp_path / "good.pt", CATEGORY)
    obj = torch.load(tmp_path / "good.pt", weights_only=True)
    change(obj)
    torch.save(obj, tmp_path / name)
    return tmp_path / name


@pytest.mark.parametrize("name, change, problem", [
    ("nostyles.pt", lambda o: o.pop("style_names"), "missing 'style_names'"),
    ("nosteps.pt", lambda o: o.pop("steps"), "missing 'steps'"),
    ("nonestyles.pt", lambda o: o.update(style_names=None), "not iterable"),
    ("flat.pt", lambda o: o["models"].update(geometry_codes=torch.zeros(3, 8)),
     "'geometry_codes' is not a code table"),
    ("listed.pt", lambda o: o["models"].update(texture_codes={"table": [[0.0] * 8] * 3}),
     "'texture_codes' is not a code table"),
    ("sizes.pt", lambda o: o["preset"]["geometry"].update(backbone_channels=[6]),
     "size mismatch"),
])
def test_a_damaged_model_file_is_one_line_naming_it(tmp_path, name, change, problem):
    with pytest.raises(CheckpointError) as err:
        Detailizer.from_checkpoint(_damaged(tmp_path, name, change))
    text = str(err.value)
    assert name in text and problem in text and "\n" not in text and len(text) < 400


def test_unreadable_files_say_why_in_a_few_words(tmp_path):
    _write_model(tmp_path / "good.pt", CATEGORY)
    data = (tmp_path / "good.pt").read_bytes()
    for name, content, why in (("empty.pt", b"", "the file is empty"),
                               ("cut.pt", data[: len(data) // 2], "truncated or corrupt"),
                               ("noise.pt", bytes(range(256)) * 20, "not a checkpoint")):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(CheckpointError, match=why) as err:
            Detailizer.from_checkpoint(tmp_path / name)
        assert name in str(err.value) and "\n" not in str(err.value)


def test_edit_session_meshes_incrementally_and_matches_a_fresh_session():
    d = _detailizer()
    session = EditSession(d)
    coarse = _shape()
    first = session.run(Request(coarse, 1, 1, None, request_id=0))
    assert first.timings["incremental"] == 0 and len(first.mesh.faces) > 0
    for i, (x, y, z) in enumerate([(8, 2, 4), (1, 3, 5), (5, 6, 3)]):
        coarse = coarse.copy()
        coarse[x:x + 1, y:y + 2, z:z + 1] ^= True
        result = session.run(Request(coarse, 1, 1, ((x, y, z), (x + 1, y + 2, z + 1)), i + 1))
        assert result.timings["incremental"] == 1
    # the stitched mesh is the mesh of the state...
    state = session.state
    reference = extract_mesh(state.occupancy, state.colors)
    assert len(result.mesh.faces) == len(reference.faces)
    np.testing.assert_array_equal(np.sort(result.mesh.vertices, axis=0),
                                  np.sort(reference.vertices, axis=0))
    # ...and the state is what a fresh session computes for the final grid
    fresh = EditSession(_detailizer()).run(Request(coarse, 1, 1, None, 9))
    _assert_same(state, _detailizer().detailize(coarse, 1, 1), 1, atol=2e-2)
    assert abs(len(fresh.mesh.faces) - len(result.mesh.faces)) <= 0.01 * len(fresh.mesh.faces)


HALF_TEXTURE = GeneratorConfig(backbone_channels=(8, 8), dilations=(1, 1),
                               head_channels=((8, 8), (8, 8)))


@pytest.mark.parametrize("colors", ["K", "K/2", "none"])
def test_a_new_shape_shows_its_half_result_first_and_edits_do_not(colors):
    d = _detailizer(texture_cfg=HALF_TEXTURE if colors == "K/2" else None)
    if colors == "none":
        d = Detailizer(CATEGORY, d.geometry, None, d.geometry_codes, None, device="cpu")
    assert d.color_factor == {"K": 1, "K/2": 2, "none": 8}[colors]
    session = EditSession(d)
    coarse = _shape()
    half, first = session.steps(Request(coarse, 1, 1, None, 0))
    assert (half.final, first.final) == (False, True)
    assert half.timings["total_ms"] < first.timings["total_ms"]
    # the K/2 mesh is the half result's surface, in the final mesh's units
    h, _ = d.detailize_progressive(coarse, 1)
    # colours at K: the K/2 mesh takes one per K/2 voxel
    ref = extract_mesh(h.occupancy, h.colors[::2, ::2, ::2] if colors == "K" else h.colors)
    assert ref.colors.std() > 0 if colors != "none" else (ref.colors == 178).all()
    _assert_same_mesh(half.mesh, Mesh(ref.vertices * 2, ref.faces, ref.colors))
    assert half.mesh.vertices.dtype == np.float32
    lo, hi = first.mesh.vertices.min(0), first.mesh.vertices.max(0)
    assert (half.mesh.vertices.min(0) > lo - 2).all() and (half.mesh.vertices.max(0) < hi + 2).all()
    np.testing.assert_array_equal(first.mesh.vertices,
                                  EditSession(d, progressive=False).run(
                                      Request(coarse, 1, 1, None, 0)).mesh.vertices)
    edited = coarse.copy()
    edited[8, 2, 4] = True
    assert [r.final for r in session.steps(Request(edited, 1, 1, ((8, 2, 4), (9, 3, 5))))] \
        == [True]


def test_a_regeneration_stopped_after_its_half_result_leaves_the_session_as_it_was():
    d = _detailizer()
    session = EditSession(d)
    coarse = _shape()
    session.run(Request(coarse, 1, 1, None, 0))
    before = session.state
    extent, mesh = session._extent, session.mesher.mesh()
    steps = session.steps(Request(np.ones((SIDE,) * 3, bool), 2, 2, None, 1))
    assert not next(steps).final
    steps.close()
    assert session.state is before and session._extent == extent
    _assert_same_mesh(session.mesher.mesh(), mesh, atol=0)
    # an edit after it is incremental on the old shape, and right
    edited = coarse.copy()
    edited[8, 2, 4] = True
    result = session.run(Request(edited, 1, 1, ((8, 2, 4), (9, 3, 5)), 2))
    assert result.timings["incremental"] == 1
    fresh = EditSession(d, progressive=False)
    _assert_same_mesh(result.mesh, fresh.run(Request(edited, 1, 1, None, 3)).mesh, atol=1e-5)
    # and a smaller shape after it leaves nothing of the old one
    small = np.zeros((SIDE,) * 3, bool)
    small[4:6, 0:2, 4:6] = True
    _assert_same_mesh(session.run(Request(small, 0, 0, None, 4)).mesh,
                      fresh.run(Request(small, 0, 0, None, 5)).mesh, atol=0)


def test_new_styles_and_a_new_shape_leave_nothing_of_the_old_one():
    session = EditSession(_detailizer())
    big = np.ones((SIDE,) * 3, bool)
    session.run(Request(big, 0, 0, None, 0))
    small = np.zeros((SIDE,) * 3, bool)
    small[3:7, 0:4, 3:7] = True
    result = session.run(Request(small, 1, 1, ((0, 0, 0), (SIDE, SIDE, SIDE)), 1))
    assert result.timings["incremental"] == 1  # the whole field changed: all redone
    # nothing is left of the big shape: all vertices lie in the small one's mask
    assert len(result.mesh.faces) > 0
    xz = result.mesh.vertices[:, [0, 2]]
    assert xz.min() > 8 * 2 - 1 and xz.max() < 8 * 8 + 1
    assert result.mesh.vertices[:, 1].max() < 8 * 5 + 1


GUIDED_TEXTURE = replace(HALF_TEXTURE, geometry_features=8)
"""Colours at K/2 that also read the geometry's x4 activation (TINY's x4 stage: 8 channels)."""


@pytest.mark.parametrize("symmetric", [False, True], ids=["whole", "mirrored"])
def test_a_texture_reading_the_geometry_is_exact_in_boxes_updates_and_progressive_passes(
        symmetric):
    category = replace(WIDE, symmetric=symmetric)
    d = _detailizer(category, precision="fp32", texture_cfg=GUIDED_TEXTURE)
    coarse = _two_blocks()
    if symmetric:
        coarse = coarse | coarse[:, :, ::-1]
    state = d.detailize(coarse, 1, 2)
    assert len(state.regions) > 1
    # a dense pass: the geometry's x4 activation of the whole grid, cut to the texture's reach
    geometry, texture, gcodes, tcodes = _nets(cfg=TINY, texture_cfg=GUIDED_TEXTURE)
    with torch.no_grad():
        x = _padded(coarse, geometry.halo)
        _, x4 = geometry.to_x4(x, gcodes[1:2])
        xt = _padded(coarse, texture.halo)
        rgb = texture(xt, gcodes[1:2], tcodes[2:3],
                      guide=texture.align_guide(geometry, x4))["half"][0]
    mask = generator_mask(coarse, 4)
    z = 40 if symmetric else 0  # a symmetric category generates the upper half
    mask[:, :, :z] = False
    expected = np.round(np.clip(rgb.permute(1, 2, 3, 0).numpy(), 0, 1) * 255)[mask]
    assert np.abs(state.colors[mask].astype(int) - expected).max() <= 1
    # the colours follow the guide: without its weights they are other colours
    with torch.no_grad():
        texture.head_layers[texture.guide_layer].conv.weight[:, 8:] = 0
        unguided = texture(xt, gcodes[1:2], tcodes[2:3],
                           guide=texture.align_guide(geometry, x4))["half"][0]
    assert (unguided - rgb).abs().max() > 2 / 255  # other uint8 colours
    half, final = d.detailize_progressive(coarse, 1, 2)
    np.testing.assert_array_equal(final.colors, state.colors)
    np.testing.assert_array_equal(final.occupancy, state.occupancy)
    for edit in ((slice(15, 19), slice(0, 3), slice(14, 19)), (slice(4, 16), slice(0, 1),
                                                               slice(4, 15))):
        coarse = coarse.copy()
        coarse[edit] ^= True
        state = d.update(state, coarse)
        _assert_same(state, d.detailize(coarse, 1, 2), d.color_factor, atol=1e-5)


def test_a_texture_reading_other_geometry_features_is_refused():
    geometry, _, gcodes, tcodes = _nets()
    texture = TextureGenerator(replace(HALF_TEXTURE, geometry_features=4))
    with pytest.raises(ValueError, match="reads 4 geometry features, the geometry "
                                         "generator's x4 stage has 8"):
        Detailizer(CATEGORY, geometry, texture, gcodes, tcodes, device="cpu")
