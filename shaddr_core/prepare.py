"""``shaddr-core prepare``: write a category's content shapes to a data folder outside git.

Layout of the folder::

    index.json          format, seed, count, the split of every shape and each massing's
                        parameters (enough to rebuild any shape's ground truth in any style)
    train/NNNNN.npz     coarse content shapes (formats.npz), NNNNN = the content index
    test/NNNNN.npz

Ground truth detailed shapes are not stored (8 styles x 256^3 per test shape would be large):
``ground_truth(folder, index, style)`` rebuilds one from the stored massing, the same every time.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from tqdm import tqdm

from shaddr_core import content, paths
from shaddr_core.categories import get_category
from shaddr_core.errors import ShaddrError, VoxelFileError
from shaddr_core.formats.files import read_bytes, write_bytes
from shaddr_core.formats.npz import load_coarse_npz, save_coarse_npz
from shaddr_core.procedural.massing import Massing
from shaddr_core.procedural.style import StyleSpec
from shaddr_core.shapes import CoarseShape, StyleShape

log = logging.getLogger(__name__)

INDEX = "index.json"
FORMAT = "shaddr-content"
VERSION = 1
DEFAULT_COUNT = 2400
"""As many content shapes as the paper's buildings (600 x 4 turns)."""
GENERATORS = ("building",)
"""Categories with a content generator."""


def prepare(category: str, out: Path | None = None, count: int | None = None,
            seed: int = 0, progress: bool = True) -> Path:
    """Write ``count`` (default DEFAULT_COUNT) content shapes of ``seed`` to ``out`` (default
    paths.default_data_dir).

    returns : the folder
    """
    get_category(category)
    if category not in GENERATORS:
        raise ShaddrError(f"no content generator for category {category!r}; "
                          f"prepare supports: {', '.join(GENERATORS)}")
    count = DEFAULT_COUNT if count is None else count
    if count < 1:
        raise ShaddrError(f"count: expected >= 1, got {count}")
    out = Path(out) if out is not None else paths.default_data_dir(category)
    for split in ("train", "test"):
        (out / split).mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    items, massings = [], {}
    cached = (-1, None)
    for index in tqdm(range(count), desc=f"prepare {category}", unit="shape",
                      disable=not progress):
        item = content.content_item(seed, index)
        if cached[0] != item.massing_index:
            cached = (item.massing_index, content.massing_coarse(item.massing))
            massings[str(item.massing_index)] = item.massing.to_dict()
        grid = content.rotate_y(cached[1], item.rotation)
        name = f"{item.split}/{index:05d}.npz"
        save_coarse_npz(out / name, CoarseShape(grid), category)
        items.append({"index": index, "file": name, "split": item.split,
                      "massing": item.massing_index, "rotation": item.rotation})
    index_data = {"format": FORMAT, "version": VERSION, "category": category, "seed": seed,
                  "count": count, "fine": content.FINE, "rotations": content.ROTATIONS,
                  "items": items, "massings": massings}
    write_bytes(out / INDEX, json.dumps(index_data, indent=1).encode())
    log.info("prepared %d %s content shapes (seed %d) in %s in %.1f s", count, category, seed,
             out, time.perf_counter() - start)
    return out


def load_index(folder: Path) -> dict:
    """The index of a prepared folder, its format checked."""
    path = Path(folder) / INDEX
    try:
        data = json.loads(read_bytes(path))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise VoxelFileError(path, f"corrupt index: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise VoxelFileError(path, f"not a content index (expected format {FORMAT!r})")
    if not 1 <= int(data.get("version", 0)) <= VERSION:
        raise VoxelFileError(path, f"content index version {data.get('version')} is not "
                                   f"readable by this program (reads 1..{VERSION})")
    return data


def train_massings(index: dict) -> list[dict]:
    """The unturned train entries of a content index, by massing: the order in which a
    preset's extra exemplars take them (``train.data.extra_exemplars``) and calibration
    leaves them (``calibrate``)."""
    return sorted((e for e in index["items"] if e["split"] == "train" and e["rotation"] == 0),
                  key=lambda e: e["massing"])


def content_files(folder: Path, split: str) -> list[Path]:
    """The content shape files of ``split`` ('train' or 'test'), in index order."""
    if split not in ("train", "test"):
        raise ValueError(f"split: expected 'train' or 'test', got {split!r}")
    data = load_index(folder)
    return [Path(folder) / e["file"] for e in data["items"] if e["split"] == split]


def load_content(folder: Path, split: str) -> list[CoarseShape]:
    """Every content shape of ``split``, in index order."""
    category = load_index(folder)["category"]
    return [load_coarse_npz(p, category) for p in content_files(folder, split)]


def content_item(folder: Path, index: int) -> content.ContentItem:
    """Content shape ``index`` of a prepared folder, its massing read from the index."""
    data = load_index(folder)
    items = data["items"]
    if not 0 <= index < len(items):
        raise IndexError(f"content index {index} out of range 0..{len(items) - 1}")
    e = items[index]
    massing = Massing.from_dict(data["massings"][str(e["massing"])])
    return content.ContentItem(int(data["seed"]), index, int(e["massing"]), int(e["rotation"]),
                               e["split"], massing)


def ground_truth(folder: Path, index: int, style: StyleSpec | str,
                 resolution: int = content.FINE) -> StyleShape:
    """The detailed ground truth of content shape ``index`` in ``style``, rebuilt on demand."""
    return content.ground_truth(content_item(folder, index), style, resolution)
