"""Listing styles: bundled first, then the user's, names unique."""

from __future__ import annotations

import pytest

from shaddr_core import paths
from shaddr_core.style_library import list_styles


def test_bundled_then_user_sorted_and_unique(tmp_path, monkeypatch):
    monkeypatch.setattr(paths, "ASSETS_DIR", tmp_path / "assets")
    monkeypatch.setenv("SHADDR_HOME", str(tmp_path / "home"))
    bundled = paths.bundled_styles_dir("building")
    user = paths.user_styles_dir("building")
    for folder, names in ((bundled, ["b_tudor", "a_brick"]), (user, ["z_mine", "a_brick",
                                                                     "c_scan"])):
        folder.mkdir(parents=True)
        for name in names:
            (folder / f"{name}.npz").write_bytes(b"")
    (bundled / "a_brick.png").write_bytes(b"")
    (user / "notes.txt").write_bytes(b"")
    (user / ".c_scan.npz.part").write_bytes(b"")  # an unfinished write
    styles = list_styles("building")
    assert [(s.name, s.bundled) for s in styles] == [
        ("a_brick", True), ("b_tudor", True), ("c_scan", False), ("z_mine", False)]
    assert styles[0].path == bundled / "a_brick.npz"
    assert styles[0].preview == bundled / "a_brick.png" and styles[1].preview is None
    assert list_styles("chair") == []


def test_unknown_category():
    with pytest.raises(ValueError, match="unknown category"):
        list_styles("spaceship")
