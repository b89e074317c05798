"""What a building style is: palette, windows, door, wall ornament and roofing, as dataclasses.

A style holds only what is finer than a coarse voxel; the massing (footprint, storeys, roof
form) comes from elsewhere, so every style can dress every massing. Sizes are in fine voxels
at 256^3 (8 per coarse voxel) and are scaled for other resolutions.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from shaddr_core.procedural.materials import Material


@dataclass(frozen=True)
class Palette:
    """A Material for every role of ``materials.ROLES``."""

    wall: Material
    base: Material
    trim: Material
    frame: Material
    glass: Material
    roof: Material
    ridge: Material
    accent: Material
    metal: Material
    door: Material
    chimney: Material
    rooftop: Material


@dataclass(frozen=True)
class Windows:
    """Window openings, one per bay per storey (or bands / a curtain wall, by ``kind``)."""

    kind: str = "punched"
    """punched: one opening per bay; ribbon: one band per storey; curtain: glass wall with a
    mullion grid; slit: narrow arrow slits (arched openings higher up)."""
    width: int = 10
    height: int = 16
    sill_height: int = 7
    """Height of the opening's bottom above the storey's floor."""
    bay: int = 24
    """Distance between window centres along the wall."""
    recess: int = 3
    """How deep the glass sits behind the wall face."""
    frame: int = 1
    """Frame width around the opening (0: none)."""
    frame_depth: int = 1
    """How far the frame stands out of the wall face."""
    sill: int = 2
    """How far the sill stands out (0: no sill)."""
    head: int = 0
    """Height of a lintel or hood above the frame (0: none)."""
    bars: tuple[int, int] = (0, 0)
    """Glazing bars: (vertical, horizontal) count."""
    arch: bool = False
    """Round-headed openings."""
    shutters: bool = False
    lattice: int = 0
    """Period of lattice glazing bars (0: none)."""
    diamond: bool = False
    """Lattice bars run diagonally (leaded lights)."""
    balconette: bool = False
    """A railing across the lower part of each opening."""
    mullion: int = 12
    """Ribbon and curtain walls: distance between mullions."""


@dataclass(frozen=True)
class Door:
    """The main entrance, in the middle bay of the main part's longest visible side."""

    width: int = 12
    height: int = 22
    recess: int = 3
    frame: int = 2
    fanlight: bool = False
    """A half-round glazed light above the door."""
    arch: bool = False
    """The door itself is round-headed (a gate)."""
    pediment: bool = False
    canopy: int = 0
    """Depth of a flat canopy above the door (0: none)."""
    steps: int = 0
    """Number of steps in front of the door."""


@dataclass(frozen=True)
class Ornament:
    """Wall detail: bands, ledges, posts, boards and balconies."""

    plinth: int = 0
    """Height of a base band at the ground (0: none)."""
    plinth_depth: int = 1
    string_course: int = 0
    """Height of a band at every floor line (0: none)."""
    string_depth: int = 1
    cornice: int = 0
    """Depth of a stepped cornice under the eaves (0: none)."""
    pilasters: int = 0
    """Width of pilasters between bays (0: none)."""
    quoins: int = 0
    """Width of corner quoin blocks (0: none)."""
    rustication: int = 0
    """Period of horizontal grooves over the ground storey (0: none)."""
    jetty: int = 0
    """Upper storeys stand out over the ground storey by this much."""
    timber_frame: bool = False
    """Posts, rails and braces over the upper storeys (half-timbering)."""
    post_grid: bool = False
    """Posts at every bay and beams at every floor on all storeys."""
    siding: int = 0
    """Lap siding board height (0: none)."""
    corner_boards: int = 0
    bed_joints: bool = False
    """The wall pattern's horizontal mortar joints are recessed (rubble stone, ashlar)."""
    corbels: bool = False
    """A corbel table under flat-roof parapets."""
    balconies: tuple[int, ...] = ()
    """Storeys (0 = ground) with a continuous balcony at their floor."""
    balcony_depth: int = 6
    veranda: int = 0
    """Depth of a deck around the ground storey (0: none)."""


@dataclass(frozen=True)
class Roofing:
    """How roofs are covered and finished; the roof's form comes from the massing."""

    overhang: int = 2
    """How far pitched eaves run past the walls."""
    thickness: int = 3
    rows: int = 0
    """Tile rows stand proud every ``rows`` up the slope (0: smooth)."""
    ribs: int = 0
    """Raised ribs down the slope every ``ribs`` along the eaves (0: none)."""
    ridge: int = 2
    """Height of the ridge (and hip) caps."""
    curve: int = 0
    """Upturn of the eaves (0: straight slopes)."""
    parapet: int = 0
    """Flat roofs: parapet height (0: none)."""
    parapet_width: int = 3
    crenel: int = 0
    """Flat roofs: merlon period of a crenellated parapet (0: plain)."""
    dormers: int = 0
    """Distance between dormers along pitched eaves (0: none)."""
    flat_overhang: int = 0
    """Flat roofs: a slab standing out past the walls (0: none)."""


@dataclass(frozen=True)
class StyleSpec:
    """A named architectural style."""

    name: str
    title: str
    description: str
    palette: Palette
    windows: Windows = field(default_factory=Windows)
    door: Door = field(default_factory=Door)
    ornament: Ornament = field(default_factory=Ornament)
    roofing: Roofing = field(default_factory=Roofing)

    def to_dict(self) -> dict:
        return asdict(self)
