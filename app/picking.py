"""Ray picking on a voxel grid: the first occupied voxel a ray meets, or the ground.

Voxel ``[i, j, l]`` of a ``(k, k, k)`` grid fills the world box ``[i, i+1] x [j, j+1] x
[l, l+1]``; the ground is the plane y = 0 under the grid. Traversal is the Amanatides-Woo DDA,
so a pick costs at most ``3k`` cell steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Hit:
    """What a ray met.

    voxel : the hit voxel; for the ground, the virtual cell under the grid ``(x, -1, z)``
    normal : the unit axis normal of the face the ray entered through
    ground : True when no voxel was hit and the ray met the ground inside the grid's footprint
    """

    voxel: tuple[int, int, int]
    normal: tuple[int, int, int]
    ground: bool = False

    @property
    def beside(self) -> tuple[int, int, int]:
        """The empty cell on the hit face's side (where adding starts)."""
        return tuple(v + n for v, n in zip(self.voxel, self.normal, strict=True))


def _box_entry(origin: np.ndarray, direction: np.ndarray, k: int) -> tuple[float, float, int]:
    """Slab test against ``[0, k]^3``: ``(t_enter, t_exit, axis entered through)``."""
    t_enter, t_exit, axis_in = -np.inf, np.inf, -1
    for a in range(3):
        if direction[a] == 0.0:
            if not 0.0 <= origin[a] <= k:
                return np.inf, -np.inf, -1
            continue
        t0 = (0.0 - origin[a]) / direction[a]
        t1 = (k - origin[a]) / direction[a]
        t0, t1 = min(t0, t1), max(t0, t1)
        if t0 > t_enter:
            t_enter, axis_in = t0, a
        t_exit = min(t_exit, t1)
    return t_enter, t_exit, axis_in


def pick_voxel(grid: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> Hit | None:
    """First occupied voxel along the ray, with the normal of the face it was entered through.

    grid : (k, k, k) bool
    origin, direction : (3,) world ray (direction need not be unit)
    """
    k = grid.shape[0]
    origin = np.asarray(origin, dtype=np.float64)
    direction = np.asarray(direction, dtype=np.float64)
    t_enter, t_exit, axis = _box_entry(origin, direction, k)
    if t_enter > t_exit or t_exit < 0.0:
        return None
    step = np.where(direction > 0, 1, -1).astype(int)
    if t_enter > 0.0:
        start = origin + direction * t_enter
    else:  # the ray starts inside the grid
        start, axis = origin.copy(), int(np.argmax(np.abs(direction)))
    cell = np.clip(np.floor(start).astype(int), 0, k - 1)
    if t_enter > 0.0:
        # on the entry face floor() may land one cell outside when stepping negative
        cell[axis] = 0 if step[axis] > 0 else k - 1
    with np.errstate(divide="ignore"):
        inv = np.where(direction != 0.0, 1.0 / direction, np.inf)
        next_boundary = cell + (step > 0)
        t_max = np.where(direction != 0.0, (next_boundary - origin) * inv, np.inf)
        t_delta = np.abs(inv)
    while True:
        if grid[cell[0], cell[1], cell[2]]:
            normal = [0, 0, 0]
            normal[axis] = -int(step[axis])
            return Hit(voxel=tuple(int(c) for c in cell), normal=tuple(normal))
        axis = int(np.argmin(t_max))
        cell[axis] += step[axis]
        if not 0 <= cell[axis] < k:
            return None
        t_max[axis] += t_delta[axis]


def pick_ground(k: int, origin: np.ndarray, direction: np.ndarray) -> Hit | None:
    """Where the ray meets the ground y = 0 inside the grid's footprint, from above."""
    if direction[1] >= 0.0 or origin[1] <= 0.0:
        return None
    t = -origin[1] / direction[1]
    x, z = origin[0] + t * direction[0], origin[2] + t * direction[2]
    if not (0.0 <= x < k and 0.0 <= z < k):
        return None
    return Hit(voxel=(int(x), -1, int(z)), normal=(0, 1, 0), ground=True)


def pick(grid: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> Hit | None:
    """The first voxel the ray meets, else the ground under the grid, else None.

    grid : (k, k, k) bool
    """
    return pick_voxel(grid, origin, direction) or pick_ground(grid.shape[0], origin, direction)
