"""``shaddr-core build-styles``: rebuild the bundled building assets from the generator.

Writes, deterministically (same bytes of grids every run):

- ``assets/styles/building/<name>.npz``: the 8 style shapes at 256^3 (formats.npz),
  ``<name>.png`` a preview each, ``contact_sheet.png`` all 8, ``styles.json`` names, titles
  and descriptions;
- ``assets/templates/building/<name>.npz``: coarse 32^3 templates for the app to open.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from shaddr_core import content, paths
from shaddr_core.formats.files import write_bytes
from shaddr_core.formats.npz import save_coarse_npz, save_style
from shaddr_core.procedural.build import build
from shaddr_core.procedural.catalog import EXEMPLARS, STYLES
from shaddr_core.procedural.footprints import random_massing
from shaddr_core.shapes import CoarseShape

log = logging.getLogger(__name__)

CATEGORY = "building"
PREVIEW_SIZE = (512, 512)
TEMPLATE_NAMES = {"georgian": "townhouse", "modernist": "villa", "cabin": "cabin",
                  "castle": "castle", "haussmann": "corner-block", "japanese": "two-tier-house",
                  "office": "office-tower", "tudor": "cross-gable"}
"""Template name of each exemplar massing."""
RANDOM_TEMPLATES = 4
"""Extra templates drawn from the content generator (seed 2024)."""


def _render(style) -> np.ndarray | None:
    """A preview picture, or None (logged) when no offscreen OpenGL is available."""
    from shaddr_core.preview import RenderUnavailableError, render_style

    try:
        return render_style(style, PREVIEW_SIZE)
    except RenderUnavailableError as exc:
        log.warning("no previews: %s", exc)
        return None


def build_styles(folder: Path, resolution: int = 256) -> list[Path]:
    """Build and save the 8 bundled style shapes with previews, contact sheet and index."""
    folder.mkdir(parents=True, exist_ok=True)
    written, images, entries = [], [], []
    for name, spec in tqdm(STYLES.items(), desc="build styles", unit="style"):
        shape = build(EXEMPLARS[name], spec, resolution)
        path = folder / f"{name}.npz"
        save_style(path, shape)
        written.append(path)
        image = _render(shape)
        if image is not None:
            Image.fromarray(image).save(folder / f"{name}.png")
            images.append(image)
        entries.append({"name": name, "title": spec.title, "description": spec.description,
                        "file": path.name, "preview": f"{name}.png",
                        "template": f"{TEMPLATE_NAMES[name]}.npz"})
    if len(images) == len(STYLES):
        from shaddr_core.preview import contact_sheet

        sheet = contact_sheet(images, [e["title"] for e in entries])
        sheet.save(folder / "contact_sheet.png")
    index = {"category": CATEGORY, "resolution": resolution, "styles": entries}
    write_bytes(folder / "styles.json", json.dumps(index, indent=1).encode())
    return written


def build_templates(folder: Path) -> list[Path]:
    """Save the coarse templates: every exemplar's massing and a few random buildings."""
    folder.mkdir(parents=True, exist_ok=True)
    massings = {TEMPLATE_NAMES[n]: m for n, m in EXEMPLARS.items()}
    for i in range(RANDOM_TEMPLATES):
        m = random_massing(np.random.default_rng([2024, i]))
        massings[f"random-{i + 1}-{m.footprint.lower()}"] = m
    written = []
    for name, massing in massings.items():
        path = folder / f"{name}.npz"
        save_coarse_npz(path, CoarseShape(content.massing_coarse(massing)), CATEGORY)
        written.append(path)
    return written


def build_assets(styles_dir: Path | None = None, templates_dir: Path | None = None,
                 resolution: int = 256) -> list[Path]:
    """Rebuild all bundled building assets (defaults: the repository's assets folders)."""
    styles_dir = Path(styles_dir) if styles_dir else paths.bundled_styles_dir(CATEGORY)
    templates_dir = Path(templates_dir) if templates_dir else paths.templates_dir(CATEGORY)
    written = build_styles(styles_dir, resolution) + build_templates(templates_dir)
    log.info("wrote %d files to %s and %s", len(written), styles_dir, templates_dir)
    return written
