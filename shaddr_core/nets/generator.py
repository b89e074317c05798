"""The valid-convolution generator shared by geometry and texture (x8 upsampling).

Layout (the paper's, widths and depths from ``GeneratorConfig``):

    coarse (B, 1, D, H, W)
      backbone: Conv3d k3 (dilation d_i) + code bias + LeakyReLU, at coarse resolution
      head, 3 stages: ConvTranspose3d k4 s2 + bias + LeakyReLU, then Conv3d k3 + bias + LeakyReLU
        after stage 2 (x4) an optional output conv -> "half"; after stage 3 (x8) -> "fine"
      (a 2-stage head ends at x4 and has only the "half" output: colours at K/2 on CPU)

Every convolution is valid (no padding), so an output voxel depends only on the input inside
its receptive field, never on where the crop starts. The *crop plan* drops a few voxels after
some layers so that every output is aligned to coarse voxels:

    input (B, 1, n0 + 2h, n1 + 2h, n2 + 2h) coarse, h = ``halo``
    -> "fine" (B, C, 8 n0, 8 n1, 8 n2): coarse voxel h + i -> fine voxels [8i, 8i + 8)
    -> "half" (B, C, 4 n0, 4 n1, 4 n2): coarse voxel h + i -> voxels [4i, 4i + 4)

so a full pass and a pass over any sub-box (padded by the halo) give the same numbers.
Output convs compute ``out_width`` (8) channels and keep the first ones: a 1- or 3-channel conv
at 256^3 hits a slow oneDNN kernel on CPU.

The forward is split at the backbone so that an inference engine can cache backbone features
(coarse resolution, ``backbone_halo`` voxels in from the input) and rerun only the head over a
changed box: ``head`` maps features ``(m + 2 head_halo)`` -> outputs ``(8m)``, same alignment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from shaddr_core.nets.layers import LEAK, BiasedConv, Conv3d, crop3d, soft_clamp


@dataclass(frozen=True)
class GeneratorConfig:
    """Widths and depths of a generator (geometry or texture)."""

    backbone_channels: tuple[int, ...] = (32, 64, 128, 256, 512)
    """Output channels of the coarse-resolution convs (the paper: 32 .. 512)."""
    dilations: tuple[int, ...] = (1, 2, 2, 1, 1)
    """Dilation of each backbone conv; their sum is the backbone's halo in coarse voxels."""
    head_channels: tuple[tuple[int, ...], ...] = ((256, 128), (64, 64), (32, 32))
    """Per x2 stage: the transposed conv's channels, then one entry per k3 conv after it.
    Three stages end at x8 ("fine"); two end at x4 ("half" only)."""
    out_width: int = 8
    """Channels the output convs compute before slicing (8 avoids a slow CPU kernel)."""
    height_period: int = 0
    """0: the input is occupancy alone (the paper's). P > 0: the backbone also sees each
    coarse row's level above the shape's ground (its lowest occupied row), as
    ``height_features``: buildings repeat their floors every P rows and dress the ground
    floor apart, which occupancy alone cannot tell a wall cell."""
    geometry_features: int = 0
    """0: the paper's generator. C > 0 (a texture generator): the first conv after the x4
    stage's transposed conv also reads C channels of the geometry generator's activation at
    the end of its own x4 stage (``guide``), so colours can follow the generated detail (a
    window's recess, a pier) that the coarse input does not show."""

    def __post_init__(self) -> None:
        if len(self.backbone_channels) != len(self.dilations) or not self.dilations:
            raise ValueError("backbone_channels and dilations must be non-empty, equal length")
        if len(self.head_channels) not in (2, 3) or any(len(s) < 2 for s in self.head_channels):
            raise ValueError("head_channels: 2 or 3 stages, each a transposed conv + >= 1 conv")

    @classmethod
    def from_dict(cls, d: dict) -> GeneratorConfig:
        return cls(
            backbone_channels=tuple(d["backbone_channels"]),
            dilations=tuple(d["dilations"]),
            head_channels=tuple(tuple(s) for s in d["head_channels"]),
            out_width=d["out_width"],
            height_period=d.get("height_period", 0),
            geometry_features=d.get("geometry_features", 0),
        )


VOXEL_COST = 1850
"""Multiply-adds that writing one output voxel of a layer costs as much as, whatever its
channels (fitted to the shipped geometry head on a 2-core CPU: its 8-channel layers at x8 are
bound by memory traffic, not arithmetic)."""

HEIGHT_CHANNELS = 3
"""Input channels of ``height_features``."""


def height_features(level: int, size: int, period: int, device: torch.device) -> torch.Tensor:
    """The height input of ``size`` rows from ``level`` up: (1, 3, 1, size, 1) float.

    level : the first row's level above the shape's ground (``voxels.ground_row``).
    Channels: sin and cos of 2 pi y / period (the row's place in its floor), and 1 on the
    ground row (y = 0). Rows below the ground (a crop's halo) get the same formula.
    """
    y = torch.arange(level, level + size, device=device, dtype=torch.float32)
    angle = y * (2 * math.pi / period)
    feats = torch.stack([angle.sin(), angle.cos(), (y == 0).float()])  # (3, size)
    return feats[None, :, None, :, None]


@dataclass
class LayerPlan:
    """Where one layer's output sits: scale (1 coarse .. 8 fine), offset in fine units after
    the crop (relative to the input of the part it belongs to), voxels cropped per side."""

    name: str
    scale: int
    offset: int = 0
    crop: int = 0
    growth: int = 0
    taps: list[str] = field(default_factory=list)


class ValidGenerator(nn.Module):
    """Coarse crop padded by ``halo`` -> aligned outputs at x8 (and x4); see the module doc.

    out_channels : channels of the "fine" (and "half") output.
    half_output : also produce the x4 output (geometry); a 2-stage head has only that one.
    """

    def __init__(self, cfg: GeneratorConfig, out_channels: int, half_output: bool) -> None:
        super().__init__()
        if out_channels > cfg.out_width:
            raise ValueError(f"out_channels {out_channels} > out_width {cfg.out_width}")
        stages = len(cfg.head_channels)
        if stages == 2:
            half_output = True
        self.cfg = cfg
        self.out_channels = out_channels
        self.backbone_layers = nn.ModuleList()
        self.in_channels = 1 + (HEIGHT_CHANNELS if cfg.height_period else 0)
        """Channels of the first conv: occupancy, then the height input if there is one."""
        c = self.in_channels
        for ch, d in zip(cfg.backbone_channels, cfg.dilations, strict=True):
            self.backbone_layers.append(BiasedConv(c, ch, dilation=d))
            c = ch
        self.head_layers = nn.ModuleList()
        head_scales = []
        self.guide_layer: int | None = None
        """The head layer that also reads the guide (``geometry_features``), if any."""
        for stage, chans in enumerate(cfg.head_channels):
            self.head_layers.append(BiasedConv(c, chans[0], up=True))
            c = chans[0]
            if stage == 1 and cfg.geometry_features:
                self.guide_layer = len(self.head_layers)
                c += cfg.geometry_features
            for ch in chans[1:]:
                self.head_layers.append(BiasedConv(c, ch))
                c = ch
            head_scales += [2 ** (stage + 1)] * len(chans)
        # Output convs by output name ("half" cannot be a module attribute name).
        self.outputs = nn.ModuleDict()
        if stages == 3:
            self.outputs["to_fine"] = Conv3d(cfg.head_channels[2][-1], cfg.out_width, 3)
        if half_output:
            self.outputs["to_half"] = Conv3d(cfg.head_channels[1][-1], cfg.out_width, 3)
        self.output_name = "fine" if stages == 3 else "half"
        """The finest output: "fine" (x8) or, for a 2-stage head, "half" (x4)."""
        self._plan(head_scales, half_output)

    # ----- crop plan -------------------------------------------------------------------------

    def _plan(self, head_scales: list[int], half_output: bool) -> None:
        """Work out the halo and the crop after each layer (see the module doc)."""
        chain = [LayerPlan(f"backbone{i}", 1) for i in range(len(self.backbone_layers))]
        chain += [LayerPlan(f"head{i}", s) for i, s in enumerate(head_scales)]
        layers = list(self.backbone_layers) + list(self.head_layers)
        scale_in = 1
        for p, layer in zip(chain, layers, strict=True):
            p.growth = layer.growth(scale_in)
            scale_in = p.scale
        last_of_stage2 = len(self.backbone_layers) + sum(len(s) for s in self.cfg.head_channels[:2])
        if len(self.cfg.head_channels) == 3:
            chain[-1].taps.append("fine")
        if half_output:
            chain[last_of_stage2 - 1].taps.append("half")
        tap_scale = {"fine": 8, "half": 4}
        tap_growth = {k: 8 // s for k, s in tap_scale.items()}  # one k3 conv at that scale

        natural = 0
        worst = 0
        for p in chain:
            natural += p.growth
            for t in p.taps:
                worst = max(worst, natural + tap_growth[t])
        halo = -(-worst // 8)
        target = 8 * halo
        # Backwards: the latest each layer's output may start so every output can reach target.
        allowed = [0] * len(chain)
        for i in range(len(chain) - 1, -1, -1):
            limits = [target - tap_growth[t] for t in chain[i].taps]
            if i + 1 < len(chain):
                limits.append(allowed[i + 1] - chain[i + 1].growth)
            allowed[i] = min(limits)
        # Forwards: crop as early as the layer's own voxel size allows.
        offset = 0
        for i, p in enumerate(chain):
            offset += p.growth
            unit = 8 // p.scale
            p.crop = (allowed[i] - offset) // unit
            offset += p.crop * unit
            p.offset = offset
        self.tap_crop: dict[str, int] = {}
        for p in chain:
            for t in p.taps:
                rest = target - (p.offset + tap_growth[t])
                unit = 8 // tap_scale[t]
                if rest < 0 or rest % unit:
                    raise AssertionError(f"crop plan cannot align output {t!r}")
                self.tap_crop[t] = rest // unit
        self.halo = halo
        """Coarse voxels of input context needed on each side of the output region."""
        self.tap_layer = {t: i - len(self.backbone_layers) for i, p in enumerate(chain)
                          for t in p.taps}
        self.tap_layer["x4"] = last_of_stage2 - 1 - len(self.backbone_layers)
        """Output name -> the index of the head layer whose activation it reads; "x4": the
        last layer of the x4 stage, whether or not an output reads it."""
        n_back = len(self.backbone_layers)
        self.backbone_halo = chain[n_back - 1].offset // 8
        """Coarse voxels the backbone eats per side (backbone features start there)."""
        self.head_halo = halo - self.backbone_halo
        """Coarse voxels of backbone features the head needs per side."""
        # Head offsets are relative to the backbone's output.
        for p in chain[n_back:]:
            p.offset -= 8 * self.backbone_halo
        self.plan = chain
        self.tap_scale = tap_scale

    def head_start(self, i: int) -> int:
        """Where head layer ``i``'s output starts, in fine units from the first output voxel
        (negative: its halo), whatever the input: what aligns two networks' activations."""
        return self.plan[len(self.backbone_layers) + i].offset + 8 * (self.backbone_halo
                                                                      - self.halo)

    # ----- forward ---------------------------------------------------------------------------

    def backbone(self, coarse: torch.Tensor, code: torch.Tensor, level: int | None = None
                 ) -> torch.Tensor:
        """coarse : (B, 1, D, H, W) float occupancy; code : (B, 8) or a (B, 8, D, H, W) field;
        level : the level of the input's first H row above the shape's ground (its lowest
        occupied row), which a generator with a height input (``height_period``) needs and
        any other ignores.

        Returns features (B, C, D - 2b, H - 2b, W - 2b), b = ``backbone_halo``.
        """
        x = coarse
        if self.cfg.height_period:
            if level is None:
                raise ValueError("this generator has a height input: pass the level of the "
                                 "input's first row above the shape's ground (level)")
            b, _, d, h, w = coarse.shape
            feats = height_features(level, h, self.cfg.height_period, coarse.device)
            x = torch.cat([coarse, feats.to(coarse.dtype).expand(b, -1, d, h, w)], dim=1)
            x = x.contiguous(memory_format=torch.channels_last_3d)
        n_back = len(self.backbone_layers)
        for layer, p in zip(self.backbone_layers, self.plan[:n_back], strict=True):
            x = F.leaky_relu(layer(x, code, 1, p.offset), LEAK, inplace=True)
            x = crop3d(x, p.crop)
        return x

    def head(self, feat: torch.Tensor, code: torch.Tensor,
             outputs: tuple[str, ...] | None = None, guide: torch.Tensor | None = None
             ) -> dict[str, torch.Tensor]:
        """feat : (B, C, m0 + 2e, ...) backbone features, e = ``head_halo``; code : (B, 8) or a
        (B, 8, *feat.shape[2:]) field aligned with ``feat``; outputs : the ones to compute
        (default all); guide : what a generator with ``geometry_features`` reads (``head_part``).

        Returns {"fine": (B, out_channels, 8 m0, ...), "half": (B, out_channels, 4 m0, ...)}
        after the soft clamp, before any mask.
        """
        return self.head_part(feat, code, outputs, guide=guide)[0]

    def head_part(self, x: torch.Tensor, code: torch.Tensor,
                  outputs: tuple[str, ...] | None = None, after: str | None = None,
                  until: str | None = None, guide: torch.Tensor | None = None
                  ) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """The head layers after the one that ``after`` taps (None: from the first) up to the
        one that ``until`` taps (None: to the last), from ``x``, the activation before them.

        guide : (B, ``geometry_features``, ...) concatenated to the input of ``guide_layer``,
        whose spatial shape it must have (``TextureGenerator.align_guide``).

        Returns the outputs among ``outputs`` tapped on the way (as ``head``) and the last
        activation, which a second part (``after=until``) goes on from: so the "half" output
        can be shown before the "fine" one is computed, with no layer run twice.
        """
        start = 0 if after is None else self.tap_layer[after] + 1
        stop = len(self.head_layers) if until is None else self.tap_layer[until] + 1
        out: dict[str, torch.Tensor] = {}
        plans = self.plan[len(self.backbone_layers):]
        for i in range(start, stop):
            p = plans[i]
            if i == self.guide_layer:
                if guide is None or guide.shape[2:] != x.shape[2:]:
                    got = None if guide is None else tuple(guide.shape)
                    raise ValueError(f"this generator reads a guide of shape (B, "
                                     f"{self.cfg.geometry_features}, {tuple(x.shape[2:])}), "
                                     f"got {got}")
                x = torch.cat([x, guide.to(x.dtype)], dim=1)
            x = F.leaky_relu(self.head_layers[i](x, code, p.scale, p.offset), LEAK, inplace=True)
            x = crop3d(x, p.crop)
            for t in p.taps:
                if outputs is not None and t not in outputs:
                    continue
                # out_width (8) channels computed, the first out_channels kept
                y = self.outputs["to_" + t](x)[:, : self.out_channels]
                out[t] = soft_clamp(crop3d(y, self.tap_crop[t]))
        return out, x

    def cost_terms(self, outputs: tuple[str, ...] | None = None) -> np.ndarray:
        """What ``pass_cost`` weighs: one row (scale, margin, weight) per convolution that a
        pass computing ``outputs`` (default all, as in ``head``) runs. A pass over n coarse
        voxels has it write ``scale n + 2 margin`` voxels a side (before its crop), each
        costing its multiply-adds plus ``VOXEL_COST``."""
        rows = []
        n_back = len(self.backbone_layers)
        layers = list(self.backbone_layers) + list(self.head_layers)
        for i, (layer, p) in enumerate(zip(layers, self.plan, strict=True)):
            start = p.offset + (8 * self.backbone_halo if i >= n_back else 0)
            conv = layer.conv
            macs = conv.in_channels * conv.out_channels * (8 if layer.up else 27)
            rows.append((p.scale, (8 * self.halo - start) * p.scale // 8 + p.crop,
                         macs + VOXEL_COST))
            for t in p.taps:
                if outputs is None or t in outputs:
                    out = self.outputs["to_" + t]
                    rows.append((p.scale, self.tap_crop[t],
                                 out.in_channels * out.out_channels * 27 + VOXEL_COST))
        return np.array(rows, np.float64)

    def head_code(self, code: torch.Tensor) -> torch.Tensor:
        """The part of a code field the head sees (a vector passes through)."""
        if code.dim() == 2:
            return code
        b = self.backbone_halo
        return code[:, :, b:-b, b:-b, b:-b]

    def check_input(self, coarse: torch.Tensor) -> None:
        if coarse.dim() != 5 or coarse.shape[1] != 1:
            raise ValueError(f"coarse: expected (B, 1, D, H, W), got {tuple(coarse.shape)}")
        if min(coarse.shape[2:]) <= 2 * self.halo:
            raise ValueError(
                f"coarse: each side must exceed 2 * halo = {2 * self.halo}, "
                f"got {tuple(coarse.shape[2:])}"
            )


def pass_cost(terms: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """The estimated work of passes whose outputs cover ``sizes`` (..., 3) coarse voxels, by
    the (T, 3) ``cost_terms`` of the nets they run: (...,) float, in multiply-adds. What
    ``voxels.split_boxes`` weighs when it splits a region into boxes, each of which pays every
    layer's halo again."""
    n = np.asarray(sizes, np.float64)[..., None, :]  # (..., 1, 3) against (T, 1)
    scale, margin, weight = terms[:, :1], terms[:, 1:2], terms[:, 2]
    return (np.prod(scale * n + 2 * margin, axis=-1) * weight).sum(axis=-1)


def count_parameters(module: nn.Module) -> int:
    """Number of trainable scalars."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
