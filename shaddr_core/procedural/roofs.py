"""Roofs as column fields: pitched surfaces with tile rows, ribs, ridge and hip caps, upturned
eaves and overhangs; flat roofs with parapets, crenellations and slabs; dormers; chimneys.

Everything here is 2-d over the (x, z) columns: a building is solid from the ground to ``top``
in each column, plus a slab where eaves overhang, which keeps a 256^3 roof to a few array
operations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from shaddr_core.procedural.massing import (
    COARSE,
    Massing,
    Part,
    PartField,
    part_field,
    roof_rise,
    voxel_heights,
)
from shaddr_core.procedural.materials import ROLE
from shaddr_core.procedural.style import StyleSpec


@dataclass
class Columns:
    """Per-column description of a building's solid, fine voxels.

    Each column is solid for ``y < top`` (walls, roofs, chimneys) and for
    ``slab_bottom <= y < slab_top`` (eaves overhanging from a neighbouring part's roof).

    top : (R, R) int32 (0: empty); skin : (R, R) int32, thickness of the top layer
    skin_role, body_role : (R, R) uint8 role labels (materials.ROLE) of that layer and below
    slab_bottom, slab_top : (R, R) int32 (equal: no slab); slab_role : (R, R) uint8, the role
    of the slab above its lowest voxel (that one is trim, the soffit)
    owner : (R, R) int16, index of the part whose walls the column belongs to (-1: none)
    roof_u, roof_v : (R, R) float32, roof pattern coordinates of the uppermost surface
    """

    top: np.ndarray
    skin: np.ndarray
    skin_role: np.ndarray
    body_role: np.ndarray
    slab_bottom: np.ndarray
    slab_top: np.ndarray
    slab_role: np.ndarray
    owner: np.ndarray
    roof_u: np.ndarray
    roof_v: np.ndarray


@dataclass(frozen=True)
class Dormer:
    """A dormer's front face: a small wall facing ``normal`` (axis 0 = x, 2 = z; sign ±1).

    ``plane`` is the index of the face's outer voxel layer along the axis; the face spans
    ``u`` along the other horizontal axis and ``v`` in y, all [lo, hi).
    """

    axis: int
    sign: int
    plane: int
    u: tuple[int, int]
    v: tuple[int, int]


def px(n: float, scale: float) -> int:
    """``n`` voxels at 256^3 as voxels at ``scale`` = resolution / 256 (0 stays 0, else >= 1)."""
    return 0 if n == 0 else max(1, int(round(n * scale)))


def _pitched(part: Part) -> bool:
    return part.roof != "flat"


def _part_surface(massing: Massing, part: Part, style: StyleSpec, res: int):
    """A part's field and its detailed roof surface height (float) and role map."""
    r = style.roofing
    scale = res / 256
    pitched = _pitched(part)
    overhang = px(r.overhang, scale) if pitched else px(r.flat_overhang, scale)
    f = part_field(massing, part, res, overhang)
    top = f.top.copy()
    role = np.full(top.shape, ROLE["roof"] if pitched else ROLE["rooftop"], np.uint8)
    if pitched and r.curve:
        reach = max(0.5 * f.ridge_d, 1.0)
        lift = np.clip((reach - f.d) / (reach + overhang), 0, 1) ** 2
        top += px(r.curve, scale) * lift
    if pitched and r.rows:
        top += np.where(np.mod(f.d, px(r.rows, scale)) < 0.5 * px(r.rows, scale), 1.0, 0.0)
    if pitched and r.ribs:
        top += np.where(np.mod(f.u, px(r.ribs, scale)) < max(1.0, 1.5 * scale), 1.0, 0.0)
    if pitched and r.ridge and part.roof != "shed":
        width = max(1.5, 3 * scale)
        cap = f.d >= f.ridge_d - width
        if part.roof != "gable":
            cap |= (np.abs(f.dx - f.dz) < width / 2) & (f.d > 0)
        top = np.where(cap & f.covered, top + px(r.ridge, scale), top)
        role = np.where(cap, ROLE["ridge"], role)
    if not pitched and overhang:
        role = np.where(f.inside, role, ROLE["trim"])
    return f, np.where(f.covered, top, 0.0), role.astype(np.uint8)


def _parapets(cols: Columns, flat: np.ndarray, fields: list[PartField], style: StyleSpec,
              res: int) -> None:
    """Raise a parapet (crenellated if the style says so) along the lower edges of flat roofs."""
    r = style.roofing
    scale = res / 256
    if not r.parapet:
        return
    width = px(r.parapet_width, scale)
    lowest = ndimage.minimum_filter(cols.top, size=2 * width + 1, mode="constant", cval=0)
    band = flat & (lowest < cols.top - 1)
    height = np.full(cols.top.shape, px(r.parapet, scale), np.int32)
    if r.crenel:
        u = np.zeros(cols.top.shape, np.float32)
        for i, f in enumerate(fields):
            u = np.where(cols.owner == i, f.u, u)
        merlon = np.mod(u, px(r.crenel, scale)) < 0.5 * px(r.crenel, scale)
        height += np.where(merlon, px(r.crenel * 0.6, scale), 0)
    cols.top = np.where(band, cols.top + height, cols.top)
    cols.skin_role = np.where(band, ROLE["trim"], cols.skin_role).astype(np.uint8)
    cols.body_role = np.where(band, ROLE["wall"], cols.body_role).astype(np.uint8)
    cols.skin = np.where(band, max(1, px(1, scale)), cols.skin)


def _dormers(massing: Massing, cols: Columns, fields: list[PartField], style: StyleSpec,
             res: int) -> list[Dormer]:
    """Gabled dormers along the eaves of pitched parts, merged into the roof columns."""
    r = style.roofing
    if not r.dormers:
        return []
    scale = res / 256
    storey = massing.storey_height * res / COARSE
    half = px(7, scale)
    front = px(3, scale)
    found = []
    for i, (part, f) in enumerate(zip(massing.parts, fields, strict=True)):
        if part.roof not in ("gable", "hip", "mansard"):
            continue
        rise = 0.8 * storey
        ds = np.arange(0, int(f.ridge_d), dtype=np.float32)
        reach = np.flatnonzero(roof_rise(part, ds, storey) >= rise + half + px(1, scale))
        depth = int(ds[reach[0]]) + front if reach.size else 0
        if not reach.size or depth > f.ridge_d - px(2, scale) or rise < px(10, scale):
            continue
        s = res / COARSE
        edges = [(2, -1, part.z0, part.x0, part.x1), (2, 1, part.z1, part.x0, part.x1)]
        if part.ridge == "z" or part.roof == "mansard":
            edges = [(0, -1, part.x0, part.z0, part.z1), (0, 1, part.x1, part.z0, part.z1)] + \
                (edges if part.roof == "mansard" else [])
        for axis, sign, wall, u0, u1 in edges:
            lo, hi = u0 * s + depth, u1 * s - depth
            n = int((hi - lo) // px(r.dormers, scale))
            for k in range(n):
                uc = int(round(lo + (k + 0.5) * (hi - lo) / n))
                w0, w1 = uc - half, uc + half
                wall_plane = int(round(wall * s))
                if sign < 0:
                    t0, t1 = wall_plane + front, wall_plane + depth
                else:
                    t0, t1 = wall_plane - depth, wall_plane - front
                box = (slice(t0, t1), slice(w0, w1)) if axis == 0 else (slice(w0, w1),
                                                                         slice(t0, t1))
                if not (cols.owner[box] == i).all():
                    continue
                us = np.arange(w0, w1) + 0.5 - uc
                gable = f.eave + rise + (half - np.abs(us))
                gable = gable[None, :] if axis == 0 else gable[:, None]
                raised = np.broadcast_to(gable, cols.top[box].shape)
                higher = raised > cols.top[box]
                cols.top[box] = np.where(higher, voxel_heights(raised, res), cols.top[box])
                cols.body_role[box] = np.where(higher, ROLE["trim"], cols.body_role[box])
                cols.skin_role[box] = np.where(higher, ROLE["roof"], cols.skin_role[box])
                cols.skin[box] = np.where(higher, px(2, scale), cols.skin[box])
                plane = t0 if sign < 0 else t1 - 1
                found.append(Dormer(axis, sign, plane, (w0, w1),
                                    (int(f.eave + px(2, scale)), int(f.eave + rise))))
    return found


def _chimneys(massing: Massing, cols: Columns, res: int) -> None:
    """Chimney stacks (pots on small ones) standing on their columns from the ground."""
    s = res / COARSE
    scale = res / 256
    for c in massing.chimneys:
        box = (slice(round(c.x0 * s), round(c.x1 * s)), slice(round(c.z0 * s), round(c.z1 * s)))
        top = int(round(c.top * s))
        cols.top[box] = np.maximum(cols.top[box], top)
        cols.body_role[box] = ROLE["chimney"]
        cols.skin_role[box] = ROLE["chimney"]
        cols.skin[box] = px(2, scale)
        sx, sz = box[0].stop - box[0].start, box[1].stop - box[1].start
        if sx * sz <= (2 * s) * (2 * s):
            pots = np.zeros((sx, sz), bool)
            step = max(2, px(6, scale))
            pots[px(2, scale):sx - px(2, scale):step, px(2, scale):sz - px(2, scale):step] = True
            pots = ndimage.binary_dilation(pots, iterations=px(1, scale))
            cols.top[box] = np.where(pots, top + px(4, scale), cols.top[box])
            cols.skin_role[box] = np.where(pots, ROLE["trim"], ROLE["chimney"])
            cols.skin[box] = np.where(pots, px(4, scale), cols.skin[box])


def roof_columns(massing: Massing, style: StyleSpec, res: int) -> tuple[Columns, list[Dormer]]:
    """The building's columns in ``style`` at resolution ``res``, and its dormers."""
    scale = res / 256
    shape = (res, res)
    top = np.zeros(shape, np.float32)
    slab_top = np.zeros(shape, np.float32)
    owner = np.full(shape, -1, np.int16)
    skin_role = np.zeros(shape, np.uint8)
    slab_role = np.zeros(shape, np.uint8)
    roof_u, roof_v = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
    slab_u, slab_v = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
    skin = np.zeros(shape, np.int32)
    slab_thick = np.zeros(shape, np.int32)
    fields = []
    for i, part in enumerate(massing.parts):
        f, part_top, role = _part_surface(massing, part, style, res)
        fields.append(f)
        slope = part.pitch if part.roof != "mansard" else 3.0
        thick = max(px(style.roofing.thickness, scale), int(np.ceil(slope)) + 1) \
            if _pitched(part) else max(1, px(1, scale))
        win = f.inside & (part_top > top)
        top = np.where(win, part_top, top)
        owner = np.where(win, i, owner).astype(np.int16)
        skin_role = np.where(win, role, skin_role)
        roof_u, roof_v = np.where(win, f.u, roof_u), np.where(win, f.d, roof_v)
        skin = np.where(win, thick, skin)
        eaves = f.covered & ~f.inside & (part_top > slab_top)
        slab_top = np.where(eaves, part_top, slab_top)
        slab_role = np.where(eaves, role, slab_role)
        slab_u, slab_v = np.where(eaves, f.u, slab_u), np.where(eaves, f.d, slab_v)
        slab_thick = np.where(eaves, thick + max(1, px(1, scale)), slab_thick)
    top_i = voxel_heights(top, res)
    slab_top_i = np.where(slab_top > top, voxel_heights(slab_top, res), 0).astype(np.int32)
    slab_bottom = np.maximum(slab_top_i - slab_thick, 0).astype(np.int32)
    above = slab_top_i > 0
    cols = Columns(top_i, skin, skin_role, np.full(shape, ROLE["wall"], np.uint8),
                   slab_bottom, slab_top_i, slab_role.astype(np.uint8), owner,
                   np.where(above, slab_u, roof_u), np.where(above, slab_v, roof_v))
    flat = np.zeros(shape, bool)
    for i, part in enumerate(massing.parts):
        if not _pitched(part):
            flat |= (owner == i) & fields[i].inside
    _parapets(cols, flat, fields, style, res)
    dormers = _dormers(massing, cols, fields, style, res)
    _chimneys(massing, cols, res)
    return cols, dormers
