"""The procedural building generator: massing, materials, facade relief, build, bundled styles."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from shaddr_core import paths, style_library
from shaddr_core.content import massing_coarse
from shaddr_core.formats.npz import load_coarse_npz
from shaddr_core.procedural.build import build
from shaddr_core.procedural.catalog import EXEMPLARS, STYLES
from shaddr_core.procedural.facade import Side, face_visibility, press
from shaddr_core.procedural.footprints import random_massing
from shaddr_core.procedural.massing import (
    COARSE,
    FOOTPRINTS,
    MARGIN,
    MAX_HEIGHT,
    ROOF_FORMS,
    Massing,
    Part,
    envelope,
    roof_top,
)
from shaddr_core.procedural.materials import PATTERNS, ROLE, Material, hash01, paint
from shaddr_core.voxels import dilate, downsample_max, surface_voxels, upsample_nearest

RES = 128
"""Builds in these tests run at 128^3 (detail sizes scale); the bundled styles are 256^3."""


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def detail_share(occ: np.ndarray, factor: int = 8) -> float:
    """Share of the surface voxels that are not on the surface of the nearest-upsampled
    max-pool: the detail a coarse grid cannot hold."""
    surface = surface_voxels(occ)
    blocky = surface_voxels(upsample_nearest(downsample_max(occ, factor), factor))
    return float((surface & ~blocky).sum() / surface.sum())


# ----- massing ---------------------------------------------------------------------------------

def test_flat_box_envelope_is_exact():
    m = Massing((Part(4, 6, 12, 10, 2, "flat"),), storey_height=3.0)
    occ = envelope(m, 64)  # 2 fine voxels per coarse voxel
    expected = np.zeros_like(occ)
    expected[8:24, 0:12, 12:20] = True
    assert np.array_equal(occ, expected)


def test_gable_profile_rises_to_the_ridge():
    part = Part(4, 8, 20, 16, 2, "gable", "x", 1.0)
    m = Massing((part,), storey_height=3.0)
    heights = envelope(m, 32).sum(axis=1)  # (x, z) column heights in coarse voxels
    row = heights[10, 8:16]
    assert row[0] == row[-1] == 7  # eave 6 plus half a voxel of slope
    assert row.max() == 10 == round(roof_top(m, part))  # ridge: eave + pitch * half width
    assert np.all(np.diff(row[:4]) > 0) and np.all(np.diff(row[4:]) < 0)
    assert np.array_equal(heights[4:20, 8:16], np.broadcast_to(row, (16, 8)))  # along x


def test_massing_round_trips_through_json():
    m = random_massing(np.random.default_rng(5))
    assert Massing.from_dict(json.loads(json.dumps(m.to_dict()))) == m


def test_random_massings_fit_the_grid_and_vary():
    kinds, roofs = set(), set()
    for i in range(200):
        m = random_massing(np.random.default_rng([11, i]))
        kinds.add(m.footprint)
        for p in m.parts:
            roofs.add(p.roof)
            assert MARGIN <= p.x0 < p.x1 <= COARSE - MARGIN
            assert MARGIN <= p.z0 < p.z1 <= COARSE - MARGIN
            assert min(p.x1 - p.x0, p.z1 - p.z0) >= 4  # walls several coarse voxels long
            assert roof_top(m, p) <= MAX_HEIGHT
        assert all(c.top < COARSE for c in m.chimneys)
    assert kinds == set(FOOTPRINTS)
    assert roofs == set(ROOF_FORMS)


def test_part_rejects_bad_values():
    with pytest.raises(ValueError, match="roof"):
        Part(0, 0, 4, 4, 1, "dome")
    with pytest.raises(ValueError, match="footprint"):
        Part(4, 0, 4, 4, 1)


# ----- materials -------------------------------------------------------------------------------

@pytest.mark.parametrize("pattern", sorted(PATTERNS))
def test_patterns_are_deterministic_and_not_flat(pattern):
    m = Material(pattern, (150, 120, 90), (60, 50, 40), 0.15)
    u, v = np.meshgrid(np.arange(64), np.arange(64))
    a = paint(m, u.ravel(), v.ravel(), 1.0)
    assert a.shape == (64 * 64, 3) and a.dtype == np.uint8
    assert np.array_equal(a, paint(m, u.ravel(), v.ravel(), 1.0))
    luminance = a.astype(np.float32).mean(axis=1)
    assert luminance.std() > 1.5, f"{pattern} is a flat fill"


def test_brick_has_mortar_lines():
    m = Material("brick", (150, 62, 45), (210, 200, 185), 0.1)
    u, v = np.meshgrid(np.arange(64), np.arange(30))
    colors = paint(m, u.ravel(), v.ravel(), 1.0).reshape(30, 64, 3)
    mortar = np.all(colors == (210, 200, 185), axis=2)
    assert mortar[::3].all()  # a bed joint every course of 3
    assert 0.3 < mortar.mean() < 0.5  # plus head joints


def test_unknown_pattern_is_refused():
    with pytest.raises(ValueError, match="unknown pattern"):
        paint(Material("marble", (1, 2, 3)), np.zeros(1), np.zeros(1), 1.0)


def test_hash_is_uniform():
    h = hash01(np.arange(20000), seed=3)
    assert 0.48 < h.mean() < 0.52 and h.min() >= 0 and h.max() < 1
    assert len(np.unique(h)) > 19000


# ----- facade relief ---------------------------------------------------------------------------

def test_press_carves_recesses_and_builds_out():
    occ = np.zeros((48, 20, 30), bool)
    occ[5:25, :10, 5:25] = True
    roles = np.where(occ, ROLE["wall"], 0).astype(np.uint8)
    owner = np.zeros(30, np.int16)
    vis = face_visibility(occ, owner[5:25], 0, 0, 1, 24, 5, 25)  # the +x face at x = 24
    assert vis.shape == (20, 20) and vis[:10].all() and not vis[10:].any()
    side = Side(0, 0, 1, 24, 5, 25, vis)
    side.rect(2, 5, 4, 8, depth=-3, role=ROLE["glass"])  # a window recessed by 3
    side.rect(6, 7, 0, 20, depth=2, role=ROLE["trim"])  # a ledge standing out by 2
    press(occ, roles, side, scale=1.0)
    assert not occ[22:25, 2:5, 9:13].any() and occ[21, 2:5, 9:13].all()
    assert (roles[21, 2:5, 9:13] == ROLE["glass"]).all()
    assert occ[25:27, 6, 5:25].all() and not occ[27, 6].any()
    assert (roles[25:27, 6, 5:25] == ROLE["trim"]).all()
    assert not occ[25:, 10:].any()  # nothing above the wall top, where the face is not open


# ----- build -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def exemplars_small():
    return {name: build(EXEMPLARS[name], spec, RES) for name, spec in STYLES.items()}


def test_build_is_deterministic():
    a = build(EXEMPLARS["tudor"], STYLES["tudor"], 64)
    b = build(EXEMPLARS["tudor"], STYLES["tudor"], 64)
    assert np.array_equal(a.occupancy, b.occupancy) and np.array_equal(a.colors, b.colors)


def test_builds_stand_on_the_ground_and_fill_the_grid(exemplars_small):
    for name, shape in exemplars_small.items():
        occ = shape.occupancy
        assert occ.shape == (RES,) * 3 and shape.colors.shape == (RES, RES, RES, 3), name
        assert occ[:, 0, :].any(), name
        xs, ys, zs = (np.flatnonzero(occ.any(axis=a)) for a in ((1, 2), (0, 2), (0, 1)))
        sides = sorted([xs[-1] - xs[0] + 1, zs[-1] - zs[0] + 1])
        assert sides[0] > RES * 0.4 and sides[1] > RES * 0.6, name
        assert ys[-1] < RES - 1, name


def test_coarse_form_comes_from_the_massing(exemplars_small):
    for name, shape in exemplars_small.items():
        coarse = downsample_max(shape.occupancy, RES // COARSE)
        assert iou(coarse, massing_coarse(EXEMPLARS[name], RES)) > 0.75, name


def test_any_massing_builds_in_every_style():
    for i in range(2):
        m = random_massing(np.random.default_rng([3, i]))
        plain = massing_coarse(m, 64)
        shapes = {name: build(m, spec, 64) for name, spec in STYLES.items()}
        mask = dilate(plain, 1)  # where a generator may put voxels for this content shape
        for name, s in shapes.items():
            assert s.occupancy[:, 0, :].any(), name
            pooled = downsample_max(s.occupancy, 2)
            assert (pooled & plain).sum() / plain.sum() > 0.95, name
            assert (pooled & ~mask).sum() / pooled.sum() < 0.01, name
        means = {n: s.colors[surface_voxels(s.occupancy)].mean(axis=0) for n, s in shapes.items()}
        for a, b in itertools.combinations(shapes, 2):
            assert not np.array_equal(shapes[a].occupancy, shapes[b].occupancy), (a, b)
            assert np.linalg.norm(means[a] - means[b]) > 8 or \
                iou(shapes[a].occupancy, shapes[b].occupancy) < 0.97, (a, b)


def test_build_refuses_a_bad_resolution():
    with pytest.raises(ValueError, match="multiple of 32"):
        build(EXEMPLARS["cabin"], STYLES["cabin"], 100)


# ----- the bundled styles ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def bundled():
    """The 8 bundled styles loaded through the style library and formats.npz."""
    from shaddr_core.formats.npz import load_style

    entries = [e for e in style_library.list_styles("building") if e.bundled]
    return {e.name: load_style(e.path) for e in entries}


def test_bundled_styles_load_at_256_with_coloured_surfaces(bundled):
    assert sorted(bundled) == sorted(STYLES)
    for name, shape in bundled.items():
        assert shape.resolution == 256 and shape.name == name
        assert shape.meta["title"] == STYLES[name].title
        colors = shape.colors[surface_voxels(shape.occupancy)].astype(np.float32)
        assert len(np.unique(colors, axis=0)) > 200, name  # patterned, not a few flat fills
        assert colors.mean(axis=1).std() > 15, name
        assert np.abs(colors - colors.mean(axis=1, keepdims=True)).mean() > 3, name  # not grey


def test_bundled_styles_differ_in_geometry(bundled):
    for a, b in itertools.combinations(sorted(bundled), 2):
        assert iou(bundled[a].occupancy, bundled[b].occupancy) < 0.75, (a, b)


def test_bundled_styles_have_detail_finer_than_the_coarse_grid(bundled):
    # A flat grid-aligned wall scores 0 here; the measured shares are 0.43 (castle: big
    # stone walls, detail in joints, slits and battlements) to 0.84 (Haussmann).
    for name, shape in bundled.items():
        assert detail_share(shape.occupancy) > 0.35, name
    blocky = upsample_nearest(downsample_max(bundled["office"].occupancy, 8), 8)
    assert detail_share(blocky) == 0.0


def test_bundled_assets_are_current(bundled):
    rebuilt = build(EXEMPLARS["japanese"], STYLES["japanese"], 256)
    assert np.array_equal(rebuilt.occupancy, bundled["japanese"].occupancy)


def test_bundled_index_previews_and_templates():
    folder = paths.bundled_styles_dir("building")
    index = json.loads((folder / "styles.json").read_text())
    assert [s["name"] for s in index["styles"]] == list(STYLES)
    for s in index["styles"]:
        assert (folder / s["file"]).is_file() and (folder / s["preview"]).is_file()
        assert (paths.templates_dir("building") / s["template"]).is_file()
    assert (folder / "contact_sheet.png").is_file()
    templates = sorted(paths.templates_dir("building").glob("*.npz"))
    assert len(templates) >= 8
    for t in templates:
        shape = load_coarse_npz(t, "building")
        assert shape.occupancy.shape == (32, 32, 32) and shape.occupancy[:, 0, :].any()
