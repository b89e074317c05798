"""Offscreen pictures of shapes: moderngl through EGL, no window or display needed.

Three things can be drawn from a three-quarter view with simple lighting: a voxel grid (its
exposed faces, one instanced quad each, so a 256^3 shape costs one small buffer), a
:class:`~shaddr_core.shapes.Mesh` with per-vertex colours, and the parts of a mesh file with
their textures (``show`` on an .obj / .glb before importing it). Everything is in fine-voxel
units, ``[x, y, z]`` with y up; voxel ``i`` spans ``[i, i + 1)``.

The camera is orthographic and fitted to the shape's bounding box. ``View(azimuth=45)`` looks
from the +x (front) and +z side, so the front (+x) faces are on the right of the picture.
"""

from __future__ import annotations

import functools
import logging
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from shaddr_core.errors import GridError, ShaddrError, VoxelFileError
from shaddr_core.formats.files import check_suffix
from shaddr_core.shapes import CoarseShape, Mesh, StyleShape, check_grid

log = logging.getLogger(__name__)

BACKGROUND = (236, 238, 242)
"""Default background colour (RGB)."""
VOXEL_COLOR = (206, 200, 188)
"""Colour of a grid drawn without colours (a coarse shape)."""
EDGE_MAX_SIDE = 64
"""Grids up to this side get dark voxel edges by default, so single voxels can be told apart."""


class RenderUnavailableError(ShaddrError):
    """No offscreen OpenGL 3.3 context could be made (EGL or Mesa missing)."""


@dataclass(frozen=True)
class View:
    """Where the camera looks from.

    azimuth : degrees around the y axis, 0 = from +x (the front), 90 = from +z
    elevation : degrees above the horizon (90 = straight down, kept just off it)
    margin : share of the picture's height (or width) left empty on each side
    """

    azimuth: float = 45.0
    elevation: float = 30.0
    margin: float = 0.06


DEFAULT_VIEW = View()


@dataclass
class MeshPart:
    """One drawable piece of a mesh, coloured by a texture, vertex colours or one colour.

    vertices : (n, 3) float
    faces : (m, 3) int
    vertex_colors : (n, 3) uint8 or None
    uv : (n, 2) float or None, texture coordinates with v = 0 at the image's bottom row
    texture : (h, w, 3) uint8 or None, row 0 = the top of the image
    tint : (3,) float in [0, 1], multiplies the texture; the colour when there is nothing else
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_colors: np.ndarray | None = None
    uv: np.ndarray | None = None
    texture: np.ndarray | None = None
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)

    @property
    def textured(self) -> bool:
        return self.texture is not None and self.uv is not None


_VOXEL_VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 in_origin;
in float in_dir;
in vec3 in_color;
out vec3 v_pos;
out vec3 v_normal;
out vec3 v_color;
out vec2 v_uv;
// face d of a voxel: corner OFFSET[d], spanned by U[d] and V[d], cross(U, V) = NORMAL[d]
const vec3 NORMAL[6] = vec3[6](vec3(1, 0, 0), vec3(-1, 0, 0), vec3(0, 1, 0),
                               vec3(0, -1, 0), vec3(0, 0, 1), vec3(0, 0, -1));
const vec3 OFFSET[6] = vec3[6](vec3(1, 0, 0), vec3(0), vec3(0, 1, 0),
                               vec3(0), vec3(0, 0, 1), vec3(0));
const vec3 U[6] = vec3[6](vec3(0, 1, 0), vec3(0, 0, 1), vec3(0, 0, 1),
                          vec3(1, 0, 0), vec3(1, 0, 0), vec3(0, 1, 0));
const vec3 V[6] = vec3[6](vec3(0, 0, 1), vec3(0, 1, 0), vec3(1, 0, 0),
                          vec3(0, 0, 1), vec3(0, 1, 0), vec3(1, 0, 0));
void main() {
    int d = int(in_dir + 0.5);
    float a = float(gl_VertexID & 1);
    float b = float(gl_VertexID >> 1);
    v_pos = in_origin + OFFSET[d] + a * U[d] + b * V[d];
    v_normal = NORMAL[d];
    v_color = in_color;
    v_uv = vec2(0.0);
    gl_Position = mvp * vec4(v_pos, 1.0);
}
"""

_MESH_VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 in_pos;
in vec3 in_normal;
in vec3 in_color;
in vec2 in_uv;
out vec3 v_pos;
out vec3 v_normal;
out vec3 v_color;
out vec2 v_uv;
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    v_color = in_color;
    v_uv = in_uv;
    gl_Position = mvp * vec4(in_pos, 1.0);
}
"""

_FRAGMENT = """
#version 330
uniform vec3 to_camera;
uniform vec3 key_light;
uniform vec3 fill_light;
uniform bool use_texture;
uniform sampler2D tex;
uniform vec3 tint;
uniform float edge_width;  // voxel units; 0 = no voxel edges
in vec3 v_pos;
in vec3 v_normal;
in vec3 v_color;
in vec2 v_uv;
out vec4 f_color;
void main() {
    vec3 albedo = use_texture ? texture(tex, v_uv).rgb * tint : v_color;
    vec3 n = normalize(v_normal);
    if (dot(n, to_camera) < 0.0) n = -n;  // two-sided
    if (edge_width > 0.0) {
        vec3 f = abs(fract(v_pos) - 0.5);  // 0.5 on the voxel planes
        vec3 in_plane = 1.0 - abs(n);
        float d = 0.5 - max(max(f.x * in_plane.x, f.y * in_plane.y), f.z * in_plane.z);
        float aa = fwidth(d);
        albedo *= mix(0.55, 1.0, smoothstep(edge_width - aa, edge_width + aa, d));
    }
    float light = 0.35 + 0.55 * max(dot(n, key_light), 0.0) + 0.2 * max(dot(n, fill_light), 0.0);
    f_color = vec4(albedo * light, 1.0);
}
"""


class _Renderer:
    """An EGL context with the two programs; one per process (see :func:`_renderer`)."""

    def __init__(self) -> None:
        try:
            import moderngl

            self.ctx = moderngl.create_standalone_context(require=330, backend="egl")
        except Exception as exc:  # moderngl raises plain Exception for a missing EGL
            raise RenderUnavailableError(
                "offscreen rendering needs OpenGL 3.3 through EGL (Debian packages libegl1 "
                f"libegl-mesa0 libgl1-mesa-dri libgbm1): {exc}"
            ) from exc
        self.moderngl = moderngl
        self.voxel_prog = self.ctx.program(vertex_shader=_VOXEL_VERTEX, fragment_shader=_FRAGMENT)
        self.mesh_prog = self.ctx.program(vertex_shader=_MESH_VERTEX, fragment_shader=_FRAGMENT)
        self.samples = min(4, self.ctx.max_samples)
        log.debug("EGL context: %s", self.ctx.info["GL_RENDERER"])


@functools.lru_cache(maxsize=1)
def _renderer() -> _Renderer:
    return _Renderer()


def _rotation(view: View) -> tuple[np.ndarray, np.ndarray]:
    """The camera's world-to-view rotation (3, 3) and its direction towards the camera (3,)."""
    # straight above or below has no "right"; stay just off it
    az, el = np.radians(view.azimuth), np.radians(np.clip(view.elevation, -89.9, 89.9))
    back = np.array([np.cos(el) * np.cos(az), np.sin(el), np.cos(el) * np.sin(az)])
    right = np.cross([0.0, 1.0, 0.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    return np.stack([right, up, back]), back


def _light(view: View, azimuth: float, elevation: float) -> np.ndarray:
    """A light direction (3,) at angles relative to the camera's azimuth."""
    az, el = np.radians(view.azimuth + azimuth), np.radians(elevation)
    return np.array([np.cos(el) * np.cos(az), np.sin(el), np.cos(el) * np.sin(az)])


def _mvp(lo: np.ndarray, hi: np.ndarray, size: tuple[int, int], view: View) -> np.ndarray:
    """Orthographic view-projection (4, 4) fitting the box ``[lo, hi]`` into the picture."""
    rot, _ = _rotation(view)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])], dtype=np.float64)
    cam = corners @ rot.T  # (8, 3) in view space, the camera looks along -z
    c_lo, c_hi = cam.min(axis=0), cam.max(axis=0)
    centre = (c_lo + c_hi) / 2
    half = np.maximum((c_hi - c_lo) / 2, 1e-6)
    aspect = size[0] / size[1]
    fill = max(1.0 - 2.0 * view.margin, 0.05)
    half_h = max(half[1], half[0] / aspect) / fill
    half_w = half_h * aspect
    depth = half[2] + 1.0
    proj = np.diag([1.0 / half_w, 1.0 / half_h, -1.0 / depth, 1.0])
    view_m = np.eye(4)
    view_m[:3, :3] = rot
    view_m[:3, 3] = -centre
    return proj @ view_m


def _to_image(data: bytes, size: tuple[int, int]) -> np.ndarray:
    """Framebuffer bytes (rows bottom-up) -> (height, width, 3) uint8 with row 0 at the top."""
    return np.flipud(np.frombuffer(data, np.uint8).reshape(size[1], size[0], 3)).copy()


def _draw(
    size: tuple[int, int],
    view: View,
    lo: np.ndarray,
    hi: np.ndarray,
    background: tuple[int, int, int],
    draw_calls: Callable[[_Renderer, Callable[..., None]], None],
) -> np.ndarray:
    """Set up a multisampled framebuffer, run ``draw_calls(r, set_uniforms)``, read it back."""
    width, height = int(size[0]), int(size[1])
    if width < 1 or height < 1:
        raise GridError(f"size: expected a positive width and height, got {size}")
    r = _renderer()
    ctx = r.ctx
    mvp = _mvp(np.asarray(lo, float), np.asarray(hi, float), (width, height), view)
    _, to_camera = _rotation(view)
    key, fill = _light(view, -50.0, 55.0), _light(view, 60.0, 10.0)

    def set_uniforms(prog, edge_width: float = 0.0, texture=None, tint=(1.0, 1.0, 1.0)) -> None:
        prog["mvp"].write(mvp.T.astype("f4").tobytes())  # column-major
        prog["to_camera"].value = tuple(to_camera)
        prog["key_light"].value = tuple(key)
        prog["fill_light"].value = tuple(fill)
        prog["edge_width"].value = float(edge_width)
        prog["use_texture"].value = texture is not None
        prog["tint"].value = tuple(float(t) for t in tint)
        if texture is not None:
            texture.use(0)
            prog["tex"].value = 0

    color_ms = ctx.renderbuffer((width, height), components=4, samples=r.samples)
    depth_ms = ctx.depth_renderbuffer((width, height), samples=r.samples)
    fbo_ms = ctx.framebuffer(color_attachments=[color_ms], depth_attachment=depth_ms)
    color = ctx.renderbuffer((width, height), components=4)
    fbo = ctx.framebuffer(color_attachments=[color])
    try:
        fbo_ms.use()
        ctx.enable(r.moderngl.DEPTH_TEST)
        ctx.disable(r.moderngl.CULL_FACE)
        fbo_ms.clear(*(c / 255 for c in background), 1.0, depth=1.0)
        draw_calls(r, set_uniforms)
        ctx.copy_framebuffer(dst=fbo, src=fbo_ms)
        data = fbo.read(components=3, alignment=1)
    finally:
        for obj in (fbo_ms, color_ms, depth_ms, fbo, color):
            obj.release()
    return _to_image(data, (width, height))


def exposed_faces(occupancy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The voxel faces that border empty space (outside the grid counts as empty).

    occupancy : (X, Y, Z) bool
    returns : voxels (f, 3) int64, the voxel of each face; directions (f,) uint8 in
    0..5 = +x, -x, +y, -y, +z, -z
    """
    occ = np.asarray(occupancy) != 0
    check_grid(occ, "occupancy")
    padded = np.pad(occ, 1)
    inner = (slice(1, -1),) * 3
    voxels, directions = [], []
    for axis in range(3):
        for sign_index, step in enumerate((1, -1)):
            neighbour = list(inner)
            neighbour[axis] = slice(1 + step, padded.shape[axis] - 1 + step)
            face = occ & ~padded[tuple(neighbour)]
            idx = np.argwhere(face)
            voxels.append(idx)
            directions.append(np.full(len(idx), 2 * axis + sign_index, np.uint8))
    return np.concatenate(voxels), np.concatenate(directions)


def render_voxels(
    occupancy: np.ndarray,
    colors: np.ndarray | None = None,
    size: tuple[int, int] = (512, 512),
    view: View = DEFAULT_VIEW,
    edges: bool | None = None,
    background: tuple[int, int, int] = BACKGROUND,
) -> np.ndarray:
    """A picture of a voxel grid's exposed faces.

    occupancy : (X, Y, Z) bool, [x, y, z] with y up
    colors : (X, Y, Z, 3) uint8 or None (then every voxel is ``VOXEL_COLOR``)
    size : (width, height) in pixels
    edges : darken voxel edges; default for grids of side <= ``EDGE_MAX_SIDE``
    returns : (height, width, 3) uint8, row 0 at the top
    """
    occ = np.asarray(occupancy) != 0
    check_grid(occ, "occupancy")
    if colors is not None and (colors.shape != (*occ.shape, 3) or colors.dtype != np.uint8):
        raise GridError(f"colors: expected uint8 {(*occ.shape, 3)}, got {colors.dtype} "
                        f"{colors.shape}")
    if not occ.any():
        raise GridError(f"render_voxels: expected an occupied voxel, got an empty {occ.shape} grid")
    if edges is None:
        edges = max(occ.shape) <= EDGE_MAX_SIDE
    voxels, directions = exposed_faces(occ)
    if colors is None:
        face_colors = np.broadcast_to(np.array(VOXEL_COLOR, np.uint8), (len(voxels), 3))
    else:
        face_colors = colors[voxels[:, 0], voxels[:, 1], voxels[:, 2]]
    # (f,) records of 20 bytes: origin 3 f4, direction f4, colour 3 u1, 1 pad
    record = np.dtype([("origin", "<f4", 3), ("dir", "<f4"), ("color", "u1", 3), ("pad", "u1")])
    instances = np.zeros(len(voxels), record)
    instances["origin"] = voxels
    instances["dir"] = directions
    instances["color"] = face_colors
    lo = voxels.min(axis=0)
    hi = voxels.max(axis=0) + 1

    def draw(r: _Renderer, set_uniforms) -> None:
        buf = r.ctx.buffer(instances.tobytes())
        vao = r.ctx.vertex_array(
            r.voxel_prog, [(buf, "3f4 1f4 3f1 1x /i", "in_origin", "in_dir", "in_color")]
        )
        try:
            set_uniforms(r.voxel_prog, edge_width=0.04 if edges else 0.0)
            vao.render(r.moderngl.TRIANGLE_STRIP, vertices=4, instances=len(instances))
        finally:
            vao.release()
            buf.release()

    return _draw(size, view, lo, hi, background, draw)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals.

    vertices : (n, 3) float, faces : (m, 3) int
    returns : (n, 3) float32, unit length (zero for unused vertices)
    """
    v = np.asarray(vertices, np.float64)
    tri = v[faces]  # (m, 3, 3)
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # (m, 3), length 2 area
    normals = np.zeros_like(v)
    for corner in range(3):
        for axis in range(3):
            normals[:, axis] += np.bincount(faces[:, corner], face_n[:, axis], minlength=len(v))
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return (normals / np.where(length > 0, length, 1.0)).astype(np.float32)


def render_parts(
    parts: list[MeshPart],
    size: tuple[int, int] = (512, 512),
    view: View = DEFAULT_VIEW,
    background: tuple[int, int, int] = BACKGROUND,
) -> np.ndarray:
    """A picture of mesh parts, each with its texture, vertex colours or tint.

    returns : (height, width, 3) uint8, row 0 at the top
    """
    parts = [p for p in parts if len(p.faces)]
    if not parts:
        raise GridError("render_parts: expected at least one triangle, got none")
    lo = np.min([p.vertices[np.unique(p.faces)].min(axis=0) for p in parts], axis=0)
    hi = np.max([p.vertices[np.unique(p.faces)].max(axis=0) for p in parts], axis=0)

    def draw(r: _Renderer, set_uniforms) -> None:
        for part in parts:
            n = len(part.vertices)
            columns = [np.asarray(part.vertices, np.float32),
                       vertex_normals(part.vertices, part.faces)]
            if part.textured:
                columns.append(np.asarray(part.uv, np.float32).reshape(n, 2))
                names, fmt = ("in_pos", "in_normal", "in_uv"), "3f4 3f4 2f4"
            else:
                if part.vertex_colors is not None:
                    rgb = np.asarray(part.vertex_colors, np.float32) / 255
                else:
                    rgb = np.broadcast_to(np.asarray(part.tint, np.float32), (n, 3))
                columns.append(rgb)
                names, fmt = ("in_pos", "in_normal", "in_color"), "3f4 3f4 3f4"
            vbo = r.ctx.buffer(np.ascontiguousarray(np.hstack(columns), np.float32).tobytes())
            ibo = r.ctx.buffer(np.ascontiguousarray(part.faces, np.uint32).tobytes())
            vao = r.ctx.vertex_array(r.mesh_prog, [(vbo, fmt, *names)], index_buffer=ibo)
            tex = None
            if part.textured:
                # GL's row 0 is v = 0, the image's bottom row
                image = np.ascontiguousarray(np.flipud(part.texture), np.uint8)
                tex = r.ctx.texture((image.shape[1], image.shape[0]), 3, image.tobytes(),
                                    alignment=1)
                tex.repeat_x = tex.repeat_y = True
            try:
                set_uniforms(r.mesh_prog, texture=tex, tint=part.tint)
                vao.render(r.moderngl.TRIANGLES)
            finally:
                for obj in (vao, vbo, ibo, tex):
                    if obj is not None:
                        obj.release()

    return _draw(size, view, lo, hi, background, draw)


def render_mesh(
    mesh: Mesh,
    size: tuple[int, int] = (512, 512),
    view: View = DEFAULT_VIEW,
    background: tuple[int, int, int] = BACKGROUND,
) -> np.ndarray:
    """A picture of a mesh with per-vertex colours (e.g. a detailized shape).

    returns : (height, width, 3) uint8, row 0 at the top
    """
    part = MeshPart(mesh.vertices, mesh.faces, vertex_colors=mesh.colors)
    return render_parts([part], size, view, background)


def render_style(style: StyleShape, size: tuple[int, int] = (512, 512),
                 view: View = DEFAULT_VIEW) -> np.ndarray:
    """A picture of a style shape in its colours: (height, width, 3) uint8."""
    return render_voxels(style.occupancy, style.colors, size, view)


def render_coarse(shape: CoarseShape, size: tuple[int, int] = (512, 512),
                  view: View = DEFAULT_VIEW) -> np.ndarray:
    """A picture of a coarse shape, voxel edges drawn: (height, width, 3) uint8."""
    return render_voxels(shape.occupancy, None, size, view)


def contact_sheet(images: list[np.ndarray], titles: list[str], columns: int = 4,
                  tile: int = 384) -> Image.Image:
    """The pictures, scaled to ``tile`` pixels wide, in a grid with a title under each."""
    images = [np.asarray(Image.fromarray(im).resize(
        (tile, round(im.shape[0] * tile / im.shape[1])), Image.LANCZOS)) for im in images]
    h, w = images[0].shape[:2]
    label = 28
    rows = -(-len(images) // columns)
    sheet = Image.new("RGB", (columns * w, rows * (h + label)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for i, (img, title) in enumerate(zip(images, titles, strict=True)):
        x, y = (i % columns) * w, (i // columns) * (h + label)
        sheet.paste(Image.fromarray(img), (x, y))
        draw.text((x + 10, y + h + 6), title, fill=(30, 30, 30))
    return sheet


def png_output(path: Path) -> Path:
    """``path`` checked as a PNG to write, its folder made (before any work goes into it)."""
    path = Path(path)
    check_suffix(path, (".png",))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise VoxelFileError(path, f"cannot write PNG: {exc}") from exc
    return path


def save_png(image: np.ndarray, path: Path) -> Path:
    """Write an (h, w, 3) uint8 picture as PNG, making the folder; returns ``path``."""
    path = png_output(path)
    try:
        Image.fromarray(np.asarray(image, np.uint8)).save(path, format="PNG")
    except OSError as exc:
        raise VoxelFileError(path, f"cannot write PNG: {exc}") from exc
    return path


def render_file(
    path: Path, size: tuple[int, int] = (512, 512), view: View = DEFAULT_VIEW
) -> np.ndarray:
    """A picture of any shape file: .vox / .binvox / coarse or style .npz, or a mesh file.

    returns : (height, width, 3) uint8
    """
    from shaddr_core.formats import COARSE_SUFFIXES, load_coarse
    from shaddr_core.formats.npz import load_style
    from shaddr_core.import_style import MESH_SUFFIXES, load_mesh_parts

    path = Path(path)
    check_suffix(path, (*COARSE_SUFFIXES, *MESH_SUFFIXES))
    suffix = path.suffix.lower()
    if suffix in MESH_SUFFIXES:
        return render_parts(load_mesh_parts(path), size, view)
    if suffix == ".npz" and _is_style_npz(path):
        return render_style(load_style(path), size, view)
    return render_coarse(load_coarse(path), size, view)


def _is_style_npz(path: Path) -> bool:
    """Whether an .npz says it is a style shape (anything unreadable: no, and load_coarse
    then names the problem)."""
    from shaddr_core.formats.npz import STYLE_FORMAT

    try:
        with np.load(path, allow_pickle=False) as archive:
            return "format" in archive.files and str(archive["format"]) == STYLE_FORMAT
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error):
        return False


def show(path: Path, output: Path, size: tuple[int, int] = (512, 512),
         view: View = DEFAULT_VIEW) -> Path:
    """``shaddr-core show``: render ``path`` to the PNG ``output``; returns ``output``."""
    png_output(output)
    image = render_file(path, size, view)
    log.info("rendered %s -> %s (%dx%d)", path, output, size[0], size[1])
    return save_png(image, output)
