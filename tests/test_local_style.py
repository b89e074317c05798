"""Local style control: style fields, painted labels, blends, independent geometry and texture."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from shaddr_core.categories import Category
from shaddr_core.detailize import Detailizer, EditSession
from shaddr_core.errors import GridError
from shaddr_core.nets import GeneratorConfig, GeometryGenerator, TextureGenerator
from shaddr_core.style_field import StyleField, nearest_labels
from shaddr_core.worker import Request

TINY = GeneratorConfig(backbone_channels=(8, 8), dilations=(1, 1),
                       head_channels=((8, 8), (8, 8), (8, 8)))
SIDE = 24
CATEGORY = Category("tiny-long", coarse=SIDE, n_styles=3)
A, B = 0, 1


@pytest.fixture(scope="module")
def detailizer() -> Detailizer:
    torch.manual_seed(2)  # style 0 carves inside the mask, style 1 fills it
    geometry, texture = GeometryGenerator(TINY), TextureGenerator(TINY)
    with torch.no_grad():  # an output that crosses the iso level inside the mask
        geometry.outputs["to_fine"].weight.mul_(6)
        geometry.outputs["to_fine"].bias.fill_(0.45)
    codes = torch.randn(3, 8)
    return Detailizer(CATEGORY, geometry, texture, codes, -codes, device="cpu",
                      precision="fp32")


def _bar() -> np.ndarray:
    """A long block along x with a bump: the two halves are x < 12 and x >= 12."""
    coarse = np.zeros((SIDE,) * 3, bool)
    coarse[1:23, 0:5, 8:15] = True
    coarse[3:21, 5:7, 10:13] = True
    return coarse


def _halves(side_a: int, side_b: int) -> np.ndarray:
    labels = np.full((SIDE,) * 3, side_b, np.uint8)
    labels[:SIDE // 2] = side_a
    return labels


def _far(d: Detailizer) -> tuple[slice, slice]:
    """Fine x ranges beyond the receptive field of the boundary at coarse x = 12."""
    return slice(0, 8 * (SIDE // 2 - d.halo)), slice(8 * (SIDE // 2 + d.halo), 8 * SIDE)


def test_half_a_half_b_equals_the_pure_styles_far_from_the_boundary(detailizer):
    d, coarse = detailizer, _bar()
    field = StyleField.from_labels(coarse, _halves(A, B))
    mixed = d.detailize(coarse, field)
    pure_a, pure_b = d.detailize(coarse, A), d.detailize(coarse, B)
    left, right = _far(d)
    np.testing.assert_allclose(mixed.occupancy[left], pure_a.occupancy[left], atol=1e-5, rtol=0)
    np.testing.assert_allclose(mixed.occupancy[right], pure_b.occupancy[right], atol=1e-5, rtol=0)
    solid = mixed.occupancy > 0.4
    for part, pure in ((left, pure_a), (right, pure_b)):
        diff = np.abs(mixed.colors[part].astype(int) - pure.colors[part].astype(int))
        assert diff[solid[part]].max() <= 1
    # the styles really differ there, so the comparison above means something
    assert np.abs(pure_a.occupancy[right] - pure_b.occupancy[right]).max() > 0.1
    assert np.abs(mixed.occupancy - pure_a.occupancy)[right].max() > 0.1


def test_blend_weight_zero_and_one_equal_the_pure_styles(detailizer):
    d, coarse = detailizer, _bar()
    pure_a, pure_b = d.detailize(coarse, A), d.detailize(coarse, B)
    for weight, pure in ((0.0, pure_a), (1.0, pure_b)):
        out = d.detailize(coarse, StyleField.uniform(SIDE, A, blend=B, weight=weight))
        np.testing.assert_array_equal(out.occupancy, pure.occupancy)
        np.testing.assert_array_equal(out.colors, pure.colors)
    half = d.detailize(coarse, StyleField.uniform(SIDE, A, blend=B, weight=0.5))
    assert np.abs(half.occupancy - pure_a.occupancy).max() > 0.05
    assert np.abs(half.occupancy - pure_b.occupancy).max() > 0.05


def test_a_painted_blend_field_equals_labels_where_its_weight_is_zero_or_one(detailizer):
    """All voxels labelled A, blended fully towards B on one half: the half/half labels."""
    d, coarse = detailizer, _bar()
    field = StyleField.uniform(SIDE, A, blend=B)
    field.weight[SIDE // 2:] = 1.0
    painted = d.detailize(coarse, field)
    labelled = d.detailize(coarse, StyleField.from_labels(coarse, _halves(A, B)))
    np.testing.assert_allclose(painted.occupancy, labelled.occupancy, atol=1e-5, rtol=0)


def test_geometry_and_texture_styles_are_independent(detailizer):
    d, coarse = detailizer, _bar()
    pure_a, crossed = d.detailize(coarse, A), d.detailize(coarse, A, B)
    np.testing.assert_array_equal(crossed.occupancy, pure_a.occupancy)
    solid = pure_a.occupancy > 0.4
    assert np.abs(crossed.colors.astype(int) - pure_a.colors.astype(int))[solid].max() > 20
    texture_only = StyleField.from_labels(coarse, _halves(A, B), texture=B)
    out = d.detailize(coarse, texture_only)
    assert (texture_only.texture == B).all() and (texture_only.texture_blend == B).all()
    left, _ = _far(d)
    np.testing.assert_allclose(out.occupancy[left], pure_a.occupancy[left], atol=1e-5, rtol=0)


def test_repainting_labels_updates_incrementally_and_equals_a_full_pass(detailizer):
    d, coarse = detailizer, _bar()
    labels = np.full((SIDE,) * 3, A, np.uint8)
    labels[22, 0, 14] = 2  # already a field (from vector codes, a first stroke redoes all)
    session = EditSession(d)
    session.run(Request(coarse, styles=StyleField.from_labels(coarse, labels)))
    labels[15:18, 0:3, 8:11] = B  # a 3^3 brush of paint
    field = StyleField.from_labels(coarse, labels)
    result = session.run(Request(coarse, styles=field, changed=((15, 0, 8), (18, 3, 11))))
    assert result.timings["incremental"] == 1.0
    state = session.state
    full = d.detailize(coarse, field)
    np.testing.assert_allclose(state.occupancy, full.occupancy, atol=1e-5, rtol=0)
    (lo, hi) = state.box
    assert np.all(np.asarray(hi) - lo <= 8 * (3 + 2 * d.halo))
    assert lo[0] >= 8 * (15 - d.halo)
    # only labels changed, and the detailizer found them itself (no box given)
    labels[5:7, 0:2, 9:11] = 1
    field = StyleField.from_labels(coarse, labels)
    state = d.update(state, coarse, styles=field)
    np.testing.assert_allclose(state.occupancy, d.detailize(coarse, field).occupancy,
                               atol=1e-5, rtol=0)
    assert state.box[1][0] <= 8 * (7 + d.halo)


def test_bf16_updates_inside_one_region_of_a_mixed_field_equal_a_full_pass(detailizer):
    """A vector code and a field round differently in bf16: an edit far inside the A half must
    take the field path the full pass took."""
    d = Detailizer(CATEGORY, detailizer.geometry, detailizer.texture, detailizer.geometry_codes,
                   detailizer.texture_codes, device="cpu", precision="bf16")
    coarse = _bar()
    field = StyleField.from_labels(coarse, _halves(A, B))
    state = d.detailize(coarse, field)
    coarse = coarse.copy()
    coarse[1, 2, 10] = False  # its box and the codes around it (2 halos) lie in the A half
    state = d.update(state, coarse)
    assert state.box[1][0] <= 8 * (SIDE // 2)
    full = d.detailize(coarse, field)
    np.testing.assert_allclose(state.occupancy, full.occupancy, atol=1e-4, rtol=0)


def test_bf16_first_paint_stroke_on_a_uniform_shape_equals_a_full_pass(detailizer):
    """From vector codes to a field: the update redoes the whole shape the way a full pass
    of the new field does, so no seam appears at the stroke's box."""
    d = Detailizer(CATEGORY, detailizer.geometry, detailizer.texture, detailizer.geometry_codes,
                   detailizer.texture_codes, device="cpu", precision="bf16")
    coarse = _bar()
    state = d.detailize(coarse, A)
    labels = np.full((SIDE,) * 3, A, np.uint8)
    labels[20:23, 0:3, 8:11] = B
    field = StyleField.from_labels(coarse, labels)
    state = d.update(state, coarse, styles=field)
    np.testing.assert_allclose(state.occupancy, d.detailize(coarse, field).occupancy,
                               atol=1e-4, rtol=0)


def test_empty_voxels_take_the_nearest_occupied_label():
    occ = np.zeros((6, 6, 6), bool)
    occ[0, 0, 0] = occ[5, 5, 5] = True
    labels = np.zeros((6, 6, 6), np.uint8)
    labels[5, 5, 5] = 4
    labels[2, 2, 2] = 7  # empty: its label means nothing
    filled = nearest_labels(occ, labels)
    assert filled[1, 1, 1] == 0 and filled[4, 4, 4] == 4 and filled[2, 2, 2] == 0
    field = StyleField.from_labels(occ, labels)
    assert field.differs(StyleField.from_labels(occ, filled)).sum() == 0
    uniform = StyleField.from_labels(occ, np.full((6, 6, 6), 3, np.uint8))
    assert not uniform.differs(StyleField.uniform(6, 3)).any()


def test_bad_fields_are_grid_errors(detailizer):
    coarse = _bar()
    with pytest.raises(GridError, match="style 3 does not exist"):
        detailizer.detailize(coarse, StyleField.uniform(SIDE, 3))  # 3 styles: 0 .. 2
    with pytest.raises(GridError, match="expected"):
        detailizer.detailize(coarse, StyleField.uniform(SIDE - 1, 0))
    with pytest.raises(GridError, match="weight"):
        StyleField.uniform(4, 0, blend=1, weight=1.5)
    with pytest.raises(GridError, match="uint8"):
        StyleField.from_labels(coarse, np.zeros((SIDE,) * 3, np.int32))
