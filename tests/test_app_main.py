"""The command line of shaddr-gui and the window layout."""

import subprocess
import sys
from pathlib import Path

import pytest

from app.layout import PANEL_WIDTH, contains, layout
from app.main import build_parser, parse_size, style_choices
from shaddr_core.categories import get_category
from shaddr_core.style_library import list_styles

REPO = Path(__file__).resolve().parent.parent


def test_size_parsing():
    assert parse_size("1600x1000") == (1600, 1000)
    assert parse_size("800X600") == (800, 600)
    for bad in ("big", "100x100", "12x", "1x2x3"):
        with pytest.raises(ValueError, match="--size"):
            parse_size(bad)


def test_options():
    args = build_parser().parse_args(["--category", "chair", "--open", "a.vox", "--size",
                                      "900x700", "--checkpoint", "ck"])
    assert (args.category, args.open_file, args.size, args.checkpoint) == (
        "chair", "a.vox", "900x700", "ck")
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--category", "spaceship"])


def test_help_needs_no_display():
    out = subprocess.run([sys.executable, "-m", "app.main", "--help"], cwd=REPO, env={},
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--checkpoint" in out.stdout


def test_style_choices_follow_the_style_library():
    cat = get_category("building")
    names, previews = style_choices(cat)
    library = list_styles("building")
    if library:
        assert names == [s.name for s in library]
    else:
        assert len(names) == cat.n_styles
    assert len(previews) == len(names)


def test_layout_splits_editing_and_gives_viewing_the_whole_area():
    edit = layout(1200, 800, editing=True)
    assert edit.panel == (0, 0, PANEL_WIDTH, 800)
    cx, _, cw, _ = edit.coarse
    dx, _, dw, _ = edit.detail
    assert cx == PANEL_WIDTH and dx == cx + cw and dx + dw == 1200
    view = layout(1200, 800, editing=False)
    assert view.coarse is None and view.detail == (PANEL_WIDTH, 0, 1200 - PANEL_WIDTH, 800)
    assert contains(edit.coarse, cx + 1, 10) and not contains(edit.coarse, dx + 1, 10)
    assert not contains(None, 0, 0)
