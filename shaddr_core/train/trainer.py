"""``shaddr-core train``: run the geometry phase, then the texture phase, resumably.

Output folder: ``checkpoint.pt`` (everything, to resume), ``model.pt`` (what inference
loads), ``config.json``, ``losses_<phase>.csv`` and ``.png``, ``previews/<phase>_<step>.png``.
Under torchrun every rank trains on its share of the content shapes; rank 0 writes the files.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from shaddr_core.categories import Category
from shaddr_core.errors import CheckpointError, ShaddrError, VoxelFileError
from shaddr_core.formats.npz import load_coarse_npz, load_style
from shaddr_core.nets import GeneratorConfig, GeometryGenerator, TextureGenerator, bf16_supported
from shaddr_core.shapes import StyleShape
from shaddr_core.style_library import list_styles
from shaddr_core.train import ddp
from shaddr_core.train.checkpoint import (
    CHECKPOINT_NAME,
    MODEL_NAME,
    atomic_save,
    load_checkpoint,
    model_from_checkpoint,
    new_checkpoint,
    remove_stale_temporaries,
)
from shaddr_core.train.data import (
    CropSampler,
    StyleData,
    extra_exemplars,
    prepare_style,
    share,
)
from shaddr_core.train.geometry import GeometryPhase
from shaddr_core.train.monitor import LossLog, save_preview, view_image
from shaddr_core.train.phase import Phase
from shaddr_core.train.presets import TrainPreset
from shaddr_core.train.texture import TexturePhase
from shaddr_core.train.widen import widen_state, widening_problem
from shaddr_core.voxels import bounding_box, crop_box, ground_row

log = logging.getLogger(__name__)

PHASES = ("geometry", "texture")
PREVIEW_VIEWS = ("front", "left")


@dataclass
class TrainJob:
    """One ``shaddr-core train`` invocation."""

    category: Category
    preset: TrainPreset
    phase: str
    """"geometry", "texture" or "all" (geometry, then texture)."""
    out_dir: Path
    data_dir: Path
    """Content shapes: a ``shaddr-core prepare`` folder (its train split) or a folder of
    ``*.npz`` coarse grids."""
    styles_dir: Path | None = None
    """Folder of style shapes to use instead of the category's style library."""
    steps: int | None = None
    """Iterations per phase (default: the preset's)."""
    resume: bool = False
    device: str = "cpu"
    preset_given: bool = False
    """The preset was named on the command line (it must then match a resumed run's)."""
    bf16: bool | None = None
    """Override of the preset's precision (also on resume): True bf16, False fp32."""
    init: Path | None = None
    """A new run that starts from this checkpoint (or run folder): its weights, optimizers and
    step counts under ``preset``, whose weight shapes must be the same (a fine-tune)."""
    fresh: tuple[str, ...] = ()
    """Phases that a run from ``init`` starts anew instead of taking them from it (for
    example a new texture generator on a trained geometry)."""


# ----- data -----------------------------------------------------------------------------------

def load_styles(category: Category, styles_dir: Path | None) -> list[StyleShape]:
    """The style shapes to train on: ``styles_dir/*.npz`` or the category's library."""
    if styles_dir is not None:
        files = sorted(Path(styles_dir).glob("*.npz"))
        where = Path(styles_dir)
    else:
        files = [s.path for s in list_styles(category.name)]
        where = Path(f"<{category.name} style library>")
    if not files:
        raise VoxelFileError(where, "no style shapes (*.npz) to train on; add some with "
                                    "`shaddr-core import-style` or pass --styles DIR")
    styles = [load_style(f) for f in files]
    for s in styles:
        if s.resolution != category.fine:
            log.warning("style %r is %d^3, the %s category expects %d^3", s.name,
                        s.resolution, category.name, category.fine)
    return styles


def load_contents(category: Category, data_dir: Path) -> list[np.ndarray]:
    """The coarse content shapes to train on: the train split of a ``shaddr-core prepare``
    folder (it has an index), or else every ``*.npz`` coarse grid directly in ``data_dir``."""
    from shaddr_core import prepare

    data_dir = Path(data_dir)
    if (data_dir / prepare.INDEX).is_file():
        shapes = prepare.load_content(data_dir, "train")
    else:
        files = sorted(data_dir.glob("*.npz")) if data_dir.is_dir() else []
        shapes = [load_coarse_npz(f, category.name) for f in files]
    if not shapes:
        raise VoxelFileError(data_dir, "no content shapes (*.npz) found; run `shaddr-core "
                                       f"prepare --category {category.name}` first or pass "
                                       "--data DIR")
    return [s.occupancy for s in shapes]


# ----- one phase ------------------------------------------------------------------------------

class _Run:
    """The state of one phase being trained: the phase, its sampler, its files."""

    def __init__(self, job: TrainJob, d: ddp.Dist, ckpt: dict, phase: Phase,
                 styles: list[StyleData], contents: list[np.ndarray],
                 alternatives: list[list[StyleData]]) -> None:
        self.job, self.dist, self.ckpt, self.phase = job, d, ckpt, phase
        self.preset = phase.preset
        self.styles = styles
        self.contents = contents
        state = ckpt["phases"].get(phase.name)
        self.start = state["step"] if state else 0
        geometry = ckpt["phases"].get("geometry")
        self.geometry_step = geometry["step"] if geometry else 0  # what texture trains on
        if state and phase.name == "texture" and state.get("geometry_step") != self.geometry_step:
            log.warning("the geometry phase moved since the texture phase was saved (step %s "
                        "-> %d): the texture phase continues on the new geometry",
                        state.get("geometry_step", "?"), self.geometry_step)
        seq = np.random.SeedSequence([self.preset.seed, d.rank, PHASES.index(phase.name)])
        rng = np.random.default_rng(seq)
        if state:
            phase.load(state["models"], state["training"])
            saved = state["rng"]  # None: started from a model file, so new random streams
            if saved is not None and len(saved) == d.world:
                rng.bit_generator.state = saved[d.rank]
            elif saved is not None:
                log.warning("resumed on %d processes, trained on %d: new random streams",
                            d.world, len(saved))
            if state["torch_rng"] is not None:
                torch.set_rng_state(state["torch_rng"])
        mine = [contents[i] for i in share(len(contents), d.rank, d.world)]
        self.sampler = CropSampler(
            styles, mine, phase.halo, self.preset.crop, self.preset.crop_margin,
            mask_dilation=1 if job.category.coarse == 32 else 0, rng=rng, device=d.device,
            symmetric=job.category.symmetric, augment=self.preset.augment,
            alternatives=alternatives, colors=phase.name == "texture")
        self.log = None
        if d.main:
            self.log = LossLog(job.out_dir / f"losses_{phase.name}.csv", phase.loss_names,
                               self.start)

    def save(self, step: int) -> None:
        """Checkpoint: every rank keeps the state (the next phase builds on it), rank 0
        writes it."""
        states = ddp.gather(self.sampler.rng.bit_generator.state, self.dist)
        ddp.check_in_sync(self.phase.model, self.dist, f"the {self.phase.name} generator")
        ddp.check_in_sync(self.phase.dis, self.dist, f"the {self.phase.name} discriminators")
        self.ckpt["phases"][self.phase.name] = {
            "step": step,
            "geometry_step": step if self.phase.name == "geometry" else self.geometry_step,
            "models": self.phase.models_state(),
            "training": self.phase.training_state(),
            "rng": states,
            "torch_rng": torch.get_rng_state(),
        }
        if not self.dist.main:
            return
        atomic_save(self.ckpt, self.job.out_dir / CHECKPOINT_NAME)
        atomic_save(model_from_checkpoint(self.ckpt), self.job.out_dir / MODEL_NAME)

    def preview(self, step: int) -> None:
        """Rendered views: the styles themselves, then content shapes x styles."""
        p = self.preset
        styles = list(range(min(p.preview_styles, len(self.styles))))
        row = []
        for s in styles:
            target = torch.from_numpy(self.styles[s].target_fine)[None, None]
            colors = torch.from_numpy(self.styles[s].colors / 255.0).float()
            colors = colors.permute(3, 0, 1, 2)[None]
            row.append(np.hstack([view_image(target, colors, v) for v in PREVIEW_VIEWS]))
        cells = [row]
        for coarse in self.contents[: p.preview_shapes]:
            lo, hi = bounding_box(coarse)
            block, offset = crop_box(coarse, lo - 1, hi + 1, pad=self.phase.halo)
            x = torch.from_numpy(block.astype(np.float32))[None, None].to(self.dist.device)
            row = []
            for s in styles:
                geo, rgb = self.phase.preview_generate(x, int(offset[1]) - ground_row(coarse), s)
                geo, rgb = geo.cpu(), (rgb.cpu() if rgb is not None else None)
                row.append(np.hstack([view_image(geo, rgb, v) for v in PREVIEW_VIEWS]))
            cells.append(row)
        out = self.job.out_dir / "previews" / f"{self.phase.name}_{step:06d}.png"
        save_preview(cells, out)
        self.log.plot(self.job.out_dir / f"losses_{self.phase.name}.png",
                      f"{self.job.category.name}: {self.phase.name} phase ({p.name} preset)")

    def run(self, target: int) -> None:
        p = self.preset
        bar = tqdm(total=target, initial=self.start, desc=self.phase.name, unit="it",
                   disable=not self.dist.main, dynamic_ncols=True)
        for step in range(self.start, target):
            t0 = time.perf_counter()
            losses = self.phase.step(step, self.sampler)
            self.phase.update_average(step)
            seconds = time.perf_counter() - t0
            done = step + 1
            if self.log is not None:
                self.log.append(step, seconds, losses)
                bar.set_postfix({k: f"{v:.3g}" for k, v in losses.items() if v == v},  # not NaN
                                refresh=False)
                bar.update(1)
            if done % p.checkpoint_every == 0 or done == target:
                self.save(done)
            preview_due = p.preview_every and done % p.preview_every == 0
            if self.dist.main and (preview_due or done == target):
                self.preview(done)
        bar.close()


# ----- the whole job --------------------------------------------------------------------------

def _open_checkpoint(job: TrainJob, style_names: list[str], d: ddp.Dist) -> dict:
    path = job.out_dir / CHECKPOINT_NAME
    needs_existing = job.resume or job.phase == "texture"
    if job.fresh and job.init is None:
        raise ShaddrError("--fresh needs --init: it names phases of --init's run to start anew")
    if job.init is not None and needs_existing:
        raise ShaddrError("--init starts a new run from another one's weights; it cannot "
                          "resume a run or start at the texture phase")
    if not needs_existing:
        if path.exists():
            raise CheckpointError(path, "a run already exists here; pass --resume to continue "
                                        "it or choose another --out")
        if job.init is not None:
            return _init_checkpoint(job, style_names, d.main)
        return new_checkpoint(job.category, job.preset, style_names, d.world)
    if not path.exists():
        what = "nothing to resume" if job.resume else \
            "the texture phase needs a trained geometry phase here (run --phase geometry)"
        raise CheckpointError(path, what)
    ckpt = load_checkpoint(path)
    _check_run(ckpt, path, job, style_names)
    if job.preset_given and ckpt["preset"]["name"] != job.preset.name:
        raise CheckpointError(path, f"trained with preset {ckpt['preset']['name']!r}, not "
                                    f"{job.preset.name!r}")
    return ckpt


def _check_run(ckpt: dict, path: Path, job: TrainJob, style_names: list[str]) -> None:
    """A checkpoint to build on must be of this category and these styles."""
    if ckpt["category"]["name"] != job.category.name:
        raise CheckpointError(path, f"trained for {ckpt['category']['name']!r}, not "
                                    f"{job.category.name!r}")
    if ckpt["style_names"] != style_names:
        raise CheckpointError(path, f"trained on styles {ckpt['style_names']}, now given "
                                    f"{style_names}")


def _init_checkpoint(job: TrainJob, style_names: list[str], main: bool) -> dict:
    """``job.init``'s checkpoint under ``job.preset`` (a new run); the main process copies its
    loss logs into the new run folder so that the plots show the whole history.

    ``job.init`` is a run folder, a checkpoint or a model file. A folder's ``model.pt``
    supplies the phases its ``checkpoint.pt`` lacks (or all of them, when it has none), as
    generators with new discriminators and optimizers: the shipped ``checkpoints/building``
    keeps the geometry phase's full state and the texture generator only in its model file.
    The phases in ``job.fresh`` are left out, so the run starts them anew."""
    src = Path(job.init)
    path = src / CHECKPOINT_NAME if src.is_dir() else src
    if src.is_dir() and not path.exists():
        path = src / MODEL_NAME  # a shipped folder with no training state
    ckpt = load_checkpoint(path, from_model=True)
    _check_run(ckpt, path, job, style_names)
    model = src / MODEL_NAME
    if src.is_dir() and path != model and model.exists():
        shipped = load_checkpoint(model, from_model=True)
        _check_run(shipped, model, job, style_names)
        for phase, state in shipped["phases"].items():
            if phase not in ckpt["phases"]:
                log.info("%s phase: its generator from %s (new discriminators and optimizers)",
                         phase, model)
                ckpt["phases"][phase] = state
    for phase in job.fresh:
        if ckpt["phases"].pop(phase, None) is not None:
            log.info("%s phase: starts anew (--fresh), not from %s", phase, src)
        else:
            log.info("%s phase: %s has none, so it starts anew anyway", phase, src)
    if job.fresh and not ckpt["phases"]:
        raise ShaddrError(f"--fresh {' '.join(job.fresh)} leaves nothing of {src} to start "
                          "from; leave out --init")
    preset = job.preset
    old = TrainPreset.from_dict(ckpt["preset"])
    builders = {"geometry": lambda: GeometryGenerator(preset.geometry, preset.multiresolution),
                "texture": lambda: TextureGenerator(preset.texture)}
    for phase, state in ckpt["phases"].items():
        want = {k: v.shape for k, v in builders[phase]().state_dict().items()}
        have = {k: v.shape for k, v in state["models"][f"{phase}_generator"].items()}
        grown = _grown_input(want, have)
        if grown is not None:
            _add_input_channels(state, phase, list(want), grown, want[grown][1])
            log.info("%s phase: %s gains %d input channels (a height input or the geometry's "
                     "features; zero weights: the same outputs to start with)", phase, grown,
                     want[grown][1] - have[grown][1])
            have = want
        problem = None
        changed = getattr(old, phase) != getattr(preset, phase)
        if want != have and changed:
            problem = widening_problem(getattr(old, phase), getattr(preset, phase))
        if want != have and changed and problem is None:
            try:
                _widen(state, phase, getattr(old, phase), getattr(preset, phase), preset.seed)
            except ValueError as exc:
                raise CheckpointError(path, f"its {phase} generator: {exc}") from None
            log.info("%s phase: the generator widened from %s to %s (copied channels: about "
                     "the same outputs to start with; a new generator optimizer)", phase,
                     _widths(getattr(old, phase)), _widths(getattr(preset, phase)))
            have = {k: v.shape for k, v in state["models"][f"{phase}_generator"].items()}
        if want != have:
            why = f" (and cannot be widened into them: {problem})" if problem else ""
            hint = _input_hint(getattr(old, phase), getattr(preset, phase), phase)
            raise CheckpointError(path, f"its {phase} generator's weights do not fit the "
                                        f"{preset.name} preset's networks{why}{hint}")
    log.info("starting from %s (%s preset, %s) with the %s preset", path, old.name,
             ", ".join(f"{k} {v['step']}" for k, v in ckpt["phases"].items()), preset.name)
    _restart_changed_discriminators(ckpt, old, preset)
    ckpt["preset"] = preset.to_dict()
    job.out_dir.mkdir(parents=True, exist_ok=True)
    for phase in ckpt["phases"]:
        csv = path.parent / f"losses_{phase}.csv"
        if main and csv.is_file():
            shutil.copyfile(csv, job.out_dir / csv.name)
    return ckpt


def _input_hint(have: GeneratorConfig, want: GeneratorConfig, phase: str) -> str:
    """The ``--set`` that gives a preset's generator ``want`` the extra inputs that ``have``'s
    weights read, at their width, or "" when it has them all."""
    sets = [f"--set {phase}.{name}={getattr(have, name)}"
            for name in ("height_period", "geometry_features")
            if getattr(have, name) and getattr(have, name) != getattr(want, name)]
    if not sets:
        return ""
    return f"; it reads an input that the preset lacks or sizes otherwise: pass {' '.join(sets)}"


def _grown_input(want: dict, have: dict) -> str | None:
    """The one convolution weight whose input channels grow when generator weight shapes
    ``have`` become ``want`` (a run gaining a height input, ``height_period``, or the
    geometry's features, ``geometry_features``), else None."""
    if want.keys() != have.keys():
        return None
    diff = [k for k in want if want[k] != have[k]]
    if len(diff) != 1:
        return None
    w, h = want[diff[0]], have[diff[0]]
    grows = len(w) == 5 and w[1] > h[1] and (w[0], *w[2:]) == (h[0], *h[2:])
    return diff[0] if grows else None


def _add_input_channels(state: dict, phase: str, keys: list[str], key: str,
                        channels: int) -> None:
    """Zero-pad the conv weight ``key`` of a phase's generator to ``channels`` inputs, in its
    weights (averaged and trained) and in the generator optimizer's moments; ``keys`` are the
    generator's weight names in parameter order (the optimizer's first parameters)."""
    def pad(w: torch.Tensor) -> torch.Tensor:
        extra = w.new_zeros(w.shape[0], channels - w.shape[1], *w.shape[2:])
        return torch.cat([w, extra], dim=1)

    training = state["training"]
    for g in _generator_states(state, phase):
        g[key] = pad(g[key])
    if training.get("opt_g") is not None:
        moments = training["opt_g"]["state"].get(keys.index(key), {})
        for name in ("exp_avg", "exp_avg_sq"):
            if name in moments:
                moments[name] = pad(moments[name])


WIDEN_NOISE = 0.01
"""Noise on a widened generator's copied channels, relative to each layer's weight spread:
enough to set the copies apart, small enough to keep the outputs (``widen.widen_state``)."""


def _widen(state: dict, phase: str, have: GeneratorConfig, want: GeneratorConfig,
           seed: int) -> None:
    """Widen a phase's generator (averaged and trained alike, ``widen.widen_state``); its
    optimizer's moments no longer fit and start anew."""
    for g in _generator_states(state, phase):
        g.update(widen_state(g, have, want, WIDEN_NOISE, seed))
    state["training"]["opt_g"] = None


def _generator_states(state: dict, phase: str) -> list[dict]:
    """A phase's generator weights in a checkpoint: the averaged (or only) ones, and the
    trained ones of a run with a moving average."""
    trained = state["training"].get("trained")
    return [state["models"][f"{phase}_generator"]] + \
        ([trained[f"{phase}_generator"]] if trained else [])


def _widths(cfg: GeneratorConfig) -> str:
    """A generator's channels, for the log."""
    return f"backbone {cfg.backbone_channels}, head {cfg.head_channels}"


def upgrade_preset(ckpt: dict, preset: TrainPreset, path: Path) -> TrainPreset:
    """Continue a run with its preset as it is defined now (the same name): the networks must
    be unchanged; changed discriminators start anew, with new optimizer state. Modifies
    ``ckpt`` and returns ``preset``; raises CheckpointError for changed networks."""
    old = TrainPreset.from_dict(ckpt["preset"])
    for name, phase in (("geometry", "geometry"), ("multiresolution", "geometry"),
                        ("texture", "texture")):
        if getattr(old, name) != getattr(preset, name) and phase in ckpt["phases"]:
            raise CheckpointError(path, f"the {preset.name} preset's {name} networks changed "
                                        "since this run started; resume without --preset or "
                                        "start a new run")
    changed = [f.name for f in fields(TrainPreset)
               if getattr(old, f.name) != getattr(preset, f.name)]
    log.warning("the %s preset changed since this run started (%s): continuing with it now",
                preset.name, ", ".join(changed))
    _restart_changed_discriminators(ckpt, old, preset)
    ckpt["preset"] = preset.to_dict()
    return preset


def _restart_changed_discriminators(ckpt: dict, old: TrainPreset, new: TrainPreset) -> None:
    """Drop the saved discriminators (and their optimizer) of phases whose config changed."""
    for phase, key in (("geometry", "geometry_discriminator"),
                       ("texture", "texture_discriminator")):
        state = ckpt["phases"].get(phase)
        if getattr(old, key) != getattr(new, key) and state is not None:
            log.warning("%s phase: new discriminators (%s -> %s)", phase, getattr(old, key),
                        getattr(new, key))
            state["training"]["discriminators"] = state["training"]["opt_d"] = None


def train(job: TrainJob) -> Path:
    """Run ``job``; returns the checkpoint path. Raises ShaddrError subclasses for bad input."""
    d = ddp.setup(job.device)
    try:
        path = _train(job, d)
        # No rank tears the group down while another may still talk to it: a rank aborted at
        # exit once ("terminate called without an active exception"), in about 30 runs of the
        # two-process test, which a closed gloo peer can cause.
        ddp.barrier(d)
        return path
    finally:
        ddp.shutdown(d)


def _train(job: TrainJob, d: ddp.Dist) -> Path:
    styles = load_styles(job.category, job.styles_dir)
    contents = load_contents(job.category, job.data_dir)
    if len(contents) < d.world:
        raise VoxelFileError(job.data_dir, f"{len(contents)} content shapes for {d.world} "
                                           "processes: each needs at least one")
    names = [s.name for s in styles]
    ckpt = _open_checkpoint(job, names, d)
    preset = TrainPreset.from_dict(ckpt["preset"])
    if job.preset_given and job.preset != preset:  # a run resumed, or its texture phase
        preset = upgrade_preset(ckpt, job.preset, job.out_dir / CHECKPOINT_NAME)
    if job.bf16 is not None and job.bf16 != preset.bf16:
        preset = replace(preset, bf16=job.bf16)
        log.info("precision: %s", "bf16" if job.bf16 else "fp32")
    elif job.bf16 is None and preset.bf16 and not bf16_supported(d.device):
        preset = replace(preset, bf16=False)
        log.warning("precision: fp32, not the preset's bf16: %s has no native bf16, and "
                    "emulated bf16 trains many times slower (--precision bf16 forces it)",
                    "this CPU" if d.device.type == "cpu" else d.device)
    ckpt["world_size"] = d.world
    if d.main:
        job.out_dir.mkdir(parents=True, exist_ok=True)
        for tmp in remove_stale_temporaries(job.out_dir):
            log.info("removed %s, left by a run killed while saving", tmp.name)
        (job.out_dir / "config.json").write_text(json.dumps(
            {"category": job.category.to_dict(), "preset": preset.to_dict(),
             "styles": names, "world_size": d.world}, indent=2))
    log.info("preparing %d style shapes, %d content shapes", len(styles), len(contents))
    prepared = [prepare_style(s, preset.crop_margin) for s in styles]
    # as many builders as this process has torch threads (OMP_NUM_THREADS)
    alternatives = extra_exemplars(styles, job.data_dir, preset.extra_exemplars,
                                   preset.crop_margin, job.category.fine, progress=d.main,
                                   workers=torch.get_num_threads())
    phases = PHASES if job.phase == "all" else (job.phase,)
    for name in phases:
        state = ckpt["phases"].get(name)
        if state is not None and not job.resume and job.init is None:
            raise CheckpointError(job.out_dir / CHECKPOINT_NAME,
                                  f"the {name} phase has already started; pass --resume")
        target = job.steps if job.steps is not None else preset.steps(name)
        if state is not None and state["step"] >= target:
            log.info("%s phase: already at step %d of %d", name, state["step"], target)
            continue
        torch.manual_seed(preset.seed)  # the same initial weights on every rank
        if name == "geometry":
            phase: Phase = GeometryPhase(preset, job.category, len(styles), d)
        else:
            if "geometry" not in ckpt["phases"]:
                raise CheckpointError(job.out_dir / CHECKPOINT_NAME,
                                      "no geometry phase to build the texture phase on")
            phase = TexturePhase(preset, job.category, len(styles), d,
                                 ckpt["phases"]["geometry"]["models"])
        run = _Run(job, d, ckpt, phase, prepared, contents, alternatives)
        t0 = time.perf_counter()
        run.run(target)
        if d.main:
            done = target - run.start
            log.info("%s phase: %d iterations, %.2f s/iteration", name, done,
                     (time.perf_counter() - t0) / max(1, done))
        ddp.barrier(d)
    path = job.out_dir / CHECKPOINT_NAME
    if d.main and job.init is not None and not path.exists():
        # every phase was at its target already: the new run holds the state it starts from
        log.info("nothing to train: %s starts from %s as it is", job.out_dir, job.init)
        atomic_save(ckpt, path)
        atomic_save(model_from_checkpoint(ckpt), job.out_dir / MODEL_NAME)
    if d.main:
        log.info("to choose the level its output is read at inside the coarse shape: "
                 "shaddr-core calibrate --category %s --checkpoint %s --content %s --write",
                 job.category.name, job.out_dir, job.data_dir)
    return path


def train_command(category: str, phase: str = "all", preset: str | None = None,
                  steps: int | None = None, out: Path | None = None, resume: bool = False,
                  device: str = "cpu", data: Path | None = None,
                  styles: Path | None = None, precision: str | None = None,
                  init: Path | None = None, overrides: list[str] | None = None,
                  fresh: Sequence[str] = ()) -> Path:
    """``shaddr-core train`` with its defaults: the ``cpu`` preset on CPU, ``paper`` on CUDA;
    data from ``paths.default_data_dir``; output in ``<user folder>/runs/<category>``;
    ``precision`` "bf16" or "fp32" overrides the preset's; ``overrides`` are ``--set``
    assignments (``presets.override_preset``), which count as a preset given; ``fresh`` names
    phases that a run from ``init`` starts anew."""
    from shaddr_core import paths
    from shaddr_core.categories import get_category
    from shaddr_core.train.presets import get_preset, override_preset

    try:
        cat = get_category(category)
        chosen = override_preset(get_preset(preset or ("paper" if device == "cuda" else "cpu")),
                                 overrides or [])
    except ValueError as exc:
        raise ShaddrError(str(exc)) from None
    job = TrainJob(
        category=cat,
        preset=chosen,
        phase=phase,
        out_dir=Path(out) if out is not None else paths.user_dir() / "runs" / category,
        data_dir=Path(data) if data is not None else paths.default_data_dir(category),
        styles_dir=Path(styles) if styles is not None else None,
        steps=steps,
        resume=resume,
        device=device,
        preset_given=preset is not None or bool(overrides),
        bf16=None if precision is None else precision == "bf16",
        init=Path(init) if init is not None else None,
        fresh=tuple(fresh),
    )
    return train(job)
