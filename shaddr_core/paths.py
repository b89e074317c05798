"""Where bundled assets, user files and generated data live.

Bundled files are found relative to this package, user files under one user folder
(``$SHADDR_HOME``, default ``~/.local/share/shaddr-studio``); never relative to the working
directory.
"""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
ASSETS_DIR = REPO_ROOT / "assets"
CHECKPOINTS_DIR = REPO_ROOT / "checkpoints"


def user_dir() -> Path:
    """The per-user folder for imported styles, autosaves and generated data."""
    env = os.environ.get("SHADDR_HOME")
    return Path(env) if env else Path.home() / ".local" / "share" / "shaddr-studio"


def bundled_styles_dir(category: str) -> Path:
    """Style shapes shipped with the project for a category."""
    return ASSETS_DIR / "styles" / category


def user_styles_dir(category: str) -> Path:
    """Style shapes the user imported for a category (seen by the trainer and the app)."""
    return user_dir() / "styles" / category


def templates_dir(category: str) -> Path:
    """Coarse template shapes shipped for the app to open with."""
    return ASSETS_DIR / "templates" / category


def default_data_dir(category: str) -> Path:
    """Where ``shaddr-core prepare`` writes content shapes by default."""
    return user_dir() / "data" / category


def default_checkpoint_dir(category: str) -> Path:
    """The bundled default model of a category."""
    return CHECKPOINTS_DIR / category
