"""``.binvox`` files (Patrick Min's binvox, as read and written by trimesh).

Layout: an ASCII header ``#binvox 1``, ``dim X Y Z``, ``translate tx ty tz``, ``scale s``,
``data``, then run-length pairs of bytes ``(value 0/1, count 1..255)`` over the voxels in
"xzy" order: x slowest, then z, y fastest (``flat = grid.transpose(0, 2, 1).ravel()``).
binvox is y up like our grids, so ``[x, y, z]`` indices carry over unchanged; this matches
trimesh's ``VoxelGrid.matrix`` for files it writes or reads (``axis_order="xzy"``).

``translate`` and ``scale`` place the grid in the source mesh's space (the whole grid spans
``scale`` units from ``translate``); they are kept on read and written as given, by default
one unit per voxel at the origin.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shaddr_core.errors import GridError, VoxelFileError
from shaddr_core.formats.files import read_bytes, write_bytes

MAX_HEADER_LINES = 16
MAX_SIDE = 4096


@dataclass
class BinvoxGrid:
    """A .binvox grid in our axes.

    occupancy : (X, Y, Z) bool, y up
    translate : (3,) float64, scale : float, the grid's placement in the source mesh's space
    """

    occupancy: np.ndarray
    translate: np.ndarray
    scale: float


def _parse_header(data: bytes, path: Path) -> tuple[tuple[int, int, int], np.ndarray, float, int]:
    """(dims, translate, scale, offset of the first data byte)."""
    if not data.startswith(b"#binvox"):
        raise VoxelFileError(path, f"not a binvox file: starts with {data[:8]!r}, not '#binvox'")
    fields: dict[str, list[str]] = {}
    pos = data.index(b"\n") + 1 if b"\n" in data else len(data)
    for _ in range(MAX_HEADER_LINES):
        end = data.find(b"\n", pos)
        if end < 0:
            break
        words = data[pos:end].decode("ascii", errors="replace").split()
        pos = end + 1
        if words and words[0] == "data":
            break
        if words and not words[0].startswith("#"):
            fields[words[0]] = words[1:]
    else:
        raise VoxelFileError(path, f"corrupt header: no 'data' line in the first "
                                   f"{MAX_HEADER_LINES} lines")
    if end < 0:
        raise VoxelFileError(path, "truncated: the header ends before its 'data' line")
    try:
        dims = tuple(int(v) for v in fields["dim"])
        translate = np.array([float(v) for v in fields.get("translate", ["0", "0", "0"])])
        scale = float(fields.get("scale", ["1"])[0])
    except (KeyError, ValueError, IndexError):
        raise VoxelFileError(path, f"corrupt header: bad or missing dim/translate/scale "
                                   f"{fields}") from None
    if len(dims) != 3 or not all(1 <= d <= MAX_SIDE for d in dims) or translate.shape != (3,):
        raise VoxelFileError(path, f"corrupt header: dim {dims} translate {translate.tolist()}")
    return dims, translate, scale, pos


def parse_binvox(data: bytes, path: Path) -> BinvoxGrid:
    """A .binvox file's bytes -> its grid (``path`` only names the file in errors)."""
    dims, translate, scale, start = _parse_header(data, path)
    rle = np.frombuffer(data, np.uint8, offset=start)
    if len(rle) % 2:
        raise VoxelFileError(path, "truncated: the run-length data ends inside a pair")
    values, counts = rle[0::2], rle[1::2]
    total = int(counts.sum(dtype=np.int64))
    n = dims[0] * dims[1] * dims[2]
    if total < n:
        raise VoxelFileError(path, f"truncated: the data covers {total} of {n} voxels")
    if total > n:
        raise VoxelFileError(path, f"corrupt: the data covers {total} voxels, dim says {n}")
    if np.any(values > 1):
        raise VoxelFileError(path, "corrupt: run values must be 0 or 1")
    flat = np.repeat(values.astype(bool), counts)
    x, y, z = dims
    occupancy = np.ascontiguousarray(flat.reshape(x, z, y).transpose(0, 2, 1))
    return BinvoxGrid(occupancy, translate, scale)


def read_binvox(path: str | Path, allow_empty: bool = False) -> BinvoxGrid:
    """Read a .binvox file into our axes; an empty grid is an error unless ``allow_empty``."""
    path = Path(path)
    grid = parse_binvox(read_bytes(path), path)
    if not allow_empty and not grid.occupancy.any():
        raise VoxelFileError(path, "the grid is empty: no occupied voxel")
    return grid


def binvox_bytes(
    occupancy: np.ndarray, translate: np.ndarray | None = None, scale: float | None = None
) -> bytes:
    """Serialise a grid as .binvox.

    occupancy : (X, Y, Z) bool, our axes
    translate : (3,) float, default the origin; scale : float, default max(X, Y, Z) (1 unit
    per voxel)
    """
    occupancy = np.asarray(occupancy)
    if occupancy.ndim != 3 or occupancy.dtype != np.bool_:
        raise GridError(f"occupancy: expected a 3-d bool grid, got {occupancy.dtype} "
                        f"{occupancy.shape}")
    translate = np.zeros(3) if translate is None else np.asarray(translate, np.float64)
    scale = float(max(occupancy.shape)) if scale is None else float(scale)
    flat = occupancy.transpose(0, 2, 1).ravel()  # xzy order
    starts = np.concatenate([[0], np.flatnonzero(flat[1:] != flat[:-1]) + 1])
    lengths = np.diff(np.append(starts, flat.size))
    # runs longer than 255 become several pairs
    pieces = (lengths + 254) // 255
    values = np.repeat(flat[starts], pieces).astype(np.uint8)
    counts = np.full(values.size, 255, np.int64)
    counts[np.cumsum(pieces) - 1] = lengths - 255 * (pieces - 1)
    pairs = np.stack([values, counts.astype(np.uint8)], axis=1)
    x, y, z = occupancy.shape
    tx, ty, tz = translate.tolist()
    header = f"#binvox 1\ndim {x} {y} {z}\ntranslate {tx} {ty} {tz}\nscale {scale}\ndata\n"
    return header.encode("ascii") + pairs.tobytes()


def write_binvox(
    path: str | Path,
    occupancy: np.ndarray,
    translate: np.ndarray | None = None,
    scale: float | None = None,
) -> None:
    """Write a grid to ``path`` (see ``binvox_bytes`` for the arguments)."""
    write_bytes(path, binvox_bytes(occupancy, translate, scale))
