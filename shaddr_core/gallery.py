"""``shaddr-core gallery``: one picture of a model's results, rows the test inputs, columns the
styles (the README's results grid).

The first row shows the style exemplars (their bundled previews), the first column the coarse
inputs; every other cell is the detailized mesh of that input in that style, rendered offscreen
by ``preview``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from shaddr_core import paths
from shaddr_core.detailize import Detailizer, load_detailizer
from shaddr_core.preview import (
    View,
    contact_sheet,
    png_output,
    render_coarse,
    render_mesh,
    save_png,
)
from shaddr_core.shapes import CoarseShape
from shaddr_core.style_field import StyleField
from shaddr_core.style_library import list_styles
from shaddr_core.surface import extract_mesh

log = logging.getLogger(__name__)

VIEW = View(azimuth=35.0, elevation=25.0)


def _blank(size: int) -> np.ndarray:
    return np.full((size, size, 3), 255, np.uint8)


def _style_pictures(category: str, names: list[str], size: int) -> list[np.ndarray]:
    """The bundled preview of each style (blank where there is none)."""
    previews = {e.name: e.preview for e in list_styles(category)}
    out = []
    for name in names:
        path = previews.get(name)
        if path is None:
            out.append(_blank(size))
            continue
        with Image.open(path) as im:
            out.append(np.asarray(im.convert("RGB").resize((size, size), Image.LANCZOS)))
    return out


def render_result(detailizer: Detailizer, coarse: np.ndarray, styles: int | StyleField,
                  size: int) -> np.ndarray:
    """The detailized mesh of ``coarse`` in ``styles`` (a style or a field): (size, size, 3)
    uint8."""
    state = detailizer.detailize(coarse, styles)
    mesh = extract_mesh(state.occupancy, state.colors)
    if not len(mesh.faces):
        return _blank(size)
    return render_mesh(mesh, (size, size), VIEW)


def gallery(category: str, output: Path, checkpoint: Path | None = None,
            content: Path | None = None, shapes: int = 4, size: int = 256) -> Path:
    """Write the results grid of the model in ``checkpoint`` (default: the bundled one) on the
    first ``shapes`` test shapes of ``content`` (default: the prepared data)."""
    from shaddr_core.evaluate import load_test_shapes

    png_output(output)
    detailizer = load_detailizer(category, checkpoint)
    names = detailizer.style_names or [f"style {i + 1}" for i in range(detailizer.n_styles)]
    tests = load_test_shapes(content or paths.default_data_dir(category), category, shapes)
    images = [_blank(size), *_style_pictures(category, names, size)]
    titles = ["coarse input", *names]
    with tqdm(total=len(tests) * (1 + len(names)), desc="gallery", unit="cell") as bar:
        for shape in tests:
            images.append(render_coarse(CoarseShape(shape.coarse), (size, size), VIEW))
            titles.append(f"test shape {shape.index}")
            bar.update()
            for i in range(len(names)):
                images.append(render_result(detailizer, shape.coarse, i, size))
                titles.append("")
                bar.update()
    sheet = contact_sheet(images, titles, columns=1 + len(names), tile=size)
    return save_png(np.asarray(sheet), output)
