"""Reading and writing whole files as bytes, with failures turned into VoxelFileError.

Every format module parses from and serialises to ``bytes`` and goes through these two
functions, so a missing file, a folder, a permission problem or a full disk reads the same
everywhere, and a failed write never leaves half a file behind.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from shaddr_core.errors import VoxelFileError


def check_suffix(path: Path, suffixes: tuple[str, ...]) -> None:
    """Raise VoxelFileError unless ``path`` ends with one of ``suffixes`` (case-insensitive)."""
    if path.suffix.lower() not in suffixes:
        known = ", ".join(suffixes)
        got = path.suffix or "no suffix"
        raise VoxelFileError(path, f"unknown file type {got!r}; expected one of {known}")


def resolved(path: Path) -> Path:
    """``path`` made absolute with symlinks followed; a symlink loop is a VoxelFileError."""
    try:
        return path.resolve()
    except (OSError, RuntimeError):  # Python 3.11-3.12 raise RuntimeError on a loop
        raise VoxelFileError(path, "cannot resolve: a loop of symbolic links") from None


def read_bytes(path: str | Path) -> bytes:
    """The whole content of ``path``."""
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise VoxelFileError(path, "no such file") from None
    except IsADirectoryError:
        raise VoxelFileError(path, "is a folder, not a file") from None
    except OSError as exc:
        raise VoxelFileError(path, f"cannot read: {exc.strerror or exc}") from None


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: a temporary file beside it, then a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.part")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise VoxelFileError(path, f"cannot write: {exc.strerror or exc}") from None
