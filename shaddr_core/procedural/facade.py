"""A wall face as a 2-d relief canvas, and how it is pressed into the 3-d grid.

A ``Side`` is one vertical face of a part, seen from outside: ``u`` runs along the wall, ``v``
up, ``t`` out of the wall (t = 0 is the wall's outer voxel layer). Details are drawn as a depth
(how far each (v, u) column of the face stands out, negative = recessed) and a role map on 2-d
arrays, then applied in one vectorised step; things with air behind them (railings, slabs,
posts) are 3-d stamps in the same (t, v, u) frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

T_IN = 8
"""Deepest recess a side may carve at 256^3 (scaled)."""
T_OUT = 16
"""Farthest a side may build out at 256^3 (scaled)."""


@dataclass
class Stamp:
    """A 3-d box in a side's (t, v, u) frame, t from ``t0`` to ``t1`` (1 = first voxel outside),
    filled where ``mask`` (v, u) is set (everywhere when None) with ``role``."""

    t0: int
    t1: int
    v0: int
    v1: int
    u0: int
    u1: int
    role: int
    mask: np.ndarray | None = None


@dataclass
class Side:
    """One wall face of a part and its canvas.

    axis : 0 (normal along x) or 2 (along z); sign : +1 or -1, the outward direction
    plane : index of the wall's outer voxel layer along ``axis``
    u0, u1 : the face's span along the other horizontal axis (grid indices, u1 exclusive)
    vis : (V, U) bool, where the face is this part's and open to the air
    depth : (V, U) int32, relief; role : (V, U) uint8, role of the relief's surface (0: keep)
    base : (V,) int32, depth of the plain wall per row (a jettied upper storey stands out)
    """

    part: int
    axis: int
    sign: int
    plane: int
    u0: int
    u1: int
    vis: np.ndarray
    depth: np.ndarray = field(init=False)
    role: np.ndarray = field(init=False)
    base: np.ndarray = field(init=False)
    stamps: list[Stamp] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.depth = np.zeros(self.vis.shape, np.int32)
        self.role = np.zeros(self.vis.shape, np.uint8)
        self.base = np.zeros(self.vis.shape[0], np.int32)

    @property
    def size(self) -> tuple[int, int]:
        """(V, U): height and length of the canvas."""
        return self.vis.shape

    def rect(self, v0: int, v1: int, u0: int, u1: int, depth: int | None = None,
             role: int | None = None, mask: np.ndarray | None = None) -> None:
        """Set depth (relative to the row's base) and role over a box, clipped to the canvas.

        mask : (v1 - v0, u1 - u0) bool or None, the part of the box to draw
        """
        V, U = self.size
        a0, a1, b0, b1 = max(v0, 0), min(v1, V), max(u0, 0), min(u1, U)
        if a1 <= a0 or b1 <= b0:
            return
        m = np.ones((a1 - a0, b1 - b0), bool) if mask is None else \
            mask[a0 - v0:a1 - v0, b0 - u0:b1 - u0]
        if depth is not None:
            d = self.depth[a0:a1, b0:b1]
            d[m] = (depth + self.base[a0:a1, None] + np.zeros_like(d))[m]
        if role is not None:
            self.role[a0:a1, b0:b1][m] = role

    def visible(self, v0: int, v1: int, u0: int, u1: int) -> bool:
        """Whether the whole box lies on the open face (and inside the canvas)."""
        V, U = self.size
        if v0 < 0 or u0 < 0 or v1 > V or u1 > U or v1 <= v0 or u1 <= u0:
            return False
        return bool(self.vis[v0:v1, u0:u1].all())

    def runs(self, v0: int, v1: int, min_len: int) -> list[tuple[int, int]]:
        """Spans [a, b) of u where rows v0..v1 are all open, at least ``min_len`` long."""
        if v0 < 0 or v1 > self.size[0] or v1 <= v0:
            return []
        open_u = np.concatenate([[False], self.vis[v0:v1].all(axis=0), [False]])
        edges = np.flatnonzero(np.diff(open_u.astype(np.int8)))
        pairs = zip(edges[::2], edges[1::2], strict=True)
        return [(int(a), int(b)) for a, b in pairs if b - a >= min_len]


def _view(grid: np.ndarray, side: Side, t_in: int, t_out: int) -> np.ndarray:
    """The part of ``grid`` around a side as a writable view with axes (t, v, u).

    t index ``t_in`` is the outer wall layer; t grows outwards.
    """
    V = side.size[0]
    if side.sign > 0:
        lo, hi = side.plane - t_in, side.plane + t_out + 1
    else:
        lo, hi = side.plane - t_out, side.plane + t_in + 1
    if lo < 0 or hi > grid.shape[side.axis]:
        raise ValueError(f"side at {side.plane} along axis {side.axis} needs layers {lo}..{hi}, "
                         f"outside the grid's {grid.shape[side.axis]}: pad the grid")
    if side.axis == 0:
        view = grid[lo:hi, :V, side.u0:side.u1]
    else:
        view = grid[side.u0:side.u1, :V, lo:hi].transpose(2, 1, 0)
    return view if side.sign > 0 else view[::-1]


def face_visibility(occ: np.ndarray, owner_line: np.ndarray, part: int, axis: int, sign: int,
                    plane: int, u0: int, u1: int) -> np.ndarray:
    """(V, U) bool: the face voxels that are occupied, open outside and owned by ``part``.

    occ : (X, Y, Z) bool; owner_line : (U,) int, the owning part of each column of the face
    """
    probe = Side(part, axis, sign, plane, u0, u1, np.zeros((occ.shape[1], u1 - u0), bool))
    layers = _view(occ, probe, 0, 1)  # (2, V, U): the wall layer and the one outside
    return layers[0] & ~layers[1] & (owner_line == part)[None, :]


def press(occ: np.ndarray, roles: np.ndarray, side: Side, scale: float) -> None:
    """Apply a side's relief and stamps to the grids in place.

    occ : (X, Y, Z) bool; roles : (X, Y, Z) uint8
    """
    t_in = max(1, int(round(T_IN * scale)))
    t_out = max(1, int(round(T_OUT * scale)))
    occ_v = _view(occ, side, t_in, t_out)
    role_v = _view(roles, side, t_in, t_out)
    depth = np.clip(side.depth, -t_in, t_out)[None]  # (1, V, U)
    t = (np.arange(occ_v.shape[0]) - t_in)[:, None, None]  # (T, 1, 1)
    vis = side.vis[None]
    change = vis & (t > np.minimum(depth, 0)) & (t <= np.maximum(depth, 0))
    occ_v[change] = np.broadcast_to(depth > 0, change.shape)[change]
    surface = vis & (side.role[None] > 0) & ((t == depth) | ((t > 0) & (t <= depth)))
    role_v[surface] = np.broadcast_to(side.role[None], surface.shape)[surface]
    for s in side.stamps:
        a0, a1 = t_in + max(s.t0, 1 - t_in), t_in + min(s.t1, t_out + 1)
        V, U = side.size
        b0, b1, c0, c1 = max(s.v0, 0), min(s.v1, V), max(s.u0, 0), min(s.u1, U)
        if a1 <= a0 or b1 <= b0 or c1 <= c0:
            continue
        m = np.ones((b1 - b0, c1 - c0), bool) if s.mask is None else \
            s.mask[b0 - s.v0:b1 - s.v0, c0 - s.u0:c1 - s.u0]
        box_occ = occ_v[a0:a1, b0:b1, c0:c1]
        box_role = role_v[a0:a1, b0:b1, c0:c1]
        box_occ[:, m] = True
        box_role[:, m] = s.role
