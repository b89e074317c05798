"""Redraw the README's picture of a progressive pass, ``docs/progressive.png``: three bundled
templates with the bundled model, the K/2 result the app shows first next to the final one.

    xvfb-run -a -s "-screen 0 1280x1024x24" .venv/bin/python docs/progressive.py

(any OpenGL context will do: it renders offscreen, as ``shaddr-core gallery`` does).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from shaddr_core.detailize import half_mesh, load_detailizer  # noqa: E402
from shaddr_core.formats import load_coarse  # noqa: E402
from shaddr_core.gallery import VIEW  # noqa: E402
from shaddr_core.preview import contact_sheet, render_mesh, save_png  # noqa: E402
from shaddr_core.surface import extract_mesh  # noqa: E402

SHAPES = (("castle", 1), ("townhouse", 2), ("cabin", 7))
"""Templates and the style (0-based) each is shown in."""
SIZE = 512


def main() -> None:
    detailizer = load_detailizer("building")
    images, titles = [], []
    for name, style in SHAPES:
        coarse = load_coarse(REPO / "assets" / "templates" / "building" / f"{name}.npz",
                             "building").occupancy
        half, full = detailizer.detailize_progressive(coarse, style)
        k = detailizer.category.fine
        style_name = detailizer.style_names[style]
        images += [render_mesh(half_mesh(half), (SIZE, SIZE), VIEW),
                   render_mesh(extract_mesh(full.occupancy, full.colors), (SIZE, SIZE), VIEW)]
        titles += [f"{name}, {style_name}: first, K/2 ({k // 2}^3)",
                   f"{name}, {style_name}: then K ({k}^3)"]
    sheet = contact_sheet(images, titles, columns=2, tile=384)
    print(save_png(np.asarray(sheet), REPO / "docs" / "progressive.png"))


if __name__ == "__main__":
    main()
