"""Project exception types: every user-facing failure is one clear line."""

from __future__ import annotations

from pathlib import Path


class ShaddrError(Exception):
    """Base class of every error the project raises on purpose."""


class VoxelFileError(ShaddrError):
    """A file could not be read or written: names the file and the problem."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class GridError(ShaddrError, ValueError):
    """An array has the wrong shape, dtype or content (an empty grid, say)."""


class CheckpointError(ShaddrError):
    """A checkpoint is missing, corrupt, or made for another category or version."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
