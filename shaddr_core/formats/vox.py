"""MagicaVoxel ``.vox`` files: read the first model, write one model with a palette.

File layout (little-endian): ``"VOX "``, int32 version (150 or 200), then a MAIN chunk whose
children are SIZE / XYZI pairs (one per model, optionally preceded by PACK), an RGBA palette,
and chunks this program does not need (nTRN, nGRP, nSHP, MATL, MATT, LAYR, rOBJ, rCAM, NOTE,
IMAP, ...), which are skipped. A chunk is: 4-byte id, int32 content size, int32 children size,
content, children.

Axes: ``.vox`` is z up, our grids are ``[x, y, z]`` with y up. Both are right-handed, so the
conversion is the rotation glTF exporters use for z-up scenes:
``ours[x, y, z] = vox[x, Y - 1 - z, y]`` where ``Y`` is the .vox model's y size, i.e.
ours_x = vox_x, ours_y = vox_z, ours_z = (Y - 1) - vox_y. Writing applies the inverse.

Palette and labels: a voxel stores a palette index 1..255 (0 is empty). ``RGBA`` entry ``i``
(0-based) is the colour of index ``i + 1``. The style label of a voxel (CoarseShape.labels) is
``palette index - 1``: index 1 = style 0, index 2 = style 1, and so on. Without an RGBA chunk
the file uses MagicaVoxel's default palette, rebuilt here by ``default_palette``.
"""

from __future__ import annotations

import colorsys
import logging
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shaddr_core.errors import GridError, VoxelFileError
from shaddr_core.formats.files import read_bytes, write_bytes

log = logging.getLogger(__name__)

MAGIC = b"VOX "
KNOWN_VERSIONS = (150, 200)
MAX_SIDE = 256
"""Voxel coordinates are single bytes."""


@dataclass
class VoxModel:
    """One .vox model in our convention.

    palette_index : (X, Y, Z) uint8, [x, y, z] y up; 0 where empty
    palette : (256, 4) uint8 RGBA; ``palette[i]`` is the colour of index i (``palette[0]`` unused)
    """

    palette_index: np.ndarray
    palette: np.ndarray

    @property
    def occupancy(self) -> np.ndarray:
        """(X, Y, Z) bool"""
        return self.palette_index > 0

    @property
    def labels(self) -> np.ndarray:
        """(X, Y, Z) uint8, palette index - 1 where occupied, 0 where empty"""
        return np.where(self.palette_index > 0, self.palette_index - 1, 0).astype(np.uint8)

    @property
    def colors(self) -> np.ndarray:
        """(X, Y, Z, 3) uint8, the RGB of each voxel's palette entry (palette[0] where empty)"""
        return self.palette[self.palette_index, :3]


def default_palette() -> np.ndarray:
    """MagicaVoxel's built-in palette, used by files without an RGBA chunk.

    returns : (256, 4) uint8 RGBA, indexed by palette index (entry 0 transparent black):
    1..215 the 6^3 colour cube (values ff, cc, 99, 66, 33, 00; blue fastest, black left out),
    then ten-step ramps of red, green, blue and grey (ee, dd, bb, aa, 88, 77, 55, 44, 22, 11).
    """
    levels = np.array([0xFF, 0xCC, 0x99, 0x66, 0x33, 0x00], np.uint8)
    cube = np.stack(np.meshgrid(levels, levels, levels, indexing="ij"), axis=-1).reshape(-1, 3)
    ramp = np.array([0xEE, 0xDD, 0xBB, 0xAA, 0x88, 0x77, 0x55, 0x44, 0x22, 0x11], np.uint8)
    ramps = []
    for channels in ((0,), (1,), (2,), (0, 1, 2)):
        rgb = np.zeros((len(ramp), 3), np.uint8)
        rgb[:, list(channels)] = ramp[:, None]
        ramps.append(rgb)
    rgb = np.concatenate([np.zeros((1, 3), np.uint8), cube[:-1], *ramps])  # (256, 3)
    alpha = np.full((256, 1), 255, np.uint8)
    alpha[0] = 0
    return np.concatenate([rgb, alpha], axis=1)


def style_palette() -> np.ndarray:
    """The palette we write: well-separated hues, so each style label has its own colour.

    returns : (256, 4) uint8 RGBA; entry ``label + 1`` is the colour of style ``label``
    """
    palette = np.zeros((256, 4), np.uint8)
    for label in range(255):
        hue = (label * 0.618034) % 1.0  # golden-ratio steps keep neighbours apart
        value = 0.9 - 0.25 * ((label // 8) % 2)
        rgb = colorsys.hsv_to_rgb(hue, 0.6, value)
        palette[label + 1, :3] = np.round(np.array(rgb) * 255)
        palette[label + 1, 3] = 255
    return palette


def vox_to_grid(index_vox: np.ndarray) -> np.ndarray:
    """(X, Y, Z) in .vox axes (z up) -> (X, Z, Y) in ours (y up); any dtype."""
    return np.flip(index_vox, axis=1).transpose(0, 2, 1)


def grid_to_vox(grid: np.ndarray) -> np.ndarray:
    """(X, Y, Z) in our axes (y up) -> (X, Z, Y) in .vox axes (z up); inverse of vox_to_grid."""
    return np.flip(grid.transpose(0, 2, 1), axis=1)


def _chunks(data: bytes, start: int, end: int, path: Path):
    """Yield (id, content) of the chunks between ``start`` and ``end``; children are skipped."""
    pos = start
    while pos < end:
        if end - pos < 12:
            raise VoxelFileError(path, f"truncated: chunk header at byte {pos} is cut off")
        cid, n_content, n_children = struct.unpack_from("<4sii", data, pos)
        if n_content < 0 or n_children < 0 or pos + 12 + n_content + n_children > end:
            raise VoxelFileError(
                path, f"truncated or corrupt: chunk {cid!r} at byte {pos} runs past the end"
            )
        yield cid, data[pos + 12 : pos + 12 + n_content]
        pos += 12 + n_content + n_children


def parse_vox(data: bytes, path: Path) -> VoxModel:
    """A .vox file's bytes -> its first model (``path`` only names the file in errors)."""
    if data[:4] != MAGIC:
        raise VoxelFileError(path, f"not a MagicaVoxel file: starts with {data[:4]!r}, not 'VOX '")
    if len(data) < 20:
        raise VoxelFileError(path, f"truncated: {len(data)} bytes, too short for a MAIN chunk")
    (version,) = struct.unpack_from("<i", data, 4)
    if version not in KNOWN_VERSIONS:
        log.warning("%s: .vox version %d is not one of %s; reading anyway", path, version,
                    KNOWN_VERSIONS)
    cid, n_content, n_children = struct.unpack_from("<4sii", data, 8)
    if cid != b"MAIN":
        raise VoxelFileError(path, f"corrupt: expected the MAIN chunk, got {cid!r}")
    children_start = 20 + n_content
    if n_content < 0 or n_children < 0 or children_start + n_children > len(data):
        raise VoxelFileError(
            path, f"truncated: MAIN announces {20 + n_content + n_children} bytes, "
            f"the file has {len(data)}"
        )

    sizes, models, palette = [], [], None
    for cid, content in _chunks(data, children_start, children_start + n_children, path):
        if cid == b"SIZE":
            if len(content) < 12:
                raise VoxelFileError(path, "corrupt: SIZE chunk shorter than 12 bytes")
            sizes.append(struct.unpack_from("<3i", content))
        elif cid == b"XYZI":
            if len(content) < 4:
                raise VoxelFileError(path, "corrupt: XYZI chunk shorter than 4 bytes")
            (n,) = struct.unpack_from("<i", content)
            if n < 0 or len(content) < 4 + 4 * n:
                raise VoxelFileError(path, f"truncated: XYZI chunk announces {n} voxels")
            models.append(np.frombuffer(content, np.uint8, count=4 * n, offset=4).reshape(n, 4))
        elif cid == b"RGBA":
            if len(content) < 1024:
                raise VoxelFileError(path, "corrupt: RGBA chunk shorter than 256 colours")
            entries = np.frombuffer(content, np.uint8, count=1024).reshape(256, 4)
            palette = np.zeros((256, 4), np.uint8)
            palette[1:] = entries[:255]
        else:
            log.debug("%s: skipping .vox chunk %r", path, cid)
    if not models or len(sizes) < len(models):
        raise VoxelFileError(path, "corrupt: no SIZE + XYZI model in the file")
    if len(models) > 1:
        log.warning("%s: the file holds %d models; using the first", path, len(models))

    size, xyzi = sizes[0], models[0]
    if any(not 1 <= s <= MAX_SIDE for s in size):
        raise VoxelFileError(path, f"corrupt: model size {size} is outside 1..{MAX_SIDE}")
    if np.any(xyzi[:, :3] >= np.array(size)):
        raise VoxelFileError(path, f"corrupt: a voxel lies outside the model size {size}")
    if np.any(xyzi[:, 3] == 0):
        log.warning("%s: skipping voxels with palette index 0 (empty)", path)
    index_vox = np.zeros(size, np.uint8)
    index_vox[xyzi[:, 0], xyzi[:, 1], xyzi[:, 2]] = xyzi[:, 3]
    return VoxModel(
        palette_index=np.ascontiguousarray(vox_to_grid(index_vox)),
        palette=default_palette() if palette is None else palette,
    )


def read_vox(path: str | Path, allow_empty: bool = False) -> VoxModel:
    """Read the first model of a .vox file, in our axes; an empty model is an error unless
    ``allow_empty``."""
    path = Path(path)
    model = parse_vox(read_bytes(path), path)
    if not allow_empty and not model.palette_index.any():
        raise VoxelFileError(path, "the grid is empty: no occupied voxel")
    return model


def vox_bytes(
    occupancy: np.ndarray, labels: np.ndarray | None = None, palette: np.ndarray | None = None
) -> bytes:
    """Serialise one model as a version-150 .vox (MAIN > SIZE, XYZI, RGBA).

    occupancy : (X, Y, Z) bool, our axes, every side <= 256
    labels : (X, Y, Z) uint8 <= 254 or None (all style 0); stored as palette index label + 1
    palette : (256, 4) uint8 RGBA indexed by palette index, default ``style_palette()``
    """
    occupancy = np.asarray(occupancy)
    if occupancy.ndim != 3 or occupancy.dtype != np.bool_:
        raise GridError(f"occupancy: expected a 3-d bool grid, got {occupancy.dtype} "
                        f"{occupancy.shape}")
    if max(occupancy.shape) > MAX_SIDE:
        raise GridError(f"occupancy: expected sides <= {MAX_SIDE} for .vox, got {occupancy.shape}")
    if labels is None:
        labels = np.zeros(occupancy.shape, np.uint8)
    labels = np.asarray(labels)
    if labels.shape != occupancy.shape or labels.dtype != np.uint8:
        raise GridError(f"labels: expected uint8 {occupancy.shape}, got {labels.dtype} "
                        f"{labels.shape}")
    if np.any(labels[occupancy] > 254):
        raise GridError("labels: expected values <= 254 for .vox (palette indices 1..255)")
    palette = style_palette() if palette is None else np.asarray(palette)
    if palette.shape != (256, 4) or palette.dtype != np.uint8:
        raise GridError(f"palette: expected uint8 (256, 4), got {palette.dtype} {palette.shape}")

    occ_vox = grid_to_vox(occupancy)
    idx_vox = grid_to_vox(labels).astype(np.uint16) + 1
    xyz = np.argwhere(occ_vox)  # (n, 3) in .vox axes
    xyzi = np.concatenate([xyz, idx_vox[occ_vox][:, None]], axis=1).astype(np.uint8)

    rgba = np.zeros((256, 4), np.uint8)
    rgba[:255] = palette[1:]
    children = [
        (b"SIZE", struct.pack("<3i", *occ_vox.shape)),
        (b"XYZI", struct.pack("<i", len(xyzi)) + xyzi.tobytes()),
        (b"RGBA", rgba.tobytes()),
    ]
    body = b"".join(struct.pack("<4sii", cid, len(c), 0) + c for cid, c in children)
    return MAGIC + struct.pack("<i", 150) + struct.pack("<4sii", b"MAIN", 0, len(body)) + body


def write_vox(
    path: str | Path,
    occupancy: np.ndarray,
    labels: np.ndarray | None = None,
    palette: np.ndarray | None = None,
) -> None:
    """Write one model to ``path`` (see ``vox_bytes`` for the arguments)."""
    write_bytes(path, vox_bytes(occupancy, labels, palette))
