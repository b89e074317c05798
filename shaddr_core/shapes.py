"""Plain data passed between layers: numpy arrays in small dataclasses, checked at the door."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shaddr_core.errors import GridError


def check_grid(grid: np.ndarray, name: str, ndim: int = 3, cube: bool = False) -> None:
    """Raise GridError unless ``grid`` has ``ndim`` dimensions (all equal when ``cube``)."""
    if grid.ndim != ndim:
        raise GridError(f"{name}: expected a {ndim}-d array, got shape {grid.shape}")
    if cube and len(set(grid.shape[:3])) != 1:
        raise GridError(f"{name}: expected a cubic grid, got shape {grid.shape}")


@dataclass
class CoarseShape:
    """A coarse content shape as the artist edits it.

    occupancy : (k, k, k) bool, indexed [x, y, z] with y up
    labels : (k, k, k) uint8 or None, a style index per voxel (local style control)
    """

    occupancy: np.ndarray
    labels: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.occupancy = np.asarray(self.occupancy)
        check_grid(self.occupancy, "occupancy", cube=True)
        if self.occupancy.dtype != np.bool_:
            raise GridError(f"occupancy: expected dtype bool, got {self.occupancy.dtype}")
        if self.labels is not None:
            self.labels = np.asarray(self.labels)
            if self.labels.shape != self.occupancy.shape or self.labels.dtype != np.uint8:
                raise GridError(
                    f"labels: expected uint8 {self.occupancy.shape}, "
                    f"got {self.labels.dtype} {self.labels.shape}"
                )


@dataclass
class StyleShape:
    """A detailed, coloured exemplar at the fine resolution.

    occupancy : (K, K, K) bool, [x, y, z] with y up
    colors : (K, K, K, 3) uint8; interior and empty voxels carry the nearest surface colour
    """

    name: str
    occupancy: np.ndarray
    colors: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_grid(self.occupancy, "occupancy", cube=True)
        if self.occupancy.dtype != np.bool_:
            raise GridError(f"occupancy: expected dtype bool, got {self.occupancy.dtype}")
        if self.colors.shape != (*self.occupancy.shape, 3) or self.colors.dtype != np.uint8:
            raise GridError(
                f"colors: expected uint8 {(*self.occupancy.shape, 3)}, "
                f"got {self.colors.dtype} {self.colors.shape}"
            )

    @property
    def resolution(self) -> int:
        return self.occupancy.shape[0]


@dataclass
class Mesh:
    """A triangle mesh with per-vertex colour, in fine-voxel units.

    vertices : (n, 3) float32
    faces : (m, 3) int32 or int64
    colors : (n, 3) uint8
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.vertices)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise GridError(f"vertices: expected (n, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise GridError(f"faces: expected (m, 3), got {self.faces.shape}")
        if self.colors.shape != (n, 3):
            raise GridError(f"colors: expected ({n}, 3), got {self.colors.shape}")
