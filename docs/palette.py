"""Redraw the README's picture of the palette term, ``docs/palette.png``: four bundled
templates, each in one style, by a model trained without the term (left) and by the bundled
model (right). The model before it is in the history:

    git show b27feca:checkpoints/building/model.pt > /tmp/before.pt
    xvfb-run -a -s "-screen 0 1280x1024x24" .venv/bin/python docs/palette.py /tmp/before.pt

(any OpenGL context will do: it renders offscreen, as ``shaddr-core gallery`` does).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from shaddr_core.detailize import Detailizer, load_detailizer  # noqa: E402
from shaddr_core.formats import load_coarse  # noqa: E402
from shaddr_core.gallery import render_result  # noqa: E402
from shaddr_core.preview import contact_sheet, save_png  # noqa: E402

SHAPES = (("cabin", 0), ("castle", 1), ("townhouse", 2), ("villa", 7))
"""Templates and the style (0-based) each is shown in."""
SIZE = 512


def main(before: str) -> None:
    models = (("without the palette term", Detailizer.from_checkpoint(before, "building")),
              ("with it (bundled)", load_detailizer("building")))
    images, titles = [], []
    for name, style in SHAPES:
        coarse = load_coarse(REPO / "assets" / "templates" / "building" / f"{name}.npz",
                             "building").occupancy
        for label, detailizer in models:
            images.append(render_result(detailizer, coarse, style, SIZE))
            titles.append(f"{name}, {detailizer.style_names[style]}: {label}")
    sheet = contact_sheet(images, titles, columns=4, tile=384)
    print(save_png(np.asarray(sheet), REPO / "docs" / "palette.png"))


if __name__ == "__main__":
    main(sys.argv[1])
