"""Category presets: grid sizes, symmetry and loss weights, in one place.

A checkpoint stores the category it was trained for, so loading it can refuse a grid of
another category. Network widths live in the training presets, not here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Category:
    """What a shape category needs to be detailized."""

    name: str
    coarse: int
    """Side of the coarse content grid (k)."""
    upsample: int = 8
    """Fine side / coarse side (K / k)."""
    symmetric: bool = False
    """Bilaterally symmetric along z: generate half and mirror."""
    alpha_geometry: float = 0.5
    """Weight of the style branch in the geometry generator loss."""
    alpha_texture: float = 0.2
    """Weight of the style branch in the texture generator loss."""
    beta: float = 10.0
    """Weight of the reconstruction losses."""
    gamma: float = 0.1
    """Weight of the intermediate-resolution (K/2) generator loss."""
    n_styles: int = 8

    @property
    def fine(self) -> int:
        """Side of the fine output grid (K)."""
        return self.coarse * self.upsample

    def to_dict(self) -> dict:
        return asdict(self)


CATEGORIES: dict[str, Category] = {
    "building": Category("building", coarse=32, symmetric=False, alpha_geometry=0.5,
                         alpha_texture=0.2, n_styles=8),
    "chair": Category("chair", coarse=32, symmetric=True, alpha_geometry=1.0,
                      alpha_texture=1.0, n_styles=16),
    "plant": Category("plant", coarse=32, symmetric=False, n_styles=20),
    "car": Category("car", coarse=64, symmetric=True, n_styles=16),
    "plane": Category("plane", coarse=64, symmetric=True, n_styles=16),
}


def get_category(name: str) -> Category:
    """The preset of a category by name, or a clear error listing the known ones."""
    try:
        return CATEGORIES[name]
    except KeyError:
        known = ", ".join(sorted(CATEGORIES))
        raise ValueError(f"unknown category {name!r}; known categories: {known}") from None
