"""Choose a model's carve level: the level its output is read at inside the coarse shape.

Inside the coarse shape a fine voxel can only be carved, outside it only added, so the two
sides take levels of their own (``detailize``). Outside, the paper's ``LEVEL`` stays: any higher
level thins the added detail that tells styles apart (checkpoints/README.md, "Session 52").
Inside, the best level depends on how sure a generator is of where its openings go, so it is
chosen per model, on train massings whose detailed truth it never saw (their coarse grids are
content it trained on, but none is an extra exemplar of its preset), built in every style with
a procedural ground truth: the detail precision and recall at each candidate level, their
means over outputs (recall over the outputs whose truth has any detail), and the level of
highest F1 of the two.
A level at the edge of a cliff, where one step higher loses more than ``CLIFF`` of F1, is not
taken: there plain walls begin to lose their outer layer, and a shape unlike the calibration
ones falls over it first.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shaddr_core import prepare
from shaddr_core.detailize import Detailizer, model_path
from shaddr_core.errors import CheckpointError, ShaddrError, VoxelFileError
from shaddr_core.evaluate import eval_shapes, eval_styles
from shaddr_core.surface import LEVEL
from shaddr_core.train.checkpoint import load_model
from shaddr_core.voxels import upsample_nearest

INSIDE_LEVELS = tuple(round(0.4 + 0.05 * i, 2) for i in range(9))
"""Candidate levels inside the coarse shape: 0.4 (the paper's one level) to 0.8."""
CLIFF = 0.01
"""The F1 a level may lose one step higher and still be taken."""


@dataclass
class LevelCounts:
    """One output's detail voxels: the truth's added (outside the nearest upsampling of the
    coarse input) and carved (inside it) ones, the output's added ones at ``LEVEL`` and those
    right, and per inside level (``INSIDE_LEVELS``) its carved ones and those right."""

    truth_added: int
    truth_carved: int
    added: int
    added_right: int
    carved: np.ndarray
    carved_right: np.ndarray


@dataclass
class LevelScore:
    """Mean detail precision and recall over the outputs at one inside level, and their F1."""

    level: float
    precision: float
    recall: float
    f1: float


def count_levels(occupancy: np.ndarray, coarse: np.ndarray, truth: np.ndarray,
                 levels: tuple[float, ...] = INSIDE_LEVELS) -> LevelCounts:
    """occupancy : (K, K, K) float, the generator's output read at one level (a detailizer
    with ``carve_level`` ``LEVEL``); coarse : (k, k, k) bool; truth : (K, K, K) bool."""
    up = upsample_nearest(np.asarray(coarse, bool), occupancy.shape[0] // coarse.shape[0])
    truth = np.asarray(truth, bool)
    outside, inside = occupancy[~up], occupancy[up]
    truth_added, truth_carved = truth[~up], ~truth[up]
    added = outside > LEVEL
    carved = [inside <= level for level in levels]
    return LevelCounts(int(truth_added.sum()), int(truth_carved.sum()), int(added.sum()),
                       int((added & truth_added).sum()),
                       np.array([int(c.sum()) for c in carved]),
                       np.array([int((c & truth_carved).sum()) for c in carved]))


def score_levels(counts: list[LevelCounts], levels: tuple[float, ...] = INSIDE_LEVELS
                 ) -> list[LevelScore]:
    """Per level: the outputs' mean detail precision (0 for an output that changes nothing)
    and recall (outputs whose truth changes nothing are left out), and the F1 of the two."""
    if not counts:
        raise ShaddrError("calibration: no outputs to score")
    right = np.array([c.added_right + c.carved_right for c in counts], np.float64)
    made = np.array([c.added + c.carved for c in counts], np.float64)
    truth = np.array([c.truth_added + c.truth_carved for c in counts], np.float64)
    if not (truth > 0).any():
        raise ShaddrError("calibration: no ground truth adds or carves anything")
    precision = np.where(made > 0, right / np.maximum(made, 1), 0.0).mean(axis=0)
    recall = (right[truth > 0] / truth[truth > 0, None]).mean(axis=0)
    f1 = np.where(precision + recall > 0,
                  2 * precision * recall / np.maximum(precision + recall, 1e-12), 0.0)
    return [LevelScore(level, float(p), float(r), float(f))
            for level, p, r, f in zip(levels, precision, recall, f1, strict=True)]


def choose_level(scores: list[LevelScore], cliff: float = CLIFF) -> float:
    """The level of highest F1 among those that lose at most ``cliff`` one step higher (the
    highest candidate has no step above it and is never taken)."""
    safe = [s for s, up in zip(scores[:-1], scores[1:], strict=True) if up.f1 >= s.f1 - cliff]
    if not safe:
        raise ShaddrError("calibration: every level stands at a cliff of F1")
    return max(safe, key=lambda s: s.f1).level


@dataclass
class Calibration:
    """What ``calibrate`` measured and chose."""

    checkpoint: str
    level: float
    scores: list[LevelScore]
    shapes: list[int]
    styles: list[str]


def calibration_items(folder: Path, n: int, extra_exemplars: int) -> list[dict]:
    """The last ``n`` unturned train massings of a prepared folder (by massing), none of them
    among the first ``extra_exemplars`` that a preset's extra exemplars take."""
    free = prepare.train_massings(prepare.load_index(folder))[extra_exemplars:]
    if not 0 < n <= len(free):
        raise VoxelFileError(Path(folder) / prepare.INDEX,
                             f"{len(free)} train massings beside the {extra_exemplars} extra "
                             f"exemplars, {n} asked for")
    return free[len(free) - n:]


def calibrate(category: str, checkpoint: Path, folder: Path, n_shapes: int = 6,
              device: str | None = None, progress: bool = True) -> Calibration:
    """Score the model in ``checkpoint`` at every inside level on ``n_shapes`` train massings
    of the prepared ``folder`` in every style with a ground truth, and choose its level."""
    from tqdm import tqdm

    path = model_path(checkpoint)
    extras = load_model(path).preset.extra_exemplars
    detailizer = Detailizer.from_checkpoint(path, category=category, device=device,
                                            carve_level=LEVEL)
    shapes = eval_shapes(folder, category, calibration_items(folder, n_shapes, extras))
    styles = [s.name for s in eval_styles(category)]
    names = detailizer.style_names or styles
    missing = [s for s in styles if s not in names]
    if missing:
        raise CheckpointError(path, f"the model has no style {', '.join(missing)}")
    counts = []
    with tqdm(total=len(shapes) * len(styles), desc="calibrate", unit="output",
              disable=not progress) as bar:
        for shape in shapes:
            for name in styles:
                code = names.index(name)
                state = detailizer.detailize(shape.coarse, code, code)
                truth = shape.ground_truth(name).occupancy
                counts.append(count_levels(state.occupancy, shape.coarse, truth))
                bar.update()
    scores = score_levels(counts)
    return Calibration(str(path), choose_level(scores), scores, [s.index for s in shapes],
                       styles)


def format_calibration(result: Calibration) -> str:
    """A table of the levels, the chosen one marked."""
    lines = [f"{result.checkpoint}: {len(result.shapes)} train massings x "
             f"{len(result.styles)} styles, outside the coarse shape at {LEVEL:g}",
             "inside  precision  recall      F1"]
    for s in result.scores:
        mark = "  <- chosen" if s.level == result.level else ""
        lines.append(f"{s.level:6.2f}  {s.precision:9.3f}  {s.recall:6.3f}  {s.f1:6.3f}{mark}")
    return "\n".join(lines)
