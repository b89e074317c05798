"""Offscreen previews (EGL): colours, orientation, textures, files, and a missing EGL."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image

from shaddr_core import preview
from shaddr_core.cli import main
from shaddr_core.errors import GridError
from shaddr_core.formats import save_coarse
from shaddr_core.formats.mesh import export_mesh
from shaddr_core.formats.npz import save_style
from shaddr_core.preview import BACKGROUND, MeshPart, View
from shaddr_core.shapes import CoarseShape, Mesh, StyleShape

COLOR = np.array([200, 80, 40])


def assert_shaded(pixel: np.ndarray, color: np.ndarray) -> None:
    """``pixel`` is ``color`` under some light: the same chromaticity, not black, not brighter."""
    ratio = pixel.astype(float) / color
    assert 0.3 < ratio.mean() <= 1.05, (pixel, color)
    np.testing.assert_allclose(ratio, ratio.mean(), atol=0.04)


def assert_background_corners(image: np.ndarray) -> None:
    for row, col in ((0, 0), (0, -1), (-1, 0), (-1, -1)):
        np.testing.assert_array_equal(image[row, col], BACKGROUND)


def test_coloured_voxel_cube():
    occ = np.zeros((8, 8, 8), bool)
    occ[1:7, 1:7, 1:7] = True
    colors = np.broadcast_to(COLOR.astype(np.uint8), (8, 8, 8, 3)).copy()
    image = preview.render_voxels(occ, colors, size=(96, 64))
    assert image.shape == (64, 96, 3) and image.dtype == np.uint8
    assert_shaded(image[32, 48], COLOR)
    assert_background_corners(image)


def test_coloured_mesh_cube():
    box = trimesh.creation.box(extents=(4, 4, 4))
    mesh = Mesh(box.vertices.astype(np.float32), box.faces,
                np.broadcast_to(COLOR.astype(np.uint8), (8, 3)).copy())
    image = preview.render_mesh(mesh, size=(64, 64))
    assert_shaded(image[32, 32], COLOR)
    assert_background_corners(image)


def _rows_and_cols(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    shape = np.any(image != BACKGROUND, axis=2)
    return np.flatnonzero(shape.any(axis=1)), shape.sum(axis=1)


def test_y_is_up():
    occ = np.zeros((16, 16, 16), bool)
    occ[2:14, 0:4, 2:14] = True  # a wide slab on the ground
    occ[7:9, 4:16, 7:9] = True  # a thin pole on it
    image = preview.render_voxels(occ, size=(128, 128))
    rows, widths = _rows_and_cols(image)
    top, bottom = rows[0], rows[-1]
    assert widths[top + 2] < 0.3 * widths.max()  # the pole is at the top
    assert np.argmax(widths) > (top + bottom) / 2  # the slab at the bottom


def test_front_is_on_the_right():
    occ = np.ones((4, 4, 4), bool)
    colors = np.full((4, 4, 4, 3), 128, np.uint8)
    colors[3] = (255, 0, 0)  # the +x (front) layer red
    colors[:3, :, 3] = (0, 0, 255)  # the rest of the +z layer blue
    image = preview.render_voxels(occ, colors, size=(100, 100))
    right, left = image[65, 72].astype(int), image[65, 28].astype(int)
    assert right[0] > 3 * right[2] and left[2] > 3 * left[0]


def test_texture_orientation():
    # a square facing +x; from the front (azimuth 0) screen right is -z
    quad = np.array([[0, -1, 1], [0, -1, -1], [0, 1, -1], [0, 1, 1]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    texture = np.zeros((2, 2, 3), np.uint8)
    texture[0, 0], texture[0, 1] = (255, 0, 0), (0, 255, 0)  # top row: red, green
    texture[1, 0], texture[1, 1] = (0, 0, 255), (255, 255, 0)  # bottom row: blue, yellow
    part = MeshPart(quad, np.array([[0, 1, 2], [0, 2, 3]]), uv=uv, texture=texture)
    image = preview.render_parts([part], size=(64, 64), view=View(azimuth=0, elevation=0))
    for (row, col), want in (((16, 16), texture[0, 0]), ((16, 48), texture[0, 1]),
                             ((48, 16), texture[1, 0]), ((48, 48), texture[1, 1])):
        got = image[row, col].astype(int)
        assert np.all((got > 60) == (want > 0)), (row, col, got, want)


def test_exposed_faces_counts():
    one = np.zeros((3, 3, 3), bool)
    one[1, 1, 1] = True
    voxels, directions = preview.exposed_faces(one)
    assert len(voxels) == 6 and sorted(directions.tolist()) == list(range(6))
    two = one.copy()
    two[2, 1, 1] = True
    assert len(preview.exposed_faces(two)[0]) == 10
    assert len(preview.exposed_faces(np.ones((5, 5, 5), bool))[0]) == 6 * 25


def test_empty_grid_is_an_error():
    with pytest.raises(GridError, match="empty"):
        preview.render_voxels(np.zeros((4, 4, 4), bool))


def test_show_coarse_npz_writes_png_of_requested_size(tmp_path):
    occ = np.zeros((32, 32, 32), bool)
    occ[8:24, 0:10, 8:24] = True
    save_coarse(tmp_path / "shape.npz", CoarseShape(occ))
    out = tmp_path / "view.png"
    assert main(["show", str(tmp_path / "shape.npz"), "-o", str(out), "--size", "120x90"]) == 0
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (90, 120, 3)
    assert_background_corners(image)
    assert_shaded(image[45, 60], np.array(preview.VOXEL_COLOR))


def test_show_style_npz_and_mesh_file(tmp_path):
    occ = np.zeros((16, 16, 16), bool)
    occ[4:12, 0:8, 4:12] = True
    colors = np.broadcast_to(COLOR.astype(np.uint8), (16, 16, 16, 3)).copy()
    save_style(tmp_path / "style.npz", StyleShape("s", occ, colors))
    image = preview.render_file(tmp_path / "style.npz", size=(64, 64))
    assert_shaded(image[32, 32], COLOR)  # coloured, so read as a style, not a coarse shape

    box = trimesh.creation.box(extents=(3, 5, 3))
    green = np.broadcast_to(np.array([40, 180, 60], np.uint8), (8, 3)).copy()
    export_mesh(tmp_path / "box.ply", Mesh(box.vertices.astype(np.float32), box.faces, green))
    out = preview.show(tmp_path / "box.ply", tmp_path / "box.png", size=(50, 70))
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (70, 50, 3)
    assert_shaded(image[35, 25], np.array([40, 180, 60]))


def test_missing_egl_is_a_clear_error(tmp_path, monkeypatch, capsys):
    import moderngl

    def no_egl(*args, **kwargs):
        raise Exception("libEGL.so.1: cannot open shared object file")

    preview._renderer.cache_clear()
    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)
    try:
        with pytest.raises(preview.RenderUnavailableError, match="EGL"):
            preview.render_voxels(np.ones((2, 2, 2), bool))
        save_coarse(tmp_path / "c.npz", CoarseShape(np.ones((4, 4, 4), bool)))
        assert main(["show", str(tmp_path / "c.npz"), "-o", str(tmp_path / "v.png")]) == 1
        err = capsys.readouterr().err.strip()
        assert "EGL" in err and len(err.splitlines()) == 1
        assert not (tmp_path / "v.png").exists()
    finally:
        preview._renderer.cache_clear()


def test_show_reports_bad_files_and_outputs_in_one_line(tmp_path, capsys):
    occ = np.zeros((32, 32, 32), bool)
    occ[8:24, 0:10, 8:24] = True
    good = tmp_path / "shape.npz"
    save_coarse(good, CoarseShape(occ))
    data = bytearray(good.read_bytes())
    data[60:200] = bytes(140)  # the compressed stream, not the zip directory
    (tmp_path / "mangled.npz").write_bytes(bytes(data))
    (tmp_path / "afile").write_text("x")
    cases = [(tmp_path / "mangled.npz", tmp_path / "v.png", "mangled.npz"),
             (tmp_path / "shape.stl", tmp_path / "v.png", ".glb"),
             (good, tmp_path / "afile" / "v.png", "cannot write PNG"),
             (good, tmp_path / "v.jpg", "'.jpg'")]
    for source, out, problem in cases:
        assert main(["show", str(source), "-o", str(out)]) == 1
        err = capsys.readouterr().err.strip()
        assert problem in err and len(err.splitlines()) == 1, err
