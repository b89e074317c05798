"""The geometry phase: generator + geometry codes against a K and a K/2 discriminator.

(The single-resolution ablation, ``TrainPreset.multiresolution`` False, drops every K/2 term.)

One iteration: a discriminator step (a style crop as real, a content crop detailized in that
style as fake; with ``style_negatives``, also another style's crop as fake for the first
style's branch), a generator step on the same fake (masked LSGAN: K + gamma * K/2, each
global + alpha * style), then reconstruction steps (a style's own coarse crop and code must
give back its smoothed fine and half targets, weight beta). Warm-up iterations do
reconstruction only. alpha, beta and gamma are the category's unless the preset replaces them
(``geometry_alpha``, ``geometry_beta``, ``geometry_gamma``).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from shaddr_core.categories import Category
from shaddr_core.losses import (
    discriminator_loss,
    generator_gan_loss,
    reconstruction_loss,
    style_branch_loss,
)
from shaddr_core.nets import GeometryGenerator, geometry_discriminator
from shaddr_core.train import ddp
from shaddr_core.train.data import Crop, CropSampler
from shaddr_core.train.phase import Phase, frozen
from shaddr_core.train.presets import TrainPreset


class GeometryDiscriminators(nn.Module):
    """The K and K/2 discriminators as one module: forward(fine, half) -> (d_fine, d_half);
    without the K/2 one (single resolution) d_half is None."""

    def __init__(self, preset: TrainPreset, n_styles: int) -> None:
        super().__init__()
        self.fine = geometry_discriminator(preset.geometry_discriminator, n_styles)
        self.coarser = (geometry_discriminator(preset.geometry_discriminator, n_styles)
                        if preset.multiresolution else None)

    def forward(self, fine: torch.Tensor, half: torch.Tensor | None
                ) -> tuple[torch.Tensor, torch.Tensor | None]:
        return self.fine(fine), None if self.coarser is None else self.coarser(half)


class GeometryPhase(Phase):
    name = "geometry"
    loss_names = ("d", "g", "recon_fine", "recon_half")

    def __init__(self, preset: TrainPreset, category: Category, n_styles: int,
                 d: ddp.Dist) -> None:
        super().__init__(preset, d)
        self.category = category
        self.alpha = category.alpha_geometry if preset.geometry_alpha is None \
            else preset.geometry_alpha
        self.beta = category.beta if preset.geometry_beta is None else preset.geometry_beta
        self.gamma = category.gamma if preset.geometry_gamma is None else preset.geometry_gamma
        # an extra exemplar's reconstruction without its K/2 term leaves ``to_half`` out
        unused = preset.multiresolution and preset.extra_exemplars > 0 \
            and not preset.extra_half_recon
        self.build(GeometryGenerator(preset.geometry, preset.multiresolution), n_styles,
                   self.prepare(GeometryDiscriminators(preset, n_styles)), unused)

    @property
    def halo(self) -> int:
        return self.generator.halo

    def _fake(self, model: nn.Module, crop: Crop, style: torch.Tensor) -> dict[str, torch.Tensor]:
        with self.autocast():
            return model(crop.coarse, style, level=crop.level)

    def _d_step(self, real: Crop, fake_in: Crop, fake: dict[str, torch.Tensor],
                other: Crop | None = None) -> float:
        """``fake``: the generator's outputs for ``fake_in`` in the style of ``real``, detached."""
        self.opt_d.zero_grad(set_to_none=True)
        with ddp.no_sync(self.dis_ddp):  # accumulate the real half locally
            with self.autocast():
                rf, rh = self.dis_ddp(real.target_fine, self._half(real.target_half))
            loss_real = self._d_terms(rf, rh, real, real.style, real=True)
            if other is not None:
                loss_real = loss_real + self.preset.style_negatives * \
                    self._negative_terms(other, real.style)
            loss_real.backward()
        with self.autocast():
            ff, fh = self.dis_ddp(fake["fine"], fake.get("half"))
        loss_fake = self._d_terms(ff, fh, fake_in, real.style, real=False)
        loss_fake.backward()  # synchronises the gradients of both halves
        self.opt_d.step()
        return float((loss_real + loss_fake).detach())

    def _half(self, target: torch.Tensor) -> torch.Tensor | None:
        return target if self.preset.multiresolution else None

    @staticmethod
    def _d_terms(d_fine: torch.Tensor, d_half: torch.Tensor | None, crop: Crop,
                 style: torch.Tensor, real: bool) -> torch.Tensor:
        """The real (or the fake) side of L_D at both resolutions."""
        loss = discriminator_loss(d_fine.float(), style, crop.mask_fine, real)
        if d_half is not None:
            loss = loss + discriminator_loss(d_half.float(), style, crop.mask_half, real)
        return loss

    def _negative_terms(self, other: Crop, style: torch.Tensor) -> torch.Tensor:
        """Another style's real crop, pulled to 0 on the branch of ``style`` (both resolutions)."""
        with self.autocast():
            of, oh = self.dis_ddp(other.target_fine, self._half(other.target_half))
        loss = style_branch_loss(of.float(), style, other.mask_fine, 0.0)
        if oh is not None:
            loss = loss + style_branch_loss(oh.float(), style, other.mask_half, 0.0)
        return loss

    def _g_step(self, real: Crop, fake_in: Crop, fake: dict[str, torch.Tensor]) -> float:
        """``fake``: the same outputs as the D step's, with their graph."""
        with frozen(self.dis), self.autocast():
            df, dh = self.dis(fake["fine"], fake.get("half"))  # plain module: no DDP sync
        loss = generator_gan_loss(df.float(), real.style, fake_in.mask_fine, self.alpha)
        if dh is not None:
            loss = loss + self.gamma * generator_gan_loss(
                dh.float(), real.style, fake_in.mask_half, self.alpha)
        self.update(self.opt_g, loss)
        return float(loss.detach())

    def _recon_step(self, crop: Crop) -> tuple[float, float]:
        """One reconstruction update; returns its K and K/2 terms (K/2 NaN when not used:
        no K/2 output, or an extra exemplar's crop under ``extra_half_recon`` False)."""
        out = self._fake(self.model_ddp, crop, crop.style)
        fine = reconstruction_loss(out["fine"].float(), crop.target_fine)
        if "half" not in out or (crop.exemplar and not self.preset.extra_half_recon):
            self.update(self.opt_g, self.beta * fine)
            return float(fine.detach()), float("nan")
        half = reconstruction_loss(out["half"].float(), crop.target_half)
        self.update(self.opt_g, self.beta * (fine + half))
        return float(fine.detach()), float(half.detach())

    def step(self, step: int, sampler: CropSampler) -> dict[str, float]:
        """One iteration; returns its losses (``loss_names``; GAN terms NaN in warm-up)."""
        losses = {"d": float("nan"), "g": float("nan")}
        if step >= self.preset.warmup_steps:
            real = sampler.style(sampler.random_style(), extras=self.preset.extra_adversarial)
            fake_in = sampler.content()
            other = None
            if self.preset.style_negatives > 0:
                other = sampler.style(sampler.random_style(other_than=int(real.style)),
                                      extras=self.preset.extra_adversarial)
            # One generator pass for both steps: the D step moves only D, so the G step's
            # fake would be the same tensor.
            fake = self._fake(self.model_ddp, fake_in, real.style)
            losses["d"] = self._d_step(real, fake_in, {k: v.detach() for k, v in fake.items()},
                                       other)
            losses["g"] = self._g_step(real, fake_in, fake)
        n = self.preset.recon_steps_at(step)
        recon = [self._recon_step(sampler.style(sampler.random_style())) for _ in range(n)]
        halves = [r[1] for r in recon if not math.isnan(r[1])]
        losses["recon_fine"] = sum(r[0] for r in recon) / n
        losses["recon_half"] = sum(halves) / len(halves) if halves else float("nan")
        return losses

    def preview_generate(self, coarse: torch.Tensor, level: int, style: int
                         ) -> tuple[torch.Tensor, None]:
        """Fine occupancy of a whole padded coarse grid (its first row ``level`` rows above
        the ground) in one style (no colours yet)."""
        with torch.no_grad(), self.autocast():
            out = self.shipped(coarse, torch.tensor([style], device=self.device), level=level)
        return out["fine"].float(), None
