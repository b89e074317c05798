"""Draw test shapes read at the paper's one level and at the detailizer's carve level, beside
their ground truths: the README's picture of the carve level (session 52).

    xvfb-run -a -s "-screen 0 1280x1024x24" .venv/bin/python docs/carve_level.py \
        docs/carve-level.png

Each cell is the +x half of the shape (the side facing the camera), so a facade fills it. Needs
the prepared data (``shaddr-core prepare --category building``) for the test shapes and their
ground truths; any OpenGL context will do (it renders offscreen, as ``shaddr-core gallery``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from shaddr_core import paths  # noqa: E402
from shaddr_core.detailize import CARVE_LEVEL, Detailizer  # noqa: E402
from shaddr_core.evaluate import load_test_shapes  # noqa: E402
from shaddr_core.preview import View, contact_sheet, render_mesh, save_png  # noqa: E402
from shaddr_core.surface import LEVEL, extract_mesh  # noqa: E402

VIEW = View(azimuth=30.0, elevation=10.0)
TILE = 320
SHAPES = ((0, ("haussmann", "georgian")), (2, ("modernist", "tudor")))
"""(test shape in split order, styles drawn)."""


def front_half(occupancy: np.ndarray) -> np.ndarray:
    """The occupancy with everything below the middle of its solid's x extent cleared."""
    xs = np.flatnonzero((occupancy > LEVEL).any(axis=(1, 2)))
    half = np.zeros_like(occupancy)
    middle = (xs[0] + xs[-1] + 1) // 2
    half[middle:] = occupancy[middle:]
    return half


def main(out: str) -> None:
    tests = load_test_shapes(paths.default_data_dir("building"), "building",
                             max(i for i, _ in SHAPES) + 1)
    levels = (LEVEL, CARVE_LEVEL)
    models = [Detailizer.from_checkpoint(REPO / "checkpoints" / "building", "building",
                                         carve_level=c) for c in levels]
    names = models[0].style_names
    images, titles = [], []
    for index, styles in SHAPES:
        shape = tests[index]
        for name in styles:
            style = names.index(name)
            for level, detailizer in zip(levels, models, strict=True):
                state = detailizer.detailize(shape.coarse, style, style)
                mesh = extract_mesh(front_half(state.occupancy), state.colors)
                images.append(render_mesh(mesh, (TILE, TILE), VIEW))
                titles.append(f"test shape {shape.index}, {name}: inside at {level:g}")
            truth = shape.ground_truth(name)
            mesh = extract_mesh(front_half(truth.occupancy.astype(np.float32)), truth.colors)
            images.append(render_mesh(mesh, (TILE, TILE), VIEW))
            titles.append("ground truth")
    sheet = contact_sheet(images, titles, columns=3, tile=TILE)
    print(save_png(np.asarray(sheet), Path(out)))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", help="PNG to write")
    main(parser.parse_args().out)
