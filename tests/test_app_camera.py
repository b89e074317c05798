"""Camera maths: matrices, rays through pixels, and the orbit / pan / zoom motions."""

import numpy as np
import pytest

from app.camera import OrbitCamera, gl_bytes, look_at, perspective

W, H = 800, 600


def _camera() -> OrbitCamera:
    return OrbitCamera.framing(32)


def test_look_at_maps_eye_to_origin_and_target_ahead():
    eye, target = np.array([3.0, 4.0, 5.0]), np.array([0.0, 1.0, 0.0])
    view = look_at(eye, target, np.array([0.0, 1.0, 0.0]))
    assert np.allclose(view @ np.append(eye, 1), [0, 0, 0, 1], atol=1e-5)
    ahead = view @ np.append(target, 1)
    assert ahead[2] == pytest.approx(-np.linalg.norm(target - eye), rel=1e-5)
    assert np.allclose(ahead[:2], 0, atol=1e-5)
    assert np.allclose(view[:3, :3] @ view[:3, :3].T, np.eye(3), atol=1e-5)


def test_perspective_maps_near_and_far_to_clip_ends():
    proj = perspective(40.0, 1.5, 0.5, 50.0)
    for z, ndc in ((-0.5, -1.0), (-50.0, 1.0)):
        clip = proj @ np.array([0.0, 0.0, z, 1.0])
        assert clip[2] / clip[3] == pytest.approx(ndc, abs=1e-5)


def test_gl_bytes_is_column_major():
    m = np.arange(16, dtype=np.float32).reshape(4, 4)
    first_column = np.frombuffer(gl_bytes(m), dtype=np.float32)[:4]
    assert np.array_equal(first_column, m[:, 0])


def test_centre_ray_goes_through_target():
    cam = _camera()
    origin, direction = cam.ray(W / 2, H / 2, W, H)
    assert np.allclose(origin, cam.eye())
    assert np.linalg.norm(direction) == pytest.approx(1.0)
    to_target = (cam.target - origin) / np.linalg.norm(cam.target - origin)
    assert np.allclose(direction, to_target, atol=1e-6)


@pytest.mark.parametrize("px,py", [(10.0, 20.0), (700.0, 90.0), (400.0, 580.0)])
def test_project_inverts_ray(px, py):
    cam = _camera()
    origin, direction = cam.ray(px, py, W, H)
    point = origin + direction * 37.0
    assert np.allclose(cam.project(point, W, H), (px, py), atol=1e-3)


def test_pixel_right_and_up_of_centre_look_right_and_up():
    cam = _camera()
    right, up, _ = cam.basis()
    _, d_right = cam.ray(W * 0.9, H / 2, W, H)
    _, d_up = cam.ray(W / 2, H * 0.1, W, H)
    _, d_centre = cam.ray(W / 2, H / 2, W, H)
    assert np.dot(d_right - d_centre, right) > 0
    assert np.dot(d_up - d_centre, up) > 0


def test_orbit_keeps_distance_and_clamps_pitch():
    cam = _camera()
    before = np.linalg.norm(cam.eye() - cam.target)
    cam.orbit(100, 0)
    assert cam.yaw != pytest.approx(35.0)
    assert np.linalg.norm(cam.eye() - cam.target) == pytest.approx(before)
    cam.orbit(0, 10_000)
    assert cam.pitch == pytest.approx(89.0)
    cam.orbit(0, -100_000)
    assert cam.pitch == pytest.approx(-89.0)


def test_pan_moves_target_point_with_the_cursor():
    cam = _camera()
    anchor = cam.target.copy()
    cam.pan(50, -30, H)
    # the world point that was at the centre now sits where the cursor went
    px, py = cam.project(anchor, W, H)
    assert px == pytest.approx(W / 2 + 50, abs=0.5)
    assert py == pytest.approx(H / 2 - 30, abs=0.5)


def test_zoom_is_clamped_and_reset_restores_home():
    cam = _camera()
    home_eye = cam.eye()
    cam.zoom(0.5)
    assert cam.distance == pytest.approx(32 * 2.6 * 0.5)
    cam.zoom(1e-6)
    assert cam.distance == pytest.approx(cam.min_distance)
    cam.zoom(1e6)
    assert cam.distance == pytest.approx(cam.max_distance)
    cam.orbit(40, 40)
    cam.pan(10, 10, H)
    cam.reset()
    assert np.allclose(cam.eye(), home_eye)
