"""The texture phase: texture generator + texture codes against one 2D discriminator per view.

The geometry generator and its codes are frozen; a sample's geometry and texture codes come
from the same style index. Generated colours are seen only through the differentiable
renderer: each view's first-hit image (RGB + alpha) of the generated geometry. One iteration:
a discriminator step over all views, a generator step on the same generated crop (sum over
views of global + alpha * style), then reconstruction steps (the rendered views of a style's
own crop, weight beta; on the generated geometry, or with ``texture_recon_geometry`` "truth"
on the style's own), each with a palette term beside it when the preset has one
(``texture_palette``). Both weights are the category's unless the preset replaces them
(``texture_alpha``, ``texture_beta``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from shaddr_core.categories import Category
from shaddr_core.losses import (
    discriminator_loss,
    generator_gan_loss,
    palette_loss,
    reconstruction_loss,
)
from shaddr_core.nets import GeometryGenerator, StyleCodes, TextureGenerator
from shaddr_core.nets.discriminators import output_size, texture_discriminator
from shaddr_core.render import render, views_for
from shaddr_core.train import ddp
from shaddr_core.train.data import MASK_MARGIN, Crop, CropSampler
from shaddr_core.train.phase import Phase, frozen
from shaddr_core.train.presets import TrainPreset


class ViewDiscriminators(nn.Module):
    """One 2D discriminator per view: forward({view: (B, 4, H, W)}) -> {view: output}."""

    def __init__(self, preset: TrainPreset, n_styles: int, views: tuple[str, ...]) -> None:
        super().__init__()
        self.nets = nn.ModuleDict(
            {v: texture_discriminator(preset.texture_discriminator, n_styles) for v in views})

    def forward(self, images: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return {v: self.nets[v](x) for v, x in images.items()}


def upsample2(x: torch.Tensor) -> torch.Tensor:
    """Nearest x2 upsampling of (B, C, D, H, W)."""
    for dim in (2, 3, 4):
        x = x.repeat_interleave(2, dim=dim)
    return x


def _inner(x: torch.Tensor, c: int) -> torch.Tensor:
    """Drop ``c`` voxels per side (a crop padded for the wider of two generators)."""
    return x if c == 0 else x[:, :, c:-c, c:-c, c:-c]


def image_masks(crop: Crop, views: tuple[str, ...]) -> dict[str, torch.Tensor]:
    """Texture discriminator masks: the 2D twin of ``masks.discriminator_mask``.

    Per view, the coarse crop's silhouette (rendered alpha at coarse resolution), cut by the
    margin and nearest-resized to the discriminator's output: (1, 1, oh, ow) float.
    """
    coarse = torch.from_numpy(crop.coarse_box).float()[None, None].to(crop.coarse.device)
    m = MASK_MARGIN["fine"]
    out = {}
    for v in views:
        alpha = render(coarse, None, v).alpha  # (1, 1, r, c) at coarse resolution
        size = tuple(output_size(8 * s) for s in alpha.shape[2:])
        out[v] = F.interpolate(alpha[:, :, m:-m, m:-m], size=size, mode="nearest")
    return out


class TexturePhase(Phase):
    name = "texture"
    loss_names = ("d", "g", "recon")

    def __init__(self, preset: TrainPreset, category: Category, n_styles: int, d: ddp.Dist,
                 geometry_models: dict) -> None:
        super().__init__(preset, d)
        if preset.texture_palette:
            self.loss_names = (*self.loss_names, "palette")
        self.category = category
        self.alpha = category.alpha_texture if preset.texture_alpha is None \
            else preset.texture_alpha
        self.beta = category.beta if preset.texture_beta is None else preset.texture_beta
        self.views = views_for(category.symmetric)
        self.geometry = GeometryGenerator(preset.geometry, preset.multiresolution)
        self.geometry.load_state_dict(geometry_models["geometry_generator"])
        self.geometry_codes = StyleCodes(n_styles)
        self.geometry_codes.load_state_dict(geometry_models["geometry_codes"])
        for net in (self.geometry, self.geometry_codes):
            net.eval().requires_grad_(False)
        self.geometry = self.prepare(self.geometry)
        self.geometry_codes.to(self.device)
        texture = TextureGenerator(preset.texture)
        if texture.guide_layer is not None:
            texture.guide_crop(self.geometry)  # ValueError if it cannot read this geometry
        self.build(texture, n_styles,
                   self.prepare(ViewDiscriminators(preset, n_styles, self.views), dims=2))

    @property
    def halo(self) -> int:
        return max(self.geometry.halo, self.generator.halo)

    def _geometry(self, coarse: torch.Tensor, level: int, style: torch.Tensor, fine: bool
                  ) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """The frozen geometry of a padded crop whose first row is ``level`` rows above the
        ground: its fine occupancy (B, 1, ...) if ``fine``, and the x4 activation that a
        texture generator with ``geometry_features`` reads (None for one without)."""
        guided = self.generator.guide_layer is not None
        if not fine and not guided:
            return None, None
        cut = self.halo - self.geometry.halo
        x, code = _inner(coarse, cut), self.geometry_codes(style)
        with self.autocast(), torch.no_grad():
            _, x4 = self.geometry.to_x4(x, code, level=level + cut)
            occ = self.geometry.from_x4(x, code, x4).float() if fine else None
        return occ, x4 if guided else None

    def _generate(self, model: nn.Module, coarse: torch.Tensor, level: int,
                  style: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Frozen geometry (B, 1, ...) and generated colours (B, 3, ...) of a padded crop whose
        first row is ``level`` rows above the ground."""
        geo, x4 = self._geometry(coarse, level, style, fine=True)
        return geo, self._colors(model, coarse, level, style, x4)

    def _colors(self, model: nn.Module, coarse: torch.Tensor, level: int,
                style: torch.Tensor, x4: torch.Tensor | None) -> torch.Tensor:
        """Generated colours (B, 3, ...) at the fine resolution (``_generate``); ``x4``: the
        geometry's x4 activation (``_geometry``)."""
        own = self.halo - self.generator.halo
        guide = None if x4 is None else self.generator.align_guide(self.geometry, x4)
        with self.autocast():
            rgb = model(_inner(coarse, own), style, self.geometry_codes(style),
                        level=level + own, guide=guide)
        rgb = rgb[self.generator.output_name].float()
        if self.generator.output_name == "half":  # colours at K/2: each covers 2^3 voxels
            rgb = upsample2(rgb)
        return rgb

    def _images(self, geometry: torch.Tensor, colors: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per view the discriminator input: RGB + alpha (B, 4, H, W)."""
        out = {}
        for v in self.views:
            r = render(geometry, colors, v)
            out[v] = torch.cat([r.rgb, r.alpha], dim=1)
        return out

    def _d_side(self, images: dict[str, torch.Tensor], style: torch.Tensor,
                masks: dict[str, torch.Tensor], real: bool) -> torch.Tensor:
        with self.autocast():
            d = self.dis_ddp(images)
        return sum(discriminator_loss(d[v].float(), style, masks[v], real) for v in self.views)

    def _d_step(self, real: Crop, geo: torch.Tensor, rgb: torch.Tensor, real_masks: dict,
                fake_masks: dict) -> float:
        """``geo``, ``rgb``: a content crop generated in the style of ``real``, detached."""
        self.opt_d.zero_grad(set_to_none=True)
        with ddp.no_sync(self.dis_ddp):  # accumulate the real half locally
            loss_real = self._d_side(self._images(real.target_fine, real.colors), real.style,
                                     real_masks, real=True)
            loss_real.backward()
        loss_fake = self._d_side(self._images(geo, rgb), real.style, fake_masks, real=False)
        loss_fake.backward()
        self.opt_d.step()
        return float((loss_real + loss_fake).detach())

    def _g_step(self, real: Crop, geo: torch.Tensor, rgb: torch.Tensor, fake_masks: dict
                ) -> float:
        """``geo``, ``rgb``: the same crop as the D step's, the colours with their graph."""
        images = self._images(geo, rgb)
        with frozen(self.dis), self.autocast():
            d = self.dis(images)  # plain module: no DDP sync for D
        loss = sum(generator_gan_loss(d[v].float(), real.style, fake_masks[v], self.alpha)
                   for v in self.views)
        self.update(self.opt_g, loss)
        return float(loss.detach())

    def _recon_step(self, crop: Crop) -> tuple[float, float]:
        """One reconstruction step; returns its reconstruction and palette terms."""
        if self.preset.texture_recon_geometry == "truth":
            geo = crop.target_fine
            _, x4 = self._geometry(crop.coarse, crop.level, crop.style, fine=False)
            rgb = self._colors(self.model_ddp, crop.coarse, crop.level, crop.style, x4)
        else:
            geo, rgb = self._generate(self.model_ddp, crop.coarse, crop.level, crop.style)
        loss = crop.coarse.new_zeros(())
        palette = crop.coarse.new_zeros(())
        for v in self.views:
            target = render(crop.target_fine, crop.colors, v)
            out = render(geo, rgb, v)
            loss = loss + reconstruction_loss(out.rgb, target.rgb, self.preset.texture_recon)
            if self.preset.texture_palette:
                palette = palette + palette_loss(out.rgb, target.rgb, out.alpha * target.alpha)
        self.update(self.opt_g, self.beta * (loss + self.preset.texture_palette * palette))
        return float(loss.detach()), float(palette.detach())

    def step(self, step: int, sampler: CropSampler) -> dict[str, float]:
        """One iteration; returns its losses (``loss_names``)."""
        real = sampler.style(sampler.random_style(), extras=self.preset.extra_adversarial)
        fake_in = sampler.content()
        real_masks = image_masks(real, self.views)
        fake_masks = image_masks(fake_in, self.views)
        # One generator pass for both steps: the D step moves only D (and the geometry is
        # frozen), so the G step's crop would come out the same.
        geo, rgb = self._generate(self.model_ddp, fake_in.coarse, fake_in.level, real.style)
        losses = {"d": self._d_step(real, geo, rgb.detach(), real_masks, fake_masks),
                  "g": self._g_step(real, geo, rgb, fake_masks)}
        n = self.preset.recon_steps_at(step)
        terms = [self._recon_step(sampler.style(sampler.random_style())) for _ in range(n)]
        losses["recon"] = sum(t[0] for t in terms) / n
        if self.preset.texture_palette:
            losses["palette"] = sum(t[1] for t in terms) / n
        return losses

    def preview_generate(self, coarse: torch.Tensor, level: int, style: int
                         ) -> tuple[torch.Tensor, torch.Tensor]:
        """Fine occupancy and colours of a whole padded coarse grid (its first row ``level``
        rows above the ground) in one style."""
        with torch.no_grad():
            return self._generate(self.shipped, coarse, level,
                                  torch.tensor([style], device=self.device))
