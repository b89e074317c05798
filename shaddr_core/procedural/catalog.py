"""The 8 bundled building styles, each with the massing of its exemplar building.

``STYLES`` maps a style name to its StyleSpec; ``EXEMPLARS`` maps it to the massing built for
the bundled style shape. Any other massing can be built in any of these styles.
"""

from __future__ import annotations

from shaddr_core.procedural.massing import Chimney, Massing, Part
from shaddr_core.procedural.materials import Material as M
from shaddr_core.procedural.style import Door, Ornament, Palette, Roofing, StyleSpec, Windows

GRAVEL = M("gravel", (140, 138, 130), (100, 98, 92), 0.25)

GEORGIAN = StyleSpec(
    "georgian", "Georgian brick townhouse",
    "Red Flemish-bond brick, white six-over-six sash windows with stone sills and lintels, "
    "quoins, string course, cornice, fanlit door with pediment, slate hip roof with dormers.",
    Palette(
        wall=M("flemish", (150, 62, 45), (208, 198, 182), 0.16),
        base=M("ashlar", (204, 196, 178), (172, 164, 150), 0.06),
        trim=M("paint", (238, 236, 228), variation=0.03),
        frame=M("paint", (246, 246, 242), variation=0.02),
        glass=M("glass", (42, 54, 68)),
        roof=M("slate", (74, 80, 90), (38, 42, 48), 0.18),
        ridge=M("metal", (92, 96, 102), variation=0.05),
        accent=M("paint", (32, 34, 32)),
        metal=M("metal", (28, 28, 30)),
        door=M("panel", (24, 62, 44), (14, 40, 28), 0.05),
        chimney=M("brick", (140, 58, 42), (200, 190, 175), 0.15),
        rooftop=GRAVEL,
    ),
    Windows(width=10, height=17, sill_height=6, bay=22, recess=3, frame=1, frame_depth=0,
            sill=2, head=3, bars=(2, 2)),
    Door(width=12, height=21, recess=3, frame=2, fanlight=True, pediment=True, steps=2),
    Ornament(plinth=6, string_course=3, cornice=3, quoins=6),
    Roofing(overhang=2, thickness=3, ridge=2, dormers=30),
)

MODERNIST = StyleSpec(
    "modernist", "White modernist villa",
    "Smooth white stucco, long recessed ribbon windows with thin dark mullions, flat roofs "
    "with thin cantilevered slabs and coping, a red door under a canopy.",
    Palette(
        wall=M("stucco", (236, 234, 226), variation=0.05),
        base=M("concrete", (172, 172, 166), (140, 140, 136), 0.06),
        trim=M("paint", (248, 248, 246), variation=0.02),
        frame=M("metal", (40, 42, 46)),
        glass=M("glass", (32, 46, 60)),
        roof=M("zinc", (176, 178, 178), (206, 208, 208), 0.06),
        ridge=M("metal", (150, 152, 154)),
        accent=M("timber", (160, 112, 72), variation=0.1),
        metal=M("metal", (44, 46, 50)),
        door=M("paint", (196, 58, 40), variation=0.03),
        chimney=M("stucco", (228, 226, 218), variation=0.05),
        rooftop=GRAVEL,
    ),
    Windows(kind="ribbon", height=11, sill_height=9, recess=4, mullion=16),
    Door(width=12, height=22, recess=3, frame=1, canopy=12),
    Ornament(),
    Roofing(parapet=3, parapet_width=2, flat_overhang=7),
)

CABIN = StyleSpec(
    "cabin", "Timber cabin",
    "Brown lap siding with corner boards, small framed windows with green shutters, a stone "
    "footing and chimney, a steep shingled gable roof with deep eaves.",
    Palette(
        wall=M("siding", (152, 98, 58), (92, 56, 32), 0.16),
        base=M("stone", (122, 117, 106), (80, 76, 70), 0.18),
        trim=M("timber", (196, 176, 140), variation=0.06),
        frame=M("paint", (216, 206, 180), variation=0.03),
        glass=M("glass", (46, 62, 64)),
        roof=M("shingle", (98, 82, 72), (52, 44, 40), 0.22),
        ridge=M("timber", (80, 60, 46)),
        accent=M("paint", (62, 86, 56), variation=0.05),
        metal=M("metal", (40, 40, 40)),
        door=M("panel", (120, 70, 36), (80, 46, 22), 0.08),
        chimney=M("stone", (134, 128, 116), (86, 82, 76), 0.2),
        rooftop=GRAVEL,
    ),
    Windows(width=10, height=12, sill_height=8, bay=26, recess=2, frame=2, frame_depth=1,
            sill=1, bars=(1, 1), shutters=True),
    Door(width=11, height=21, recess=2, frame=2, steps=1),
    Ornament(plinth=6, siding=4, corner_boards=3),
    Roofing(overhang=7, thickness=3, rows=5, ridge=2),
)

CASTLE = StyleSpec(
    "castle", "Stone castle",
    "Grey rubble-coursed stone, arrow slits and arched windows, a battered plinth, corbel "
    "tables under crenellated parapets, slate spires on the towers, an arched gate.",
    Palette(
        wall=M("stone", (152, 147, 136), (96, 93, 88), 0.18),
        base=M("stone", (124, 119, 110), (84, 80, 76), 0.16),
        trim=M("ashlar", (178, 173, 162), (150, 146, 138), 0.08),
        frame=M("ashlar", (168, 162, 150), (140, 136, 128), 0.08),
        glass=M("glass", (24, 26, 32)),
        roof=M("slate", (60, 66, 78), (34, 38, 46), 0.2),
        ridge=M("metal", (72, 72, 78)),
        accent=M("timber", (92, 62, 40), variation=0.12),
        metal=M("metal", (50, 50, 54)),
        door=M("panel", (96, 62, 36), (60, 38, 22), 0.1),
        chimney=M("stone", (140, 135, 126), (90, 86, 80), 0.18),
        rooftop=M("stone", (112, 107, 100), (80, 78, 72), 0.15),
    ),
    Windows(kind="slit", width=7, height=13, sill_height=7, bay=22, recess=4, frame=2,
            frame_depth=1, sill=0, arch=True),
    Door(width=16, height=22, recess=5, frame=3, arch=True),
    Ornament(plinth=8, plinth_depth=2, bed_joints=True, corbels=True),
    Roofing(overhang=2, thickness=3, ridge=2, parapet=5, parapet_width=3, crenel=8),
)

HAUSSMANN = StyleSpec(
    "haussmann", "Haussmann apartment block",
    "Cream dressed limestone, a rusticated ground floor, tall French windows with iron "
    "balconettes, continuous balconies on the second and fifth floors, string courses, a heavy "
    "cornice and a zinc mansard roof with dormers and chimney stacks.",
    Palette(
        wall=M("ashlar", (224, 212, 186), (192, 180, 156), 0.06),
        base=M("ashlar", (206, 193, 166), (176, 164, 140), 0.06),
        trim=M("paint", (232, 222, 200), variation=0.04),
        frame=M("paint", (240, 238, 230), variation=0.02),
        glass=M("glass", (46, 56, 70)),
        roof=M("zinc", (118, 128, 140), (164, 172, 180), 0.1),
        ridge=M("metal", (98, 106, 116)),
        accent=M("paint", (44, 46, 50)),
        metal=M("metal", (26, 28, 32)),
        door=M("panel", (42, 52, 64), (26, 32, 40), 0.05),
        chimney=M("brick", (182, 112, 82), (214, 200, 180), 0.1),
        rooftop=M("zinc", (118, 128, 140), (164, 172, 180), 0.1),
    ),
    Windows(width=9, height=20, sill_height=3, bay=18, recess=3, frame=1, frame_depth=1, sill=0,
            head=3, bars=(1, 2), balconette=True),
    Door(width=14, height=24, recess=4, frame=2, arch=True),
    Ornament(rustication=4, string_course=3, string_depth=2, cornice=4, balconies=(2, 5),
             balcony_depth=6),
    Roofing(overhang=0, thickness=3, ridge=2, dormers=18),
)

JAPANESE = StyleSpec(
    "japanese", "Japanese tile-roof house",
    "White plaster between dark timber posts and beams, wide shoji lattice windows, a stone "
    "podium with a veranda, deep upturned eaves on ribbed grey tile roofs with heavy ridges.",
    Palette(
        wall=M("stucco", (238, 232, 218), variation=0.04),
        base=M("stone", (132, 130, 122), (90, 88, 84), 0.14),
        trim=M("timber", (72, 46, 30), variation=0.1),
        frame=M("timber", (62, 40, 28), variation=0.1),
        glass=M("paint", (236, 226, 196), variation=0.04),
        roof=M("kawara", (72, 77, 84), (40, 42, 46), 0.1),
        ridge=M("paint", (46, 48, 52), variation=0.04),
        accent=M("timber", (86, 56, 36), variation=0.12),
        metal=M("metal", (60, 60, 60)),
        door=M("panel", (112, 76, 46), (70, 46, 28), 0.08),
        chimney=M("stucco", (230, 224, 210), variation=0.04),
        rooftop=M("kawara", (72, 77, 84), (40, 42, 46), 0.1),
    ),
    Windows(width=16, height=14, sill_height=9, bay=26, recess=1, frame=2, frame_depth=1,
            sill=0, lattice=4),
    Door(width=16, height=22, recess=2, frame=2),
    Ornament(plinth=8, plinth_depth=3, post_grid=True, veranda=7),
    Roofing(overhang=8, thickness=3, ribs=4, ridge=4, curve=6),
)

OFFICE = StyleSpec(
    "office", "Glass and steel office",
    "Blue-green glass curtain walls on a tight aluminium mullion grid with dark spandrel "
    "panels at every floor, corner columns, flat roofs behind parapets, rooftop plant.",
    Palette(
        wall=M("metal", (142, 148, 154), variation=0.05),
        base=M("concrete", (150, 150, 148), (122, 122, 120), 0.05),
        trim=M("paint", (58, 64, 72), variation=0.04),
        frame=M("metal", (172, 176, 182)),
        glass=M("glass", (72, 112, 132)),
        roof=M("zinc", (92, 98, 106), (140, 146, 152), 0.06),
        ridge=M("metal", (150, 154, 160)),
        accent=M("metal", (120, 126, 132)),
        metal=M("metal", (188, 192, 198), variation=0.06),
        door=M("glass", (56, 90, 108)),
        chimney=M("concrete", (160, 162, 164), (130, 132, 134), 0.05),
        rooftop=M("gravel", (124, 124, 120), (92, 92, 90), 0.2),
    ),
    Windows(kind="curtain", mullion=10),
    Door(width=22, height=24, recess=2, frame=1, canopy=14),
    Ornament(),
    Roofing(parapet=4, parapet_width=2),
)

TUDOR = StyleSpec(
    "tudor", "Tudor half-timbered house",
    "A brick ground floor under a jettied upper storey of dark oak posts, rails and braces "
    "with cream plaster infill, leaded diamond-pane casements, steep brown tile gables and "
    "tall brick chimneys.",
    Palette(
        wall=M("stucco", (228, 214, 178), variation=0.05),
        base=M("brick", (150, 70, 50), (192, 182, 166), 0.16),
        trim=M("timber", (62, 42, 28), variation=0.1),
        frame=M("timber", (56, 38, 26), variation=0.1),
        glass=M("glass", (62, 72, 74)),
        roof=M("tiles", (122, 72, 50), (70, 40, 30), 0.2),
        ridge=M("tiles", (92, 52, 38), (60, 34, 26), 0.1),
        accent=M("timber", (54, 36, 24), variation=0.12),
        metal=M("metal", (52, 52, 54)),
        door=M("panel", (92, 56, 30), (60, 36, 20), 0.08),
        chimney=M("brick", (156, 72, 50), (196, 186, 170), 0.15),
        rooftop=GRAVEL,
    ),
    Windows(width=12, height=12, sill_height=8, bay=24, recess=2, frame=2, frame_depth=1,
            sill=1, lattice=4, diamond=True),
    Door(width=11, height=20, recess=2, frame=2, arch=True),
    Ornament(plinth=4, jetty=3, timber_frame=True),
    Roofing(overhang=4, thickness=3, rows=5, ridge=3),
)

STYLES: dict[str, StyleSpec] = {s.name: s for s in (
    GEORGIAN, MODERNIST, CABIN, CASTLE, HAUSSMANN, JAPANESE, OFFICE, TUDOR)}

EXEMPLARS: dict[str, Massing] = {
    "georgian": Massing(
        (Part(5, 9, 27, 23, 3, "hip", "x", 0.6),),
        3.25, (Chimney(7, 15, 9, 17, 15.5), Chimney(23, 15, 25, 17, 15.5)), "rectangle"),
    "modernist": Massing(
        (Part(3, 6, 27, 24, 1, "flat"), Part(3, 9, 20, 22, 2, "flat"),
         Part(20, 12, 25, 17, 3, "flat")),
        3.25, (), "setback"),
    "cabin": Massing(
        (Part(6, 10, 25, 23, 2, "gable", "x", 1.05), Part(12, 5, 19, 11, 1, "gable", "z", 1.0)),
        3.5, (Chimney(25, 15, 27, 17, 16.5),), "T"),
    "castle": Massing(
        (Part(5, 23, 27, 27, 3, "flat"), Part(5, 5, 27, 9, 3, "flat"),
         Part(5, 5, 9, 27, 3, "flat"), Part(23, 5, 27, 27, 3, "flat"),
         Part(3, 3, 10, 10, 5, "hip", "x", 1.5), Part(22, 3, 29, 10, 5, "flat"),
         Part(3, 22, 10, 29, 5, "flat"), Part(22, 22, 29, 29, 5, "hip", "x", 1.5),
         Part(12, 11, 20, 19, 7, "flat")),
        3.0, (), "courtyard"),
    "haussmann": Massing(
        (Part(3, 4, 29, 14, 6, "mansard", "x", 0.35), Part(3, 4, 13, 28, 6, "mansard", "z", 0.35)),
        2.75, (Chimney(8, 8, 10, 9, 22.5), Chimney(21, 8, 23, 9, 22.5),
               Chimney(7, 21, 8, 23, 22.5)), "L"),
    "japanese": Massing(
        (Part(5, 6, 27, 26, 1, "hip", "x", 0.3), Part(9, 10, 23, 22, 3, "hip", "x", 0.6)),
        3.5, (), "setback"),
    "office": Massing(
        (Part(3, 5, 29, 27, 2, "flat"), Part(9, 9, 23, 21, 7, "flat")),
        3.5, (Chimney(12, 12, 18, 17, 27.0),), "setback"),
    "tudor": Massing(
        (Part(4, 10, 28, 20, 2, "gable", "x", 1.15), Part(16, 5, 25, 26, 2, "gable", "z", 1.1)),
        3.25, (Chimney(6, 14, 8, 16, 15.0), Chimney(21, 25, 23, 27, 14.5)), "T"),
}
