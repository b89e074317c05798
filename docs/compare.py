"""Draw two models side by side on bundled templates, each template in one style: the model
before a change (left of each pair) and after it (right). The README's two such pictures:

    git show b27feca:checkpoints/building/model.pt > /tmp/recon.pt     # session 36
    git show b1cf9b1:checkpoints/building/model.pt > /tmp/palette.pt   # session 41
    xvfb-run -a -s "-screen 0 1280x1024x24" .venv/bin/python docs/compare.py \
        /tmp/recon.pt /tmp/palette.pt docs/palette.png \
        --labels "without the palette term,with it (session 41)"
    xvfb-run -a -s "-screen 0 1280x1024x24" .venv/bin/python docs/compare.py \
        /tmp/palette.pt checkpoints/building/model.pt docs/guided.png \
        --labels "coarse input only,with the geometry features (bundled)" \
        --shapes townhouse:georgian,corner-block:haussmann,castle:castle,cabin:cabin

(any OpenGL context will do: it renders offscreen, as ``shaddr-core gallery`` does).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from shaddr_core.detailize import Detailizer  # noqa: E402
from shaddr_core.formats import load_coarse  # noqa: E402
from shaddr_core.gallery import render_result  # noqa: E402
from shaddr_core.preview import contact_sheet, save_png  # noqa: E402

SIZE = 512


def main(before: str, after: str, out: str, labels: list[str],
         shapes: list[tuple[str, str]]) -> None:
    """Render each (template, style name) by both models, side by side, and save the sheet."""
    models = [(label, Detailizer.from_checkpoint(path, "building"))
              for label, path in zip(labels, (before, after), strict=True)]
    images, titles = [], []
    for name, style_name in shapes:
        if any(style_name not in detailizer.style_names for _, detailizer in models):
            sys.exit(f"compare.py: style {style_name!r} is not in both models")
        style = models[0][1].style_names.index(style_name)
        coarse = load_coarse(REPO / "assets" / "templates" / "building" / f"{name}.npz",
                             "building").occupancy
        for label, detailizer in models:
            images.append(render_result(detailizer, coarse, style, SIZE))
            titles.append(f"{name}, {style_name}: {label}")
    sheet = contact_sheet(images, titles, columns=4, tile=384)
    print(save_png(np.asarray(sheet), Path(out)))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("before", help="model file drawn on the left of each pair")
    parser.add_argument("after", help="model file drawn on the right")
    parser.add_argument("out", help="PNG to write")
    parser.add_argument("--labels", default="before,after", help="two comma-separated captions")
    parser.add_argument("--shapes", help="template:style pairs, comma-separated",
                        default="cabin:cabin,castle:castle,townhouse:georgian,villa:tudor")
    args = parser.parse_args()
    labels = args.labels.split(",")
    shapes = [tuple(item.split(":")) for item in args.shapes.split(",")]
    if len(labels) != 2:
        parser.error(f"--labels needs two captions, not {len(labels)}")
    if any(len(item) != 2 for item in shapes):
        parser.error("--shapes takes template:style pairs, e.g. townhouse:georgian")
    main(args.before, args.after, args.out, labels, shapes)
