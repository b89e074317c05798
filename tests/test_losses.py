"""Each loss against a hand computation on a tiny input."""

from __future__ import annotations

import pytest
import torch

from shaddr_core.losses import (
    L1_SCALE,
    branches,
    discriminator_loss,
    generator_gan_loss,
    masked_square,
    palette_loss,
    reconstruction_loss,
)


def _d() -> torch.Tensor:
    """A (2, 3, 2) discriminator output: 2 samples, global + 2 style branches, 2 patches."""
    return torch.tensor([
        [[0.5, 1.0], [0.2, 0.4], [0.9, 0.1]],
        [[0.0, 0.3], [0.6, 0.8], [1.0, 0.7]],
    ])


MASK = torch.tensor([[[1.0, 0.0]], [[1.0, 1.0]]])  # (2, 1, 2)
STYLE = torch.tensor([1, 0])  # sample 0 is style 1 (channel 2), sample 1 style 0 (channel 1)


def test_masked_square_by_hand():
    d = _d()[:, :1]  # global: [0.5, 1.0], [0.0, 0.3]
    # sample 0: (0.5 - 1)^2 / 1 = 0.25; sample 1: ((0 - 1)^2 + (0.3 - 1)^2) / 2 = 0.745
    assert masked_square(d, 1.0, MASK).item() == pytest.approx((0.25 + 0.745) / 2)
    # towards 0: sample 0: 0.25; sample 1: (0 + 0.09) / 2
    assert masked_square(d, 0.0, MASK).item() == pytest.approx((0.25 + 0.045) / 2)


def test_empty_mask_gives_zero():
    assert masked_square(torch.rand(1, 1, 3), 1.0, torch.zeros(1, 1, 3)).item() == 0.0


def test_branches_pick_global_and_own_style():
    glob, own = branches(_d(), STYLE)
    assert torch.equal(glob, _d()[:, :1])
    assert torch.equal(own[0, 0], torch.tensor([0.9, 0.1]))  # channel 1 + 1
    assert torch.equal(own[1, 0], torch.tensor([0.6, 0.8]))  # channel 1 + 0


def test_discriminator_loss_by_hand():
    real = discriminator_loss(_d(), STYLE, MASK, real=True)
    # global towards 1: (0.25 + 0.745) / 2; style towards 1: sample 0 (0.9 - 1)^2 = 0.01,
    # sample 1 ((0.6 - 1)^2 + (0.8 - 1)^2) / 2 = 0.1
    assert real.item() == pytest.approx((0.25 + 0.745) / 2 + (0.01 + 0.1) / 2)
    fake = discriminator_loss(_d(), STYLE, MASK, real=False)
    # global towards 0: (0.25 + 0.045) / 2; style: 0.81 and (0.36 + 0.64) / 2
    assert fake.item() == pytest.approx((0.25 + 0.045) / 2 + (0.81 + 0.5) / 2)


def test_generator_loss_weights_the_style_branch():
    g = generator_gan_loss(_d(), STYLE, MASK, alpha=0.5)
    assert g.item() == pytest.approx((0.25 + 0.745) / 2 + 0.5 * (0.01 + 0.1) / 2)


def test_reconstruction_by_hand():
    pred = torch.tensor([[[[1.0, 2.0], [3.0, 4.0]]], [[[0.0, 0.0], [0.0, 0.0]]]])  # (2,1,2,2)
    target = torch.zeros(2, 1, 2, 2)
    # sample 0: (1 + 4 + 9 + 16) / 4 = 7.5; sample 1: 0
    assert reconstruction_loss(pred, target).item() == pytest.approx(3.75)
    # images: squared error summed over channels, divided by the area (H x W)
    rgb = torch.ones(1, 3, 2, 2)
    assert reconstruction_loss(rgb, torch.zeros_like(rgb)).item() == pytest.approx(3.0)
    with pytest.raises(ValueError, match="shapes differ"):
        reconstruction_loss(pred, target[:, :, :1])
    # L1: |error| summed over channels, divided by the area, times L1_SCALE
    assert reconstruction_loss(pred, target, "l1").item() == pytest.approx(
        L1_SCALE * (1 + 2 + 3 + 4) / 4 / 2)
    with pytest.raises(ValueError, match="unknown norm"):
        reconstruction_loss(pred, target, "l3")


def test_losses_reach_the_discriminator_output():
    d = _d().requires_grad_()
    generator_gan_loss(d, STYLE, MASK, alpha=1.0).backward()
    assert d.grad[0, 0, 1] == 0  # masked out
    assert d.grad[0, 1].abs().sum() == 0  # another style's branch
    assert d.grad[0, 2, 0] != 0


def test_palette_loss_by_hand():
    # two pixels: pred black and black, target red and black. Along a unit direction u the
    # sorted projections are (0, 0) against (0, u_r) in some order: mean |difference| |u_r| / 2
    pred = torch.zeros(1, 3, 1, 2)
    target = torch.zeros(1, 3, 1, 2)
    target[0, 0, 0, 0] = 1.0
    mask = torch.ones(1, 1, 1, 2)
    u_r = (1 + 4 / 2 ** 0.5 + 4 / 3 ** 0.5) / 13  # mean |u_r| over the 13 directions
    assert palette_loss(pred, target, mask).item() == pytest.approx(u_r / 2, rel=1e-6)
    with pytest.raises(ValueError, match="shapes differ"):
        palette_loss(pred, target[:, :, :, :1], mask)
    with pytest.raises(ValueError, match="shapes differ"):
        palette_loss(pred, target, mask[:, 0])  # a mask without its channel


def test_palette_loss_asks_for_the_colours_not_their_places():
    g = torch.Generator().manual_seed(0)
    target = torch.rand(2, 3, 8, 8, generator=g)
    mask = (torch.rand(2, 1, 8, 8, generator=g) > 0.3).float()
    # the same colours at other pixels of the mask: nothing to pay
    moved = target.clone()
    for b in range(2):
        m = mask[b, 0] > 0.5
        pixels = target[b][:, m]
        moved[b][:, m] = pixels[:, torch.randperm(pixels.shape[1], generator=g)]
    assert palette_loss(moved, target, mask).item() == pytest.approx(0.0, abs=1e-6)
    assert reconstruction_loss(moved, target, "l1").item() > 0.05  # a per-pixel term pays
    # the median colour everywhere pays; pixels outside the mask never count
    median = target.flatten(2).median(dim=2).values[:, :, None, None].expand_as(target)
    loss = palette_loss(median, target, mask)
    assert loss.item() > 0.05
    outside = median + 5.0 * (1 - mask)
    assert palette_loss(outside, target, mask).item() == pytest.approx(loss.item())
    # a sample with fewer than 2 pixels counts 0 towards the batch mean
    one = mask.clone()
    one[1] = 0.0
    one[1, 0, 0, 0] = 1.0
    assert palette_loss(median, target, one).item() == pytest.approx(
        palette_loss(median[:1], target[:1], mask[:1]).item() / 2)
    # it has a gradient towards the target's mix
    pred = median.clone().requires_grad_(True)
    palette_loss(pred, target, mask).backward()
    assert pred.grad.abs().sum() > 0 and float((pred.grad * (1 - mask)).abs().sum()) == 0.0
