"""ShaDDR Studio core: voxel data, networks, training and inference (no GUI code)."""

__version__ = "0.1.0"
