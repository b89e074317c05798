"""The viewport's GL drawing, offscreen (EGL, no window): what lands on which pixels."""

import numpy as np
import pytest

from app.camera import OrbitCamera
from app.meshes import STYLE_TINTS, style_tints
from app.viewport import ADD_COLOR, BACKGROUND, Viewport, brush_color
from shaddr_core.shapes import Mesh

moderngl = pytest.importorskip("moderngl")

K, W, H = 16, 320, 240


@pytest.fixture
def gl():
    try:
        ctx = moderngl.create_standalone_context(require=330, backend="egl")
    except Exception as exc:  # noqa: BLE001 - no EGL here: nothing to draw with
        pytest.skip(f"no headless OpenGL 3.3 (EGL): {exc}")
    fbo = ctx.simple_framebuffer((W, H))
    fbo.use()
    vp = Viewport(ctx, K, 8)
    yield ctx, fbo, vp
    vp.release()
    fbo.release()
    ctx.release()


def _pixels(fbo) -> np.ndarray:
    """(H, W, 3) uint8, row 0 at the top."""
    data = np.frombuffer(fbo.read(components=3), np.uint8).reshape(H, W, 3)
    return data[::-1]


def _at(img, camera, point):
    px, py = camera.project(np.asarray(point, float), W, H)
    return img[int(py), int(px)].astype(int)


def _block() -> np.ndarray:
    grid = np.zeros((K, K, K), bool)
    grid[4:12, 0:5, 4:12] = True
    return grid


def _cube_mesh(lo, hi, color) -> Mesh:
    corners = np.array([(x, y, z) for x in (lo, hi) for y in (0, hi) for z in (lo, hi)],
                       np.float32) * 8
    faces = np.array([(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
                      (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)], np.int32)
    return Mesh(corners, faces, np.tile(np.array(color, np.uint8), (8, 1)))


def test_coarse_pane_draws_the_voxels_and_the_brush(gl):
    ctx, fbo, vp = gl
    cam = OrbitCamera.framing(K)
    vp.set_grid(_block())
    vp.draw_coarse((0, 0, W, H), H, cam, brush_color("add", 0))
    img = _pixels(fbo)
    top = _at(img, cam, (8.3, 5, 8.3))
    assert top.min() > 100 and abs(top[0] - top[2]) < 60  # lit clay, not the background
    assert np.abs(img[2, 2] - np.array(BACKGROUND) * 255).max() < 3
    vp.set_brush([((8, 5, 8), (9, 6, 9))])
    vp.draw_coarse((0, 0, W, H), H, cam, brush_color("add", 0))
    lit = _at(_pixels(fbo), cam, (8.5, 5.5, 8.5))
    assert lit[1] > lit[0] + 20 and lit[1] > lit[2]  # tinted green by the add highlight
    assert np.argmax(ADD_COLOR) == 1


def test_coarse_voxels_show_their_style_by_a_tint(gl):
    ctx, fbo, vp = gl
    cam = OrbitCamera.framing(K)
    grid = _block()
    labels = np.zeros(grid.shape, np.uint8)
    labels[:8] = 1  # style 0 is reddish, style 1 bluish
    vp.set_grid(grid, style_tints(labels))
    vp.draw_coarse((0, 0, W, H), H, cam, brush_color("paint", 1))
    img = _pixels(fbo)
    blue, red = _at(img, cam, (7.5, 5, 8.5)), _at(img, cam, (9.5, 5, 8.5))
    assert blue[2] > blue[0] + 20 and red[0] > red[2] + 20
    assert brush_color("paint", 1) == tuple(float(c) for c in STYLE_TINTS[1])


def test_detail_pane_draws_the_mesh_and_follows_its_changes(gl):
    ctx, fbo, vp = gl
    cam = OrbitCamera.framing(K)
    vp.set_mesh(_cube_mesh(4, 12, (220, 30, 30)))
    assert vp.triangles == 12
    vp.draw_detail((0, 0, W, H), H, cam)
    centre = _at(_pixels(fbo), cam, (8, 6, 8))
    assert centre[0] > 2 * centre[1] and centre[0] > 2 * centre[2]  # the red mesh
    vp.set_mesh(_cube_mesh(4, 12, (30, 30, 220)))
    vp.draw_detail((0, 0, W, H), H, cam)  # a new mesh is drawn, not the cached picture
    centre = _at(_pixels(fbo), cam, (8, 6, 8))
    assert centre[2] > 2 * centre[0]
    vp.set_mesh(None)
    vp.draw_detail((0, 0, W, H), H, cam)
    centre = _at(_pixels(fbo), cam, (8, 6, 8))
    assert abs(centre[0] - centre[2]) < 30  # only the grey ground is left


def test_the_detail_pane_is_redrawn_when_the_camera_moves(gl):
    ctx, fbo, vp = gl
    cam = OrbitCamera.framing(K)
    vp.set_mesh(_cube_mesh(6, 10, (30, 200, 30)))
    vp.draw_detail((0, 0, W, H), H, cam)
    first = _pixels(fbo).copy()
    vp.draw_detail((0, 0, W, H), H, cam)
    assert np.array_equal(_pixels(fbo), first)  # copied back unchanged
    cam.orbit(120, 0)
    vp.draw_detail((0, 0, W, H), H, cam)
    assert (np.abs(_pixels(fbo).astype(int) - first).sum(axis=2) > 30).mean() > 0.01
