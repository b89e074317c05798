"""Training: presets, data crops, the geometry and texture phases, checkpoints, DDP."""
