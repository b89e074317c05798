"""Patterned colours: brick bonds with mortar, stone blocks, stucco, siding boards, timber, roof
tiles, slate and zinc rows, glass, paint, metal, gravel, concrete.

Every pattern is a pure function of integer voxel coordinates (hashed, no random state), so a
building looks the same every time it is built. Wall patterns run in the wall plane
(``u = x + z`` along the wall, ``v = y`` up); roof patterns in the roof plane (``u`` along the
eaves, ``v`` = distance up the slope), both given by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROLES = ("wall", "base", "trim", "frame", "glass", "roof", "ridge", "accent", "metal", "door",
         "chimney", "rooftop")
"""What a voxel is part of; a style maps each role to a Material. Label 0 means none."""
ROLE = {name: i + 1 for i, name in enumerate(ROLES)}

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class Material:
    """A coloured pattern: ``pattern`` names one of ``PATTERNS``.

    color : the main colour; accent : mortar, shadow lines, seams or leading
    variation : tone spread between units (bricks, blocks, boards, tiles), 0..1
    size : unit size multiplier (1 = the pattern's own size at 256^3)
    """

    pattern: str
    color: RGB
    accent: RGB = (0, 0, 0)
    variation: float = 0.1
    size: float = 1.0


def hash01(*coords: np.ndarray, seed: int = 0) -> np.ndarray:
    """A deterministic pseudo-random float32 in [0, 1) per element of the integer arrays."""
    h = np.full(np.broadcast(*coords).shape, (seed * 0x9E3779B1 + 0x7F4A7C15) & 0xFFFFFFFF,
                np.uint32)
    for c in coords:
        h ^= np.asarray(c).astype(np.int64).astype(np.uint32)
        h *= np.uint32(0x85EBCA6B)
        h ^= h >> np.uint32(13)
        h *= np.uint32(0xC2B2AE35)
        h ^= h >> np.uint32(16)
    return (h >> np.uint32(8)).astype(np.float32) / np.float32(1 << 24)


def value_noise(u: np.ndarray, v: np.ndarray, scale: float, seed: int = 0) -> np.ndarray:
    """Smooth 2-d value noise in [0, 1) with features about ``scale`` voxels across."""
    fu, fv = u / scale, v / scale
    iu, iv = np.floor(fu).astype(np.int64), np.floor(fv).astype(np.int64)
    tu, tv = fu - iu, fv - iv
    tu, tv = tu * tu * (3 - 2 * tu), tv * tv * (3 - 2 * tv)
    a, b = hash01(iu, iv, seed=seed), hash01(iu + 1, iv, seed=seed)
    c, d = hash01(iu, iv + 1, seed=seed), hash01(iu + 1, iv + 1, seed=seed)
    return (a + (b - a) * tu) * (1 - tv) + (c + (d - c) * tu) * tv


def _tone(material: Material, unit: np.ndarray) -> np.ndarray:
    """Per-unit brightness factor around 1, spread by the material's variation."""
    return 1.0 + material.variation * (2.0 * unit - 1.0)


def _units(u: np.ndarray, v: np.ndarray, length: float, height: float, shift: float):
    """Course index, unit index along the course and the position inside a unit (running bond).

    Courses of ``height`` in v; units of ``length`` in u, every other course shifted by
    ``shift`` of a unit.
    """
    course = np.floor(v / height).astype(np.int64)
    uu = u + (course % 2) * shift * length
    unit = np.floor(uu / length).astype(np.int64)
    return course, unit, uu - unit * length, v - course * height


def _brick(m: Material, u, v, s):
    length, height = 8 * s, 3 * s
    course, unit, pu, pv = _units(u, v, length, height, 0.5)
    mortar = (pu < 1) | (pv < 1)
    tone = _tone(m, hash01(course, unit, seed=1)) * (0.94 + 0.12 * hash01(u, v, seed=2))
    return tone, mortar


def _flemish(m: Material, u, v, s):
    """Flemish bond: stretchers and darker headers alternate in every course."""
    height, period = 3 * s, 12 * s
    course = np.floor(v / height).astype(np.int64)
    uu = u + (course % 2) * 0.5 * period
    cell = np.floor(uu / period).astype(np.int64)
    pu = uu - cell * period
    header = pu >= 8 * s
    unit = cell * 2 + header
    start = np.where(header, 8 * s, 0)
    mortar = (pu - start < 1) | (v - course * height < 1)
    tone = _tone(m, hash01(course, unit, seed=3)) * np.where(header, 0.8, 1.0)
    tone = tone * (0.94 + 0.12 * hash01(u, v, seed=4))
    return tone, mortar


def _stone(m: Material, u, v, s):
    """Rubble-coursed blocks: course heights and block lengths vary per course."""
    top = int(np.max(v, initial=0)) + 16
    heights = (6 + 5 * hash01(np.arange(top), seed=5)) * s
    edges = np.cumsum(heights)
    course = np.searchsorted(edges, v, side="right")
    start = np.where(course > 0, edges[np.maximum(course - 1, 0)], 0.0)
    length = (11 + 9 * hash01(course, seed=6)) * s
    uu = u + hash01(course, seed=7) * length
    unit = np.floor(uu / length).astype(np.int64)
    mortar = (uu - unit * length < 1) | (v - start < 1)
    tone = _tone(m, hash01(course, unit, seed=8)) * (0.9 + 0.2 * value_noise(u, v, 3, seed=9))
    return tone, mortar


def _ashlar(m: Material, u, v, s):
    """Dressed limestone: regular courses, long blocks, fine joints."""
    course, unit, pu, pv = _units(u, v, 22 * s, 8 * s, 0.5)
    joint = (pu < 1) | (pv < 1)
    tone = _tone(m, hash01(course, unit, seed=10)) * (0.96 + 0.08 * value_noise(u, v, 4, seed=11))
    return tone, joint


def _stucco(m: Material, u, v, s):
    n = 0.6 * value_noise(u, v, 20 * s, seed=12) + 0.4 * value_noise(u, v, 5 * s, seed=13)
    tone = _tone(m, n) * (0.97 + 0.06 * hash01(u, v, seed=14))
    return tone, np.zeros(u.shape, bool)


def _siding(m: Material, u, v, s):
    """Lap boards: a shadow line under every board, grain running along it."""
    board = np.floor(v / (4 * s)).astype(np.int64)
    shadow = v - board * 4 * s < 1
    grain = value_noise(u, board * 7.0, 9 * s, seed=15)
    tone = _tone(m, hash01(board, seed=16)) * (0.9 + 0.2 * grain)
    return tone, shadow


def _timber(m: Material, u, v, s):
    grain = value_noise(u + 0.3 * v, v * 0.15, 3 * s, seed=17)
    tone = _tone(m, grain) * (0.95 + 0.1 * hash01(u, v, seed=18))
    return tone, np.zeros(u.shape, bool)


def _rows(m: Material, u, v, length, height, seed):
    """Roof rows up the slope: units shifted every row, a shadow at each row's lower edge."""
    course, unit, _, pv = _units(u, v, length, height, 0.5)
    shadow = pv < 1
    tone = _tone(m, hash01(course, unit, seed=seed)) * (0.93 + 0.14 * hash01(u, v, seed=seed + 1))
    return tone, shadow


def _tiles(m: Material, u, v, s):
    return _rows(m, u, v, 6 * s, 5 * s, 19)


def _slate(m: Material, u, v, s):
    return _rows(m, u, v, 7 * s, 4 * s, 21)


def _shingle(m: Material, u, v, s):
    row = np.floor(v / (5 * s)).astype(np.int64)
    width = (4 + 5 * hash01(row, seed=23)) * s
    return _rows(m, u + row * 3.7 * s, v, width, 5 * s, 24)


def _zinc(m: Material, u, v, s):
    """Standing-seam zinc: light seams along the slope, soft streaks."""
    seam = np.mod(u, 8 * s) < 1
    tone = _tone(m, value_noise(u * 0.5, v * 0.1, 4 * s, seed=26))
    return tone, seam


def _kawara(m: Material, u, v, s):
    """Japanese pan tiles: alternating light and dark channels, a dark cap every row."""
    channel = np.floor(u / (4 * s)).astype(np.int64)
    row = np.floor(v / (8 * s)).astype(np.int64)
    tone = np.where(channel % 2 == 0, 1.08, 0.86) * _tone(m, hash01(channel, row, seed=27))
    cap = v - row * 8 * s < 1
    return tone, cap


def _glass(m: Material, u, v, s):
    """Glass: sky reflection brighter higher up each pane row, a few diagonal sheens."""
    sky = value_noise(u, v, 30 * s, seed=28)
    sheen = np.mod(u + v, 48 * s) < 5 * s
    tone = (0.85 + 0.3 * sky) * np.where(sheen, 1.18, 1.0)
    return tone, np.zeros(u.shape, bool)


def _paint(m: Material, u, v, s):
    tone = _tone(m, 0.5 + 0.5 * (hash01(u, v, seed=29) - 0.5))
    return tone, np.zeros(u.shape, bool)


def _metal(m: Material, u, v, s):
    tone = _tone(m, value_noise(u * 0.2, v, 6 * s, seed=30))
    return tone, np.zeros(u.shape, bool)


def _gravel(m: Material, u, v, s):
    tone = _tone(m, hash01(np.floor(u / s), np.floor(v / s), seed=31))
    return tone, hash01(u, v, seed=32) < 0.08


def _concrete(m: Material, u, v, s):
    """Board-marked concrete panels: joints on a grid, cloudy tone."""
    joint = (np.mod(u, 48 * s) < 1) | (np.mod(v, 28 * s) < 1)
    tone = _tone(m, value_noise(u, v, 10 * s, seed=33)) * (0.97 + 0.06 * hash01(u, v, seed=34))
    return tone, joint


def _panel(m: Material, u, v, s):
    """Panelled door: vertical moulding lines, wood grain."""
    line = np.mod(u, 6 * s) < 1
    tone = _tone(m, value_noise(u * 0.3, v, 3 * s, seed=35))
    return tone, line


PATTERNS = {
    "brick": _brick, "flemish": _flemish, "stone": _stone, "ashlar": _ashlar,
    "stucco": _stucco, "siding": _siding, "timber": _timber, "tiles": _tiles, "slate": _slate,
    "shingle": _shingle, "zinc": _zinc, "kawara": _kawara, "glass": _glass, "paint": _paint,
    "metal": _metal, "gravel": _gravel, "concrete": _concrete, "panel": _panel,
}


def _pattern(material: Material):
    try:
        return PATTERNS[material.pattern]
    except KeyError:
        raise ValueError(f"unknown pattern {material.pattern!r}; known: {sorted(PATTERNS)}") \
            from None


def bed_joints(material: Material, height: int, scale: float) -> np.ndarray:
    """(height,) bool: the rows where the pattern's accent (mortar) runs all along the wall,
    i.e. the horizontal joints between courses."""
    u, v = np.meshgrid(np.arange(64, dtype=np.float32), np.arange(height, dtype=np.float32))
    _, accent = _pattern(material)(material, u.ravel(), v.ravel(),
                                   max(scale * material.size, 1.0 / 3.0))
    return accent.reshape(height, 64).mean(axis=1) > 0.9


def paint(material: Material, u: np.ndarray, v: np.ndarray, scale: float) -> np.ndarray:
    """Colours of ``material`` at plane coordinates (u, v).

    u, v : (n,) float or int, voxel units; scale : voxels per 256^3 voxel (resolution / 256)
    returns : (n, 3) uint8
    """
    pattern = _pattern(material)
    u = np.asarray(u, np.float32)
    v = np.asarray(v, np.float32)
    s = max(scale * material.size, 1.0 / 3.0)
    tone, accent = pattern(material, u, v, s)
    base = np.asarray(material.color, np.float32) * np.asarray(tone, np.float32)[:, None]
    rgb = np.where(accent[:, None], np.asarray(material.accent, np.float32), base)
    return np.clip(rgb, 0, 255).astype(np.uint8)
