"""Mesh import: texture and vertex colours on the right faces, robust filling, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image
from trimesh.visual.material import SimpleMaterial

from shaddr_core import import_style as imp
from shaddr_core.cli import main
from shaddr_core.errors import ShaddrError, VoxelFileError
from shaddr_core.formats.npz import load_style
from shaddr_core.style_library import list_styles
from shaddr_core.voxels import bounding_box

RES = 32
# (axis, sign) of each box face -> its colour, all distinct
FACE_COLORS = {
    (0, 1): (220, 30, 30), (0, -1): (30, 200, 30), (1, 1): (30, 30, 220),
    (1, -1): (230, 220, 30), (2, 1): (220, 30, 220), (2, -1): (30, 210, 220),
}
EXTENT = (2.0, 1.0, 1.5)


def _face_quads(extent=EXTENT):
    """Per face: its 4 corners (4, 3) and their (a, b) in [0, 1]^2 across the face."""
    half = np.asarray(extent) / 2
    for axis, sign in FACE_COLORS:
        u_ax, v_ax = (a for a in range(3) if a != axis)
        corners, ab = [], []
        for a, b in ((0, 0), (1, 0), (1, 1), (0, 1)):
            p = np.zeros(3)
            p[axis], p[u_ax], p[v_ax] = sign * half[axis], (2 * a - 1) * half[u_ax], \
                (2 * b - 1) * half[v_ax]
            corners.append(p)
            ab.append((a, b))
        yield np.array(corners), np.array(ab, float)


def textured_box() -> trimesh.Trimesh:
    """A box whose six faces map to six differently coloured cells of a 3 x 2 texture atlas
    (UVs inset from the cell borders; a flipped u or v lands on another face's colour)."""
    atlas = np.zeros((64, 96, 3), np.uint8)
    vertices, uv, faces = [], [], []
    for n, ((corners, ab), color) in enumerate(zip(_face_quads(), FACE_COLORS.values(),
                                                   strict=True)):
        col, row = n % 3, n // 3
        atlas[row * 32:(row + 1) * 32, col * 32:(col + 1) * 32] = color
        base = len(vertices)
        vertices += list(corners)
        # image row 0 is the top, v = 1
        uv += [((col + 0.2 + 0.6 * a) / 3, 1 - (row + 0.2 + 0.6 * b) / 2) for a, b in ab]
        faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    mesh = trimesh.Trimesh(np.array(vertices), np.array(faces), process=False)
    material = SimpleMaterial(image=Image.fromarray(atlas), diffuse=(255, 255, 255, 255))
    mesh.visual = trimesh.visual.TextureVisuals(uv=np.array(uv), material=material)
    return mesh


def vertex_colored_box(skip_bottom: bool = False) -> trimesh.Trimesh:
    """The same box with the face colours as vertex colours (4 own vertices per face)."""
    vertices, colors, faces = [], [], []
    for (corners, _), (key, color) in zip(_face_quads(), FACE_COLORS.items(), strict=True):
        if skip_bottom and key == (1, -1):
            continue
        base = len(vertices)
        vertices += list(corners)
        colors += [(*color, 255)] * 4
        faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return trimesh.Trimesh(np.array(vertices), np.array(faces), vertex_colors=np.array(colors),
                           process=False)


def assert_face_colors(occupancy: np.ndarray, colors: np.ndarray) -> None:
    """Every surface voxel inside each face of the box (edges excluded) has that face's colour."""
    lo, hi = bounding_box(occupancy)
    for (axis, sign), color in FACE_COLORS.items():
        index = [slice(lo[a] + 1, hi[a] - 1) for a in range(3)]
        index[axis] = hi[axis] - 1 if sign > 0 else lo[axis]
        face = colors[tuple(index)].reshape(-1, 3)
        assert len(face) > 20
        np.testing.assert_array_equal(face, np.broadcast_to(color, face.shape),
                                      err_msg=f"face {axis} {sign}")


def assert_filled_box(occupancy: np.ndarray) -> None:
    lo, hi = bounding_box(occupancy)
    assert occupancy[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]].all()
    assert occupancy.sum() == np.prod(hi - lo)
    # normalised: largest side fills the grid less the margin, centred in x / z, on the ground
    side = hi - lo
    assert side[0] == RES - 2 * max(1, RES // 32)
    np.testing.assert_allclose(side / side[0], np.array(EXTENT) / EXTENT[0], atol=2.5 / side[0])
    assert lo[1] == 0
    assert abs((lo[0] + hi[0]) / 2 - RES / 2) <= 0.5 and abs((lo[2] + hi[2]) / 2 - RES / 2) <= 0.5


@pytest.mark.parametrize("suffix", [".obj", ".glb"])
def test_textured_box_gets_each_face_texture_colour(tmp_path, suffix):
    path = tmp_path / f"box{suffix}"
    textured_box().export(path)
    if suffix == ".obj":
        assert list(tmp_path.glob("*.mtl")) and list(tmp_path.glob("*.png"))
    parts = imp.load_mesh_parts(path)
    assert any(p.textured for p in parts)
    style = imp.mesh_to_style(path, "box", RES)
    assert style.occupancy.shape == (RES,) * 3
    assert_filled_box(style.occupancy)
    assert_face_colors(style.occupancy, style.colors)


def test_gltf_base_color_factor_multiplies_the_texture(tmp_path):
    mesh = textured_box()
    material = mesh.visual.material.to_pbr()
    material.baseColorFactor = [0.5, 1.0, 1.0, 1.0]
    mesh.visual.material = material
    mesh.export(tmp_path / "half_red.glb")
    style = imp.mesh_to_style(tmp_path / "half_red.glb", "box", RES)
    lo, hi = bounding_box(style.occupancy)
    top = style.colors[(lo[0] + hi[0]) // 2, hi[1] - 1, (lo[2] + hi[2]) // 2]
    np.testing.assert_allclose(top, [15, 30, 220], atol=1)  # (30, 30, 220) with red halved


def test_ply_vertex_colours(tmp_path):
    path = tmp_path / "box.ply"
    vertex_colored_box().export(path)
    style = imp.mesh_to_style(path, "box", RES)
    assert_filled_box(style.occupancy)
    assert_face_colors(style.occupancy, style.colors)


def test_vertex_colours_are_interpolated(tmp_path):
    # a slab whose corners are black at x = -1 and white at x = 1: the grey grows with x
    mesh = trimesh.creation.box(bounds=[[-1, 0, 0], [1, 1, 0.2]])
    grey = np.where(mesh.vertices[:, 0] > 0, 255, 0).astype(np.uint8)
    mesh.visual = trimesh.visual.ColorVisuals(
        mesh, vertex_colors=np.c_[grey, grey, grey, np.full_like(grey, 255)])
    mesh.export(tmp_path / "ramp.ply")
    style = imp.mesh_to_style(tmp_path / "ramp.ply", "ramp", RES)
    lo, hi = bounding_box(style.occupancy)
    row = style.colors[lo[0]:hi[0], hi[1] - 1, (lo[2] + hi[2]) // 2].astype(int)  # the top
    assert (row == row[:, :1]).all()  # grey
    assert row[0, 0] < 20 and row[-1, 0] > 235
    assert np.all(np.diff(row[:, 0]) >= 0) and len(np.unique(row[:, 0])) > 10


def test_open_bottom_is_closed_by_the_ground(tmp_path):
    path = tmp_path / "open.ply"
    vertex_colored_box(skip_bottom=True).export(path)
    occupancy, _ = imp.voxelize_parts(imp.load_mesh_parts(path), RES)
    assert_filled_box(occupancy)


def test_intersecting_walls_keep_their_courtyard_empty(tmp_path):
    walls = [trimesh.creation.box(bounds=b) for b in (
        [[0, 0, 0], [4, 1, 1]], [[0, 0, 3], [4, 1, 4]], [[0, 0, 0], [1, 1, 4]],
        [[3, 0, 0], [4, 1, 4]])]  # a square ring of four overlapping boxes
    path = tmp_path / "ring.glb"
    trimesh.Scene(walls).export(path)
    occupancy, _ = imp.voxelize_parts(imp.load_mesh_parts(path), RES)
    lo, hi = bounding_box(occupancy)
    mid = (lo + hi) // 2
    assert not occupancy[mid[0], lo[1]:hi[1], mid[2]].any()  # courtyard open to the sky
    wall = hi[0] - lo[0]
    assert occupancy[lo[0] + 1:lo[0] + wall // 4 - 1, lo[1]:hi[1], mid[2]].all()  # solid walls


@pytest.mark.parametrize("close_gaps, filled", [(0, False), (1, True)])
def test_fill_interior_seals_a_one_voxel_hole(close_gaps, filled):
    shell = np.zeros((16, 16, 16), bool)
    shell[3:13, 3:13, 3:13] = True
    shell[4:12, 4:12, 4:12] = False
    shell[8, 8, 3] = False  # a hole in the -z wall
    solid = imp.fill_interior(shell, close_gaps)
    inside = solid[4:12, 4:12, 4:12]
    assert inside.all() if filled else not inside.any()
    assert not solid[:3].any() and not solid[:, 13:].any()  # the outside stays empty
    assert (solid >= shell).all()


def test_z_up_mesh_is_stood_upright(tmp_path):
    path = tmp_path / "tower.ply"
    trimesh.creation.box(extents=(1.0, 1.0, 4.0)).export(path)  # tall along z
    occupancy, _ = imp.voxelize_parts(imp.load_mesh_parts(path), RES, up="z")
    side = np.subtract(*bounding_box(occupancy)[::-1])
    assert side[1] > 3 * side[0] and side[1] > 3 * side[2]


@pytest.mark.parametrize("name, data", [
    ("broken.glb", b"glTF" + bytes(range(40))),
    ("broken.ply", b"ply\nformat nonsense\n"),
    ("broken.obj", b"this is not a mesh\n"),
])
def test_corrupt_file_names_the_file(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(VoxelFileError) as info:
        imp.load_mesh_parts(path)
    assert str(path) in str(info.value)


def test_unsupported_and_missing_files(tmp_path):
    fbx = tmp_path / "model.fbx"
    fbx.write_bytes(b"x")
    with pytest.raises(VoxelFileError, match="unsupported") as info:
        imp.load_mesh_parts(fbx)
    assert str(fbx) in str(info.value)
    with pytest.raises(VoxelFileError, match="no such file"):
        imp.load_mesh_parts(tmp_path / "missing.glb")


def test_gltf_without_its_buffer_names_the_missing_file(tmp_path):
    files = trimesh.creation.box().export(file_type="gltf")
    gltf = tmp_path / "model.gltf"
    gltf.write_bytes(files["model.gltf"])
    missing = next(name for name in files if name.endswith(".bin"))
    with pytest.raises(VoxelFileError, match=f"missing: {missing}") as info:
        imp.load_mesh_parts(gltf)
    assert str(gltf) in str(info.value)


def test_import_style_command_saves_a_user_style(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SHADDR_HOME", str(tmp_path / "home"))
    mesh = tmp_path / "box.glb"
    textured_box().export(mesh)
    argv = ["import-style", str(mesh), "--category", "building", "--name", "my_box",
            "--resolution", str(RES)]
    assert main(argv) == 0
    entry = next(s for s in list_styles("building") if s.name == "my_box")
    assert not entry.bundled and entry.path.is_file() and entry.preview is not None
    assert Image.open(entry.preview).size == (512, 512)
    style = load_style(entry.path)
    assert style.name == "my_box" and style.meta["source"] == "box.glb"
    assert_face_colors(style.occupancy, style.colors)
    # the same name again needs --force
    assert main(argv) == 1
    assert "already exists" in capsys.readouterr().err
    assert main([*argv, "--force"]) == 0


def test_bad_style_name(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADDR_HOME", str(tmp_path))
    for name in ("", "../escape", "a b", ".hidden"):
        with pytest.raises(ShaddrError, match="style name"):
            imp.import_style(tmp_path / "x.glb", "building", name, RES)


def test_bad_settings_and_degenerate_meshes_are_named(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADDR_HOME", str(tmp_path / "home"))
    mesh = tmp_path / "box.glb"
    textured_box().export(mesh)
    with pytest.raises(ShaddrError, match="resolution: expected at least 8, got 0"):
        imp.import_style(mesh, "building", "zero", resolution=0)  # not the default 256
    with pytest.raises(ShaddrError, match="close gaps: expected 0 or more"):
        imp.import_style(mesh, "building", "gaps", RES, close_gaps=-1)
    point = tmp_path / "point.obj"
    point.write_text("v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n")
    with pytest.raises(VoxelFileError, match="nonzero extent") as info:
        imp.import_style(point, "building", "point", RES)
    assert "point.obj" in str(info.value)
    assert not {s.name for s in list_styles("building")} & {"zero", "gaps", "point"}
