"""Wall detail drawn on a facade ``Side``: windows with frames, sills and heads recessed into the
wall, doors with frames, plinths, rustication, quoins, pilasters, string courses, cornices,
corbel tables, siding, half-timbering, post-and-beam grids, jetties, balconies and verandas.

All sizes come from the style in voxels at 256^3 and go through ``px`` for other resolutions.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from shaddr_core.procedural.facade import Side, Stamp
from shaddr_core.procedural.materials import ROLE, bed_joints
from shaddr_core.procedural.roofs import Dormer, px
from shaddr_core.procedural.style import StyleSpec, Windows


@dataclass(frozen=True)
class Storeys:
    """Floor lines of a part: ``count`` storeys of ``height`` fine voxels."""

    height: float
    count: int

    def floor(self, k: int) -> int:
        return int(round(k * self.height))

    @property
    def eave(self) -> int:
        return self.floor(self.count)


def bay_centres(length: int, bay: float, margin: float) -> list[int]:
    """Evenly spread window centres along a wall of ``length``, about ``bay`` apart."""
    room = length - 2 * margin
    if room < bay * 0.6:
        return [length // 2] if length >= 2 * margin else []
    n = max(1, int(room // bay))
    return [int(round(margin + (i + 0.5) * room / n)) for i in range(n)]


def _railing(height: int, length: int, step: int) -> np.ndarray:
    """(height, length) bool: bars every ``step``, a top and a bottom rail, end posts."""
    m = np.zeros((height, length), bool)
    m[:, ::step] = True
    m[:, -1] = True
    m[0] = m[-1] = True
    return m


def _diagonal(height: int, width: int, rising: bool, thickness: float) -> np.ndarray:
    """(height, width) bool: a straight brace from one bottom corner to the other top corner."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float32)
    frac = (v + 0.5) / height
    target = frac * width if rising else (1 - frac) * width
    return np.abs(u + 0.5 - target) < thickness * max(1.0, width / height)


def _ring(opening: np.ndarray, width: int) -> np.ndarray:
    """(h, w) bool: a frame ``width`` voxels wide around ``opening``, square at the corners."""
    if not width:
        return np.zeros_like(opening)
    grown = ndimage.binary_dilation(opening, structure=np.ones((3, 3), bool), iterations=width)
    return grown & ~opening


def window(side: Side, v0: int, v1: int, uc: int, spec: Windows, scale: float,
           width: int | None = None) -> bool:
    """One window unit with its opening bottom at v0 and top at v1, centred at uc.

    Draws frame, recessed glass, glazing bars or lattice, sill, head, shutters and a
    balconette as the spec says; returns False (drawing nothing) if it does not fit the face.
    """
    w = width if width is not None else px(spec.width, scale)
    fw, sill, head = px(spec.frame, scale), px(2, scale) if spec.sill else 0, px(spec.head, scale)
    shutter = (w + 1) // 2 if spec.shutters else 0
    arch = w // 2 if spec.arch else 0
    u0, u1 = uc - w // 2, uc - w // 2 + w
    bv0, bv1 = v0 - fw - sill, v1 + arch + fw + head
    bu0, bu1 = u0 - fw - max(px(1, scale), shutter), u1 + fw + max(px(1, scale), shutter)
    if v1 <= v0 or not side.visible(bv0, bv1 + 1, bu0, bu1):
        return False
    vv, uu = np.mgrid[bv0:bv1, bu0:bu1]
    opening = (vv >= v0) & (vv < v1) & (uu >= u0) & (uu < u1)
    if arch:
        centre = u0 + w / 2
        opening |= (vv >= v1) & ((uu + 0.5 - centre) ** 2 + (vv + 0.5 - v1) ** 2 <= (w / 2) ** 2)
    frame = _ring(opening, fw)
    recess = px(spec.recess, scale)
    side.rect(bv0, bv1, bu0, bu1, px(spec.frame_depth, scale), ROLE["frame"], frame)
    side.rect(bv0, bv1, bu0, bu1, -recess, ROLE["glass"], opening)
    bars = np.zeros_like(opening)
    nu, nv = spec.bars
    for j in range(nu):
        bars |= uu == u0 + int(round((j + 1) * w / (nu + 1)))
    for j in range(nv):
        bars |= vv == v0 + int(round((j + 1) * (v1 - v0) / (nv + 1)))
    if spec.lattice:
        period = px(spec.lattice, scale)
        if spec.diamond:
            bars |= (np.mod(uu + vv, period) == 0) | (np.mod(uu - vv, period) == 0)
        else:
            bars |= (np.mod(uu - u0, period) == 0) | (np.mod(vv - v0, period) == 0)
    bars &= opening
    if bars.any():
        role = ROLE["metal"] if spec.diamond else ROLE["frame"]
        side.rect(bv0, bv1, bu0, bu1, -recess + 1, role, bars)
    if sill:
        side.rect(v0 - fw - sill, v0 - fw, u0 - fw - px(1, scale), u1 + fw + px(1, scale),
                  px(spec.sill, scale), ROLE["trim"])
    if head:
        top = v1 + arch + fw
        side.rect(top, top + head, u0 - fw - px(1, scale), u1 + fw + px(1, scale),
                  px(spec.frame_depth, scale) + px(1, scale), ROLE["trim"])
    if shutter:
        louvres = np.mod(np.arange(v0, v1), max(2, px(3, scale)))[:, None] != 0
        louvres = np.broadcast_to(louvres, (v1 - v0, shutter))
        for a in (u0 - fw - shutter, u1 + fw):
            side.rect(v0, v1, a, a + shutter, px(1, scale), ROLE["accent"], louvres)
    if spec.balconette:
        h = max(3, int((v1 - v0) * 0.3))
        length = u1 - u0 + 2 * fw
        side.stamps.append(Stamp(1, 1 + px(1, scale), v0, v0 + h, u0 - fw, u1 + fw,
                                 ROLE["metal"], _railing(h, length, max(2, px(3, scale)))))
    return True


def _fitted(side: Side, lo: int, hi: int, v0: int, v1: int, uc: int, spec: Windows,
            scale: float) -> tuple[int, int] | None:
    """The window rows (v0, v1), shortened to the part of storey [lo, hi) that is open around
    ``uc`` (a lower roof or an eave may hide some), or None when under half would remain."""
    w = px(spec.width, scale)
    fw = px(spec.frame, scale)
    reach = w // 2 + fw + px(1, scale) + ((w + 1) // 2 if spec.shutters else 0)
    a, b = max(uc - reach, 0), min(uc + reach + 1, side.size[1])
    rows = side.vis[lo:hi, a:b].all(axis=1)
    if not rows.any():
        return None
    padded = np.concatenate([[False], rows, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    starts, ends = edges[::2], edges[1::2]
    best = int(np.argmax(ends - starts))
    top = lo + int(ends[best]) - fw - px(spec.head, scale) - (w // 2 if spec.arch else 0) - 1
    bottom = lo + int(starts[best]) + fw + (px(2, scale) if spec.sill else 0)
    a0, a1 = max(v0, bottom), min(v1, top)
    return (a0, a1) if a1 - a0 >= max(2, (v1 - v0) // 2) else None


def _punched(side: Side, storeys: Storeys, style: StyleSpec, scale: float, skip: set) -> None:
    spec = style.windows
    centres = bay_centres(side.size[1], px(spec.bay, scale), px(spec.bay * 0.5, scale))
    for k in range(storeys.count):
        lo, hi = storeys.floor(k), storeys.floor(k + 1)
        v0 = lo + px(spec.sill_height, scale)
        room = hi - px(2 + spec.head, scale) - px(spec.frame, scale)
        if spec.arch:
            room -= px(spec.width, scale) // 2
        v1 = min(v0 + px(spec.height, scale), room)
        for uc in centres:
            if (k, uc) in skip:
                continue
            rows = _fitted(side, lo, hi, v0, v1, uc, spec, scale)
            if rows:
                window(side, rows[0], rows[1], uc, spec, scale)


def _slits(side: Side, storeys: Storeys, style: StyleSpec, scale: float, skip: set) -> None:
    """Castle openings: arrow slits below, arched windows on the top storey."""
    spec = style.windows
    centres = bay_centres(side.size[1], px(spec.bay, scale), px(spec.bay * 0.5, scale))
    slit = Windows(kind="slit", width=3, height=14, recess=6, frame=1, frame_depth=0, sill=0)
    for k in range(storeys.count):
        top = k == storeys.count - 1 and storeys.count > 1
        v0 = storeys.floor(k) + px(spec.sill_height, scale)
        for i, uc in enumerate(centres):
            if (k, uc) in skip:
                continue
            if top:
                room = storeys.floor(k + 1) - px(spec.width, scale) // 2 - px(4, scale)
                window(side, v0, min(v0 + px(spec.height, scale), room), uc, spec, scale)
            elif i % 2 == k % 2:
                window(side, v0 + px(4, scale), v0 + px(4 + slit.height, scale), uc, slit, scale)


def _ribbons(side: Side, storeys: Storeys, style: StyleSpec, scale: float) -> None:
    """One long recessed band of glass per storey, thin mullions, a slab edge below."""
    spec = style.windows
    margin = px(6, scale)
    for k in range(storeys.count):
        v0 = storeys.floor(k) + px(spec.sill_height, scale)
        v1 = min(v0 + px(spec.height, scale), storeys.floor(k + 1) - px(3, scale))
        for a, b in side.runs(v0 - px(2, scale), v1 + px(2, scale), 4 * margin):
            a, b = a + margin, b - margin
            recess = px(spec.recess, scale)
            side.rect(v0, v1, a, b, -recess, ROLE["glass"])
            step = px(spec.mullion, scale)
            for u in range(a + step, b - step // 2, step):
                side.rect(v0, v1, u, u + 1, -recess + 1, ROLE["metal"])
            side.rect(v0 - px(2, scale), v0, a, b, px(1, scale), ROLE["trim"])


def _curtain(side: Side, storeys: Storeys, style: StyleSpec, scale: float) -> None:
    """A glass wall with a mullion grid, transoms and spandrel panels at every floor."""
    spec = style.windows
    V, U = side.size
    top = min(storeys.eave, V)
    side.rect(0, top, 0, U, -px(1, scale), ROLE["glass"])
    step, w = px(spec.mullion, scale), px(2, scale)
    u = np.arange(U)
    mullions = (np.mod(u - U // 2, step) < w) | (u < px(3, scale)) | (u >= U - px(3, scale))
    side.rect(0, top, 0, U, px(2, scale), ROLE["metal"], np.broadcast_to(mullions, (top, U)))
    for k in range(1, storeys.count + 1):
        f = storeys.floor(k)
        side.rect(f - px(5, scale), f, 0, U, 0, ROLE["trim"])
        side.rect(f - px(1, scale), f + px(1, scale), 0, U, px(1, scale), ROLE["metal"])


def _timber_frame(side: Side, storeys: Storeys, style: StyleSpec, scale: float,
                  centres: list[int]) -> None:
    """Half-timbering over the upper storeys: posts, rails, studs and braces."""
    V, U = side.size
    lo = storeys.floor(1) if storeys.count > 1 else 0
    beam, d = px(2.5, scale), px(1, scale)
    bay = px(style.windows.bay, scale)
    posts = [0, U - beam] + [c - bay // 2 - beam // 2 for c in centres[1:]]
    for p in posts:
        side.rect(lo, V, p, p + beam, d, ROLE["accent"])
    win_w = px(style.windows.width, scale) + 2 * px(style.windows.frame + 1, scale)
    for k in range(1 if storeys.count > 1 else 0, storeys.count):
        f, g = storeys.floor(k), storeys.floor(k + 1)
        sill = f + px(style.windows.sill_height, scale) - px(3, scale)
        for a in (f, sill, g - beam):
            side.rect(a, a + beam, 0, U, d, ROLE["accent"])
        for c in centres:
            for a0, a1, rising in ((c - bay // 2, c - win_w // 2, True),
                                   (c + win_w // 2, c + bay // 2, False)):
                a0, a1 = max(a0 + beam, 0), min(a1, U)
                if a1 - a0 >= beam and g - beam - f - beam > beam:
                    h = g - beam - (f + beam)
                    side.rect(f + beam, g - beam, a0, a1, d, ROLE["accent"],
                              _diagonal(h, a1 - a0, rising, max(1.0, 1.2 * scale * 2)))
    if storeys.eave < V:
        for u in range(px(6, scale), U, px(10, scale)):
            side.rect(storeys.eave, V, u, u + beam, d, ROLE["accent"])


def _post_grid(side: Side, storeys: Storeys, style: StyleSpec, scale: float,
               centres: list[int]) -> None:
    """Posts at every bay and beams at every floor (Japanese framing), a timber wainscot."""
    V, U = side.size
    post, d = px(4, scale), px(1, scale)
    bay = px(style.windows.bay, scale)
    for p in [0, U - post] + [c - bay // 2 - post // 2 for c in centres[1:]]:
        side.rect(0, V, p, p + post, d, ROLE["accent"])
    for k in range(1, storeys.count + 1):
        f = storeys.floor(k)
        side.rect(f - post, f, 0, U, d, ROLE["accent"])
    for k in range(storeys.count):
        f = storeys.floor(k) + px(style.ornament.plinth, scale)
        side.rect(f, f + px(7, scale), 0, U, 0, ROLE["accent"])


def _door_centre(side: Side, style: StyleSpec, scale: float) -> int:
    """The bay nearest the middle of the face, where the main entrance goes."""
    U = side.size[1]
    centres = bay_centres(U, px(style.windows.bay, scale), px(style.windows.bay * 0.5, scale))
    return min(centres or [U // 2], key=lambda c: abs(c - U // 2))


def _door(side: Side, storeys: Storeys, style: StyleSpec, scale: float, uc: int) -> None:
    """The main entrance centred at ``uc``: frame, recessed door, fanlight, pediment, steps,
    canopy (nothing if it does not fit the face)."""
    spec = style.door
    V, U = side.size
    w, fw = px(spec.width, scale), px(spec.frame, scale)
    step = px(2, scale)
    v0 = step * spec.steps + px(style.ornament.plinth, scale) // 2
    v1 = min(v0 + px(spec.height, scale), storeys.floor(1) - px(4, scale))
    u0, u1 = uc - w // 2, uc - w // 2 + w
    fan = w // 2 if spec.fanlight or spec.arch else 0
    pediment = px(6, scale) if spec.pediment else 0
    if v1 - v0 < px(8, scale) or not side.visible(0, v1 + fan + fw + pediment + 1,
                                                  u0 - fw - px(2, scale),
                                                  u1 + fw + px(2, scale)):
        return
    vv, uu = np.mgrid[0:V, u0 - fw:u1 + fw]
    opening = (vv >= v0) & (vv < v1) & (uu >= u0) & (uu < u1)
    light = np.zeros_like(opening)
    if fan:
        light = (vv >= v1) & ((uu + 0.5 - (u0 + w / 2)) ** 2 + (vv + 0.5 - v1) ** 2 <= fan ** 2)
    if spec.arch:
        opening, light = opening | light, np.zeros_like(light)
    frame = _ring(opening | light, fw)
    frame &= vv >= v0
    side.rect(0, V, u0 - fw, u1 + fw, px(1, scale), ROLE["frame"], frame)
    side.rect(0, V, u0 - fw, u1 + fw, -px(spec.recess, scale), ROLE["door"], opening)
    side.rect(0, V, u0 - fw, u1 + fw, -px(spec.recess, scale) + px(1, scale), ROLE["glass"],
              light)
    top = v1 + fan + fw
    if pediment:
        half = (w + 2 * fw + px(4, scale)) // 2
        vv2, uu2 = np.mgrid[top:top + pediment, uc - half:uc + half]
        tri = np.abs(uu2 + 0.5 - uc) <= half * (1 - (vv2 - top) / pediment)
        side.rect(top, top + pediment, uc - half, uc + half, px(2, scale), ROLE["trim"], tri)
    for i in range(spec.steps):
        out = px(3, scale) * (spec.steps - i)
        side.rect(i * step, (i + 1) * step, u0 - fw - px(2, scale), u1 + fw + px(2, scale),
                  out, ROLE["base"])
    if spec.canopy:
        side.stamps.append(Stamp(1, px(spec.canopy, scale) + 1, top + px(2, scale),
                                 top + px(4, scale), u0 - px(6, scale), u1 + px(6, scale),
                                 ROLE["trim"]))


def _balconies(side: Side, storeys: Storeys, style: StyleSpec, scale: float) -> None:
    """Continuous balconies at the floors the style names: slab, brackets, railing."""
    o = style.ornament
    depth, rail = px(o.balcony_depth, scale), px(9, scale)
    slab = px(2, scale)
    for k in o.balconies:
        if not 1 <= k < storeys.count:
            continue
        f = storeys.floor(k)
        for a, b in side.runs(f - slab, f + rail, px(3 * style.windows.bay, scale)):
            a, b = a + px(4, scale), b - px(4, scale)
            side.stamps.append(Stamp(1, depth + 1, f - slab, f, a, b, ROLE["trim"]))
            side.stamps.append(Stamp(depth, depth + 1, f, f + rail, a, b, ROLE["metal"],
                                     _railing(rail, b - a, max(2, px(3, scale)))))
            for end in (a, b - 1):
                side.stamps.append(Stamp(1, depth + 1, f, f + rail, end, end + 1, ROLE["metal"]))
            for u in range(a + px(4, scale), b - px(4, scale), px(style.windows.bay, scale)):
                side.stamps.append(Stamp(1, depth, f - slab - px(3, scale), f - slab, u,
                                         u + px(2, scale), ROLE["trim"]))


def _veranda(side: Side, storeys: Storeys, style: StyleSpec, scale: float) -> None:
    """A timber deck along the ground storey with posts up to the eaves."""
    o = style.ornament
    depth, deck = px(o.veranda, scale), max(px(o.plinth, scale), px(4, scale))
    post = px(3, scale)
    for a, b in side.runs(0, storeys.eave, px(2 * style.windows.bay, scale)):
        side.stamps.append(Stamp(1, depth + 1, deck - px(3, scale), deck, a, b, ROLE["accent"]))
        for u in [a, b - post] + list(range(a + px(30, scale), b - px(20, scale),
                                            px(30, scale))):
            side.stamps.append(Stamp(depth - post + 1, depth + 1, deck, storeys.floor(1),
                                     u, u + post, ROLE["accent"]))


def _bands(side: Side, storeys: Storeys, style: StyleSpec, scale: float,
           centres: list[int]) -> None:
    """Siding, jetty, plinth, rustication, quoins, pilasters, string courses, cornice, corbels."""
    o = style.ornament
    V, U = side.size
    eave = min(storeys.eave, V)
    if o.bed_joints:
        rows = bed_joints(style.palette.wall, V, scale)[:eave, None]
        side.rect(0, eave, 0, U, -px(1, scale), None, np.broadcast_to(rows, (eave, U)))
    if o.siding:
        board = px(o.siding, scale)
        v = np.arange(V)
        lap = (np.mod(v, board) < board // 2)[:, None]
        side.rect(0, V, 0, U, px(1, scale), ROLE["wall"], np.broadcast_to(lap, (V, U)))
    if o.corner_boards:
        cb = px(o.corner_boards, scale)
        for a in (0, U - cb):
            side.rect(0, eave, a, a + cb, px(2, scale), ROLE["trim"])
    if o.jetty and storeys.count > 1:
        f = storeys.floor(1)
        side.base[f:] = px(o.jetty, scale)
        side.rect(f, V, 0, U, 0, ROLE["wall"])
        side.rect(0, f, 0, U, 0, ROLE["base"])
        side.rect(f, f + px(4, scale), 0, U, px(1, scale), ROLE["accent"])
    if o.plinth:
        side.rect(0, px(o.plinth, scale), 0, U, px(o.plinth_depth, scale), ROLE["base"])
    if o.rustication:
        f = storeys.floor(1) if storeys.count > 1 else eave
        groove = (np.mod(np.arange(f), px(o.rustication, scale)) == 0)[:, None]
        side.rect(0, f, 0, U, 0, ROLE["base"])
        side.rect(0, f, 0, U, -px(1, scale), ROLE["base"], np.broadcast_to(groove, (f, U)))
    if o.quoins:
        q, course = px(o.quoins, scale), px(8, scale)
        for i, v in enumerate(range(px(o.plinth, scale), eave - course + 1, course)):
            long = q + (q // 2 if i % 2 else 0)
            side.rect(v + px(1, scale), v + course, 0, long, px(1, scale), ROLE["base"])
            side.rect(v + px(1, scale), v + course, U - long, U, px(1, scale), ROLE["base"])
    if o.pilasters:
        w = px(o.pilasters, scale)
        bay = px(style.windows.bay, scale)
        lo, hi = px(o.plinth, scale), eave - px(o.cornice, scale) - px(2, scale)
        for c in centres[1:]:
            p = c - bay // 2 - w // 2
            side.rect(lo, hi, p, p + w, px(2, scale), ROLE["trim"])
            side.rect(hi - px(3, scale), hi, p - px(1, scale), p + w + px(1, scale),
                      px(3, scale), ROLE["trim"])
    if o.string_course:
        h = px(o.string_course, scale)
        for k in range(1, storeys.count):
            f = storeys.floor(k)
            side.rect(f - h // 2 - 1, f - h // 2 - 1 + h, 0, U, px(o.string_depth, scale),
                      ROLE["trim"])
    if o.cornice and eave <= V:
        steps = px(o.cornice, scale)
        for j in range(steps):
            side.rect(eave - 2 * (j + 1), eave - 2 * j, 0, U, steps - j, ROLE["trim"])
        side.rect(eave - 2 * steps - px(3, scale), eave - 2 * steps, 0, U, 1, ROLE["trim"])
    if o.corbels and eave < V:
        ledge, step = px(2, scale), px(6, scale)
        side.rect(eave - ledge, V, 0, U, ledge, ROLE["base"])
        brackets = (np.mod(np.arange(U), step) < step // 2)[None, :]
        h = px(5, scale)
        side.rect(eave - ledge - h, eave - ledge, 0, U, ledge, ROLE["base"],
                  np.broadcast_to(brackets, (h, U)))


def dress_side(side: Side, storeys: Storeys, style: StyleSpec, scale: float, front: bool) -> None:
    """Draw a style's whole wall detail on one face (the door only on the ``front`` face)."""
    o, spec = style.ornament, style.windows
    U = side.size[1]
    centres = bay_centres(U, px(spec.bay, scale), px(spec.bay * 0.5, scale))
    _bands(side, storeys, style, scale, centres)
    if o.timber_frame:
        _timber_frame(side, storeys, style, scale, centres)
    if o.post_grid:
        _post_grid(side, storeys, style, scale, centres)
    door = _door_centre(side, style, scale) if front else None
    skip = {(0, door)} if front else set()
    if spec.kind == "ribbon":
        _ribbons(side, storeys, style, scale)
    elif spec.kind == "curtain":
        _curtain(side, storeys, style, scale)
    elif spec.kind == "slit":
        _slits(side, storeys, style, scale, skip)
    else:
        _punched(side, storeys, style, scale, skip)
    if door is not None:
        _door(side, storeys, style, scale, door)
    if o.balconies:
        _balconies(side, storeys, style, scale)
    if o.veranda:
        _veranda(side, storeys, style, scale)


def dress_dormer(side: Side, dormer: Dormer, style: StyleSpec, scale: float) -> None:
    """A single framed window in a dormer's face, above where the roof in front hides it."""
    spec = style.windows
    if spec.kind != "punched":
        spec = Windows(width=spec.width, frame=1, sill=1, bars=(1, 1), recess=spec.recess)
    spec = replace(spec, balconette=False, shutters=False)
    V, U = side.size
    margin = px(3, scale)
    w = min(px(spec.width, scale), U - 2 * (margin + px(spec.frame, scale)))
    open_rows = np.flatnonzero(side.vis[:, U // 2])
    if w < 3 or not open_rows.size:
        return
    v0 = int(open_rows[0]) + px(spec.frame, scale) + px(3, scale)
    v1 = dormer.v[1] - px(2, scale) - (w // 2 if spec.arch else 0)
    window(side, v0, v1, U // 2, spec, scale, width=w)
