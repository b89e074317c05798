"""What the two training phases share: precision, memory layout, optimizers, state."""

from __future__ import annotations

import contextlib
import copy
import logging
from collections.abc import Iterator

import torch
from torch import nn

from shaddr_core.nets import StyleCodes
from shaddr_core.train import ddp
from shaddr_core.train.ddp import Dist
from shaddr_core.train.presets import TrainPreset

log = logging.getLogger(__name__)


class GeneratorWithCodes(nn.Module):
    """A generator and its style code table as one module (one DDP wrapper, one optimizer)."""

    def __init__(self, generator: nn.Module, codes: nn.Module) -> None:
        super().__init__()
        self.generator = generator
        self.codes = codes

    def forward(self, coarse: torch.Tensor, style: torch.Tensor, *extra: torch.Tensor,
                level: int | None = None, guide: torch.Tensor | None = None):
        """Geometry: ``(coarse, style)``; texture: ``(coarse, style, geometry_code)``;
        ``level``: the input's first row above the shape's ground, for a height input;
        ``guide``: the geometry's x4 activation, for a texture generator that reads it."""
        code = self.codes(style)
        if extra:
            return self.generator(coarse, extra[0], code, level=level, guide=guide)
        return self.generator(coarse, code, level=level)


@contextlib.contextmanager
def frozen(module: nn.Module) -> Iterator[None]:
    """No parameter gradients for ``module`` inside (the input still gets its gradient)."""
    params = [p for p in module.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


def average_decay(ema: float, step: int) -> float:
    """The moving average's decay after a phase's iteration ``step``: ``ema``, but no more
    than (1 + step) / (10 + step), so that a run from scratch averages its recent weights and
    not its random start (0.999 alone still keeps 37% of it after 1000 iterations). From
    iteration 8990 on it is ``ema`` (0.999) itself."""
    return min(ema, (1 + step) / (10 + step))


class Phase:
    """Base of GeometryPhase and TexturePhase: ``step`` one iteration, ``state`` in and out."""

    name = ""
    loss_names: tuple[str, ...] = ()

    def __init__(self, preset: TrainPreset, d: Dist) -> None:
        self.preset = preset
        self.dist = d
        self.device = d.device

    def autocast(self):
        """bfloat16 autocast when the preset asks for it (losses are taken in float32)."""
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.preset.bf16)

    def prepare(self, module: nn.Module, dims: int = 3) -> nn.Module:
        """To the device, channels-last (faster convolutions on CPU and GPU)."""
        fmt = torch.channels_last_3d if dims == 3 else torch.channels_last
        return module.to(self.device).to(memory_format=fmt)

    def adam(self, module: nn.Module) -> torch.optim.Adam:
        return torch.optim.Adam(module.parameters(), lr=self.preset.lr, betas=self.preset.betas)

    def build(self, generator: nn.Module, n_styles: int, dis: nn.Module,
              unused: bool = False) -> None:
        """The generator with its style codes, the (prepared) discriminators, their optimizers
        and DDP wrappers: what both phases train. ``unused``: some of the generator's updates
        leave some of its weights out (``ddp.wrap``)."""
        self.generator = generator
        self.codes = StyleCodes(n_styles)
        self.model = self.prepare(GeneratorWithCodes(generator, self.codes))
        self.dis = dis
        self.opt_g = self.adam(self.model)
        self.opt_d = self.adam(self.dis)
        self.model_ddp = ddp.wrap(self.model, self.dist, unused)
        self.dis_ddp = ddp.wrap(self.dis, self.dist)
        self.average = None
        if self.preset.ema > 0:
            self.average = copy.deepcopy(self.model).requires_grad_(False)

    @property
    def shipped(self) -> nn.Module:
        """The generator with codes that the model file gets: the average when there is one."""
        return self.model if self.average is None else self.average

    @torch.no_grad()
    def update_average(self, step: int) -> None:
        """One step of the moving average (``preset.ema``) towards the current weights, after
        the phase's iteration ``step`` (``average_decay``)."""
        if self.average is None:
            return
        weight = 1.0 - average_decay(self.preset.ema, step)
        for avg, new in zip(self.average.parameters(), self.model.parameters(), strict=True):
            avg.lerp_(new, weight)  # the generators have no buffers

    @staticmethod
    def update(opt: torch.optim.Optimizer, loss: torch.Tensor) -> None:
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    # ----- state (a subclass sets generator, codes, dis, opt_g, opt_d) ---------------------

    def models_state(self) -> dict:
        """What inference needs (goes into the model file too): the averaged generator and
        codes under ``preset.ema``, else the trained ones."""
        return self._generator_state(self.shipped)

    def _generator_state(self, model: nn.Module) -> dict:
        return {f"{self.name}_generator": model.generator.state_dict(),
                f"{self.name}_codes": model.codes.state_dict()}

    def training_state(self) -> dict:
        """Discriminators and optimizers; under ``preset.ema`` also the trained (not averaged)
        generator and codes, which a resumed run goes on from."""
        state = {"discriminators": self.dis.state_dict(), "opt_g": self.opt_g.state_dict(),
                 "opt_d": self.opt_d.state_dict()}
        if self.average is not None:
            state["trained"] = self._generator_state(self.model)
        return state

    def load(self, models: dict, training: dict) -> None:
        """Everything from a checkpoint; what is stored as None (discriminators after a preset
        upgrade, ``trainer.upgrade_preset``; everything but the generator from a model file,
        ``checkpoint.checkpoint_from_model``) keeps its new weights and optimizer. A moving
        average starts from ``models``; training goes on from the trained weights where the
        checkpoint has them (a run with ``preset.ema``), else from ``models`` too."""
        trained = training.get("trained") or models
        self.generator.load_state_dict(trained[f"{self.name}_generator"])
        self.codes.load_state_dict(trained[f"{self.name}_codes"])
        if self.average is not None:
            self.average.generator.load_state_dict(models[f"{self.name}_generator"])
            self.average.codes.load_state_dict(models[f"{self.name}_codes"])
        if training["opt_g"] is not None:
            self.opt_g.load_state_dict(training["opt_g"])
        else:
            log.warning("%s phase: a new generator optimizer (started from a model file, a "
                        "widened generator or a packed run)", self.name)
        if training["discriminators"] is not None:
            self.dis.load_state_dict(training["discriminators"])
            self.opt_d.load_state_dict(training["opt_d"])
        else:
            log.warning("%s phase: new discriminators (started from a model file or a changed "
                        "preset)", self.name)
        for opt in (self.opt_g, self.opt_d):  # a changed preset's optimizer settings apply
            for group in opt.param_groups:
                group["lr"], group["betas"] = self.preset.lr, self.preset.betas
