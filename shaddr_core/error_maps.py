"""``shaddr-core error-maps``: pictures of where a model's detail disagrees with the ground truth.

The paired figures of ``evaluate`` (detail precision / recall) say how much of the detail is
wrong; these pictures say where. For each test shape, one PNG: per style, the model's output
and the ground truth side by side, every voxel that only one of them has painted by why:

- on the output: red, matter added outside the coarse shape that the truth does not add
  (a false addition); yellow, matter kept inside the coarse shape that the truth carves away
  (a missed carve);
- on the truth: blue, matter the truth adds that the output lacks (a missed addition);
  orange, matter the truth keeps that the output carves away (a false carve).

Voxels both share are grey, so the two pictures together show each disagreement once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from shaddr_core import metrics, paths
from shaddr_core.errors import CheckpointError, ShaddrError, VoxelFileError
from shaddr_core.evaluate import bundled_checkpoint, eval_styles, load_test_shapes, model_method
from shaddr_core.preview import View, contact_sheet, render_voxels, save_png

AGREE = (200, 200, 200)
FALSE_ADDED = (220, 40, 40)
MISSED_CARVE = (235, 200, 30)
MISSED_ADDED = (40, 70, 220)
FALSE_CARVE = (240, 140, 30)
VIEW = View(azimuth=35.0, elevation=25.0)


def error_colors(out: np.ndarray, gt: np.ndarray,
                 coarse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Colour grids that paint ``out``'s and ``gt``'s disagreements (see the module doc).

    out, gt : (f X, f Y, f Z) bool; coarse : (X, Y, Z) bool
    returns : (out colours, gt colours), each (f X, f Y, f Z, 3) uint8
    """
    d = metrics.detail_voxels(out, gt, coarse)
    out_colors = np.empty((*out.shape, 3), np.uint8)
    out_colors[:] = AGREE
    out_colors[d.out_added & ~d.gt_added] = FALSE_ADDED
    out_colors[d.gt_carved & ~d.out_carved] = MISSED_CARVE
    gt_colors = np.empty_like(out_colors)
    gt_colors[:] = AGREE
    gt_colors[d.gt_added & ~d.out_added] = MISSED_ADDED
    gt_colors[d.out_carved & ~d.gt_carved] = FALSE_CARVE
    return out_colors, gt_colors


def _picture(occupancy: np.ndarray, colors: np.ndarray, size: int) -> np.ndarray:
    """A voxel picture, or a blank one for an empty grid (a model may output nothing)."""
    if not occupancy.any():
        return np.full((size, size, 3), 255, np.uint8)
    return render_voxels(occupancy, colors, (size, size), VIEW)


def error_maps(category: str, output_dir: Path, checkpoint: Path | None = None,
               content: Path | None = None, shapes: int = 1, styles: list[str] | None = None,
               size: int = 320, device: str | None = None) -> list[Path]:
    """Write ``output_dir/test_shape_<index>.png`` for the first ``shapes`` test shapes.

    checkpoint : the model (default: the bundled one)
    styles : names of the styles to show (default: every style with a ground truth)
    returns : the PNGs written
    """
    if shapes < 1 or size < 16:
        raise ShaddrError(f"expected --shapes >= 1 and --size >= 16, got {shapes} and {size}")
    checkpoint = checkpoint if checkpoint is not None else bundled_checkpoint(category)
    if checkpoint is None:
        raise CheckpointError(paths.default_checkpoint_dir(category),
                              "no bundled model (pass --checkpoint)")
    library = eval_styles(category)
    known = [s.name for s in library]
    wanted = styles or known
    unknown = [n for n in wanted if n not in known]
    if unknown:
        raise ShaddrError(f"--styles: no ground truth for {', '.join(unknown)} "
                         f"(known: {', '.join(known)})")
    output_dir = Path(output_dir)
    try:
        output_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise VoxelFileError(output_dir, f"cannot make the folder: {exc.strerror}") from None
    run = model_method(category, Path(checkpoint), device, wanted)
    tests = load_test_shapes(content or paths.default_data_dir(category), category, shapes)
    written = []
    with tqdm(total=len(tests) * len(wanted), desc="error maps", unit="output") as bar:
        for shape in tests:
            images, titles = [], []
            for name in wanted:
                out = run(shape.coarse, wanted.index(name)).occupancy
                gt = shape.ground_truth(name).occupancy
                scores = metrics.detail_scores(out, gt, shape.coarse)
                out_colors, gt_colors = error_colors(out, gt, shape.coarse)
                images += [_picture(out, out_colors, size), _picture(gt, gt_colors, size)]
                titles += [f"{name}: output, detail P {scores.precision:.2f} "
                           f"R {scores.recall:.2f}", f"{name}: ground truth"]
                bar.update()
            sheet = contact_sheet(images, titles, columns=4 if len(wanted) > 1 else 2, tile=size)
            path = output_dir / f"test_shape_{shape.index}.png"
            written.append(save_png(np.asarray(sheet), path))
    return written
