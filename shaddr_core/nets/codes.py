"""Style code tables, learned as in an auto-decoder (one 8-d code per style shape)."""

from __future__ import annotations

import torch
from torch import nn

from shaddr_core.nets.layers import CODE_DIM


class StyleCodes(nn.Module):
    """A table (n_styles, 8) initialised to zero; ``forward(index (B,))`` -> (B, 8)."""

    def __init__(self, n_styles: int) -> None:
        super().__init__()
        self.table = nn.Parameter(torch.zeros(n_styles, CODE_DIM))

    @property
    def n_styles(self) -> int:
        return self.table.shape[0]

    def forward(self, index: torch.Tensor) -> torch.Tensor:
        return self.table[index]

    def field(self, labels: torch.Tensor) -> torch.Tensor:
        """A code field for local style control: labels (B, D, H, W) long -> (B, 8, D, H, W)."""
        return self.table[labels].permute(0, 4, 1, 2, 3)
