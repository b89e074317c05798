"""``shaddr-core evaluate``: geometry, paired and texture metrics over the test split.

Every test content shape of a prepared folder (``shaddr-core prepare``) is detailized in every
style that has a ground truth (the bundled styles of the procedural catalogue), by each method:

- ``model``: the trained Detailizer (``--checkpoint``, else the bundled model if there is one);
- ``ablation``: a second checkpoint, e.g. the single-resolution "DECOR-GAN-up" (``--ablation``);
- ``nearest``: the coarse input upsampled by nearest neighbour, in the style's mean colour;
- ``wrong_style``: the content's massing built in the previous style (a control: a perfect
  building in the wrong style shows which figures measure style and which only the massing);
- ``ground_truth``: the content's massing built in the style (the ceiling).

and each output is scored with ``metrics``: Strict- and Loose-IoU against the input; LP-IoU
and LP-F-score (0.95) against patches of all style shapes (IoU: every distinct surface patch,
as DECOR-GAN); LP-IoU at 0.98 over facade patches,
and the share of facade patches that carry detail (are no plain wall) and match at 0.98;
Div-IoU / Div-F-score over the outputs of each content shape; IoU with the ground truth and
detail precision / recall, overall and apart for matter added outside the coarse shape and
carved from inside it; and a texture distance: the colour histogram of the output's
rendered views (``render``) against those of each style shape, its distance to its own style
and whether its own is the nearest; and, paired with the ground truth's colours, the colour
error and contrast on the surface both share, and the palette recall (how much of each of the
truth's main colours the output has), with the colour it lacks most.
Figures are means over all outputs of a method, and over those of each style. The paired
geometry figures are also taken on the exemplars themselves (``exemplar_scores``), to tell
fitting from generalising.
"""

from __future__ import annotations

import json
import logging
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path

import numpy as np
import torch

from shaddr_core import metrics, paths, prepare
from shaddr_core.categories import Category, get_category
from shaddr_core.detailize import CARVE_LEVEL, Detailizer, stored_carve_level
from shaddr_core.errors import CheckpointError, VoxelFileError
from shaddr_core.formats.npz import load_coarse_npz, load_style
from shaddr_core.procedural.catalog import STYLES
from shaddr_core.render import render_views, views_for
from shaddr_core.shapes import StyleShape
from shaddr_core.style_library import list_styles
from shaddr_core.surface import LEVEL
from shaddr_core.voxels import bounding_box, crop_box, surface_voxels, upsample_nearest

log = logging.getLogger(__name__)

METHODS = ("model", "ablation", "nearest", "wrong_style", "ground_truth")
"""Methods in the order they are reported."""
METRICS = ("strict_iou", "loose_iou", "lp_iou", "lp_fscore", "div_iou", "div_fscore",
           "facade_lp_iou", "facade_detail", "gt_iou", "detail_precision", "detail_recall",
           "added_precision", "added_recall", "carved_precision", "carved_recall",
           "style_precision", "style_recall", "texture_distance", "texture_nearest_own",
           "texture_error", "texture_contrast", "palette_recall")
"""The figures reported per method (means over its outputs)."""
RESULT_KEYS = {"category": str, "test_shapes": int, "styles": list, "seconds": (int, float),
               "methods": dict, "outputs": list}
"""What a saved result must hold, and of which type, to be shown again (``load_result``)."""


@dataclass(frozen=True)
class EvalSettings:
    """How a model's outputs are read, and the sample sizes and seed of the patch metrics."""

    n_patches: int = 1000
    """Surface patches per output."""
    n_facade: int = 1000
    """Facade patches per output."""
    n_candidates: int = 2000
    """Sampled patches per style shape on its surface, and as many on its walls, for the
    F-score and the plain-wall test (IoU is taken against every distinct surface patch)."""
    seed: int = 0
    level: float = LEVEL
    """Level above which a model's voxel counts as solid: the mesh surface's (the authors'
    0.4), on the detailizer's occupancy, which inside the coarse shape is lowered by
    ``carve_level - LEVEL``. Only the models' outputs are thresholded; the baselines are
    boolean."""
    carve_level: float | None = None
    """The detailizer's ``carve_level`` for every model: ``LEVEL`` reads the generator's output
    at one level, as the paper does; None reads each model at its own
    (``detailize.stored_carve_level``), which the result's settings then record (the
    ablation's as ``ablation_carve_level`` where it differs)."""


def inside_level(level: float, carve_level: float) -> float:
    """The raw generator occupancy a voxel inside the coarse shape needs to count as solid
    when the detailizer's state, lowered there by ``carve_level - LEVEL``, is read at
    ``level``."""
    return level + carve_level - LEVEL


@dataclass
class Output:
    """One output to score: occupancy (K, K, K) bool, colours (K, K, K, 3) uint8."""

    occupancy: np.ndarray
    colors: np.ndarray


Method = Callable[[np.ndarray, int], Output]
"""A method under evaluation: (coarse (k, k, k) bool, style index) -> its output."""


@dataclass
class EvalShape:
    """A content shape to score: its index, coarse grid (k, k, k) bool, and its ground truth in
    a style given by name."""

    index: int
    coarse: np.ndarray
    ground_truth: Callable[[str], StyleShape]


# ----- inputs ---------------------------------------------------------------------------------


def eval_styles(category: str) -> list[StyleShape]:
    """The category's library styles that have a ground truth generator, in library order."""
    shapes = []
    for entry in list_styles(category):
        if entry.name not in STYLES:
            log.warning("style %r has no procedural ground truth: not evaluated", entry.name)
            continue
        shapes.append(load_style(entry.path))
    if not shapes:
        raise VoxelFileError(paths.bundled_styles_dir(category),
                             "no style shapes with a ground truth to evaluate against "
                             "(run `shaddr-core build-styles`)")
    return shapes


def load_test_shapes(folder: Path, category: str, limit: int | None = None) -> list[EvalShape]:
    """The test split of a prepared folder: the first ``limit`` shapes, taking every massing's
    unturned shape before any turned one, so a small limit still spans many buildings."""
    try:
        index = prepare.load_index(folder)
    except VoxelFileError as exc:
        raise VoxelFileError(exc.path, f"{exc.problem} (run `shaddr-core prepare`)") from None
    items = sorted((e for e in index["items"] if e["split"] == "test"),
                   key=lambda e: (e["rotation"], e["index"]))
    if not items:
        raise VoxelFileError(Path(folder) / prepare.INDEX, "no test content shapes")
    return eval_shapes(folder, category, items[:limit])


def eval_shapes(folder: Path, category: str, items: list[dict]) -> list[EvalShape]:
    """Index entries of a prepared folder as shapes to score, with their ground truths."""
    fine = get_category(category).fine
    return [EvalShape(e["index"], load_coarse_npz(Path(folder) / e["file"], category).occupancy,
                      partial(prepare.ground_truth, Path(folder), e["index"], resolution=fine))
            for e in items]


def model_method(category: str, checkpoint: Path, device: str | None,
                 style_names: list[str], level: float = LEVEL,
                 carve_level: float | None = None) -> Method:
    """The model in ``checkpoint`` as a method, read with ``carve_level`` (None: its own) and
    thresholded at
    ``level`` (``EvalSettings``); evaluated style i is the model's style named
    ``style_names[i]`` (a model without names takes the styles in library order)."""
    detailizer = Detailizer.from_checkpoint(checkpoint, category=category, device=device,
                                            carve_level=carve_level)
    names = detailizer.style_names or style_names
    missing = [n for n in style_names if n not in names]
    if missing:
        raise CheckpointError(checkpoint, f"the model has no style {', '.join(missing)}")
    codes = [names.index(n) for n in style_names]

    def run(coarse: np.ndarray, style: int) -> Output:
        state = detailizer.detailize(coarse, codes[style], codes[style])
        return Output(state.occupancy > level,
                      upsample_nearest(state.colors, detailizer.color_factor))

    return run


def bundled_checkpoint(category: str) -> Path | None:
    """The bundled model folder of ``category``, or None when it holds no model."""
    from shaddr_core.train.checkpoint import CHECKPOINT_NAME, MODEL_NAME

    folder = paths.default_checkpoint_dir(category)
    return folder if any((folder / n).is_file() for n in (MODEL_NAME, CHECKPOINT_NAME)) else None


# ----- texture --------------------------------------------------------------------------------


def visible_colors(occupancy: np.ndarray, colors: np.ndarray, symmetric: bool) -> np.ndarray:
    """The colours of the first hits of every training view (``render.views_for``).

    occupancy : (K, K, K) bool; colors : (K, K, K, 3) uint8 -> (n, 3) uint8
    """
    if not occupancy.any():
        return np.zeros((0, 3), np.uint8)
    lo, hi = bounding_box(occupancy)
    occ, _ = crop_box(occupancy, lo, hi)
    col, _ = crop_box(colors, lo, hi)
    geometry = torch.from_numpy(occ.astype(np.float32))[None, None]  # (1, 1, X, Y, Z)
    rgb = torch.from_numpy(np.moveaxis(col, -1, 0).astype(np.float32))[None]  # (1, 3, X, Y, Z)
    pixels = []
    for view in render_views(geometry, rgb, views_for(symmetric)).values():
        hit = view.alpha[0, 0] > 0  # (R, C)
        pixels.append(view.rgb[0].permute(1, 2, 0)[hit])  # (n, 3)
    return torch.cat(pixels).round().to(torch.uint8).numpy()


def style_histogram(style: StyleShape, symmetric: bool) -> np.ndarray:
    """(B,) colour histogram of a style shape's rendered views."""
    return metrics.color_histogram(visible_colors(style.occupancy, style.colors, symmetric))


def surface_colors(shape: StyleShape | Output) -> np.ndarray:
    """(n, 3) uint8: the colours of a shape's surface voxels."""
    return shape.colors[surface_voxels(shape.occupancy)]


def mean_color(style: StyleShape) -> np.ndarray:
    """(3,) uint8: the mean colour of a style's surface voxels."""
    return surface_colors(style).mean(axis=0).round().astype(np.uint8)


# ----- scoring --------------------------------------------------------------------------------


PAIRED = ("gt_iou", "detail_precision", "detail_recall", "added_precision", "added_recall",
          "carved_precision", "carved_recall")
"""The figures paired with a ground truth's geometry (``metrics.detail_scores``)."""


def _paired(d: metrics.DetailScores) -> dict[str, float]:
    """``d`` under the report's names: iou -> gt_iou, precision -> detail_precision, ..."""
    values = (d.iou, d.precision, d.recall, d.added_precision, d.added_recall,
              d.carved_precision, d.carved_recall)
    return dict(zip(PAIRED, values, strict=True))


def exemplar_scores(styles: list[StyleShape], models: dict[str, Method],
                    progress: bool = True) -> dict[str, dict[str, float]]:
    """The paired figures of each model on every style's own coarse shape against the style
    shape itself: self-reconstruction, what the reconstruction term trains. Set beside the
    test split's figures, they show how much of the error is generalisation to new massings.

    returns : {method: {metric of ``PAIRED``: mean over the styles}}
    """
    from tqdm import tqdm

    from shaddr_core.train.data import style_coarse

    rows: dict[str, list[dict]] = {m: [] for m in models}
    for t, style in enumerate(tqdm(styles, desc="exemplars", unit="style", disable=not progress)):
        coarse = style_coarse(style)
        for method, make in models.items():
            d = metrics.detail_scores(make(coarse, t).occupancy, style.occupancy, coarse)
            rows[method].append(_paired(d))
    return {m: {k: round(float(np.mean([r[k] for r in v])), 4) for k in PAIRED}
            for m, v in rows.items()}


def score_output(out: Output, coarse: np.ndarray, gt: Output, style: int,
                 bank: metrics.StylePatchBank, style_hists: np.ndarray, symmetric: bool,
                 settings: EvalSettings,
                 patches: metrics.PatchScores | None = None,
                 others: tuple[np.ndarray, int] | None = None,
                 truth: TruthColors | None = None) -> tuple[dict, metrics.PatchScores]:
    """All per-output figures of ``out`` (made in style index ``style``), and its patch scores.

    coarse : (k, k, k) bool input; gt : the ground truth; style_hists : (S, B)
    patches : the output's patch scores when already known (outputs with the same geometry)
    others : how many of the other styles' truths fill each voxel, and how many there are
        (``metrics.style_detail_scores``); None leaves the style figures out
    truth : ``truth_colors(gt)`` when already made (the same truth scores every method)
    """
    if patches is None:
        patches = metrics.score_patches(out.occupancy, bank, settings.n_patches,
                                        settings.n_facade, settings.seed)
    paired = _paired(metrics.detail_scores(out.occupancy, gt.occupancy, coarse))
    colors = metrics.color_scores(out.occupancy, out.colors, gt.occupancy, gt.colors)
    hist = metrics.color_histogram(visible_colors(out.occupancy, out.colors, symmetric))
    distances = metrics.histogram_distances(hist, style_hists)[0]  # (S,)
    nearest = int(np.argmin(distances))
    row = {
        "strict_iou": metrics.strict_iou(out.occupancy, coarse),
        "loose_iou": metrics.loose_iou(out.occupancy, coarse),
        "lp_iou": metrics.lp_score(patches.iou),
        "lp_fscore": metrics.lp_score(patches.fscore),
        "facade_lp_iou": metrics.lp_score(patches.facade_iou, metrics.FACADE_THRESHOLD),
        "facade_detail": metrics.facade_detail_score(patches),
        **paired,
        **({} if others is None else dict(zip(
            ("style_precision", "style_recall"),
            metrics.style_detail_scores(out.occupancy, gt.occupancy, *others), strict=True))),
        "texture_distance": float(distances[style]),
        "texture_nearest_own": float(nearest == style),
        "texture_nearest": nearest,
        "texture_error": colors.error,
        "texture_contrast": colors.contrast,
        **palette_figures(out, truth if truth is not None else truth_colors(gt)),
    }
    return row, patches


MISSING_SHARE = 0.05
"""The least share of the truth's surface whose colour, lost, an output row names."""


@dataclass(frozen=True)
class TruthColors:
    """A ground truth's surface colours ((n, 3) uint8) and their palette, made once per truth."""

    colors: np.ndarray
    palette: metrics.Palette


def truth_colors(gt: Output) -> TruthColors:
    colors = surface_colors(gt)
    return TruthColors(colors, metrics.color_palette(colors))


def palette_figures(out: Output, truth: TruthColors) -> dict:
    """``palette_recall``, and ``palette_missing``: the truth's colour that ``out`` lacks most
    ("#rrggbb"), or None when it lacks less than ``MISSING_SHARE`` of the truth's surface."""
    lost = metrics.palette_missing(surface_colors(out), truth.colors, truth.palette)
    worst = int(lost.lost.argmax())
    named = lost.lost[worst] >= MISSING_SHARE
    return {"palette_recall": lost.recall,
            "palette_missing": _hex(lost.colors[worst]) if named else None}


def _hex(rgb: np.ndarray) -> str:
    return "#" + "".join(f"{int(round(c)):02x}" for c in rgb)


def _rgb(hex_color: str) -> np.ndarray:
    return np.array([int(hex_color[i:i + 2], 16) for i in (1, 3, 5)], np.float64)


def missing_colors(rows: list[dict]) -> list[list]:
    """[style, colour ("#rrggbb"), outputs] for each colour that outputs of a style lack
    (``palette_figures``), most first: a style's missing colours grouped with the first of a
    group within ``metrics.PALETTE_RADIUS``, each group named by its mean."""
    groups: list[tuple[str, list[np.ndarray]]] = []
    for r in rows:
        if not r.get("palette_missing"):
            continue
        rgb = _rgb(r["palette_missing"])
        for style, members in groups:
            if style == r["style"] and np.linalg.norm(members[0] - rgb) <= metrics.PALETTE_RADIUS:
                members.append(rgb)
                break
        else:
            groups.append((r["style"], [rgb]))
    groups.sort(key=lambda g: -len(g[1]))
    return [[s, _hex(np.mean(m, axis=0)), len(m)] for s, m in groups]


def _summary(rows: list[dict]) -> dict:
    return {m: round(float(np.mean([r[m] for r in rows])), 4) for m in METRICS
            if rows and m in rows[0]}


def run_evaluation(category: Category, shapes: list[EvalShape], styles: list[StyleShape],
                   models: dict[str, Method], settings: EvalSettings | None = None,
                   progress: bool = True) -> dict:
    """Score every method on every test shape in every style.

    category : grid sizes (``upsample``) and symmetry (which views are rendered)
    styles : the style shapes (fine occupancy and colours), style index = place in the list
    models : method name -> function (coarse, style index) -> Output; ``nearest`` and
        ``ground_truth`` are always added, and ``wrong_style`` (style t scored on the truth of
        style t - 1) with two styles or more
    returns : {"methods": {method: {metric: mean}}, "by_style": the same means by style,
        "confusions" / "texture_confusions": the styles that outputs look most like by
        geometry / colours instead of their own, "missing_colors": the styles whose outputs
        lack a colour of their truth, "outputs": one row of figures per output}
    """
    from tqdm import tqdm

    settings = settings or EvalSettings()
    bank = metrics.StylePatchBank([s.occupancy for s in styles], settings.n_candidates,
                                  seed=settings.seed, factor=category.upsample)
    style_hists = np.stack([style_histogram(s, category.symmetric) for s in styles])  # (S, B)
    means = [mean_color(s) for s in styles]
    rows: list[dict] = []
    bar = tqdm(total=len(shapes) * len(styles), desc=f"evaluate {category.name}", unit="output",
               disable=not progress)
    for shape in shapes:
        plain = upsample_nearest(shape.coarse, category.upsample)
        known: dict[str | int, metrics.PatchScores] = {}  # geometry met again: "nearest", a truth
        mine: dict[str, list[dict]] = {}
        counts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        truths = [shape.ground_truth(style.name) for style in styles]
        filled = np.sum([g.occupancy for g in truths], axis=0, dtype=np.int16)
        for t, style in enumerate(styles):
            gt = truths[t]
            others = (filled - gt.occupancy, len(styles) - 1) if len(styles) > 1 else None
            outputs = {method: make(shape.coarse, t) for method, make in models.items()}
            outputs["nearest"] = Output(plain, np.broadcast_to(means[t], (*plain.shape, 3)))
            outputs["ground_truth"] = truth = Output(gt.occupancy, gt.colors)
            gt_colors = truth_colors(truth)
            geometry = {"nearest": "nearest", "ground_truth": t}
            if len(styles) > 1:
                previous = (t - 1) % len(styles)
                outputs["wrong_style"] = Output(truths[previous].occupancy,
                                                truths[previous].colors)
                geometry["wrong_style"] = previous
            for method, out in outputs.items():
                key = geometry.get(method)
                row, patches = score_output(out, shape.coarse, truth, t, bank,
                                            style_hists, category.symmetric, settings,
                                            known.get(key), others, gt_colors)
                if key is not None:
                    known[key] = patches
                row = {"method": method, "content": shape.index, "style": style.name, **row,
                       "texture_nearest": styles[row["texture_nearest"]].name}
                rows.append(row)
                mine.setdefault(method, []).append(row)
                counts.setdefault(method, []).append(
                    (metrics.match_counts(patches.iou), metrics.match_counts(patches.fscore)))
            bar.update()
        for method, pairs in counts.items():
            iou_counts = np.stack([p[0] for p in pairs])
            div_iou = metrics.diversity(iou_counts)
            div_f = metrics.diversity(np.stack([p[1] for p in pairs]))
            nearest = metrics.diversity_nearest(iou_counts)
            for row, a, b, k in zip(mine[method], div_iou, div_f, nearest, strict=True):
                row["div_iou"], row["div_fscore"] = float(a), float(b)
                row["div_iou_nearest"] = styles[k].name
    bar.close()
    present = [m for m in METHODS if m in {r["method"] for r in rows}]
    present += sorted({r["method"] for r in rows} - set(present))
    return {"methods": {m: _summary([r for r in rows if r["method"] == m]) for m in present},
            "by_style": by_style(rows, present),
            "confusions": {m: confusions([r for r in rows if r["method"] == m])
                           for m in present},
            "texture_confusions": {m: confusions([r for r in rows if r["method"] == m],
                                                 "texture_nearest") for m in present},
            "missing_colors": {m: missing_colors([r for r in rows if r["method"] == m])
                               for m in present},
            "outputs": rows}


def by_style(rows: list[dict], methods: list[str]) -> dict:
    """{method: {style: {metric: mean}}}: the per-method means taken apart by the style the
    output was made in (for ``wrong_style``: the style whose truth it stands in for)."""
    styles = list(dict.fromkeys(r["style"] for r in rows))
    return {m: {s: _summary([r for r in rows if r["method"] == m and r["style"] == s])
                for s in styles} for m in methods}


def confusions(rows: list[dict], nearest: str = "div_iou_nearest") -> list[list]:
    """[style, the style it looks most like, outputs] for every pair with outputs that look
    most like another style, most frequent first: by geometry (Div-IoU's bias-removed counts)
    or, with ``nearest="texture_nearest"``, by the colours of the rendered views."""
    pairs = Counter((r["style"], r[nearest]) for r in rows if r[nearest] != r["style"])
    return [[own, like, n] for (own, like), n in pairs.most_common()]


def evaluate(category: str, checkpoint: Path | None = None, ablation: Path | None = None,
             content_dir: Path | None = None, limit: int | None = None,
             settings: EvalSettings | None = None, device: str | None = None,
             progress: bool = True) -> dict:
    """``shaddr-core evaluate``: the methods of the module docstring on the test split of a
    prepared folder, in every bundled style that has a ground truth.

    checkpoint : the model (default: the bundled one; without either only the baselines and
        the ground truth are evaluated)
    returns : ``run_evaluation``'s result with the run's category, content folder, models,
        styles, number of test shapes, settings, the models' ``exemplar_scores`` and seconds
    """
    start = time.perf_counter()
    settings = settings or EvalSettings()
    cat = get_category(category)
    content_dir = Path(content_dir) if content_dir else paths.default_data_dir(category)
    shapes = load_test_shapes(content_dir, category, limit)
    styles = eval_styles(category)
    names = [s.name for s in styles]
    checkpoint = checkpoint if checkpoint is not None else bundled_checkpoint(category)
    if checkpoint is None:
        log.warning("no model to evaluate (no --checkpoint, no bundled model): baselines only")
    paths_ = {method: Path(path) for method, path in (("model", checkpoint),
                                                     ("ablation", ablation)) if path is not None}
    carve = {method: stored_carve_level(path) if settings.carve_level is None
             else settings.carve_level for method, path in paths_.items()}
    for method, path in paths_.items():
        if inside_level(settings.level, carve[method]) >= 1.0:
            raise CheckpointError(path, f"read at {carve[method]:g} inside the coarse shape, "
                                        f"level {settings.level:g} finds nothing solid there")
    models = {method: model_method(category, path, device, names, settings.level,
                                   carve[method]) for method, path in paths_.items()}
    default = CARVE_LEVEL if settings.carve_level is None else settings.carve_level
    first = next(iter(carve.values()), default)  # the model's, else the ablation's
    recorded = {**asdict(settings), "carve_level": first}
    if carve.get("ablation", first) != first:
        recorded["ablation_carve_level"] = carve["ablation"]
    log.info("evaluating %d test shapes x %d styles; loading took %.1f s", len(shapes),
             len(styles), time.perf_counter() - start)
    result = run_evaluation(cat, shapes, styles, models, settings, progress)
    exemplars = exemplar_scores(styles, models, progress)
    result = {
        "category": category,
        "content": str(content_dir),
        "checkpoint": None if checkpoint is None else str(checkpoint),
        "ablation": None if ablation is None else str(ablation),
        "test_shapes": len(shapes),
        "styles": names,
        "settings": {**recorded, "patch": metrics.PATCH,
                     "lp_threshold": metrics.LP_THRESHOLD,
                     "facade_threshold": metrics.FACADE_THRESHOLD},
        **result,
        "exemplars": exemplars,
        "seconds": round(time.perf_counter() - start, 1),
    }
    log.info("evaluated %d outputs in %.1f s", len(result["outputs"]), result["seconds"])
    return result


def _ablation_inside(settings: dict, level: float) -> str:
    """The footer's note of an ablation read at a carve level of its own."""
    own = settings.get("ablation_carve_level")
    return "" if own is None else f", the ablation's at {inside_level(level, own):g}"


def load_result(path: Path, category: str) -> dict:
    """A result written by ``evaluate --out``, to be shown again without scoring again."""
    path = Path(path)
    try:
        result = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise VoxelFileError(path, f"cannot read an evaluation result: {exc}") from None
    missing = [k for k in RESULT_KEYS if not isinstance(result, dict) or k not in result]
    if missing:
        raise VoxelFileError(path, "not an evaluation result written by `evaluate --out` "
                                   f"(no {', '.join(missing)})")
    wrong = [k for k, kind in RESULT_KEYS.items() if not isinstance(result[k], kind)]
    settings = result.get("settings", {})
    if not isinstance(settings, dict) or not all(
            isinstance(settings.get(k, LEVEL), (int, float)) for k in ("level", "carve_level")):
        wrong.append("settings")
    if wrong:
        raise VoxelFileError(path, f"an evaluation result with malformed {', '.join(wrong)}")
    if result["category"] != category:
        raise VoxelFileError(path, f"a result of category {result['category']!r}, "
                                   f"not {category!r}")
    if "by_style" not in result:  # written before the per-style figures were kept
        try:
            result["by_style"] = by_style(result["outputs"], list(result["methods"]))
        except (KeyError, TypeError) as exc:
            raise VoxelFileError(path, f"an output's figures are malformed ({exc!r})") from None
    return result


def _header(label: str, width: int, names: list[str], least: int = 6) -> tuple[str, list[int]]:
    """A table's first line (``label``, then one right-aligned column per name) and the
    columns' widths."""
    cols = [max(len(n), least) for n in names]
    return " ".join([f"{label:<{width}}", *(f"{n:>{w}}" for n, w in zip(names, cols,
                                                                        strict=True))]), cols


def _row(label: str, width: int, figures: list[dict], metric: str, cols: list[int]) -> str:
    """A table line: ``label``, then ``metric`` of each dict of figures (nan where absent)."""
    return " ".join([f"{label:<{width}}", *(f"{f.get(metric, float('nan')):>{w}.3f}"
                                            for f, w in zip(figures, cols, strict=True))])


def format_style_table(result: dict, metric: str) -> str:
    """One metric taken apart by style: one row per style (and one for all), one column per
    method."""
    methods = result["methods"]
    styles = list(next(iter(result["by_style"].values()), {}))
    width = max([len(metric), *map(len, styles)])
    header, cols = _header(metric, width, list(methods))
    lines = [header]
    lines += [_row(s, width, [result["by_style"][m][s] for m in methods], metric, cols)
              for s in styles]
    lines.append(_row("all", width, list(methods.values()), metric, cols))
    return "\n".join(lines)


def format_table(result: dict, per_style: tuple[str, ...] = ()) -> str:
    """The per-method means as a plain-text table: one row per metric, one column per method;
    then, for each metric of ``per_style``, its table by style (``format_style_table``)."""
    methods = result["methods"]
    width = max(len(m) for m in METRICS)
    header, cols = _header("metric", width, list(methods))
    lines = [header]
    lines += [_row(metric, width, list(methods.values()), metric, cols) for metric in METRICS
              if any(metric in f for f in methods.values())]
    settings = result.get("settings") or {}  # results before these were settings: one level
    level = settings.get("level", LEVEL)
    inside = inside_level(level, settings.get("carve_level", LEVEL))
    lines.append(f"{result['test_shapes']} test shapes x {len(result['styles'])} styles, "
                 f"models solid above occupancy {level:g} ({inside:g} inside the coarse "
                 f"shape{_ablation_inside(settings, level)}), {result['seconds']:.0f} s")
    for key, what in (("confusions", "looks most like another style (Div-IoU)"),
                      ("texture_confusions", "colours nearest another style's"),
                      ("missing_colors", f"lacks a colour of its truth (>= {MISSING_SHARE:.0%} "
                                         "of the truth's surface)")):
        for method, pairs in result.get(key, {}).items():
            if pairs and method not in ("nearest", "wrong_style"):  # baselines, not models
                lines.append(f"{method}: {what}: " + ", ".join(
                    f"{own} -> {like} x{n}" for own, like, n in pairs))
    exemplars = result.get("exemplars")
    if exemplars:
        lines.append("on the exemplars' own coarse shapes (self-reconstruction):")
        header, ex_cols = _header("metric", width, list(exemplars), least=8)
        lines.append(header)
        lines += [_row(k, width, list(exemplars.values()), k, ex_cols) for k in PAIRED]
    for metric in per_style:
        lines += ["", format_style_table(result, metric)]
    return "\n".join(lines)
