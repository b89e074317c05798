"""Building massing: footprint parts, storeys and roof forms, with no style in it.

A massing is what a coarse 32^3 grid can hold: box parts on integer coarse coordinates, each
with a number of storeys and a roof form, plus chimney stacks. Any massing can be built in any
style (``procedural.build``); the style adds only what is finer than a coarse voxel.

Units: coarse voxels of a ``COARSE``^3 grid, y up. ``part_field`` turns a part into column
fields at a fine resolution.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

COARSE = 32
"""Side of the coarse grid that massing coordinates refer to."""
ROOF_FORMS = ("flat", "gable", "hip", "mansard", "shed")
FOOTPRINTS = ("rectangle", "L", "T", "U", "courtyard", "wings", "towers", "setback")
MARGIN = 2
"""Coarse voxels kept free at the sides of the grid for eaves, balconies and cornices."""
MAX_HEIGHT = 29.0
"""Highest roof top, coarse voxels: leaves room for ridge caps and chimney pots."""
MANSARD_PITCH = 3.0
"""Rise over run of a mansard's steep lower slope; its upper slope uses ``Part.pitch``."""


@dataclass(frozen=True)
class Part:
    """One box-shaped volume: footprint ``[x0, x1) x [z0, z1)`` in coarse voxels.

    ``ridge`` is the axis the ridge runs along ("x" or "z") for gable, mansard and hip roofs;
    a shed roof rises across it. ``pitch`` is rise over run (mansard: of the upper slope).
    """

    x0: int
    z0: int
    x1: int
    z1: int
    storeys: int
    roof: str = "flat"
    ridge: str = "x"
    pitch: float = 0.0

    def __post_init__(self) -> None:
        if self.x1 <= self.x0 or self.z1 <= self.z0:
            raise ValueError(f"part footprint: expected x1 > x0 and z1 > z0, got {self}")
        if self.roof not in ROOF_FORMS:
            raise ValueError(f"roof: expected one of {ROOF_FORMS}, got {self.roof!r}")
        if self.ridge not in ("x", "z"):
            raise ValueError(f"ridge: expected 'x' or 'z', got {self.ridge!r}")
        if self.storeys < 1:
            raise ValueError(f"storeys: expected >= 1, got {self.storeys}")


@dataclass(frozen=True)
class Chimney:
    """A chimney stack: footprint in coarse voxels and the height of its top."""

    x0: int
    z0: int
    x1: int
    z1: int
    top: float


@dataclass(frozen=True)
class Massing:
    """The coarse form of a building: parts (the first is the main one) and chimneys."""

    parts: tuple[Part, ...]
    storey_height: float = 3.0
    """Coarse voxels per storey."""
    chimneys: tuple[Chimney, ...] = field(default_factory=tuple)
    footprint: str = "rectangle"
    """Which generator made it (informative only)."""

    def eave(self, part: Part) -> float:
        """Height of a part's walls, coarse voxels."""
        return part.storeys * self.storey_height

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> Massing:
        return cls(
            parts=tuple(Part(**p) for p in data["parts"]),
            storey_height=float(data["storey_height"]),
            chimneys=tuple(Chimney(**c) for c in data.get("chimneys", ())),
            footprint=str(data.get("footprint", "rectangle")),
        )


@dataclass
class PartField:
    """A part's roof surface over all columns of a fine grid (fine voxel units).

    inside : (R, R) bool, the wall footprint; ``covered`` the footprint grown by the overhang
    top : (R, R) float32, roof surface height where ``covered`` (0 elsewhere)
    eave : float, wall height
    d : (R, R) float32, distance from the nearest eave line inwards (negative in the overhang)
    u : (R, R) float32, coordinate along that eave line
    dx, dz : (R, R) float32, distances from the x and z edges (for hips and ridges)
    ridge_d : float, the value of ``d`` at the ridge
    """

    inside: np.ndarray
    covered: np.ndarray
    top: np.ndarray
    eave: float
    d: np.ndarray
    u: np.ndarray
    dx: np.ndarray
    dz: np.ndarray
    ridge_d: float


def roof_rise(part: Part, d: np.ndarray, storey: float) -> np.ndarray:
    """Height of the roof surface above the eave at inward distance ``d`` (any units).

    ``storey`` is the storey height in the same units (a mansard's lower slope is one storey).
    """
    if part.roof == "flat":
        return np.zeros_like(d)
    if part.roof == "mansard":
        lower = 0.9 * storey
        steep = MANSARD_PITCH * d
        return np.where(steep < lower, steep, lower + part.pitch * (d - lower / MANSARD_PITCH))
    return part.pitch * d


def part_field(massing: Massing, part: Part, resolution: int, overhang: float = 0.0) -> PartField:
    """Column fields of ``part`` at ``resolution`` (fine voxels), eaves grown by ``overhang``.

    The roof keeps its slope out to the overhang, so the eaves end below the wall top.
    """
    s = resolution / COARSE
    centres = np.arange(resolution, dtype=np.float32) + 0.5
    x0, x1, z0, z1 = part.x0 * s, part.x1 * s, part.z0 * s, part.z1 * s
    dx = np.minimum(centres - x0, x1 - centres)[:, None] * np.ones((1, resolution), np.float32)
    dz = np.minimum(centres - z0, z1 - centres)[None, :] * np.ones((resolution, 1), np.float32)
    inside = (dx > 0) & (dz > 0)
    half_x, half_z = (x1 - x0) / 2, (z1 - z0) / 2
    xs = np.broadcast_to(centres[:, None], dx.shape)
    zs = np.broadcast_to(centres[None, :], dz.shape)
    if part.roof == "gable":
        d, u, ridge_d = (dz, xs, half_z) if part.ridge == "x" else (dx, zs, half_x)
        covered = (dx > -overhang) & (dz > -overhang)
    elif part.roof == "shed":
        # rises across the ridge axis, from the low edge at the smaller coordinate
        if part.ridge == "x":
            d, u, ridge_d = zs - z0, xs, z1 - z0
        else:
            d, u, ridge_d = xs - x0, zs, x1 - x0
        covered = (dx > -overhang) & (dz > -overhang)
    else:
        # flat, hip, mansard: the nearest edge of all four is the eave
        d = np.minimum(dx, dz)
        u = np.where(dz <= dx, xs, zs)
        ridge_d = min(half_x, half_z)
        covered = (dx > -overhang) & (dz > -overhang)
    d = np.minimum(d, ridge_d).astype(np.float32)
    eave = massing.eave(part) * s
    top = np.where(covered, eave + roof_rise(part, d, massing.storey_height * s), 0.0)
    return PartField(inside, covered, top.astype(np.float32), eave, d,
                     np.asarray(u, np.float32), dx, dz, float(ridge_d))


def voxel_heights(top: np.ndarray, resolution: int) -> np.ndarray:
    """Column heights in voxels from surface heights: the voxels whose centres lie below."""
    return np.clip(np.floor(top + 0.5), 0, resolution).astype(np.int32)


def envelope(massing: Massing, resolution: int) -> np.ndarray:
    """The plain solid of a massing (walls, roofs, chimneys; no eaves or detail).

    returns : (R, R, R) bool, [x, y, z] with y up
    """
    top = np.zeros((resolution, resolution), np.float32)
    for part in massing.parts:
        f = part_field(massing, part, resolution)
        top = np.maximum(top, np.where(f.inside, f.top, 0.0))
    s = resolution / COARSE
    for c in massing.chimneys:
        sl = (slice(round(c.x0 * s), round(c.x1 * s)), slice(round(c.z0 * s), round(c.z1 * s)))
        top[sl] = np.maximum(top[sl], c.top * s)
    heights = voxel_heights(top, resolution)
    y = np.arange(resolution, dtype=np.int32)
    return y[None, :, None] < heights[:, None, :]


def roof_top(massing: Massing, part: Part) -> float:
    """Highest point of a part's roof, coarse voxels."""
    half = min(part.x1 - part.x0, part.z1 - part.z0) / 2
    if part.roof == "gable":
        half = (part.z1 - part.z0 if part.ridge == "x" else part.x1 - part.x0) / 2
    elif part.roof == "shed":
        half = part.z1 - part.z0 if part.ridge == "x" else part.x1 - part.x0
    rise = roof_rise(part, np.array([half], np.float32), massing.storey_height)[0]
    return massing.eave(part) + float(rise)
