"""The texture generator: coarse occupancy + geometry and texture codes -> RGB at x8 (or x4)."""

from __future__ import annotations

import torch

from shaddr_core.nets.generator import GeneratorConfig, ValidGenerator


class TextureGenerator(ValidGenerator):
    """``forward(coarse, geometry_code, texture_code)`` -> {"fine": (B, 3, 8n..)}, RGB in ~[0, 1]
    (a 2-stage head: {"half": (B, 3, 4n..)}, one colour per 2^3 fine voxels; ``output_name``).

    The backbone is biased by the (detached) geometry code, the head by the texture code; both
    may be (B, 8) vectors or fields aligned with ``coarse`` (see ``GeometryGenerator``). Not
    masked: only the colours of visible surface voxels matter.
    """

    def __init__(self, cfg: GeneratorConfig) -> None:
        super().__init__(cfg, out_channels=3, half_output=False)

    def forward(
        self, coarse: torch.Tensor, geometry_code: torch.Tensor, texture_code: torch.Tensor,
        level: int | None = None,
    ) -> dict[str, torch.Tensor]:
        """``level``: the input's first row above the ground (``backbone``)."""
        self.check_input(coarse)
        feat = self.backbone(coarse, geometry_code.detach(), level)
        return self.head(feat, self.head_code(texture_code))
