"""Orbit camera: orbit / pan / zoom maths, view and projection matrices, pixel rays.

World units are coarse voxels: the editing grid fills ``[0, k]^3`` with y up. Matrices are
numpy ``(4, 4) float32`` acting on column vectors (``M @ v``); upload them to GL transposed
(column-major), see :func:`gl_bytes`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

ORBIT_DEG_PER_PIXEL = 0.4
PITCH_LIMIT_DEG = 89.0


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """View matrix ``(4, 4)`` of a camera at ``eye`` looking at ``target``."""
    f = target - eye
    f = f / np.linalg.norm(f)
    r = np.cross(f, up)
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4, dtype=np.float32)
    m[0, :3], m[1, :3], m[2, :3] = r, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection ``(4, 4)`` (clip z in [-1, 1])."""
    t = 1.0 / math.tan(math.radians(fov_y_deg) / 2)
    m = np.zeros((4, 4), dtype=np.float32)
    m[0, 0] = t / aspect
    m[1, 1] = t
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def gl_bytes(matrix: np.ndarray) -> bytes:
    """A ``(4, 4)`` matrix as the column-major float32 bytes a GL ``mat4`` uniform takes."""
    return np.ascontiguousarray(matrix.T, dtype=np.float32).tobytes()


@dataclass
class OrbitCamera:
    """A camera orbiting ``target`` at ``distance``; yaw turns about y, pitch lifts the eye.

    ``home`` holds the (target, yaw, pitch, distance) that :meth:`reset` returns to.
    """

    target: np.ndarray
    yaw: float = 35.0
    pitch: float = 25.0
    distance: float = 60.0
    fov_y: float = 35.0
    min_distance: float = 2.0
    max_distance: float = 1000.0
    home: tuple = field(default=(), repr=False)

    def __post_init__(self) -> None:
        self.target = np.asarray(self.target, dtype=np.float64)
        if not self.home:
            self.home = (self.target.copy(), self.yaw, self.pitch, self.distance)

    @classmethod
    def framing(cls, k: int) -> OrbitCamera:
        """The default view of a ``k^3`` grid: the whole grid in view, seen from the front-right."""
        return cls(target=np.array([k / 2, k * 0.35, k / 2]), distance=k * 2.6,
                   min_distance=k * 0.2, max_distance=k * 10)

    def reset(self) -> None:
        """Back to the view the camera started with."""
        target, self.yaw, self.pitch, self.distance = self.home
        self.target = target.copy()

    # --- the three motions -------------------------------------------------------------
    def orbit(self, dx: float, dy: float) -> None:
        """Turn by a mouse motion of ``(dx, dy)`` pixels (right-drag turns the scene right)."""
        self.yaw = (self.yaw - dx * ORBIT_DEG_PER_PIXEL) % 360.0
        self.pitch = float(np.clip(self.pitch + dy * ORBIT_DEG_PER_PIXEL,
                                   -PITCH_LIMIT_DEG, PITCH_LIMIT_DEG))

    def pan(self, dx: float, dy: float, viewport_height: float) -> None:
        """Slide the target so that a point at the target's depth follows the cursor."""
        scale = 2 * self.distance * math.tan(math.radians(self.fov_y) / 2) / viewport_height
        right, up, _ = self.basis()
        self.target = self.target - right * dx * scale + up * dy * scale

    def zoom(self, factor: float) -> None:
        """Multiply the distance by ``factor`` (< 1 moves closer), within the limits."""
        self.distance = float(np.clip(self.distance * factor, self.min_distance,
                                      self.max_distance))

    # --- geometry ----------------------------------------------------------------------
    def eye(self) -> np.ndarray:
        """Camera position ``(3,)``."""
        yaw, pitch = math.radians(self.yaw), math.radians(self.pitch)
        offset = np.array([math.cos(pitch) * math.sin(yaw), math.sin(pitch),
                           math.cos(pitch) * math.cos(yaw)])
        return self.target + self.distance * offset

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit ``(right, up, forward)`` vectors of the camera in world space."""
        forward = self.target - self.eye()
        forward = forward / np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 1.0, 0.0])
        right = right / np.linalg.norm(right)
        return right, np.cross(right, forward), forward

    def view_matrix(self) -> np.ndarray:
        return look_at(self.eye(), self.target, np.array([0.0, 1.0, 0.0]))

    def clip_planes(self) -> tuple[float, float]:
        return max(self.distance * 0.02, 0.05), self.distance * 4 + 100

    def projection_matrix(self, aspect: float) -> np.ndarray:
        near, far = self.clip_planes()
        return perspective(self.fov_y, aspect, near, far)

    def ray(self, px: float, py: float, width: float, height: float
            ) -> tuple[np.ndarray, np.ndarray]:
        """World ray ``(origin (3,), unit direction (3,))`` through pixel ``(px, py)``.

        ``(px, py)`` are viewport pixels from the top-left corner, as the mouse reports them.
        """
        ndc_x = 2.0 * px / width - 1.0
        ndc_y = 1.0 - 2.0 * py / height
        tan_half = math.tan(math.radians(self.fov_y) / 2)
        right, up, forward = self.basis()
        direction = forward + right * ndc_x * tan_half * width / height + up * ndc_y * tan_half
        return self.eye(), direction / np.linalg.norm(direction)

    def project(self, point: np.ndarray, width: float, height: float) -> tuple[float, float]:
        """Viewport pixel ``(px, py)`` of a world point: the inverse of :meth:`ray`."""
        clip = self.projection_matrix(width / height) @ self.view_matrix() @ np.append(point, 1.0)
        ndc = clip[:3] / clip[3]
        return (ndc[0] + 1.0) * width / 2.0, (1.0 - ndc[1]) * height / 2.0
