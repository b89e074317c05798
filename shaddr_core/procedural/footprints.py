"""Random massings: footprints (rectangle, L, T, U, courtyard, wings, towers, setback), storeys,
roof forms and chimneys, drawn from a numpy Generator so a seed gives the same building.
"""

from __future__ import annotations

import numpy as np

from shaddr_core.procedural.massing import (
    COARSE,
    FOOTPRINTS,
    MARGIN,
    MAX_HEIGHT,
    ROOF_FORMS,
    Chimney,
    Massing,
    Part,
    roof_top,
)

ROOF_WEIGHTS = (0.24, 0.30, 0.24, 0.11, 0.11)
"""Chance of each of ``ROOF_FORMS`` for a random massing."""
PITCH_RANGE = {"flat": (0.0, 0.0), "gable": (0.5, 1.15), "hip": (0.45, 0.9),
               "mansard": (0.25, 0.45), "shed": (0.2, 0.45)}


def _int(rng: np.random.Generator, lo: int, hi: int) -> int:
    """A random integer in [lo, hi] (hi clipped up to lo)."""
    return int(rng.integers(lo, max(lo, hi) + 1))


def _boxes(kind: str, rng: np.random.Generator, w: int, d: int) -> list[tuple]:
    """Footprint boxes (x0, z0, x1, z1, storey offset) inside a w x d rectangle."""
    if kind == "L":
        a, b = _int(rng, 5, d // 2 + 1), _int(rng, 5, w // 2 + 1)
        return [(0, 0, w, a, 0), (0, 0, b, d, _int(rng, -1, 0))]
    if kind == "T":
        a, b = _int(rng, 5, d // 2 + 1), _int(rng, 5, w // 2)
        c = (w - b) // 2 + _int(rng, -2, 2)
        c = min(max(c, 0), w - b)
        return [(0, 0, w, a, 0), (c, 0, c + b, d, _int(rng, -1, 0))]
    if kind == "U":
        a, b = _int(rng, 5, d // 2), _int(rng, 4, w // 3)
        return [(0, 0, w, a, 0), (0, 0, b, d, _int(rng, -1, 0)), (w - b, 0, w, d, 0)]
    if kind == "courtyard":
        t = _int(rng, 4, min(w, d) // 2 - 2)
        return [(0, 0, w, t, 0), (0, d - t, w, d, 0), (0, 0, t, d, 0), (w - t, 0, w, d, 0)]
    if kind == "wings":
        c = _int(rng, 6, w // 2)
        x = (w - c) // 2
        a = _int(rng, 5, d - 3)
        z = _int(rng, 0, d - a)
        return [(x, 0, x + c, d, 1), (0, z, w, z + a, -_int(rng, 0, 1))]
    if kind == "towers":
        t = _int(rng, 4, min(7, min(w, d) // 2))
        inset = t // 2
        parts = [(inset, inset, w - inset, d - inset, 0)]
        corners = [(0, 0), (w - t, 0), (0, d - t), (w - t, d - t)]
        keep = rng.permutation(4)[: _int(rng, 1, 4)]
        for i in sorted(keep.tolist()):
            x, z = corners[i]
            parts.append((x, z, x + t, z + t, _int(rng, 2, 4)))
        return parts
    if kind == "setback":
        ix, iz = _int(rng, 2, max(2, w // 4)), _int(rng, 2, max(2, d // 4))
        return [(0, 0, w, d, 0), (ix, iz, w - ix, d - iz, _int(rng, 2, 5))]
    return [(0, 0, w, d, 0)]


def _fit(massing_storey: float, part: Part) -> Part:
    """``part`` with storeys, then pitch, lowered until its roof stays under MAX_HEIGHT."""
    probe = Massing((part,), massing_storey)
    while roof_top(probe, part) > MAX_HEIGHT:
        if part.storeys > 1:
            part = Part(part.x0, part.z0, part.x1, part.z1, part.storeys - 1, part.roof,
                        part.ridge, part.pitch)
        else:
            part = Part(part.x0, part.z0, part.x1, part.z1, 1, part.roof, part.ridge,
                        round(part.pitch * 0.8, 3))
        probe = Massing((part,), massing_storey)
    return part


def _offset(rng: np.random.Generator, size: int) -> int:
    """A placement of a span of ``size`` inside the margins, never exactly centred."""
    lo, hi = MARGIN, COARSE - MARGIN - size
    o = _int(rng, lo, hi)
    if 2 * o + size == COARSE:
        o = o + 1 if o < hi else o - 1
    return o


def random_massing(rng: np.random.Generator) -> Massing:
    """A random building massing that fits the coarse grid with ``MARGIN`` free at the sides.

    The footprint's centre is never the grid's centre, so the four quarter turns of a massing
    are four different grids.
    """
    kind = FOOTPRINTS[int(rng.integers(len(FOOTPRINTS)))]
    span = COARSE - 2 * MARGIN
    w = _int(rng, 12 if kind != "courtyard" else 16, span - 1)
    d = _int(rng, 10 if kind != "courtyard" else 16, span - 2)
    if kind == "courtyard" and min(w, d) < 16:
        kind = "U"
    storey = round(float(rng.uniform(2.5, 3.6)) * 4) / 4
    storeys = _int(rng, 1, 5)
    roof = ROOF_FORMS[int(rng.choice(len(ROOF_FORMS), p=ROOF_WEIGHTS))]
    ox, oz = _offset(rng, w), _offset(rng, d)
    parts = []
    for x0, z0, x1, z1, extra in _boxes(kind, rng, w, d):
        part_roof = roof
        if kind == "towers" and extra > 0:
            part_roof = "hip" if rng.random() < 0.5 else "flat"
        lo, hi = PITCH_RANGE[part_roof]
        along_x = (x1 - x0) >= (z1 - z0)
        if rng.random() < 0.15:
            along_x = not along_x
        part = Part(ox + x0, oz + z0, ox + x1, oz + z1, max(1, storeys + extra), part_roof,
                    "x" if along_x else "z", round(float(rng.uniform(lo, hi)), 3))
        parts.append(_fit(storey, part))
    massing = Massing(tuple(parts), storey, (), kind)
    return Massing(massing.parts, storey, _chimneys(rng, massing), kind)


def _chimneys(rng: np.random.Generator, massing: Massing) -> tuple[Chimney, ...]:
    """Chimney stacks on a pitched main part, or a rooftop box on a flat one."""
    main = massing.parts[0]
    top = roof_top(massing, main)
    if main.roof == "flat":
        if rng.random() > 0.4 or min(main.x1 - main.x0, main.z1 - main.z0) < 8:
            return ()
        sx, sz = _int(rng, 2, 4), _int(rng, 2, 4)
        x = _int(rng, main.x0 + 2, main.x1 - 2 - sx)
        z = _int(rng, main.z0 + 2, main.z1 - 2 - sz)
        h = min(top + float(rng.uniform(1.5, 3.0)), COARSE - 1.0)
        return (Chimney(x, z, x + sx, z + sz, round(h, 2)),)
    if rng.random() > 0.65:
        return ()
    stacks = []
    for _ in range(_int(rng, 1, 2)):
        if main.ridge == "x":
            x = _int(rng, main.x0 + 1, main.x1 - 3)
            z = (main.z0 + main.z1) // 2 - 1 + _int(rng, 0, 1)
        else:
            z = _int(rng, main.z0 + 1, main.z1 - 3)
            x = (main.x0 + main.x1) // 2 - 1 + _int(rng, 0, 1)
        h = min(top + float(rng.uniform(1.0, 2.0)), COARSE - 1.0)
        stacks.append(Chimney(x, z, x + 2, z + 1 + _int(rng, 0, 1), round(h, 2)))
    return tuple(stacks)
