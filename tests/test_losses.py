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
