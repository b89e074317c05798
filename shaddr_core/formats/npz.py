"""The project's own compressed ``.npz`` files: coarse content shapes and style shapes.

Both are ``numpy.savez_compressed`` archives read with ``allow_pickle=False``. Common keys:
``format`` (``"shaddr-coarse"`` or ``"shaddr-style"``), ``version`` (int), ``shape`` (3,)
int64 and ``occupancy``: the grid bit-packed in C order (``np.packbits(grid.ravel())``).

Coarse shape: optional ``labels`` (k, k, k) uint8 and ``category`` (str, "" when unknown).

Style shape: ``name`` (str), ``meta`` (JSON text) and ``surface_colors`` (n, 3) uint8, the
colours of the surface voxels (``voxels.surface_voxels``) in C order. Interior and empty
voxels are not stored: on load every voxel takes its nearest surface voxel's colour
(``voxels.fill_nearest_colors``), which is what StyleShape.colors holds by definition. So a
256^3 style takes at most K^3 / 8 bytes (2 MiB) + 3 bytes per surface voxel before compression,
instead of 64 MiB dense; the test building (180 k surface voxels, noisy brick colours) takes
0.43 MB. Loading costs a distance transform: about 3 s at 256^3 on a 2-core CPU.
"""

from __future__ import annotations

import io
import json
import logging
import zipfile
import zlib
from pathlib import Path

import numpy as np

from shaddr_core.errors import GridError, VoxelFileError
from shaddr_core.formats.files import read_bytes, write_bytes
from shaddr_core.shapes import CoarseShape, StyleShape
from shaddr_core.voxels import fill_nearest_colors, surface_voxels

log = logging.getLogger(__name__)

COARSE_FORMAT = "shaddr-coarse"
STYLE_FORMAT = "shaddr-style"
VERSION = 1


def _npz_bytes(**arrays: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def _read_npz(path: Path, expected_format: str) -> dict[str, np.ndarray]:
    """Every array of a ShaDDR .npz of ``expected_format``, its format and version checked."""
    data = read_bytes(path)
    if not data.startswith(b"PK"):  # np.load would take it for a pickle and say so
        raise VoxelFileError(path, "not an .npz archive (no zip header)" if data
                             else "the file is empty")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            arrays = {key: archive[key] for key in archive.files}
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError) as exc:
        raise VoxelFileError(path, f"not a valid .npz archive (corrupt or truncated): {exc}") \
            from None
    if "format" not in arrays:
        raise VoxelFileError(path, f"not a ShaDDR file: no 'format' entry, expected "
                                   f"{expected_format!r}")
    found = str(arrays["format"])
    if found != expected_format:
        raise VoxelFileError(path, f"is a {found!r} file, expected {expected_format!r}")
    try:
        version = int(arrays.get("version", -1))
    except (TypeError, ValueError):
        version = -1
    if not 1 <= version <= VERSION:
        raise VoxelFileError(path, f"{found} version {version} is not readable by this program "
                                   f"(reads 1..{VERSION})")
    return arrays


def _array(arrays: dict, key: str, path: Path, dtype: type, shape: tuple | None = None):
    """``arrays[key]`` checked for presence, dtype and (when given) shape."""
    if key not in arrays:
        raise VoxelFileError(path, f"corrupt: missing entry {key!r}")
    value = arrays[key]
    if value.dtype != dtype or (shape is not None and value.shape != shape):
        want = f"{np.dtype(dtype)} {shape}" if shape is not None else f"{np.dtype(dtype)}"
        raise VoxelFileError(path, f"{key}: expected {want}, got {value.dtype} {value.shape}")
    return value


def _unpack_occupancy(arrays: dict, path: Path, allow_empty: bool = False) -> np.ndarray:
    shape = _array(arrays, "shape", path, np.int64, (3,))
    if np.any(shape < 1) or len(set(shape.tolist())) != 1:
        raise VoxelFileError(path, f"shape: expected a positive cube, got {shape.tolist()}")
    n = int(np.prod(shape))
    packed = _array(arrays, "occupancy", path, np.uint8, ((n + 7) // 8,))
    occupancy = np.unpackbits(packed, count=n).astype(bool).reshape(shape)
    if not allow_empty and not occupancy.any():
        raise VoxelFileError(path, "the grid is empty: no occupied voxel")
    return occupancy


def _packed(occupancy: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "shape": np.array(occupancy.shape, np.int64),
        "occupancy": np.packbits(occupancy.ravel()),
    }


def save_coarse_npz(path: str | Path, shape: CoarseShape, category: str | None = None) -> None:
    """Write a coarse shape (and the category it was made for, if known)."""
    arrays = {
        "format": np.array(COARSE_FORMAT),
        "version": np.array(VERSION),
        "category": np.array(category or ""),
        **_packed(shape.occupancy),
    }
    if shape.labels is not None:
        arrays["labels"] = shape.labels
    write_bytes(path, _npz_bytes(**arrays))


def load_coarse_npz(
    path: str | Path, category: str | None = None, allow_empty: bool = False
) -> CoarseShape:
    """Read a coarse shape; a different stored category than ``category`` is only logged.
    An empty grid is an error unless ``allow_empty``."""
    path = Path(path)
    arrays = _read_npz(path, COARSE_FORMAT)
    occupancy = _unpack_occupancy(arrays, path, allow_empty)
    labels = None
    if "labels" in arrays:
        labels = _array(arrays, "labels", path, np.uint8, occupancy.shape)
    stored = str(arrays.get("category", ""))
    if category and stored and stored != category:
        log.warning("%s: made for category %r, loaded as %r", path, stored, category)
    return CoarseShape(occupancy, labels)


def save_style(path: str | Path, style: StyleShape) -> None:
    """Write a style shape: packed occupancy + surface colours + name and meta."""
    path = Path(path)
    if not style.occupancy.any():
        raise GridError("style occupancy: expected at least one occupied voxel, got none")
    try:
        meta = json.dumps(style.meta)
    except (TypeError, ValueError) as exc:
        raise VoxelFileError(path, f"cannot save meta as JSON: {exc}") from None
    surface = surface_voxels(style.occupancy)
    arrays = {
        "format": np.array(STYLE_FORMAT),
        "version": np.array(VERSION),
        "name": np.array(style.name),
        "meta": np.array(meta),
        **_packed(style.occupancy),
        "surface_colors": style.colors[surface],
    }
    write_bytes(path, _npz_bytes(**arrays))


def load_style(path: str | Path) -> StyleShape:
    """Read a style shape; interior and empty colours are refilled from the surface."""
    path = Path(path)
    arrays = _read_npz(path, STYLE_FORMAT)
    occupancy = _unpack_occupancy(arrays, path)
    surface = surface_voxels(occupancy)
    n = int(surface.sum())
    surface_colors = _array(arrays, "surface_colors", path, np.uint8, (n, 3))
    sparse = np.zeros((*occupancy.shape, 3), np.uint8)
    sparse[surface] = surface_colors
    try:
        meta = json.loads(str(arrays.get("meta", "{}")))
    except json.JSONDecodeError as exc:
        raise VoxelFileError(path, f"corrupt meta: {exc}") from None
    if not isinstance(meta, dict):
        kind = type(meta).__name__
        raise VoxelFileError(path, f"corrupt meta: expected a JSON object, got {kind}")
    return StyleShape(
        name=str(arrays.get("name", path.stem)),
        occupancy=occupancy,
        colors=fill_nearest_colors(surface, sparse),
        meta=meta,
    )
