"""Widen a trained generator's layers without changing what it computes (Net2WiderNet).

A run that moves to a wider preset can start from a narrower run's weights instead of from
scratch: each layer's new channels copy existing ones (weights, bias and code bias), and the
next layer's weights from each copied channel are split evenly between its copies, so the
wider network gives the same outputs. The copies would then get the same gradients forever;
a little noise on their incoming weights (``noise`` times the layer's weight spread) sets
them apart, at the price of outputs that differ slightly from the narrow network's.
"""

from __future__ import annotations

import torch

from shaddr_core.nets.generator import GeneratorConfig


def layer_channels(cfg: GeneratorConfig) -> list[tuple[str, int, bool]]:
    """The generator's channel-producing layers in order: (state dict prefix, output channels,
    whether it is a transposed conv, whose weight is laid out (in, out, ...))."""
    layers = [(f"backbone_layers.{i}", c, False) for i, c in enumerate(cfg.backbone_channels)]
    k = 0
    for stage in cfg.head_channels:
        for j, c in enumerate(stage):
            layers.append((f"head_layers.{k}", c, j == 0))
            k += 1
    return layers


def widening_problem(have: GeneratorConfig, want: GeneratorConfig) -> str | None:
    """Why ``have``'s weights cannot be widened into ``want``, or None when they can (the same
    layers, dilations, input and output convs, and no layer narrower)."""
    if (have.dilations, have.out_width, have.height_period, have.geometry_features) != \
            (want.dilations, want.out_width, want.height_period, want.geometry_features):
        return ("dilations, output width, height input and geometry features must stay the "
                "same (an input is added by a second --init, and never dropped)")
    if [len(s) for s in have.head_channels] != [len(s) for s in want.head_channels]:
        return "the head must keep its stages and layers"
    pairs = zip(layer_channels(have), layer_channels(want), strict=True)
    if any(w < h for (_, h, _), (_, w, _) in pairs):
        return "no layer may get narrower"
    return None


def _copies(old: int, new: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Which old channel each of ``new`` channels copies (the first ``old`` are themselves,
    then round and round), and how many copies each old channel has."""
    source = torch.arange(new) % old
    return source, torch.bincount(source, minlength=old)


def widen_state(state: dict[str, torch.Tensor], have: GeneratorConfig, want: GeneratorConfig,
                noise: float = 0.01, seed: int = 0) -> dict[str, torch.Tensor]:
    """A generator state dict of config ``have`` as one of config ``want``.

    noise : std of the noise added to each new channel's incoming weights, relative to the
        layer's weight std (0: exactly the same outputs).
    seed : the noise's seed; the same seed widens a run's averaged and trained generators
        alike, so that their channels still correspond.
    Raises ValueError when ``widening_problem`` names one, or when ``state`` is not a
    generator of config ``have``.
    """
    problem = widening_problem(have, want)
    if problem is not None:
        raise ValueError(f"cannot widen {have} into {want}: {problem}")
    for prefix, old, transposed in layer_channels(have):
        w = state.get(f"{prefix}.conv.weight")
        channels = None if w is None else w.shape[1 if transposed else 0]
        if channels != old:
            found = "is missing" if w is None else f"has {channels} channels"
            raise ValueError(f"the weights are not of the generator to widen: {prefix} "
                             f"{found}, not {old}")
    rng = torch.Generator().manual_seed(seed)
    out = dict(state)
    previous: tuple[torch.Tensor, torch.Tensor] | None = None  # the last layer's copies
    taps: dict[str, tuple[torch.Tensor, torch.Tensor]] = {}  # a layer -> its copies
    for (prefix, old, transposed), (_, new, _) in zip(layer_channels(have), layer_channels(want),
                                                     strict=True):
        in_dim, out_dim = (0, 1) if transposed else (1, 0)
        w = state[f"{prefix}.conv.weight"]
        spread = float(w.float().std())
        if previous is not None:
            w = _split_inputs(w, in_dim, *previous)
        source, counts = _copies(old, new)
        w = w.index_select(out_dim, source)
        extra = w.narrow(out_dim, old, new - old)
        if noise and new > old:
            extra += noise * spread * torch.randn(extra.shape, generator=rng, dtype=w.dtype)
        out[f"{prefix}.conv.weight"] = w
        out[f"{prefix}.conv.bias"] = state[f"{prefix}.conv.bias"][source]
        if f"{prefix}.code.weight" in state:
            out[f"{prefix}.code.weight"] = state[f"{prefix}.code.weight"][source]
        previous = taps[prefix] = (source, counts)
    # The output convs read the last layer ("fine") and the last of stage 2 ("half"); a
    # model without one of them has no weights for it.
    layers = [prefix for prefix, _, _ in layer_channels(have)]
    stage2_last = len(have.backbone_channels) + sum(len(s) for s in have.head_channels[:2]) - 1
    readers = {"outputs.to_fine": layers[-1], "outputs.to_half": layers[stage2_last]}
    for name, prefix in readers.items():
        if f"{name}.weight" in state:
            out[f"{name}.weight"] = _split_inputs(state[f"{name}.weight"], 1, *taps[prefix])
    return out


def _split_inputs(w: torch.Tensor, dim: int, source: torch.Tensor, counts: torch.Tensor
                  ) -> torch.Tensor:
    """``w``'s input channels (along ``dim``) copied like the layer before it, each copy
    carrying an even share of the old weight, so that the copies together add up as before."""
    share = (1.0 / counts[source]).to(w.dtype)
    shape = [1] * w.dim()
    shape[dim] = -1
    return w.index_select(dim, source) * share.view(shape)
