"""Checkpoints: the full training state, and the slim model file inference loads.

Both are ``torch.save`` files of plain containers and tensors (loadable with
``weights_only=True``), written atomically: to a temporary file in the same folder, flushed to
disk, then ``os.replace``d over the old one, so a kill at any moment leaves either the old or
the new file, never a broken one (and, if it came mid-write, the killed writer's temporary
file, which the next run in that folder removes).

Training checkpoint (``checkpoint.pt``): ``format``, ``version``, ``category`` (dict),
``preset`` (dict), ``style_names``, ``world_size``, and per phase ("geometry", "texture") a dict
with ``step``, ``models`` (state dicts), ``training`` (discriminators and optimizers) and
``rng`` (one numpy generator state per DDP rank), plus ``torch_rng``.

A model file can also start a run (``checkpoint_from_model``): its generators with new
discriminators and optimizers.

Model file (``model.pt``): ``format``, ``version``, ``category``, ``preset`` (only the generator
configs are needed), ``style_names``, ``steps`` and ``models`` with ``geometry_generator``,
``geometry_codes`` and, once trained, ``texture_generator``, ``texture_codes``; and, once
``shaddr-core calibrate --write`` has chosen it, ``carve_level`` (float).
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import torch

from shaddr_core.categories import Category
from shaddr_core.errors import CheckpointError
from shaddr_core.nets import GeometryGenerator, TextureGenerator
from shaddr_core.train.presets import TrainPreset

CHECKPOINT_FORMAT = "shaddr-checkpoint"
MODEL_FORMAT = "shaddr-model"
VERSION = 1

CHECKPOINT_NAME = "checkpoint.pt"
MODEL_NAME = "model.pt"


def atomic_save(obj: dict, path: Path) -> None:
    """``torch.save`` to ``path`` so that no reader ever sees a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(buffer.getbuffer())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _running(pid: int) -> bool:
    """Whether a process with this id exists (signal 0 checks without sending anything)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, but is another user's
        pass
    return True


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Delete the temporary files of ``atomic_save`` whose writer no longer runs (a run killed
    while writing leaves one behind); returns the files removed."""
    removed = []
    for tmp in Path(folder).glob(".*.*.tmp"):
        pid = tmp.name.rsplit(".", 2)[-2]
        if pid.isdigit() and not _running(int(pid)):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def _load(path: Path, *expected: str) -> dict:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "no such file")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt file
        raise CheckpointError(path, f"cannot be read: {_unreadable(path, exc)}") from None
    if not isinstance(obj, dict) or obj.get("format") not in expected:
        found = obj.get("format") if isinstance(obj, dict) else type(obj).__name__
        raise CheckpointError(path, f"is {found!r}, expected a {' or '.join(expected)} file")
    if obj.get("version") != VERSION:
        raise CheckpointError(path, f"version {obj.get('version')} is not readable by this "
                                    f"program (reads {VERSION})")
    return obj


def _unreadable(path: Path, exc: Exception) -> str:
    """Why ``torch.load`` failed, in a few words (torch's own text runs to paragraphs)."""
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    if path.stat().st_size == 0:
        return "the file is empty"
    if isinstance(exc, EOFError) or "zip archive" in str(exc):
        return f"truncated or corrupt ({type(exc).__name__})"
    return f"not a checkpoint or model file ({type(exc).__name__})"


def _problem(exc: Exception) -> str:
    """One line for what is wrong inside a readable model file."""
    if isinstance(exc, KeyError):
        return f"missing {exc}"
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = " ".join(lines[:2]) + (f" (and {len(lines) - 2} more)" if len(lines) > 2 else "")
    return text if len(text) <= 240 else text[:237] + "..."


def _table(models: dict, key: str) -> torch.Tensor:
    entry = models[key]
    if not isinstance(entry, dict) or not isinstance(entry.get("table"), torch.Tensor):
        raise TypeError(f"{key!r} is not a code table")
    return entry["table"]


def load_checkpoint(path: Path, from_model: bool = False) -> dict:
    """A training checkpoint, its format and version checked; with ``from_model`` a model
    file is accepted too, as ``checkpoint_from_model`` makes it one."""
    if not from_model:
        return _load(path, CHECKPOINT_FORMAT)
    obj = _load(path, CHECKPOINT_FORMAT, MODEL_FORMAT)
    if obj["format"] == CHECKPOINT_FORMAT:
        return obj
    try:
        return checkpoint_from_model(obj)
    except (KeyError, TypeError) as exc:
        raise CheckpointError(path, f"incomplete model: {_problem(exc)}") from None


NEW_TRAINING = {"discriminators": None, "opt_g": None, "opt_d": None}
"""The training state of a phase rebuilt from a model file: new discriminators, optimizers."""


def checkpoint_from_model(obj: dict) -> dict:
    """A training checkpoint from a model file's content: each trained phase's generator,
    codes and step, with new discriminators, optimizers and random streams (``NEW_TRAINING``),
    so that a shipped model can be fine-tuned."""
    steps, models = obj["steps"], obj["models"]
    phases = {}
    for phase in ("geometry", "texture"):
        if f"{phase}_generator" in models:
            phases[phase] = {
                "step": int(steps[phase]),
                "geometry_step": int(steps["geometry"]),
                "models": {k: models[k] for k in (f"{phase}_generator", f"{phase}_codes")},
                "training": dict(NEW_TRAINING),
                "rng": None,
                "torch_rng": None,
            }
    ckpt = new_checkpoint(Category(**obj["category"]), TrainPreset.from_dict(obj["preset"]),
                          obj["style_names"], 1)
    ckpt["phases"] = phases
    return ckpt


def new_checkpoint(category: Category, preset: TrainPreset, style_names: list[str],
                   world_size: int) -> dict:
    """An empty training checkpoint for this run."""
    return {
        "format": CHECKPOINT_FORMAT,
        "version": VERSION,
        "category": category.to_dict(),
        "preset": preset.to_dict(),
        "style_names": list(style_names),
        "world_size": world_size,
        "phases": {},
    }


def model_from_checkpoint(ckpt: dict) -> dict:
    """The model file's content from a training checkpoint (generators and codes only)."""
    models: dict = {}
    steps: dict = {}
    for phase, state in ckpt["phases"].items():
        models.update(state["models"])
        steps[phase] = state["step"]
    return {
        "format": MODEL_FORMAT,
        "version": VERSION,
        "category": ckpt["category"],
        "preset": ckpt["preset"],
        "style_names": ckpt["style_names"],
        "steps": steps,
        "models": models,
    }


@dataclass
class Model:
    """Trained generators and code tables, rebuilt from a model file (eval mode, CPU).

    geometry_codes, texture_codes : (n_styles, 8); texture parts are None before the texture
    phase has run.
    """

    category: Category
    preset: TrainPreset
    style_names: list[str]
    steps: dict
    geometry: GeometryGenerator
    geometry_codes: torch.Tensor
    texture: TextureGenerator | None
    texture_codes: torch.Tensor | None
    carve_level: float | None = None
    """The level its output is read at inside the coarse shape (``calibrate``), if chosen."""


def load_model(path: Path) -> Model:
    """Rebuild the generators from a model file (or a training checkpoint) alone."""
    path = Path(path)
    obj = _load(path, MODEL_FORMAT, CHECKPOINT_FORMAT)
    try:
        if obj["format"] == CHECKPOINT_FORMAT:
            obj = model_from_checkpoint(obj)
        style_names, steps = list(obj["style_names"]), dict(obj["steps"])
        preset = TrainPreset.from_dict(obj["preset"])
        category = Category(**obj["category"])
        models = obj["models"]
        geometry = GeometryGenerator(preset.geometry, preset.multiresolution)
        geometry.load_state_dict(models["geometry_generator"])
        geometry_codes = _table(models, "geometry_codes")
        texture = texture_codes = None
        if "texture_generator" in models:
            texture = TextureGenerator(preset.texture)
            texture.load_state_dict(models["texture_generator"])
            texture_codes = _table(models, "texture_codes")
        carve_level = obj.get("carve_level")
        if carve_level is not None and not (isinstance(carve_level, float)
                                            and 0.0 < carve_level < 1.0):
            raise ValueError(f"carve_level {carve_level!r} is not a level between 0 and 1")
    except (KeyError, TypeError, RuntimeError, ValueError, IndexError, AttributeError) as exc:
        raise CheckpointError(path, f"incomplete or mismatched model: {_problem(exc)}") \
            from None
    for net in (geometry, texture):
        if net is not None:
            net.eval()
    return Model(category, preset, style_names, steps, geometry, geometry_codes, texture,
                 texture_codes, carve_level)


def load_model_file(path: Path) -> dict:
    """A model file's content, its format and version checked; a training checkpoint is
    refused (a run rewrites its model file from it at every save)."""
    obj = _load(path, MODEL_FORMAT, CHECKPOINT_FORMAT)
    if obj["format"] != MODEL_FORMAT:
        raise CheckpointError(path, f"is a training checkpoint: write the level into its "
                                    f"{MODEL_NAME}")
    return obj


def write_carve_level(path: Path, level: float) -> None:
    """Store the level a model file's output is read at inside the coarse shape (atomically)."""
    obj = load_model_file(path)
    if not 0.0 < level < 1.0:
        raise ValueError(f"carve_level: expected a level between 0 and 1, got {level}")
    obj["carve_level"] = float(level)
    atomic_save(obj, Path(path))

