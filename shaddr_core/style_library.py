"""Which style shapes a category has: the bundled ones and the ones the user imported.

Bundled styles live in ``assets/styles/<category>/``, imported ones in the user folder
(``paths.user_styles_dir``); both are ``<name>.npz`` style shapes (``formats.npz``), with an
optional ``<name>.png`` preview beside them. The trainer and the app both list styles here, so
they agree on the names and on the order: bundled styles first, then the user's, each sorted by
name. A style's index is its place in that list.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import NamedTuple

from shaddr_core import paths
from shaddr_core.categories import get_category

log = logging.getLogger(__name__)


class StyleEntry(NamedTuple):
    """One style shape file: its name (the file's stem), path, and whether it ships bundled."""

    name: str
    path: Path
    bundled: bool

    @property
    def preview(self) -> Path | None:
        """The preview PNG beside the style, if there is one."""
        png = self.path.with_suffix(".png")
        return png if png.is_file() else None


def _npz_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.suffix == ".npz" and p.is_file()
                  and not p.name.startswith("."))


def list_styles(category: str) -> list[StyleEntry]:
    """Bundled then user styles of ``category``; a user style named like a bundled one is
    skipped (with a warning), so names are unique."""
    get_category(category)
    bundled = [StyleEntry(p.stem, p, True) for p in _npz_files(paths.bundled_styles_dir(category))]
    taken = {s.name for s in bundled}
    user = []
    for p in _npz_files(paths.user_styles_dir(category)):
        if p.stem in taken:
            log.warning("%s: skipped, a bundled %s style has the same name", p, category)
            continue
        user.append(StyleEntry(p.stem, p, False))
    return bundled + user
