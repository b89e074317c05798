"""Local style control as plain data: which styles every coarse voxel is detailized in.

A ``StyleField`` gives each coarse voxel a geometry style and a texture style (the networks
have separate codes), each mixed with a second style by a weight:

    geometry code(v) = (1 - weight(v)) * geometry_codes[geometry(v)]
                       + weight(v) * geometry_codes[geometry_blend(v)]

and the same for texture. A whole shape in one style is the uniform field. The detailizer
turns a field into code fields over the coarse grid that bias every layer (``nets.layers``).

Empty voxels carry styles too, because the networks read codes around the surface; labels
coming from a file or an editor only mean something at occupied voxels, so ``from_labels``
gives every empty voxel the label of its nearest occupied one. A shape labelled all A is then
exactly the uniform field A.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from shaddr_core.errors import GridError
from shaddr_core.shapes import check_grid

FIELDS = ("geometry", "texture", "geometry_blend", "texture_blend", "weight")


@dataclass
class StyleField:
    """Per coarse voxel: geometry and texture style, their blend partners and the blend weight.

    geometry, texture, geometry_blend, texture_blend : (k, k, k) uint8 style indices
    weight : (k, k, k) float32 in [0, 1] (0: the first style alone, 1: the partner alone)
    """

    geometry: np.ndarray
    texture: np.ndarray
    geometry_blend: np.ndarray
    texture_blend: np.ndarray
    weight: np.ndarray

    def __post_init__(self) -> None:
        for name in FIELDS:
            arr = np.asarray(getattr(self, name))
            check_grid(arr, f"style field {name}", cube=True)
            dtype = np.float32 if name == "weight" else np.uint8
            if arr.dtype != dtype:
                raise GridError(f"style field {name}: expected {np.dtype(dtype)}, got {arr.dtype}")
            if arr.shape != np.shape(self.geometry):
                raise GridError(f"style field {name}: expected shape {np.shape(self.geometry)}, "
                                f"got {arr.shape}")
            setattr(self, name, arr)
        if not np.all((self.weight >= 0) & (self.weight <= 1)):
            raise GridError("style field weight: expected values in [0, 1]")

    @classmethod
    def uniform(cls, k: int, geometry: int, texture: int | None = None,
                blend: int | None = None, weight: float = 0.0) -> StyleField:
        """The whole ``k^3`` grid in one geometry and one texture style, both mixed with
        style ``blend`` (default: none) by ``weight``."""
        texture = geometry if texture is None else texture
        full = lambda v: np.full((k, k, k), v, np.uint8)  # noqa: E731
        return cls(full(geometry), full(texture), full(geometry if blend is None else blend),
                   full(texture if blend is None else blend),
                   np.full((k, k, k), weight, np.float32))

    @classmethod
    def from_labels(cls, occupancy: np.ndarray, labels: np.ndarray,
                    geometry: int | None = None, texture: int | None = None,
                    blend: dict[int, tuple[int, float]] | None = None) -> StyleField:
        """The field of a labelled coarse shape (``CoarseShape.labels``, a painted sculpt).

        occupancy : (k, k, k) bool; labels : (k, k, k) uint8, read at occupied voxels only
        geometry, texture : one style for the whole shape instead of each voxel's label
        blend : label -> (partner style, weight): voxels of that label are mixed with the
            partner, in geometry and texture alike
        """
        occupancy, labels = np.asarray(occupancy), np.asarray(labels)
        if labels.shape != occupancy.shape or labels.dtype != np.uint8:
            raise GridError(f"labels: expected uint8 {occupancy.shape}, "
                            f"got {labels.dtype} {labels.shape}")
        filled = nearest_labels(occupancy, labels)
        geo = filled if geometry is None else np.full_like(filled, geometry)
        tex = filled.copy() if texture is None else np.full_like(filled, texture)
        geo_partner, tex_partner = geo.copy(), tex.copy()
        weight = np.zeros(filled.shape, np.float32)
        for label, (other, w) in (blend or {}).items():
            at = filled == label
            geo_partner[at] = other
            tex_partner[at] = other
            weight[at] = w
        return cls(geo, tex, geo_partner, tex_partner, weight)

    def check(self, n_styles: int) -> None:
        """GridError unless every style index is below ``n_styles``."""
        for name in FIELDS[:4]:
            top = int(getattr(self, name).max())
            if top >= n_styles:
                raise GridError(f"style field {name}: style {top} does not exist "
                                f"(the model has {n_styles} styles)")

    def copy(self) -> StyleField:
        return StyleField(*(getattr(self, name).copy() for name in FIELDS))

    def differs(self, other: StyleField) -> np.ndarray:
        """(k, k, k) bool: the voxels whose codes may differ between the two fields."""
        out = np.zeros(self.geometry.shape, bool)
        for name in FIELDS:
            out |= getattr(self, name) != getattr(other, name)
        return out

    def uniform_styles(self, box: tuple[slice, slice, slice],
                       names: tuple[str, ...] = FIELDS) -> tuple | None:
        """The values of the fields ``names`` (default all) if every voxel in ``box`` has the
        same ones, else None."""
        values = []
        for name in names:
            part = getattr(self, name)[box]
            first = part.flat[0]
            if not np.all(part == first):
                return None
            values.append(first.item())
        return tuple(values)


def nearest_labels(occupancy: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``labels`` with every empty voxel set to the label of its nearest occupied voxel
    (all zeros for an empty grid)."""
    if not occupancy.any():
        return np.zeros_like(labels)
    if occupancy.all():
        return labels.copy()
    _, index = distance_transform_edt(~occupancy, return_indices=True)
    return labels[tuple(index)]
