"""``shaddr-core pack``: a run folder copied small enough to commit, and still resumable.

A long CPU run outlives a session only through what is committed, and a full training
checkpoint of the wider presets (33 MB at the backbone2x widths) is over what a repository
should hold. The packed copy keeps what a resume needs and what a reader looks at: the
checkpoint with the generators' Adam moments left out (a resume starts new ones and says so)
and the discriminators' moments in bfloat16 (``Optimizer.load_state_dict`` casts them back to
the parameters' float32), ``config.json``, the loss logs and plots, and each phase's latest
preview. ``model.pt`` is left out: ``evaluate`` and ``detailize`` read the checkpoint itself,
and the resumed run's first save writes it again.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

from shaddr_core.errors import ShaddrError
from shaddr_core.train.checkpoint import CHECKPOINT_NAME, MODEL_NAME, atomic_save, load_checkpoint

log = logging.getLogger(__name__)


def slim_checkpoint(ckpt: dict) -> dict:
    """The checkpoint with each phase's generator optimizer dropped and its discriminator
    optimizer's moments in bfloat16; everything else (weights, averages, steps, random
    streams) as it was."""
    phases = {}
    for name, phase in ckpt["phases"].items():
        training = dict(phase["training"])
        training["opt_g"] = None
        if training.get("opt_d") is not None:
            opt_d = training["opt_d"]
            state = {key: {k: (v.bfloat16() if k in ("exp_avg", "exp_avg_sq") else v)
                           for k, v in moments.items()}
                     for key, moments in opt_d["state"].items()}
            training["opt_d"] = {**opt_d, "state": state}
        phases[name] = {**phase, "training": training}
    return {**ckpt, "phases": phases}


def _latest_preview(run: Path, phase: str) -> Path | None:
    previews = sorted((run / "previews").glob(f"{phase}_*.png"))
    return previews[-1] if previews else None


def pack_run(run: Path, dest: Path) -> list[Path]:
    """Write the packed copy of the run folder ``run`` into ``dest`` (made if missing) and
    return the files written. Files of an earlier pack in ``dest`` that this one replaces (a
    stale ``model.pt``, older previews of the same phases) are removed, so the folder always
    describes one state; a folder that holds a model but no run checkpoint (a shipped
    model's) is refused."""
    run, dest = Path(run), Path(dest)
    if run.is_file():
        raise ShaddrError(f"{run}: is a file; name the run folder (`train --out`)")
    if dest.exists() and not dest.is_dir():
        raise ShaddrError(f"{dest}: is a file, not a folder to pack into")
    if dest.resolve() == run.resolve():
        raise ShaddrError(f"{dest}: pack into another folder than the run's own")
    if (dest / MODEL_NAME).is_file() and not (dest / CHECKPOINT_NAME).is_file():
        raise ShaddrError(f"{dest}: holds a {MODEL_NAME} and no {CHECKPOINT_NAME} (a model "
                          "folder, not a packed run); pack into a new folder")
    source = run / CHECKPOINT_NAME
    ckpt = load_checkpoint(source)
    dest.mkdir(parents=True, exist_ok=True)
    atomic_save(slim_checkpoint(ckpt), dest / CHECKPOINT_NAME)
    written = [dest / CHECKPOINT_NAME]
    (dest / MODEL_NAME).unlink(missing_ok=True)
    names = ["config.json"] + [f"losses_{phase}.{ext}" for phase in ckpt["phases"]
                               for ext in ("csv", "png")]
    for name in names:
        if (run / name).is_file():
            shutil.copyfile(run / name, dest / name)
            written.append(dest / name)
    for phase in ckpt["phases"]:
        for old in (dest / "previews").glob(f"{phase}_*.png"):
            old.unlink()
        latest = _latest_preview(run, phase)
        if latest is not None:
            (dest / "previews").mkdir(exist_ok=True)
            written.append(Path(shutil.copyfile(latest, dest / "previews" / latest.name)))
    log.info("packed %s (%s) into %s: checkpoint %.1f MB -> %.1f MB", run,
             ", ".join(f"{k} {v['step']}" for k, v in ckpt["phases"].items()), dest,
             source.stat().st_size / 1e6, (dest / CHECKPOINT_NAME).stat().st_size / 1e6)
    return written
