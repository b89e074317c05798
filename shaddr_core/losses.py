"""ShaDDR's losses (paper, supplement section 2): masked least-squares GAN and reconstruction.

A discriminator output ``d`` is (B, 1 + n_styles, ...): channel 0 the global branch, channel
1 + s the branch of style s. Every GAN term is ``||(d - target) * M||^2 / ||M||_1`` per sample
(masks are 0/1), averaged over the batch; the style term uses the branch of each sample's own
style. The weights alpha (style branch), beta (reconstruction) and gamma (the K/2 resolution)
come from ``categories.Category``. ``palette_loss`` is this project's addition to the texture
reconstruction (a preset's ``texture_palette``), not the paper's.
"""

from __future__ import annotations

import torch


def _per_sample_sum(x: torch.Tensor) -> torch.Tensor:
    return x.flatten(1).sum(dim=1)


def masked_square(d: torch.Tensor, target: float, mask: torch.Tensor) -> torch.Tensor:
    """``||(d - target) * mask||^2 / ||mask||_1``, per sample, batch mean (0 for an empty mask).

    d : (B, 1, ...) one branch; mask : (B, 1, ...) or broadcastable, 0/1
    """
    mask = mask.to(d.dtype)
    num = _per_sample_sum(((d - target) * mask) ** 2)
    den = _per_sample_sum(mask.expand_as(d)).clamp(min=1.0)
    return (num / den).mean()


def branches(d: torch.Tensor, style: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The global branch and each sample's style branch: d (B, 1 + S, ...), style (B,) long
    -> two (B, 1, ...) tensors."""
    index = (1 + style).view(-1, *([1] * (d.dim() - 1))).expand(-1, 1, *d.shape[2:])
    return d[:, :1], d.gather(1, index)


def discriminator_loss(
    d: torch.Tensor, style: torch.Tensor, mask: torch.Tensor, real: bool
) -> torch.Tensor:
    """One side of L_D (one resolution or view): global + style branch, pulled to 1 for real
    samples, to 0 for generated ones. L_D = this(real) + this(fake)."""
    target = 1.0 if real else 0.0
    glob, own = branches(d, style)
    return masked_square(glob, target, mask) + masked_square(own, target, mask)


def style_branch_loss(
    d: torch.Tensor, style: torch.Tensor, mask: torch.Tensor, target: float
) -> torch.Tensor:
    """The style branch of each sample's ``style`` alone, pulled to ``target`` under ``mask``."""
    return masked_square(branches(d, style)[1], target, mask)


def generator_gan_loss(
    d_fake: torch.Tensor, style: torch.Tensor, mask: torch.Tensor, alpha: float
) -> torch.Tensor:
    """L_G = global + alpha * style, both pulling the fake towards 1 under its mask."""
    glob, own = branches(d_fake, style)
    return masked_square(glob, 1.0, mask) + alpha * masked_square(own, 1.0, mask)


L1_SCALE = 0.3
"""Weight of the L1 reconstruction: its gradient, 0.3 per unit, is L2's (twice the error) at an
error of 0.15, about a trained texture generator's, so beta keeps its meaning."""
NORMS = ("l1", "l2")
"""The distances ``reconstruction_loss`` knows."""


def reconstruction_loss(pred: torch.Tensor, target: torch.Tensor,
                        norm: str = "l2") -> torch.Tensor:
    """``||pred - target||^2 / |target|`` where |target| is the spatial size (volume or image
    area), summed over channels, batch mean; norm "l1": ``L1_SCALE * |pred - target|`` instead.

    L2 (the paper's) pulls towards the mean of what a voxel may be, L1 towards the median: a
    colour the generator cannot place is then one of the style's colours, not a blend of them.
    pred, target : (B, C, ...) same shape
    """
    if pred.shape != target.shape:
        raise ValueError(f"reconstruction: shapes differ: {tuple(pred.shape)} vs "
                         f"{tuple(target.shape)}")
    if norm not in NORMS:
        raise ValueError(f"reconstruction: unknown norm {norm!r} (l1 or l2)")
    area = target[0, 0].numel()
    d = pred - target
    per_voxel = L1_SCALE * d.abs() if norm == "l1" else d ** 2
    return (_per_sample_sum(per_voxel) / area).mean()


def _palette_directions() -> torch.Tensor:
    """The 13 directions of a cube's axes, face diagonals and body diagonals, unit length."""
    dirs = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1),
            (0, 1, 1), (0, 1, -1), (1, 1, 1), (1, 1, -1), (1, -1, 1), (-1, 1, 1)]
    d = torch.tensor(dirs, dtype=torch.float32)
    return d / d.norm(dim=1, keepdim=True)


PALETTE_DIRECTIONS = _palette_directions()
"""(13, 3): the RGB directions along which ``palette_loss`` compares colour distributions."""


def palette_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """How far the mix of colours in ``pred`` is from ``target``'s over ``mask``, wherever the
    pixels are: a sliced 1-Wasserstein distance (the colours projected on
    ``PALETTE_DIRECTIONS``, each projection sorted, the mean absolute difference), in float32,
    per sample, batch mean; samples with fewer than 2 masked pixels count 0.

    pred, target : (B, 3, H, W); mask : (B, 1, H, W) 0/1, the pixels both images show
    """
    if pred.shape != target.shape or mask.shape != (pred.shape[0], 1, *pred.shape[2:]):
        raise ValueError(f"palette: shapes differ: {tuple(pred.shape)}, {tuple(target.shape)},"
                         f" mask {tuple(mask.shape)}")
    pred, target = pred.float(), target.float()
    dirs = PALETTE_DIRECTIONS.to(pred)
    total = pred.new_zeros(())
    for p, t, m in zip(pred, target, mask > 0.5, strict=True):
        m = m[0]
        if int(m.sum()) < 2:
            continue
        p_sorted = (dirs @ p[:, m]).sort(dim=1).values  # (13, n)
        t_sorted = (dirs @ t[:, m]).sort(dim=1).values
        total = total + (p_sorted - t_sorted).abs().mean()
    return total / pred.shape[0]
