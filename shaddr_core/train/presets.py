"""Named training presets: network sizes, crops, schedule and precision, as dataclasses.

A preset travels inside every checkpoint (``TrainPreset.to_dict``), so a model is always
rebuilt from what trained it. Loss weights are per category (``categories.Category``); a
preset may replace each phase's two (``geometry_alpha``, ``geometry_beta``, ``texture_alpha``,
``texture_beta``) and the geometry phase's K/2 weight (``geometry_gamma``).
"""

from __future__ import annotations

import ast
from dataclasses import asdict, dataclass, field, fields, is_dataclass, replace

from shaddr_core.losses import NORMS
from shaddr_core.nets import DiscriminatorConfig, GeneratorConfig

CHOICES = {"texture_recon": NORMS, "texture_recon_geometry": ("generated", "truth")}
"""The preset fields that take one of a few words, and those words."""


@dataclass(frozen=True)
class TrainPreset:
    """Everything about a training run except the category and the data."""

    name: str
    geometry: GeneratorConfig = field(default_factory=GeneratorConfig)
    """Geometry generator widths and depths."""
    texture: GeneratorConfig = field(default_factory=GeneratorConfig)
    """Texture generator widths and depths."""
    geometry_discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    """The two 3D discriminators (K and K/2)."""
    texture_discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    """The 2D discriminators, one per view."""
    multiresolution: bool = True
    """False: the single-resolution ablation ("DECOR-GAN-up" in the paper): the geometry
    generator has no K/2 output, so no K/2 discriminator or reconstruction term either."""
    crop: int | None = None
    """Side of the random coarse crops that contain surface; None = whole shapes (their
    bounding box plus ``crop_margin``)."""
    crop_margin: int = 2
    """Coarse voxels around a whole shape's bounding box (2 = the paper's 16 fine voxels)."""
    augment: bool = False
    """Style crops in random orientations (quarter turns about the vertical, a mirror)."""
    extra_exemplars: int = 0
    """More exemplars per style: this many train-split content massings of the prepared data,
    built in each procedural style (``train.data.extra_exemplars``); a style crop comes from
    any of its style's shapes. 0 = the paper's one exemplar per style."""
    extra_adversarial: bool = True
    """False: the extra exemplars feed only the reconstruction terms, and the discriminators'
    real patches come from the bundled exemplar alone (the style the outputs should look
    like)."""
    extra_half_recon: bool = True
    """False: reconstruction crops from the extra exemplars train the K output alone; the K/2
    output reconstructs the bundled exemplar only (a test of whether the extras merge the
    styles through the K/2 path; they do not: checkpoints/README.md, session 11)."""
    style_negatives: float = 0.0
    """Weight of a third geometry discriminator term: a real crop of another style, which the
    style branch of the iteration's style must call fake, so that each branch tells its style
    from the others and not only real from generated. 0 = the paper's discriminator. (Tried in
    session 12: no gain in Div-IoU, alone or with alpha 2; checkpoints/README.md.)"""
    geometry_alpha: float | None = None
    """Weight of the style branch in the geometry generator loss; None = the category's
    ``alpha_geometry``."""
    geometry_beta: float | None = None
    """Weight of the geometry reconstruction terms; None = the category's ``beta``."""
    geometry_gamma: float | None = None
    """Weight of the K/2 adversarial term in the geometry generator loss; None = the
    category's ``gamma`` (0.1, the authors' code; the paper gives 0.5)."""
    texture_alpha: float | None = None
    """Weight of the style branch in the texture generator loss; None = the category's
    ``alpha_texture``."""
    texture_beta: float | None = None
    """Weight of the texture reconstruction term; None = the category's ``beta``."""
    geometry_steps: int = 40_000
    """Iterations of the geometry phase (one = a D step, a G step, reconstruction steps)."""
    texture_steps: int = 40_000
    """Iterations of the texture phase."""
    warmup_steps: int = 0
    """First geometry iterations that are reconstruction steps only (no GAN)."""
    recon_steps: int = 4
    """Reconstruction steps per iteration until ``recon_switch``."""
    recon_steps_after: int = 1
    """Reconstruction steps per iteration from ``recon_switch`` on."""
    recon_switch: int = 5000
    """Iteration at which ``recon_steps`` becomes ``recon_steps_after``."""
    texture_recon: str = "l2"
    """Distance of the texture reconstruction term: "l2" (the paper's) or "l1"
    (``losses.reconstruction_loss``)."""
    texture_recon_geometry: str = "generated"
    """The geometry the texture reconstruction term renders the generated colours on:
    "generated" (the paper's: the frozen geometry generator's output, whose openings need not
    be where the exemplar's are, so a pixel compares a pier's colour with a window's) or
    "truth" (the exemplar's own geometry: each colour is compared where it belongs)."""
    texture_palette: float = 0.0
    """Weight (>= 0) of a palette term beside each texture reconstruction term, relative to
    it: the distance between the mixes of colours of the rendered and the target view,
    wherever the pixels are (``losses.palette_loss``). Where the generator cannot tell which
    of a style's colours goes where, a per-pixel term teaches the median colour there; this
    one asks for each colour in its share and places none. 0 = no palette term."""
    lr: float = 1e-4
    """Adam learning rate of every optimizer (codes included)."""
    ema: float = 0.0
    """Decay per iteration of an exponential moving average of the generator and its codes;
    the model file (and the next phase) gets the average, not the last iteration's weights,
    which a GAN leaves jittering about; less over a phase's first iterations
    (``phase.average_decay``). 0 = off (the last weights)."""
    betas: tuple[float, float] = (0.9, 0.999)
    """Adam betas."""
    bf16: bool = False
    """bfloat16 autocast (fast on CPUs with AMX and on recent GPUs); losses stay float32."""
    checkpoint_every: int = 500
    """Iterations between checkpoints (and at the end of each phase)."""
    preview_every: int = 2000
    """Iterations between preview images and loss plots (0 = only at the end)."""
    preview_shapes: int = 2
    """Content shapes in a preview image (rows)."""
    preview_styles: int = 3
    """Styles in a preview image (columns)."""
    seed: int = 0
    """Seed of the weights and of the data sampling (each DDP rank offsets it)."""

    def __post_init__(self) -> None:
        for key, words in CHOICES.items():
            if getattr(self, key) not in words:
                raise ValueError(f"{key}: {getattr(self, key)!r} is not one of "
                                 + ", ".join(repr(w) for w in words))
        if self.texture_palette < 0:
            raise ValueError(f"texture_palette: {self.texture_palette} is below 0")

    def steps(self, phase: str) -> int:
        return self.geometry_steps if phase == "geometry" else self.texture_steps

    def recon_steps_at(self, step: int) -> int:
        return self.recon_steps if step < self.recon_switch else self.recon_steps_after

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainPreset:
        d = dict(d)
        for key in ("geometry", "texture"):
            d[key] = GeneratorConfig.from_dict(d[key])
        for key in ("geometry_discriminator", "texture_discriminator"):
            d[key] = DiscriminatorConfig.from_dict(d[key])
        d["betas"] = tuple(d["betas"])
        return cls(**d)


PAPER = TrainPreset(
    name="paper",
    # The authors' sizes (facts.md section 1): g = 32, d = 32, whole shapes, fp32, 20 epochs
    # of ~2000 building content shapes per phase.
    geometry=GeneratorConfig(),
    texture=GeneratorConfig(),
    geometry_discriminator=DiscriminatorConfig(width=32),
    texture_discriminator=DiscriminatorConfig(width=32),
    crop=None,
    geometry_steps=40_000,
    texture_steps=40_000,
    recon_steps=4,
    recon_steps_after=1,
    recon_switch=5000,
    lr=1e-4,
    bf16=False,
    checkpoint_every=1000,
    preview_every=2000,
)

_CPU_GEOMETRY = GeneratorConfig(
    # A 2-layer dilation-1 backbone (influence radius 5 coarse voxels: cheap incremental
    # edits) and 8 channels at the finest level, where a 256^3 pass spends most of its time.
    backbone_channels=(32, 128),
    dilations=(1, 1),
    head_channels=((64, 32), (32, 16), (8, 8)),
)

_CPU_TEXTURE = GeneratorConfig(
    # Colours at K/2 (a 2-stage head): one colour per 2^3 fine voxels, as the renderer and the
    # mesh colours upsample them.
    backbone_channels=(32, 128),
    dilations=(1, 1),
    head_channels=((32, 32), (16, 16)),
)

CPU = TrainPreset(
    name="cpu",
    # Trains on 2 CPU cores in hours and runs a 256^3 shape in under a second on them: narrow
    # generators, d = 16 discriminators capped at 64 channels, 6^3 coarse crops (48^3 fine)
    # with surface, style crops in random orientations (8 exemplars are few), bf16, a
    # reconstruction warm-up and Adam 2e-4 / (0.5, 0.999) (the suggestions of facts.md
    # section 3); an L1 texture reconstruction term (truer colours than L2's blend: see
    # checkpoints/README.md).
    geometry=_CPU_GEOMETRY,
    texture=_CPU_TEXTURE,
    geometry_discriminator=DiscriminatorConfig(width=16, max_channels=64),
    texture_discriminator=DiscriminatorConfig(width=16, max_channels=64),
    crop=6,
    augment=True,
    geometry_steps=58_000,
    texture_steps=16_000,
    texture_recon="l1",
    warmup_steps=1000,
    recon_steps=2,
    recon_steps_after=1,
    recon_switch=4000,
    lr=2e-4,
    betas=(0.5, 0.999),
    bf16=True,
    checkpoint_every=250,
    preview_every=1000,
)

CPU_SINGLE = replace(
    CPU,
    # The paper's single-resolution ablation ("DECOR-GAN-up") with the CPU preset's budget.
    name="cpu-single",
    multiresolution=False,
)

CPU_WIDE = replace(
    CPU,
    # The cpu preset with a geometry backbone dilated (2, 2): it reaches about 6 coarse cells
    # instead of 4, so fewer cells along a long wall look alike to it (checkpoints/README.md).
    name="cpu-wide",
    geometry=replace(_CPU_GEOMETRY, dilations=(2, 2)),
)

CPU_WIDE_SINGLE = replace(
    CPU_WIDE,
    # The single-resolution ablation of ``cpu-wide``.
    name="cpu-wide-single",
    multiresolution=False,
)

CPU_MULTI = replace(
    CPU,
    # The cpu preset with 3 exemplars per style instead of 1 (a trial: checkpoints/README.md,
    # session 8).
    name="cpu-multi",
    extra_exemplars=2,
)

CPU_MULTI_SINGLE = replace(
    CPU_MULTI,
    # The single-resolution ablation of ``cpu-multi``.
    name="cpu-multi-single",
    multiresolution=False,
)

CPU_MULTI_RECON = replace(
    CPU_MULTI,
    # ``cpu-multi`` with the extra exemplars as reconstruction pairs only: the discriminators
    # see the bundled exemplar alone. The shipped building model's geometry 58000-66000
    # (checkpoints/README.md).
    name="cpu-multi-recon",
    extra_adversarial=False,
)

CPU_MULTI_RECON_FINE = replace(
    CPU_MULTI_RECON,
    # ``cpu-multi-recon`` with the extras reconstructing the K output only. Its ablation is
    # ``cpu-multi-recon-single`` (no K/2 output, so the field changes nothing there).
    name="cpu-multi-recon-fine",
    extra_half_recon=False,
)

CPU_MULTI_RECON_NEG = replace(
    CPU_MULTI_RECON,
    # ``cpu-multi-recon`` with each style branch also shown the other styles' real crops as
    # fake (``style_negatives``): a trial against styles that drift together, which did not
    # help (checkpoints/README.md, session 12).
    name="cpu-multi-recon-neg",
    style_negatives=1.0,
)

CPU_MULTI_RECON_SINGLE = replace(
    CPU_MULTI_RECON,
    # The single-resolution ablation of ``cpu-multi-recon``.
    name="cpu-multi-recon-single",
    multiresolution=False,
)

CPU_MULTI_RECON_AB = replace(
    CPU_MULTI_RECON,
    # ``cpu-multi-recon`` with the geometry style branch weighted 2 (building: 0.5) and the
    # geometry reconstruction 20 (10): the shipped building model's geometry 66000-69000,
    # which keep each style apart (checkpoints/README.md, sessions 12 and 13).
    name="cpu-multi-recon-ab",
    geometry_alpha=2.0,
    geometry_beta=20.0,
)

CPU_MULTI_RECON_AB_SINGLE = replace(
    CPU_MULTI_RECON_AB,
    # The single-resolution ablation of ``cpu-multi-recon-ab``.
    name="cpu-multi-recon-ab-single",
    multiresolution=False,
)

CPU_MULTI_RECON_ABX4 = replace(
    CPU_MULTI_RECON_AB,
    # ``cpu-multi-recon-ab`` with 5 exemplars per style instead of 3: the shipped building
    # model's geometry 69000-72000 (checkpoints/README.md, sessions 13 and 14).
    name="cpu-multi-recon-abx4",
    extra_exemplars=4,
)

CPU_MULTI_RECON_ABX4_SINGLE = replace(
    CPU_MULTI_RECON_ABX4,
    # The single-resolution ablation of ``cpu-multi-recon-abx4``.
    name="cpu-multi-recon-abx4-single",
    multiresolution=False,
)

CPU_MULTI_RECON_ABX8_EMA = replace(
    CPU_MULTI_RECON_ABX4,
    # 9 exemplars per style and a moving average of the generator (decay 0.999), which keeps
    # the styles apart that the extras alone merge: the shipped building model's geometry
    # 72000-78000 and texture 18500-21000 (checkpoints/README.md, sessions 15 and 16).
    name="cpu-multi-recon-abx8-ema",
    extra_exemplars=8,
    ema=0.999,
)

CPU_MULTI_RECON_ABX8_EMA_SINGLE = replace(
    CPU_MULTI_RECON_ABX8_EMA,
    # The single-resolution ablation of ``cpu-multi-recon-abx8-ema``.
    name="cpu-multi-recon-abx8-ema-single",
    multiresolution=False,
)

CPU_MULTI_RECON_ABX8_EMA_HEIGHT = replace(
    CPU_MULTI_RECON_ABX8_EMA,
    # ``cpu-multi-recon-abx8-ema`` whose geometry backbone also sees each row's height in
    # floors of 3 coarse rows (the building storey) and the ground row, which occupancy alone
    # cannot tell a wall cell (checkpoints/README.md, sessions 8 and 19). ``--init`` from a
    # run without it starts with the new input's weights at zero: the same outputs.
    name="cpu-multi-recon-abx8-ema-height",
    geometry=replace(_CPU_GEOMETRY, height_period=3),
)

CPU_MULTI_RECON_ABX8_EMA_HEIGHT_SINGLE = replace(
    CPU_MULTI_RECON_ABX8_EMA_HEIGHT,
    # The single-resolution ablation of ``cpu-multi-recon-abx8-ema-height``.
    name="cpu-multi-recon-abx8-ema-height-single",
    multiresolution=False,
)

CPU_WIDE_MULTI_RECON_ABX8_EMA = replace(
    CPU_MULTI_RECON_ABX8_EMA,
    name="cpu-wide-multi-recon-abx8-ema",
    geometry=CPU_WIDE.geometry,
)

CPU_WIDE_MULTI_RECON_ABX8_EMA_SINGLE = replace(
    CPU_WIDE_MULTI_RECON_ABX8_EMA,
    name="cpu-wide-multi-recon-abx8-ema-single",
    multiresolution=False,
)

CPU_MULTI_RECON_ABX8_EMA_COARSE2X = replace(
    CPU_MULTI_RECON_ABX8_EMA,
    # ``cpu-multi-recon-abx8-ema`` with twice the channels in the coarse half of the geometry
    # generator (the backbone and the first x2 stage, up to 4x their weights), which carved more of
    # the truth's recesses in a trial of reconstruction alone (checkpoints/README.md, session
    # 33). ``--init`` from the narrower run copies its channels (``train.widen``).
    name="cpu-multi-recon-abx8-ema-coarse2x",
    geometry=replace(_CPU_GEOMETRY, backbone_channels=(64, 256),
                     head_channels=((128, 64), *_CPU_GEOMETRY.head_channels[1:])),
)

CPU_MULTI_RECON_ABX8_EMA_COARSE2X_SINGLE = replace(
    CPU_MULTI_RECON_ABX8_EMA_COARSE2X,
    # The single-resolution ablation of ``cpu-multi-recon-abx8-ema-coarse2x``.
    name="cpu-multi-recon-abx8-ema-coarse2x-single",
    multiresolution=False,
)

CPU_RECIPE = replace(
    CPU_MULTI_RECON_ABX8_EMA,
    # The shipped recipe as one run from scratch at the shipped widths: the geometry of
    # ``cpu-multi-recon-abx8-ema`` from its first iteration, then the shipped texture phase (the
    # reconstruction on the exemplar's geometry, the palette term and the geometry generator's
    # x4 features), so that one command makes the whole model where the shipped one is nine
    # stages (checkpoints/README.md, session 65). The control of ``cpu-backbone2x-height``.
    name="cpu-recipe",
    texture=replace(_CPU_TEXTURE, geometry_features=16),
    texture_recon_geometry="truth",
    texture_palette=1.0,
    geometry_steps=40_000,
    texture_steps=20_000,
)

CPU_RECIPE_SINGLE = replace(
    CPU_RECIPE,
    # The single-resolution ablation of ``cpu-recipe``.
    name="cpu-recipe-single",
    multiresolution=False,
)

CPU_BACKBONE2X_HEIGHT = replace(
    CPU_RECIPE,
    # ``cpu-recipe`` with the geometry backbone at twice the channels (64, 256) and the height
    # input: in trials of reconstruction alone they placed more of the truth's carved detail at
    # the same precision, and at 0.7x the cost of also widening the first x2 stage, which
    # placed no more in all (checkpoints/README.md, sessions 51 and 54).
    name="cpu-backbone2x-height",
    geometry=replace(_CPU_GEOMETRY, backbone_channels=(64, 256), height_period=3),
)

CPU_BACKBONE2X_HEIGHT_SINGLE = replace(
    CPU_BACKBONE2X_HEIGHT,
    # The single-resolution ablation of ``cpu-backbone2x-height``.
    name="cpu-backbone2x-height-single",
    multiresolution=False,
)

_SMOKE_GENERATOR = GeneratorConfig(
    backbone_channels=(8,), dilations=(1,), head_channels=((8, 8), (8, 8), (4, 4))
)

SMOKE = TrainPreset(
    name="smoke",
    # For tests: tiny networks, 5^3 crops (the smallest the K/2 discriminator mask allows).
    geometry=_SMOKE_GENERATOR,
    texture=replace(_SMOKE_GENERATOR, head_channels=((8, 8), (8, 8))),
    geometry_discriminator=DiscriminatorConfig(width=4, max_channels=8),
    texture_discriminator=DiscriminatorConfig(width=4, max_channels=8),
    crop=5,
    texture_recon="l1",  # the cpu preset's
    geometry_steps=20,
    texture_steps=32,
    recon_steps=2,
    recon_steps_after=1,
    recon_switch=10,
    lr=2e-3,
    betas=(0.5, 0.999),
    bf16=True,
    checkpoint_every=5,
    preview_every=0,
    preview_shapes=1,
    preview_styles=2,
)

PRESETS: dict[str, TrainPreset] = {
    p.name: p for p in (PAPER, CPU, CPU_SINGLE, CPU_WIDE, CPU_WIDE_SINGLE, CPU_MULTI,
                        CPU_MULTI_SINGLE, CPU_MULTI_RECON, CPU_MULTI_RECON_FINE,
                        CPU_MULTI_RECON_NEG, CPU_MULTI_RECON_SINGLE, CPU_MULTI_RECON_AB,
                        CPU_MULTI_RECON_AB_SINGLE, CPU_MULTI_RECON_ABX4,
                        CPU_MULTI_RECON_ABX4_SINGLE, CPU_MULTI_RECON_ABX8_EMA,
                        CPU_MULTI_RECON_ABX8_EMA_SINGLE, CPU_MULTI_RECON_ABX8_EMA_HEIGHT,
                        CPU_MULTI_RECON_ABX8_EMA_HEIGHT_SINGLE, CPU_WIDE_MULTI_RECON_ABX8_EMA,
                        CPU_WIDE_MULTI_RECON_ABX8_EMA_SINGLE, CPU_MULTI_RECON_ABX8_EMA_COARSE2X,
                        CPU_MULTI_RECON_ABX8_EMA_COARSE2X_SINGLE, CPU_RECIPE, CPU_RECIPE_SINGLE,
                        CPU_BACKBONE2X_HEIGHT,
                        CPU_BACKBONE2X_HEIGHT_SINGLE, SMOKE)}


def get_preset(name: str) -> TrainPreset:
    """A preset by name; unknown names list the known ones (``override_preset`` replaces
    fields)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; known presets: "
                         f"{', '.join(sorted(PRESETS))}") from None


def _tuples(value: object) -> object:
    """Lists (at any depth) as tuples, as the configs hold them."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list | tuple) else value


_KINDS = {"int": int, "float": float, "bool": bool, "str": str, "tuple": tuple}


def _parse_value(key: str, text: str, annotation: str) -> object:
    """``text`` as a Python literal of the field's declared type (``annotation``, e.g.
    "float | None"); an int may stand for a float, and a string field takes bare text
    (``texture_recon=l1``)."""
    names = [a.strip() for a in annotation.split("|")]
    try:
        value = _tuples(ast.literal_eval(text))
    except (ValueError, SyntaxError):
        if names[0] == "str":
            return text
        raise ValueError(f"--set {key}: {text!r} is not a Python literal") from None
    if value is None and "None" in names:
        return value
    kind = _KINDS.get(names[0].split("[")[0])
    if kind is float and type(value) is int:
        return float(value)
    if kind is not None and type(value) is not kind:
        raise ValueError(f"--set {key}: expected {annotation}, got {text!r}")
    return value


def override_preset(preset: TrainPreset, assignments: list[str]) -> TrainPreset:
    """``preset`` with fields replaced by ``FIELD=VALUE`` assignments (``shaddr-core train
    --set``): a top-level field (``geometry_beta=40``) or one of a network config
    (``geometry.dilations=(2,2)``), the value a Python literal. The checkpoint stores the
    result, so a run resumed without ``--preset`` keeps it."""
    top = {f.name: f for f in fields(TrainPreset) if f.name != "name"}
    for assignment in assignments:
        key, sep, text = assignment.partition("=")
        key = key.strip()
        if not sep:
            raise ValueError(f"--set {assignment!r}: expected FIELD=VALUE")
        outer, _, inner = key.partition(".")
        if outer not in top:
            raise ValueError(f"--set {key}: no such preset field; known: {', '.join(sorted(top))}")
        current = getattr(preset, outer)
        if not inner:
            if is_dataclass(current):
                raise ValueError(f"--set {key}: set one of its fields, e.g. {key}."
                                 f"{fields(current)[0].name}=...")
            value = _parse_value(key, text, top[outer].type)
            try:
                preset = replace(preset, **{outer: value})
            except ValueError as exc:  # a word field's check names the field itself
                raise ValueError(f"--set {exc}") from None
            continue
        inners = {f.name: f for f in fields(current)} if is_dataclass(current) else {}
        if inner not in inners:
            raise ValueError(f"--set {key}: {outer} has no field {inner!r}"
                             + (f"; known: {', '.join(sorted(inners))}" if inners else ""))
        value = _parse_value(key, text, inners[inner].type)
        try:
            preset = replace(preset, **{outer: replace(current, **{inner: value})})
        except (ValueError, TypeError) as exc:
            raise ValueError(f"--set {key}: {exc}") from None
    return preset
