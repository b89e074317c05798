"""Build a massing in a style: ``build(massing, style, resolution) -> StyleShape``.

Order of work: roof columns (2-d) give the solid and its roles; every visible wall face of
every part is dressed as a relief canvas and pressed in; dormer faces get their windows; the
surface voxels are painted from their roles' materials and the rest takes the nearest surface
colour. Everything is array work on boxes and slices: a 256^3 building takes seconds.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from shaddr_core.procedural.details import Storeys, dress_dormer, dress_side
from shaddr_core.procedural.facade import T_OUT, Side, face_visibility, press
from shaddr_core.procedural.massing import COARSE, Massing
from shaddr_core.procedural.materials import ROLE, ROLES, paint
from shaddr_core.procedural.roofs import Columns, px, roof_columns
from shaddr_core.procedural.style import StyleSpec
from shaddr_core.shapes import StyleShape
from shaddr_core.voxels import fill_nearest_colors, surface_voxels

log = logging.getLogger(__name__)

ROOF_PATTERN_ROLES = ("roof", "ridge", "rooftop")
"""Roles painted in roof coordinates (along the eaves, up the slope)."""


def _solid(cols: Columns, res: int) -> tuple[np.ndarray, np.ndarray]:
    """Occupancy and role grids from the columns: (R, R, R) bool and uint8."""
    y = np.arange(res, dtype=np.int32)[None, :, None]
    solid = y < cols.top[:, None, :]
    slab = (y >= cols.slab_bottom[:, None, :]) & (y < cols.slab_top[:, None, :])
    in_skin = y >= (cols.top - cols.skin)[:, None, :]
    roles = np.where(in_skin, cols.skin_role[:, None, :], cols.body_role[:, None, :])
    soffit = y == cols.slab_bottom[:, None, :]
    slab_roles = np.where(soffit, ROLE["trim"], cols.slab_role[:, None, :])
    roles = np.where(solid, roles, np.where(slab, slab_roles, 0)).astype(np.uint8)
    return solid | slab, roles


def _part_sides(massing: Massing, occ: np.ndarray, owner: np.ndarray, res: int,
                pad: int) -> list[Side]:
    """The four faces of every part with their visibility, in padded grid indices."""
    s = res // COARSE
    sides = []
    for i, p in enumerate(massing.parts):
        x0, x1, z0, z1 = p.x0 * s + pad, p.x1 * s + pad, p.z0 * s + pad, p.z1 * s + pad
        for axis, sign, plane, u0, u1 in ((0, -1, x0, z0, z1), (0, 1, x1 - 1, z0, z1),
                                          (2, -1, z0, x0, x1), (2, 1, z1 - 1, x0, x1)):
            line = owner[plane, u0:u1] if axis == 0 else owner[u0:u1, plane]
            vis = face_visibility(occ, line, i, axis, sign, plane, u0, u1)
            sides.append(Side(i, axis, sign, plane, u0, u1, vis))
    return sides


def _front(sides: list[Side], occ: np.ndarray, ground: int) -> Side | None:
    """The main part's face with the most ground-storey wall that looks out on open ground
    (not into a courtyard or at another part)."""
    level = occ[:, min(1, occ.shape[1] - 1), :]  # (X, Z) footprint just above the ground

    def street(side: Side) -> int:
        line = level[side.plane + side.sign:: side.sign] if side.axis == 0 else \
            level[:, side.plane + side.sign:: side.sign].T
        blocked = line[:, side.u0:side.u1].any(axis=0)  # (U,)
        return int((side.vis[:ground].any(axis=0) & ~blocked).sum())

    main = [s for s in sides if s.part == 0]
    best = max(main, key=lambda s: (street(s), int(s.vis[:ground].sum()),
                                    s.axis == 2 and s.sign < 0))
    return best if best.vis[:ground].any() else None


def _paint(occ: np.ndarray, roles: np.ndarray, cols: Columns, style: StyleSpec,
           scale: float) -> np.ndarray:
    """Colours of the surface voxels from their roles; every other voxel the nearest one's."""
    surface = surface_voxels(occ)
    x, y, z = np.nonzero(surface)
    role = roles[x, y, z]
    sparse = np.zeros((*occ.shape, 3), np.uint8)
    for name in ROLES:
        pick = role == ROLE[name]
        if not pick.any():
            continue
        if name in ROOF_PATTERN_ROLES:
            u, v = cols.roof_u[x[pick], z[pick]], cols.roof_v[x[pick], z[pick]]
        else:
            u, v = x[pick] + z[pick], y[pick]
        sparse[x[pick], y[pick], z[pick]] = paint(getattr(style.palette, name), u, v, scale)
    unlabelled = role == 0
    if unlabelled.any():
        sparse[x[unlabelled], y[unlabelled], z[unlabelled]] = paint(
            style.palette.wall, x[unlabelled] + z[unlabelled], y[unlabelled], scale)
    return fill_nearest_colors(surface, sparse)


def build(massing: Massing, style: StyleSpec, resolution: int = 256) -> StyleShape:
    """The building ``massing`` in ``style`` as a coloured fine grid.

    resolution : the fine side, a multiple of ``COARSE`` (256 = 8 x 32); detail sizes scale
    returns : StyleShape with occupancy (R, R, R) bool and colours (R, R, R, 3) uint8
    """
    if resolution % COARSE or resolution < COARSE:
        raise ValueError(f"resolution: expected a multiple of {COARSE}, got {resolution}")
    start = time.perf_counter()
    scale = resolution / 256
    cols, dormers = roof_columns(massing, style, resolution)
    occ, roles = _solid(cols, resolution)
    pad = px(T_OUT + 2, scale)
    occ = np.pad(occ, ((pad, pad), (0, 0), (pad, pad)))
    roles = np.pad(roles, ((pad, pad), (0, 0), (pad, pad)))
    owner = np.pad(cols.owner, pad, constant_values=-1)
    sides = _part_sides(massing, occ, owner, resolution, pad)
    storey = massing.storey_height * resolution / COARSE
    front = _front(sides, occ, int(storey))
    for side in sides:
        if not side.vis.any():
            continue
        part = massing.parts[side.part]
        dress_side(side, Storeys(storey, part.storeys), style, scale, side is front)
    for d in dormers:
        plane = d.plane + pad
        u0, u1 = d.u[0] + pad, d.u[1] + pad
        line = owner[plane, u0:u1] if d.axis == 0 else owner[u0:u1, plane]
        part = int(line[len(line) // 2])
        vis = face_visibility(occ, line, part, d.axis, d.sign, plane, u0, u1)
        vis[: d.v[0]] = False
        side = Side(part, d.axis, d.sign, plane, u0, u1, vis)
        dress_dormer(side, d, style, scale)
        sides.append(side)
    for side in sides:
        if side.vis.any():
            press(occ, roles, side, scale)
    occ = np.ascontiguousarray(occ[pad:-pad, :, pad:-pad])
    roles = np.ascontiguousarray(roles[pad:-pad, :, pad:-pad])
    colors = _paint(occ, roles, cols, style, scale)
    meta = {"generator": "shaddr_core.procedural", "style": style.name, "title": style.title,
            "resolution": resolution, "massing": massing.to_dict()}
    log.debug("built %s at %d^3 in %.2f s", style.name, resolution, time.perf_counter() - start)
    return StyleShape(style.name, occ, colors, meta)
