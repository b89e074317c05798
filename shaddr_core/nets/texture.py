"""The texture generator: coarse occupancy + geometry and texture codes -> RGB at x8 (or x4)."""

from __future__ import annotations

import torch

from shaddr_core.nets.generator import GeneratorConfig, ValidGenerator
from shaddr_core.nets.layers import crop3d


class TextureGenerator(ValidGenerator):
    """``forward(coarse, geometry_code, texture_code)`` -> {"fine": (B, 3, 8n..)}, RGB in ~[0, 1]
    (a 2-stage head: {"half": (B, 3, 4n..)}, one colour per 2^3 fine voxels; ``output_name``).

    The backbone is biased by the (detached) geometry code, the head by the texture code; both
    may be (B, 8) vectors or fields aligned with ``coarse`` (see ``GeometryGenerator``). Not
    masked: only the colours of visible surface voxels matter. With ``geometry_features`` its
    x4 stage also reads the geometry generator's x4 activation (``align_guide``).
    """

    def __init__(self, cfg: GeneratorConfig) -> None:
        super().__init__(cfg, out_channels=3, half_output=False)

    def forward(
        self, coarse: torch.Tensor, geometry_code: torch.Tensor, texture_code: torch.Tensor,
        level: int | None = None, guide: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """``level``: the input's first row above the ground (``backbone``); ``guide``: the
        aligned geometry activation (``align_guide``) that a generator with
        ``geometry_features`` reads."""
        self.check_input(coarse)
        feat = self.backbone(coarse, geometry_code.detach(), level)
        return self.head(feat, self.head_code(texture_code), guide=guide)

    def guide_crop(self, geometry: ValidGenerator) -> int:
        """x4 voxels to cut per side off ``geometry``'s x4 activation so that it is what
        ``guide_layer`` reads; ValueError if this generator cannot read that activation."""
        channels = geometry.cfg.head_channels[1][-1]
        if channels != self.cfg.geometry_features:
            raise ValueError(f"the texture generator reads {self.cfg.geometry_features} "
                             f"geometry features, the geometry generator's x4 stage has "
                             f"{channels}")
        # both start a whole number of x4 voxels (2 fine units) before the output region
        margin = self.head_start(self.guide_layer - 1) - geometry.head_start(
            geometry.tap_layer["x4"])
        if margin < 0 or margin % 2:
            raise ValueError("the geometry generator's x4 activation does not cover the "
                             "texture generator's (a wider texture halo)")
        return margin // 2

    def align_guide(self, geometry: ValidGenerator, x4: torch.Tensor) -> torch.Tensor | None:
        """The geometry generator's x4 activation ``x4`` (``GeometryGenerator.to_x4``, of the
        same output region), detached and cut to what ``guide_layer`` reads; None for a
        generator without ``geometry_features``."""
        if self.guide_layer is None:
            return None
        return crop3d(x4.detach(), self.guide_crop(geometry))
