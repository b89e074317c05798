"""PatchGAN discriminators: 3D for geometry (one per resolution), 2D for texture (one per view).

The "rf18" pattern of the paper, in 3D or 2D: conv k4 s1 -> d; k3 s2 -> 2d; k3 -> 4d; k3 -> 8d;
k3 -> 16d; 1x1 -> (1 + n_styles); no padding, LeakyReLU 0.02, sigmoid. Output channel 0 is the
global branch, channel 1 + s the branch of style s. Output voxel ``j`` sees input voxels
``[2j, 2j + 18)``: an input of side ``S`` gives ``(S - 6) // 2 - 5`` outputs
(256 -> 120, 128 -> 56, 64 -> 24); ``masks.discriminator_mask`` lines its mask up with that.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from shaddr_core.nets.layers import LEAK, Conv3d


@dataclass(frozen=True)
class DiscriminatorConfig:
    """Width of a PatchGAN discriminator (the receptive field is fixed at 18)."""

    width: int = 32
    """d: channels of the first conv; later convs double it (2d, 4d, 8d, 16d)."""
    max_channels: int | None = None
    """Cap on any conv's channels (None = no cap); the last convs dominate the cost."""

    def channels(self) -> list[int]:
        chans = [self.width * m for m in (1, 2, 4, 8, 16)]
        return [min(c, self.max_channels) if self.max_channels else c for c in chans]

    @classmethod
    def from_dict(cls, d: dict) -> DiscriminatorConfig:
        return cls(width=d["width"], max_channels=d["max_channels"])


RECEPTIVE_FIELD = 18
STRIDE = 2


def output_size(side: int) -> int:
    """Output side of an rf18 discriminator for an input side (0 or less: too small)."""
    return (side - 6) // 2 - 5


class PatchDiscriminator(nn.Module):
    """``forward(x)`` -> (B, 1 + n_styles, *out) in (0, 1).

    dims : 3 for geometry (x : (B, 1, D, H, W)), 2 for texture (x : (B, 4, H, W), RGB + alpha).
    """

    def __init__(self, cfg: DiscriminatorConfig, n_styles: int, dims: int, in_channels: int):
        super().__init__()
        conv = Conv3d if dims == 3 else nn.Conv2d
        chans = cfg.channels()
        self.dims = dims
        self.convs = nn.ModuleList()
        c = in_channels
        for i, ch in enumerate(chans):
            if i == 0:
                self.convs.append(conv(c, ch, 4))
            else:
                self.convs.append(conv(c, ch, 3, stride=2 if i == 1 else 1))
            c = ch
        self.out = conv(c, 1 + n_styles, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() != self.dims + 2 or min(x.shape[2:]) < RECEPTIVE_FIELD:
            raise ValueError(
                f"discriminator: expected a ({self.dims + 2})-d input with sides >= "
                f"{RECEPTIVE_FIELD}, got {tuple(x.shape)}"
            )
        for c in self.convs:
            x = F.leaky_relu(c(x), LEAK, inplace=True)
        return torch.sigmoid(self.out(x))


def geometry_discriminator(cfg: DiscriminatorConfig, n_styles: int) -> PatchDiscriminator:
    """3D discriminator of one output resolution: occupancy (B, 1, D, H, W)."""
    return PatchDiscriminator(cfg, n_styles, dims=3, in_channels=1)


def texture_discriminator(cfg: DiscriminatorConfig, n_styles: int) -> PatchDiscriminator:
    """2D discriminator of one view: rendered RGB + alpha (B, 4, H, W)."""
    return PatchDiscriminator(cfg, n_styles, dims=2, in_channels=4)
