"""A user's textured mesh -> a StyleShape (``shaddr-core import-style``).

Steps, all on numpy arrays in fine-voxel units (``[x, y, z]``, y up, voxel ``i`` spans
``[i, i + 1)``):

1. Read the file's parts with trimesh (OBJ + MTL + textures, GLB / glTF, PLY with vertex or
   face colours). OBJ textures are used as they are (trimesh's reading; exporters write a Kd
   beside map_Kd that viewers ignore), glTF textures are multiplied by ``baseColorFactor`` as
   the glTF spec says; a part without texture or colours takes its material's colour.
2. Normalise: the largest side fills the grid less a margin of one coarse voxel
   (``resolution // 32``) on each side; centred in x and z, standing on the ground (the
   lowest point in the voxel layer y = 0). The extremes sit on voxel centres.
3. Sample the surface densely: on every triangle a lattice of barycentric points no more than
   ``spacing`` (0.4 voxel) apart along its two shorter edges, plus points along the third.
   Each sample's colour comes from the texture at its interpolated UV (nearest texel) or from
   the interpolated vertex colours. The voxels holding a sample are the *shell*; each takes
   the colour of its sample nearest to the voxel's centre.
4. Fill the interior by flood-filling the outside, made robust for meshes that are not
   watertight (the usual case for downloaded buildings: missing floors, parts that only touch,
   small cracks): the flood starts at the grid's sides and top but not its bottom, because the
   shape stands on the ground at y = 0 and the ground closes an open floor; it runs around the
   shell dilated by ``close_gaps`` voxels, so cracks narrower than ``2 close_gaps + 1`` voxels
   do not let it in; and afterwards the outside grows back by the same ``close_gaps``, so
   everything the dilation took is given back except what is enclosed. No normals, winding or
   ray parity are used, so flipped or inconsistent faces and intersecting parts do not matter.
   The cost: slots narrower than the sealing width are filled, and a hole wider than it
   leaves a hollow shell (logged as a warning).
5. Colours: the surface voxels of the solid that are in the shell keep their sampled colour;
   every other voxel takes its nearest one's (``voxels.fill_nearest_colors``).
"""

from __future__ import annotations

import logging
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import ndimage
from tqdm import tqdm

from shaddr_core import paths
from shaddr_core.categories import get_category
from shaddr_core.errors import GridError, ShaddrError, VoxelFileError
from shaddr_core.preview import MeshPart, RenderUnavailableError, render_style, save_png
from shaddr_core.shapes import StyleShape
from shaddr_core.voxels import dilate, fill_nearest_colors, surface_voxels

log = logging.getLogger(__name__)

MESH_SUFFIXES = (".obj", ".glb", ".gltf", ".ply")
DEFAULT_COLOR = (180, 180, 180)
"""Colour of a part with no texture, colours or material colour."""
MIN_RESOLUTION = 8
"""Smallest grid side a mesh is voxelized at."""
SPACING = 0.4
"""Largest distance between neighbouring surface samples, in voxels."""
CHUNK = 1 << 20
"""Surface samples processed at a time."""
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def _unit_rgb(color) -> tuple[float, float, float]:
    """An RGB(A) colour as uint8 0..255 or float 0..1 -> (3,) floats in [0, 1]."""
    c = np.asarray(color, dtype=np.float64).reshape(-1)[:3]
    if np.asarray(color).dtype == np.uint8 or c.max(initial=0) > 1.0:
        c = c / 255.0
    return tuple(float(v) for v in np.clip(c, 0.0, 1.0))


def _part(tm) -> MeshPart:
    """A MeshPart from one trimesh.Trimesh, with whatever colours it carries."""
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial, SimpleMaterial

    vertices = np.asarray(tm.vertices, np.float64)
    faces = np.asarray(tm.faces, np.int64)
    visual = tm.visual
    if isinstance(visual, TextureVisuals):
        material, uv = visual.material, visual.uv
        if isinstance(material, PBRMaterial):
            image = material.baseColorTexture
            tint = _unit_rgb(material.baseColorFactor if material.baseColorFactor is not None
                             else (1.0, 1.0, 1.0))
        elif isinstance(material, SimpleMaterial):
            image = material.image
            tint = (1.0, 1.0, 1.0) if image is not None else _unit_rgb(material.diffuse)
        else:
            image = None
            tint = _unit_rgb(material.main_color) if material is not None else \
                _unit_rgb(DEFAULT_COLOR)
        if image is not None and uv is not None and len(uv) == len(vertices):
            texture = np.asarray(image.convert("RGB"), np.uint8)
            return MeshPart(vertices, faces, uv=np.asarray(uv, np.float64), texture=texture,
                            tint=tint)
        return MeshPart(vertices, faces, tint=tint)
    if visual.kind == "vertex":
        return MeshPart(vertices, faces, vertex_colors=np.asarray(visual.vertex_colors)[:, :3])
    if visual.kind == "face":
        # one vertex per face corner, so each face keeps its own colour
        colors = np.repeat(np.asarray(visual.face_colors)[:, :3], 3, axis=0)
        return MeshPart(vertices[faces].reshape(-1, 3), np.arange(faces.size).reshape(-1, 3),
                        vertex_colors=colors)
    return MeshPart(vertices, faces, tint=_unit_rgb(DEFAULT_COLOR))


def load_mesh_parts(path: Path) -> list[MeshPart]:
    """The triangle parts of a mesh file, scene transforms applied, with their colours.

    Raises VoxelFileError naming the file for an unsupported suffix, a file trimesh cannot
    read, or one without triangles.
    """
    import trimesh

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        known = ", ".join(MESH_SUFFIXES)
        raise VoxelFileError(path, f"unsupported mesh type {suffix or 'no suffix'!r}; "
                                   f"expected one of {known}")
    if not path.is_file():
        raise VoxelFileError(path, "no such file")
    try:
        scene = trimesh.load_scene(path, process=False)
        meshes = [g for g in scene.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        parts = [_part(m) for m in meshes]
    except FileNotFoundError as exc:  # a .gltf's buffer or image, or an .obj's material
        raise VoxelFileError(path, f"a file it refers to is missing: {exc} (expected in "
                                   f"{path.parent})") from None
    except Exception as exc:  # trimesh raises many types on bad input
        raise VoxelFileError(path, f"cannot read as a {suffix[1:]} mesh: {exc}") from None
    if not parts:
        raise VoxelFileError(path, "no triangles in the file")
    for part in parts:
        if not np.isfinite(part.vertices).all():
            raise VoxelFileError(path, "vertices with NaN or infinite coordinates")
    log.info("%s: %d part(s), %d triangles, %d textured", path, len(parts),
             sum(len(p.faces) for p in parts), sum(p.textured for p in parts))
    return parts


def sample_colors(part: MeshPart, corners: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """The surface colour at points given by triangle corners and barycentric weights.

    corners : (p, 3) int, vertex indices of each point's triangle
    bary : (p, 3) float, weights of those corners
    returns : (p, 3) uint8
    """
    if part.textured:
        uv = np.einsum("pk,pkc->pc", bary, part.uv[corners])  # (p, 2)
        h, w = part.texture.shape[:2]
        col = np.floor(uv[:, 0] * w).astype(np.int64) % w  # nearest texel, repeat wrap
        row = np.floor((1.0 - uv[:, 1]) * h).astype(np.int64) % h  # v = 0 is the bottom row
        rgb = part.texture[row, col].astype(np.float64) * np.asarray(part.tint)
    elif part.vertex_colors is not None:
        rgb = np.einsum("pk,pkc->pc", bary, part.vertex_colors[corners].astype(np.float64))
    else:
        rgb = np.broadcast_to(np.asarray(part.tint) * 255.0, (len(bary), 3))
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8)


def _ragged(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For counts (n,): owner (sum,) of each item and its index within its owner."""
    owner = np.repeat(np.arange(len(counts)), counts)
    starts = np.cumsum(counts) - counts
    return owner, np.arange(owner.size) - starts[owner]


def _lattice(faces: np.ndarray, lengths: np.ndarray, spacing: float):
    """Barycentric sample points of triangles whose corner 0 has the largest angle.

    faces : (m, 3) int; lengths : (m, 3) float, lengths of the edges 0-1, 0-2, 1-2
    returns : triangle (p,) int, bary (p, 3) float
    """
    n1 = np.maximum(np.ceil(lengths[:, 0] / spacing), 1).astype(np.int64)
    n2 = np.maximum(np.ceil(lengths[:, 1] / spacing), 1).astype(np.int64)
    n3 = np.maximum(np.ceil(lengths[:, 2] / spacing), 1).astype(np.int64)
    # rows i = 0..n1 along edge 0-1; row i holds j = 0..floor(n2 (1 - i / n1)) along edge 0-2
    tri_of_row, i = _ragged(n1 + 1)
    a = i / n1[tri_of_row]
    per_row = np.floor(n2[tri_of_row] * (1.0 - a) + 1e-9).astype(np.int64) + 1
    row, j = _ragged(per_row)
    tri_lat = tri_of_row[row]
    a = a[row]
    b = j / n2[tri_lat]
    # points along the third edge 1-2
    tri_edge, k = _ragged(n3 + 1)
    t = k / n3[tri_edge]
    triangle = np.concatenate([tri_lat, tri_edge])
    w1 = np.concatenate([a, 1.0 - t])
    w2 = np.concatenate([b, t])
    bary = np.stack([1.0 - w1 - w2, w1, w2], axis=1)
    return triangle, np.clip(bary, 0.0, 1.0)


def _largest_angle_first(vertices: np.ndarray, faces: np.ndarray):
    """Faces rolled so corner 0 is opposite the longest edge, and their edge lengths.

    returns : faces (m, 3) int, lengths (m, 3) float of the edges 0-1, 0-2, 1-2
    """
    tri = vertices[faces]  # (m, 3, 3)
    opposite = np.stack([np.linalg.norm(tri[:, 1] - tri[:, 2], axis=1),
                         np.linalg.norm(tri[:, 0] - tri[:, 2], axis=1),
                         np.linalg.norm(tri[:, 0] - tri[:, 1], axis=1)], axis=1)  # (m, 3)
    first = np.argmax(opposite, axis=1)
    order = (first[:, None] + np.arange(3)) % 3
    faces = np.take_along_axis(faces, order, axis=1)
    op = np.take_along_axis(opposite, order, axis=1)
    return faces, np.stack([op[:, 2], op[:, 1], op[:, 0]], axis=1)


def _normalise(parts: list[MeshPart], resolution: int, margin: int, up: str) -> list[MeshPart]:
    """The parts with their vertices scaled and moved into the grid (step 2)."""
    if up not in ("y", "z"):
        raise GridError(f"up: expected 'y' or 'z', got {up!r}")
    if up == "z":  # a rotation about x: z up becomes y up, handedness kept
        parts = [replace(p, vertices=p.vertices[:, [0, 2, 1]] * [1.0, 1.0, -1.0]) for p in parts]
    used = np.concatenate([p.vertices[np.unique(p.faces)] for p in parts])
    lo, hi = used.min(axis=0), used.max(axis=0)
    side = float((hi - lo).max())
    if side <= 0:
        raise GridError("mesh: expected a nonzero extent, got all vertices at one point")
    # extremes land on voxel centres, so faces of an axis-aligned box fall in one layer of
    # voxels each instead of on the boundary between two
    scale = (resolution - 2 * margin - 1) / side
    # x and z: centre to the grid's centre; y: the lowest point to the centre of layer 0
    shift = np.array([resolution / 2, 0.5, resolution / 2]) - scale * np.array(
        [(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2])
    return [replace(p, vertices=p.vertices * scale + shift) for p in parts]


def bake_shell(
    parts: list[MeshPart], resolution: int, spacing: float = SPACING
) -> tuple[np.ndarray, np.ndarray]:
    """Sample the (normalised) surface: the voxels it passes through and their colours.

    returns : shell (K, K, K) bool, colors (K, K, K, 3) uint8 (zero off the shell)
    """
    k = resolution
    best = np.full(k**3, np.inf, np.float32)
    colors = np.zeros((k**3, 3), np.uint8)
    jobs = []
    for part in parts:
        faces, lengths = _largest_angle_first(part.vertices, part.faces)
        # upper bound of each triangle's sample count, to cut the work into chunks
        n = np.ceil(lengths / spacing) + 1
        estimate = n[:, 0] * n[:, 1] + n[:, 2]
        bounds = np.searchsorted(np.cumsum(estimate), np.arange(CHUNK, estimate.sum(), CHUNK))
        jobs += [(part, faces[s], lengths[s]) for s in
                 np.split(np.arange(len(faces)), np.unique(bounds))]
    total = 0
    for part, faces, lengths in tqdm(jobs, desc="sampling surface", unit="chunk", leave=False,
                                     disable=len(jobs) < 8):
        if not len(faces):
            continue
        triangle, bary = _lattice(faces, lengths, spacing)
        corners = faces[triangle]  # (p, 3)
        points = np.einsum("pk,pkc->pc", bary, part.vertices[corners])  # (p, 3)
        # a point on a voxel boundary (an axis-aligned face at a whole coordinate) goes to the
        # voxel above it, not to either side by rounding noise
        whole = np.rint(points)
        points = np.where(np.abs(points - whole) < 1e-7, whole, points)
        voxel = np.clip(np.floor(points).astype(np.int64), 0, k - 1)
        dist = np.sum((points - voxel - 0.5) ** 2, axis=1).astype(np.float32)
        flat = (voxel[:, 0] * k + voxel[:, 1]) * k + voxel[:, 2]
        order = np.lexsort((dist, flat))  # by voxel, nearest sample first
        first = order[np.r_[True, flat[order][1:] != flat[order][:-1]]]
        better = dist[first] < best[flat[first]]
        first = first[better]
        best[flat[first]] = dist[first]
        colors[flat[first]] = sample_colors(part, corners[first], bary[first])
        total += len(points)
    log.debug("%d surface samples", total)
    return np.isfinite(best).reshape(k, k, k), colors.reshape(k, k, k, 3)


def fill_interior(shell: np.ndarray, close_gaps: int = 1) -> np.ndarray:
    """The shell plus every voxel it encloses, for shells that need not be closed.

    The outside is flooded from the grid's sides and top (not its bottom: the ground closes
    the shape there) around the shell dilated by ``close_gaps``, then grown back by
    ``close_gaps``. See the module docstring.

    shell : (K, K, K) bool
    returns : (K, K, K) bool, a superset of ``shell``
    """
    shell = np.asarray(shell, bool)
    r = int(close_gaps)
    pad = r + 1
    sealed = np.pad(dilate(shell, r) if r else shell, pad)
    # the ground: the padding below y = 0 is neither outside nor free
    sealed[:, :pad] = True
    labels, _ = ndimage.label(~sealed)  # 6-connected free regions
    border = np.zeros(sealed.shape, bool)
    border[[0, -1]] = border[:, -1] = border[:, :, [0, -1]] = True
    outside_ids = np.unique(labels[border & ~sealed])
    outside = np.isin(labels, outside_ids[outside_ids > 0])
    outside[:, :pad] = False
    if r:
        outside = dilate(outside, r)
    inner = (slice(pad, -pad),) * 3
    return shell | ~outside[inner]


def voxelize_parts(
    parts: list[MeshPart],
    resolution: int,
    up: str = "y",
    close_gaps: int = 1,
    spacing: float = SPACING,
) -> tuple[np.ndarray, np.ndarray]:
    """Mesh parts -> a filled, coloured grid (steps 2-5 of the module docstring).

    returns : occupancy (K, K, K) bool, colors (K, K, K, 3) uint8
    """
    check_settings(resolution, close_gaps)
    margin = max(1, resolution // 32)
    parts = _normalise(parts, resolution, margin, up)
    steps = tqdm(total=3, desc=f"voxelizing at {resolution}^3", unit="step",
                 disable=resolution < 128)
    steps.set_postfix_str("sampling the surface")
    shell, shell_colors = bake_shell(parts, resolution, spacing)
    steps.update()
    steps.set_postfix_str("filling the inside")
    occupancy = fill_interior(shell, close_gaps)
    steps.update()
    steps.set_postfix_str("spreading colours")
    n_shell, n_solid = int(shell.sum()), int(occupancy.sum())
    log.info("voxelized at %d^3: %d shell voxels, %d filled inside", resolution, n_shell,
             n_solid - n_shell)
    if n_solid - n_shell < 0.05 * n_shell:
        log.warning("little or no enclosed volume: the mesh may have a hole wider than %d "
                    "voxels, so the style is a hollow shell", 2 * close_gaps + 1)
    surface = surface_voxels(occupancy)
    known = surface & shell
    colors = fill_nearest_colors(known if known.any() else shell, shell_colors)
    steps.update()
    steps.close()
    return occupancy, colors


def mesh_to_style(
    path: Path, name: str, resolution: int, up: str = "y", close_gaps: int = 1
) -> StyleShape:
    """Read a mesh file and voxelize it into a StyleShape named ``name``."""
    path = Path(path)
    check_settings(resolution, close_gaps)
    parts = load_mesh_parts(path)
    try:
        occupancy, colors = voxelize_parts(parts, resolution, up, close_gaps)
    except GridError as exc:
        raise VoxelFileError(path, str(exc)) from None
    meta = {"source": path.name, "imported": True, "up": up, "close_gaps": close_gaps}
    return StyleShape(name=name, occupancy=occupancy, colors=colors, meta=meta)


def check_settings(resolution: int, close_gaps: int) -> None:
    """ShaddrError for a grid side or gap closing that cannot be voxelized at."""
    if resolution < MIN_RESOLUTION:
        raise ShaddrError(f"resolution: expected at least {MIN_RESOLUTION}, got {resolution}")
    if close_gaps < 0:
        raise ShaddrError(f"close gaps: expected 0 or more voxels, got {close_gaps}")


def check_name(name: str) -> str:
    """A style name usable as a file name, or ShaddrError saying what is allowed."""
    if not _NAME.fullmatch(name):
        raise ShaddrError(f"style name {name!r}: use 1-64 letters, digits, '_', '-' or '.', "
                          "starting with a letter or digit")
    return name


def import_style(
    path: Path,
    category: str,
    name: str,
    resolution: int | None = None,
    up: str = "y",
    close_gaps: int = 1,
    overwrite: bool = False,
) -> Path:
    """``shaddr-core import-style``: voxelize a mesh into the user's styles of ``category``.

    Writes ``<user_styles_dir>/<name>.npz`` and ``<name>.png`` (a preview; skipped with a
    warning if offscreen rendering is unavailable). The resolution defaults to the category's
    fine side. Returns the .npz path.
    """
    from shaddr_core.formats.npz import save_style
    from shaddr_core.style_library import list_styles

    cat = get_category(category)
    check_name(name)
    resolution = cat.fine if resolution is None else resolution
    check_settings(resolution, close_gaps)
    for style in list_styles(category):
        if style.name == name and (style.bundled or not overwrite):
            where = "a bundled style" if style.bundled else f"{style.path} (use --force)"
            raise ShaddrError(f"style {name!r} already exists for {category}: {where}")
    if resolution != cat.fine:
        log.warning("%s styles are %d^3 for training; importing at %d^3", category, cat.fine,
                    resolution)
    style = mesh_to_style(path, name, resolution, up, close_gaps)
    style.meta["category"] = category
    out_dir = paths.user_styles_dir(category)
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{name}.npz"
    save_style(out, style)
    try:
        save_png(render_style(style), out.with_suffix(".png"))
    except RenderUnavailableError as exc:
        log.warning("no preview written: %s", exc)
    log.info("imported %s as style %r -> %s", path, name, out)
    return out
