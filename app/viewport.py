"""GL drawing of the 3D panes with moderngl: coarse voxels, ground grid, brush, detailed mesh.

One :class:`Viewport` owns every GL object it makes (programs, buffers, vertex arrays) and
frees them in :meth:`Viewport.release`; it needs a current GL 3.3 context and touches nothing
else. Buffers are rebuilt only when their content changes (an edit, a new result).
"""

from __future__ import annotations

import moderngl
import numpy as np

from app.camera import OrbitCamera, gl_bytes
from app.editor import Box
from app.layout import Rect
from app.meshes import STYLE_TINTS, box_edges, box_triangles, exposed_faces, ground_grid
from shaddr_core.shapes import Mesh

BACKGROUND = (0.16, 0.17, 0.19)
VOXEL_COLOR = (0.78, 0.74, 0.68)
GROUND_COLOR = (0.22, 0.235, 0.26)
GRID_COLOR = (0.36, 0.38, 0.42)
ADD_COLOR = (0.30, 0.85, 0.45)
REMOVE_COLOR = (0.95, 0.35, 0.30)


def brush_color(mode: str, style: int) -> tuple[float, float, float]:
    """The highlight colour of a brush: green adds, red removes, a paint brush has the tint
    of the style it paints."""
    if mode == "paint":
        return tuple(float(c) for c in STYLE_TINTS[style % len(STYLE_TINTS)])
    return ADD_COLOR if mode == "add" else REMOVE_COLOR

_LIGHT = np.array([0.55, 0.75, 0.3])  # the two walls the home view sees differ
_LIGHT = tuple(_LIGHT / np.linalg.norm(_LIGHT))

_VOXEL_VS = """
#version 330
uniform mat4 mvp;
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in vec3 in_tint;
out vec3 v_normal;
out vec2 v_uv;
out vec3 v_tint;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_normal = in_normal;
    v_uv = in_uv;
    v_tint = in_tint;
}
"""
_VOXEL_FS = """
#version 330
uniform vec3 color;
uniform vec3 light;
uniform float alpha;
uniform float edge_strength;
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_tint;
out vec4 f_color;
void main() {
    float diffuse = max(dot(normalize(v_normal), light), 0.0);
    float sky = 0.5 + 0.5 * v_normal.y;
    vec3 shade = color * v_tint * (0.35 + 0.15 * sky + 0.55 * diffuse);
    // darken a thin band at the border of each voxel face: the voxel grid stays readable
    vec2 d = min(v_uv, 1.0 - v_uv) / max(fwidth(v_uv), vec2(1e-5));
    float edge = 1.0 - clamp(min(d.x, d.y) - 0.5, 0.0, 1.0);
    f_color = vec4(shade * (1.0 - edge_strength * edge), alpha);
}
"""
_LINE_VS = """
#version 330
uniform mat4 mvp;
in vec3 in_pos;
void main() { gl_Position = mvp * vec4(in_pos, 1.0); }
"""
_LINE_FS = """
#version 330
uniform vec4 color;
out vec4 f_color;
void main() { f_color = color; }
"""
_DETAIL_VS = """
#version 330
uniform mat4 mvp;
uniform float scale;
in vec3 in_pos;
in vec3 in_color;
out vec3 v_pos;
out vec3 v_color;
void main() {
    v_pos = in_pos * scale;
    v_color = in_color;
    gl_Position = mvp * vec4(v_pos, 1.0);
}
"""
_DETAIL_FS = """
#version 330
uniform vec3 light;
in vec3 v_pos;
in vec3 v_color;
out vec4 f_color;
void main() {
    // flat shading from screen-space derivatives: no normals to compute or upload
    vec3 n = normalize(cross(dFdx(v_pos), dFdy(v_pos)));
    float diffuse = abs(dot(n, light));
    float sky = 0.5 + 0.5 * abs(n.y);
    f_color = vec4(v_color * (0.40 + 0.15 * sky + 0.50 * diffuse), 1.0);
}
"""


_BLIT_VS = """
#version 330
in vec2 in_pos;
out vec2 v_uv;
void main() {
    v_uv = in_pos * 0.5 + 0.5;
    gl_Position = vec4(in_pos, 0.0, 1.0);
}
"""
_BLIT_FS = """
#version 330
uniform sampler2D image;
in vec2 v_uv;
out vec4 f_color;
void main() { f_color = texture(image, v_uv); }
"""


class _Drawable:
    """A vertex buffer and its vertex array, replaced whole when the data changes."""

    def __init__(self, ctx: moderngl.Context, program: moderngl.Program, layout: str,
                 attrs: tuple[str, ...]) -> None:
        self.ctx, self.program, self.layout, self.attrs = ctx, program, layout, attrs
        self.vbo: moderngl.Buffer | None = None
        self.ibo: moderngl.Buffer | None = None
        self.cbo: moderngl.Buffer | None = None
        self.vao: moderngl.VertexArray | None = None

    def release(self) -> None:
        for obj in (self.vao, self.vbo, self.cbo, self.ibo):
            if obj is not None:
                obj.release()
        self.vao = self.vbo = self.cbo = self.ibo = None

    def set(self, data: np.ndarray) -> None:
        """Interleaved float32 rows matching ``layout``."""
        self.release()
        if len(data):
            self.vbo = self.ctx.buffer(np.ascontiguousarray(data, np.float32).tobytes())
            self.vao = self.ctx.vertex_array(self.program, [(self.vbo, self.layout, *self.attrs)])

    def set_mesh(self, vertices: np.ndarray, colors: np.ndarray, faces: np.ndarray) -> None:
        """Separate position (3f) and colour (3 normalised bytes) buffers plus an index buffer."""
        self.release()
        if len(faces):
            self.vbo = self.ctx.buffer(np.ascontiguousarray(vertices, np.float32).tobytes())
            self.cbo = self.ctx.buffer(np.ascontiguousarray(colors, np.uint8).tobytes())
            self.ibo = self.ctx.buffer(np.ascontiguousarray(faces, np.int32).tobytes())
            self.vao = self.ctx.vertex_array(
                self.program, [(self.vbo, "3f", "in_pos"), (self.cbo, "3f1", "in_color")],
                index_buffer=self.ibo, index_element_size=4)

    def render(self, mode: int = moderngl.TRIANGLES) -> None:
        if self.vao is not None:
            self.vao.render(mode)


class Viewport:
    """Draws the coarse pane and the detailed pane of one category's grid.

    k : the coarse grid side; upsample : fine side / coarse side (mesh units -> world units)
    """

    def __init__(self, ctx: moderngl.Context, k: int, upsample: int) -> None:
        self.ctx, self.k, self.upsample = ctx, k, upsample
        self.voxel_prog = ctx.program(vertex_shader=_VOXEL_VS, fragment_shader=_VOXEL_FS)
        self.line_prog = ctx.program(vertex_shader=_LINE_VS, fragment_shader=_LINE_FS)
        self.detail_prog = ctx.program(vertex_shader=_DETAIL_VS, fragment_shader=_DETAIL_FS)
        voxel = (self.voxel_prog, "3f 3f 2f 3f", ("in_pos", "in_normal", "in_uv", "in_tint"))
        self.voxels = _Drawable(ctx, *voxel)
        self.brush = _Drawable(ctx, *voxel)
        self.ground = _Drawable(ctx, *voxel)
        self.grid_lines = _Drawable(ctx, self.line_prog, "3f", ("in_pos",))
        self.brush_lines = _Drawable(ctx, self.line_prog, "3f", ("in_pos",))
        self.detail = _Drawable(ctx, self.detail_prog, "", ())
        self.detail_preview = _Drawable(ctx, self.detail_prog, "", ())
        self.ground.set(box_triangles([((0, -0.2, 0), (k, 0, k))], inset=0.0))
        self.grid_lines.set(ground_grid(k) + np.float32([0.0, 0.002, 0.0]))
        self.triangles = 0
        self._brush_boxes: list[Box] = []
        # the detailed pane is drawn into its own framebuffer and only copied to the screen
        # while neither the camera nor the mesh changed: brush hovers and strokes then cost
        # the coarse pane alone (software GL draws a 200 k-triangle mesh in ~50 ms)
        self.blit_prog = ctx.program(vertex_shader=_BLIT_VS, fragment_shader=_BLIT_FS)
        self.blit_quad = _Drawable(ctx, self.blit_prog, "2f", ("in_pos",))
        self.blit_quad.set(np.array([(-1, -1), (1, -1), (-1, 1), (1, 1)], np.float32))
        self._fbo: moderngl.Framebuffer | None = None
        self._fbo_parts: tuple = ()
        self._detail_key: tuple | None = None
        self._mesh_version = 0

    def release(self) -> None:
        """Free every GL object this viewport made."""
        for d in (self.voxels, self.brush, self.ground, self.grid_lines, self.brush_lines,
                  self.detail, self.detail_preview, self.blit_quad):
            d.release()
        self._release_fbo()
        for prog in (self.voxel_prog, self.line_prog, self.detail_prog, self.blit_prog):
            prog.release()

    def _release_fbo(self) -> None:
        for obj in (self._fbo, *self._fbo_parts):
            if obj is not None:
                obj.release()
        self._fbo, self._fbo_parts, self._detail_key = None, (), None

    def _detail_target(self, size: tuple[int, int]) -> moderngl.Framebuffer:
        """The offscreen framebuffer of the detailed pane, remade when the pane's size changes."""
        if self._fbo is None or self._fbo.size != size:
            self._release_fbo()
            color = self.ctx.texture(size, 4)
            depth = self.ctx.depth_renderbuffer(size)
            self._fbo = self.ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
            self._fbo_parts = (color, depth)
        return self._fbo

    # --- content ----------------------------------------------------------------------
    def set_grid(self, grid: np.ndarray, tints: np.ndarray | None = None) -> None:
        """grid : (k, k, k) bool, the coarse shape to draw; tints : (k, k, k, 3) per voxel
        (each voxel's style, ``meshes.style_tints``)."""
        self.voxels.set(exposed_faces(grid, tints))

    def set_brush(self, boxes: list[Box]) -> None:
        """The footprint to highlight (empty list: none)."""
        if boxes == self._brush_boxes:
            return
        self._brush_boxes = list(boxes)
        self.brush.set(box_triangles(boxes))
        self.brush_lines.set(box_edges(boxes))

    def set_mesh(self, mesh: Mesh | None, preview: Mesh | None = None) -> None:
        """The detailed result in mesh units, and an optional lighter copy to draw in motion."""
        if mesh is None:
            self._mesh_version += 1
            self.detail.release()
            self.detail_preview.release()
            self.triangles = 0
            return
        self._mesh_version += 1
        self.detail.set_mesh(mesh.vertices, mesh.colors, mesh.faces)
        self.triangles = len(mesh.faces)
        if preview is None:
            self.detail_preview.release()
        else:
            self.detail_preview.set_mesh(preview.vertices, preview.colors, preview.faces)

    # --- drawing ----------------------------------------------------------------------
    def _begin(self, rect: Rect, window_height: int, scale: float) -> float:
        """Viewport for a pane in window pixels, cleared; returns the pane's aspect ratio."""
        x, y, w, h = (int(round(v * scale)) for v in rect)
        fb_y = int(round(window_height * scale)) - y - h
        self.ctx.viewport = (x, fb_y, w, h)
        self.ctx.clear(*BACKGROUND, 1.0, depth=1.0, viewport=(x, fb_y, w, h))
        return w / max(h, 1)

    def _draw_ground(self, mvp: bytes) -> None:
        """Depth-tested, unculled drawing with the ground plane first (both panes)."""
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.CULL_FACE)
        self.voxel_prog["mvp"].write(mvp)
        self.voxel_prog["light"].value = _LIGHT
        self.voxel_prog["alpha"].value = 1.0
        self.voxel_prog["edge_strength"].value = 0.0
        self.voxel_prog["color"].value = GROUND_COLOR
        self.ground.render()

    def draw_coarse(self, rect: Rect, window_height: int, camera: OrbitCamera,
                    brush: tuple[float, float, float], scale: float = 1.0) -> None:
        """The coarse pane: ground, grid lines, shaded voxels, the brush highlight."""
        aspect = self._begin(rect, window_height, scale)
        mvp = gl_bytes(camera.projection_matrix(aspect) @ camera.view_matrix())
        ctx = self.ctx
        self._draw_ground(mvp)
        self.line_prog["mvp"].write(mvp)
        self.line_prog["color"].value = (*GRID_COLOR, 1.0)
        self.grid_lines.render(moderngl.LINES)
        self.voxel_prog["color"].value = VOXEL_COLOR
        self.voxel_prog["edge_strength"].value = 0.35
        self.voxels.render()
        if self._brush_boxes:
            color = brush
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
            ctx.depth_mask = False
            self.voxel_prog["color"].value = color
            self.voxel_prog["alpha"].value = 0.4
            self.voxel_prog["edge_strength"].value = 0.0
            self.brush.render()
            ctx.disable(moderngl.DEPTH_TEST)
            self.line_prog["color"].value = (*color, 0.9)
            self.brush_lines.render(moderngl.LINES)
            ctx.depth_mask = True
            ctx.disable(moderngl.BLEND)
        self._end()

    def draw_detail(self, rect: Rect, window_height: int, camera: OrbitCamera,
                    moving: bool = False, scale: float = 1.0) -> None:
        """The detailed pane: the ground and the latest detailed mesh (lighter while moving).

        Redrawn only when the camera, the mesh or the pane changed; else the last picture is
        copied back.
        """
        x, y, w, h = (int(round(v * scale)) for v in rect)
        fb_y = int(round(window_height * scale)) - y - h
        screen = self.ctx.fbo
        key = (w, h, *camera.target, camera.yaw, camera.pitch, camera.distance, camera.fov_y,
               self._mesh_version, moving)
        target = self._detail_target((max(w, 1), max(h, 1)))
        if key != self._detail_key:
            target.use()
            self._draw_detail_scene(target, camera, moving)
            self._detail_key = key
            screen.use()
        self.ctx.viewport = (x, fb_y, w, h)
        self._fbo_parts[0].use(0)
        self.blit_quad.render(moderngl.TRIANGLE_STRIP)

    def _draw_detail_scene(self, target: moderngl.Framebuffer, camera: OrbitCamera,
                           moving: bool) -> None:
        w, h = target.size
        self.ctx.viewport = (0, 0, w, h)
        target.clear(*BACKGROUND, 1.0, depth=1.0)
        mvp = gl_bytes(camera.projection_matrix(w / h) @ camera.view_matrix())
        self._draw_ground(mvp)
        self.detail_prog["mvp"].write(mvp)
        self.detail_prog["scale"].value = 1.0 / self.upsample
        self.detail_prog["light"].value = _LIGHT
        mesh = self.detail_preview if moving and self.detail_preview.vao else self.detail
        mesh.render()
        self._end()

    def _end(self) -> None:
        self.ctx.disable(moderngl.DEPTH_TEST)
