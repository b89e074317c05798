"""Editor logic: brush footprints, add / remove sides, strokes, symmetry, undo and redo."""

import numpy as np
import pytest

from app.editor import (
    BRUSH_SIZES,
    Editor,
    brush_box,
    changed_box,
    mirror_boxes,
)
from app.picking import Hit
from shaddr_core.errors import GridError

K = 16


def _editor(**kw):
    grid = np.zeros((K, K, K), bool)
    grid[4:12, 0:8, 4:12] = True  # a block standing on the ground
    return Editor(grid, **kw)


TOP = Hit(voxel=(8, 7, 8), normal=(0, 1, 0))
SIDE = Hit(voxel=(11, 4, 8), normal=(1, 0, 0))
GROUND = Hit(voxel=(1, -1, 1), normal=(0, 1, 0), ground=True)


@pytest.mark.parametrize("size", BRUSH_SIZES)
def test_add_on_top_puts_a_size_cube_above_the_face(size):
    ed = _editor()
    ed.brush = size
    before = ed.grid.copy()
    box = ed.click(TOP, "add")
    added = ed.grid & ~before
    assert added.sum() == size ** 3
    xs, ys, zs = np.nonzero(added)
    assert ys.min() == 8 and ys.max() == 7 + size  # starts beside the face, grows up
    assert xs.min() == 8 - size // 2 and xs.max() == 8 + size // 2
    assert zs.min() == 8 - size // 2 and zs.max() == 8 + size // 2
    assert box == changed_box(before, ed.grid)


@pytest.mark.parametrize("size", BRUSH_SIZES)
def test_remove_digs_into_the_clicked_face(size):
    ed = _editor()
    ed.brush = size
    before = ed.grid.copy()
    ed.click(SIDE, "remove")
    removed = before & ~ed.grid
    assert removed.sum() == size ** 3
    xs, ys, zs = np.nonzero(removed)
    assert xs.max() == 11 and xs.min() == 12 - size  # from the hit voxel inwards along -x
    assert not (ed.grid & ~before).any()


def test_add_on_the_side_face_grows_outwards():
    ed = _editor()
    ed.brush = 3
    ed.click(SIDE, "add")
    assert ed.grid[12:15, 3:6, 7:10].all()
    assert not ed.grid[15].any()


def test_ground_adds_at_the_bottom_layer_and_remove_on_ground_does_nothing():
    ed = _editor()
    assert ed.click(GROUND, "add") == ((1, 0, 1), (2, 1, 2))
    assert ed.grid[1, 0, 1]
    n = ed.grid.sum()
    assert ed.click(GROUND, "remove") is None and ed.grid.sum() == n


def test_brush_is_clipped_at_the_grid_border():
    box = brush_box(Hit((0, 0, 0), (0, 1, 0)), 7, "add", K)
    assert box == ((0, 1, 0), (4, 8, 4))
    assert brush_box(Hit((5, K - 1, 5), (0, 1, 0)), 3, "add", K) is None
    with pytest.raises(ValueError):
        brush_box(TOP, 2, "add", K)


def test_footprint_matches_what_a_click_changes_and_changes_nothing_itself():
    ed = _editor(mirror=(True, False, False))
    ed.brush = 3
    before = ed.grid.copy()
    boxes = ed.footprint(TOP, "add")
    assert len(boxes) == 2 and np.array_equal(ed.grid, before)
    ed.click(TOP, "add")
    expect = before.copy()
    for lo, hi in boxes:
        expect[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = True
    assert np.array_equal(ed.grid, expect)


def test_mirror_symmetry_along_each_axis():
    for axis in range(3):
        mirror = tuple(a == axis for a in range(3))
        ed = Editor(np.zeros((K, K, K), bool), mirror=mirror)
        ed.click(Hit((2, 3, 4), (0, 1, 0)), "add")
        assert np.array_equal(ed.grid, np.flip(ed.grid, axis=axis))
        assert ed.grid.sum() == 2
    boxes = mirror_boxes(((2, 3, 4), (3, 4, 5)), (True, True, True), K)
    assert len(boxes) == 8
    # a box already on the mid-plane is its own image: no duplicate
    assert len(mirror_boxes(((7, 0, 0), (9, 1, 1)), (True, False, False), K)) == 1


def test_stroke_is_one_undo_step_and_slides_over_the_base_surface():
    ed = _editor()
    before = ed.grid.copy()
    ed.begin_stroke("add")
    assert ed.pick_grid is not ed.grid  # picks against the stroke's base
    boxes = [ed.dab(Hit((x, 7, 8), (0, 1, 0))) for x in range(4, 12)]
    assert all(b is not None for b in boxes)
    assert ed.dab(Hit((4, 7, 8), (0, 1, 0))) is None  # already painted
    box = ed.end_stroke()
    assert box == ((4, 8, 8), (12, 9, 9))
    assert ed.grid[4:12, 8, 8].all() and (ed.grid & ~before).sum() == 8
    assert len(ed.undo_stack) == 1
    ed.undo()
    assert np.array_equal(ed.grid, before)
    with pytest.raises(RuntimeError):
        ed.dab(TOP)


def test_undo_redo_sequences():
    ed = _editor()
    states = [ed.grid.copy()]
    ed.click(TOP, "add")
    states.append(ed.grid.copy())
    ed.click(SIDE, "remove")
    states.append(ed.grid.copy())
    ed.brush = 5
    ed.click(GROUND, "add")
    states.append(ed.grid.copy())
    for i in (2, 1, 0):
        assert ed.undo() is not None
        assert np.array_equal(ed.grid, states[i])
    assert ed.undo() is None
    assert np.array_equal(ed.grid, states[0])
    for i in (1, 2):
        ed.redo()
        assert np.array_equal(ed.grid, states[i])
    # a new edit after undo drops the redo branch
    ed.click(Hit((8, 7, 5), (0, 1, 0)), "add")
    assert ed.redo() is None
    ed.undo()
    assert np.array_equal(ed.grid, states[2])


def test_undo_returns_the_box_to_recompute():
    ed = _editor()
    ed.brush = 3
    box = ed.click(TOP, "add")
    assert ed.undo() == box
    assert ed.redo() == box


def test_replace_is_undoable_and_checks_the_grid():
    ed = _editor()
    old = ed.grid.copy()
    new = np.zeros((K, K, K), bool)
    new[0, 0, 0] = True
    ed.replace(new)
    assert np.array_equal(ed.grid, new)
    ed.undo()
    assert np.array_equal(ed.grid, old)
    with pytest.raises(GridError):
        ed.replace(np.zeros((K + 1,) * 3, bool))
    with pytest.raises(GridError):
        ed.replace(np.zeros((K, K, K), np.uint8))


def test_dirty_tracks_the_saved_grid():
    ed = _editor()
    assert not ed.dirty
    ed.click(TOP, "add")
    assert ed.dirty
    ed.mark_saved()
    assert not ed.dirty
    ed.click(SIDE, "add")
    ed.undo()
    assert not ed.dirty  # back to what is on disk


def test_paint_sets_the_style_of_existing_voxels_only_and_is_undoable():
    ed = _editor()
    before = ed.grid.copy()
    ed.brush, ed.style = 3, 2
    box = ed.click(SIDE, "paint")
    assert np.array_equal(ed.grid, before)  # nothing added or removed
    painted = ed.labels == 2
    assert painted.sum() == 27 and (ed.grid[painted]).all()  # dug into the wall, 3 deep
    assert box == ((9, 3, 7), (12, 6, 10)) and ed.dirty
    assert ed.click(GROUND, "paint") is None  # the ground has no style
    ed.undo()
    assert not (ed.labels == 2).any() and not ed.dirty
    ed.redo()
    assert (ed.labels == 2).sum() == 27


def test_added_voxels_take_the_brush_style_and_restyle_changes_all():
    ed = _editor(style=1)
    assert (ed.labels == 1).all()
    ed.style = 4
    before = ed.grid.copy()
    ed.click(TOP, "add")
    added = ed.grid & ~before
    assert (ed.labels[added] == 4).all() and (ed.labels[before] == 1).all()
    ed.restyle(6)
    assert (ed.labels == 6).all() and ed.style == 6
    ed.undo()
    assert (ed.labels[added] == 4).all() and (ed.labels[before] == 1).all()
    with pytest.raises(GridError, match="uint8 label grid"):
        ed.replace(ed.grid, np.zeros((K, K, K), np.int64))
