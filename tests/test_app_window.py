"""The real app in a real window under Xvfb, driven by X input events (xdotool).

One app process serves the module: it opens a known block, and every test acts through the
mouse and keyboard, then checks what the app wrote (the autosaved grid) and what it drew
(screenshots with ImageMagick's ``import``). Each test leaves the sculpt as it found it.
"""

from __future__ import annotations

import io
import os
import queue
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.camera import OrbitCamera
from app.layout import layout
from shaddr_core.formats import load_coarse, save_coarse
from shaddr_core.shapes import CoarseShape

REPO = Path(__file__).resolve().parent.parent
K = 32
W, H = 1100, 640
TOP = 8
"""The block fills x, z in [8, 24) and y in [0, 8)."""

pytestmark = [
    pytest.mark.skipif(not os.environ.get("DISPLAY"),
                       reason="no X display: run the tests under xvfb-run (see the Makefile)"),
    pytest.mark.skipif(not (shutil.which("xdotool") and shutil.which("import")),
                       reason="xdotool and ImageMagick's import are needed to drive the window"),
]


def block() -> np.ndarray:
    grid = np.zeros((K, K, K), bool)
    grid[8:24, 0:TOP, 8:24] = True
    return grid


def xdo(*args: str) -> str:
    return subprocess.run(["xdotool", *args], check=True, capture_output=True, text=True,
                          timeout=30).stdout


class App:
    """A running ``shaddr-gui`` with its log lines collected as they come."""

    def __init__(self, home: Path, shape: Path, checkpoint: Path) -> None:
        env = {**os.environ, "SHADDR_HOME": str(home), "PYTHONUNBUFFERED": "1"}
        cmd = [sys.executable, "-m", "app.main", "--category", "building", "--open", str(shape),
               "--size", f"{W}x{H}", "--checkpoint", str(checkpoint), "-v"]
        self.home = home
        self.proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._new: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        out = xdo("search", "--sync", "--onlyvisible", "--pid", str(self.proc.pid),
                  "--name", "ShaDDR Studio")
        self.window = out.split()[0]
        xdo("windowfocus", "--sync", self.window)
        self.move(W - 5, H - 5)

    def _read(self) -> None:
        for line in self.proc.stdout:
            self._new.put(line.rstrip())

    def wait_log(self, pattern: str, start: int = 0, timeout: float = 60.0) -> re.Match:
        """The first log line from index ``start`` on matching ``pattern`` (waits for it)."""
        deadline = time.monotonic() + timeout
        while True:
            for line in self.lines[start:]:
                if m := re.search(pattern, line):
                    return m
            start = len(self.lines)
            left = deadline - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                raise AssertionError(f"no log line matching {pattern!r}; the app said:\n"
                                     + "\n".join(self.lines[-30:]))
            try:
                self.lines.append(self._new.get(timeout=min(left, 0.5)))
            except queue.Empty:
                pass

    def wait_result(self, request: int, start: int = 0) -> None:
        """Wait for the result of request ``request`` (or of a newer one that replaced it)."""
        while True:
            m = self.wait_log(r"result (\d+): \d+ triangles", start)
            if int(m.group(1)) >= request:
                return
            start = next(i for i in range(start, len(self.lines))
                         if m.group(0) in self.lines[i]) + 1

    def mark(self) -> int:
        """An index into the log: what comes after this call."""
        while not self._new.empty():
            self.lines.append(self._new.get())
        return len(self.lines)

    # --- input ------------------------------------------------------------------------
    def move(self, x: float, y: float) -> None:
        xdo("mousemove", "--window", self.window, str(int(round(x))), str(int(round(y))))

    def click(self, x: float, y: float, button: int = 1) -> None:
        self.move(x, y)
        time.sleep(0.15)
        xdo("click", str(button))

    def drag(self, points: list[tuple[float, float]], button: int = 1) -> None:
        self.move(*points[0])
        time.sleep(0.15)
        xdo("mousedown", str(button))
        for p in points[1:]:
            time.sleep(0.1)
            self.move(*p)
        time.sleep(0.1)
        xdo("mouseup", str(button))

    def key(self, *keys: str) -> None:
        for k in keys:
            xdo("key", k)
            time.sleep(0.1)

    # --- output -----------------------------------------------------------------------
    def screenshot(self) -> np.ndarray:
        """(H, W, 3) uint8 of the window as the X server shows it."""
        time.sleep(0.4)  # let the frames after the last event land
        png = subprocess.run(["import", "-window", self.window, "png:-"], check=True,
                             capture_output=True, timeout=30).stdout
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def autosave(self) -> np.ndarray | None:
        path = self.home / "autosave" / "building.npz"
        return load_coarse(path).occupancy if path.is_file() else None

    def grid_after(self, before: np.ndarray, timeout: float = 10.0) -> np.ndarray:
        """The autosaved grid once it differs from ``before``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            grid = self.autosave()
            if grid is not None and not np.array_equal(grid, before):
                return grid
            time.sleep(0.1)
        raise AssertionError("the autosaved grid did not change")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)


def coarse_pixel(point: tuple[float, float, float]) -> tuple[float, float]:
    """Window pixel of a world point in the coarse pane, with the app's start-up camera."""
    x, y, w, h = layout(W, H, editing=True).coarse
    px, py = OrbitCamera.framing(K).project(np.asarray(point, float), w, h)
    return x + px, y + py


def top_face(x: int, z: int) -> tuple[float, float]:
    """Pixel of the centre of the block's top face over column (x, z)."""
    return coarse_pixel((x + 0.5, TOP, z + 0.5))


def pane(img: np.ndarray, rect) -> np.ndarray:
    x, y, w, h = rect
    return img[y:y + h, x:x + w].astype(np.int16)


@pytest.fixture(scope="module")
def shape_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("shapes") / "block.npz"
    save_coarse(path, CoarseShape(block()), "building")
    return path


def untrained_model(path: Path) -> Path:
    """An untrained CPU-preset building model that still shows a surface and style colours.

    Its geometry outputs are biased to "occupied", so the surface follows the coarse shape
    (inside the generator mask), and its texture codes are spread, so each style colours it
    differently: what the window tests need to see, without hours of training.
    """
    import torch

    from shaddr_core.categories import get_category
    from shaddr_core.nets import GeometryGenerator, TextureGenerator
    from shaddr_core.train.checkpoint import atomic_save, model_from_checkpoint, new_checkpoint
    from shaddr_core.train.presets import CPU

    torch.manual_seed(0)
    n = 8
    geometry, texture = GeometryGenerator(CPU.geometry), TextureGenerator(CPU.texture)
    with torch.no_grad():
        for conv in geometry.outputs.values():
            conv.bias.fill_(1.0)
    ckpt = new_checkpoint(get_category("building"), CPU, [f"style{i}" for i in range(n)], 1)
    ckpt["phases"]["geometry"] = {"step": 0, "models": {
        "geometry_generator": geometry.state_dict(),
        "geometry_codes": {"table": torch.randn(n, 8)}}}
    ckpt["phases"]["texture"] = {"step": 0, "models": {
        "texture_generator": texture.state_dict(),
        "texture_codes": {"table": 3 * torch.randn(n, 8)}}}
    atomic_save(model_from_checkpoint(ckpt), path)
    return path


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """The bundled building model if there is one, else an untrained one."""
    from shaddr_core.paths import default_checkpoint_dir

    bundled = default_checkpoint_dir("building")
    if any((bundled / name).is_file() for name in ("model.pt", "checkpoint.pt")):
        return bundled
    return untrained_model(tmp_path_factory.mktemp("model") / "model.pt")


@pytest.fixture(scope="module")
def app(tmp_path_factory, shape_file, checkpoint):
    home = tmp_path_factory.mktemp("home")
    running = App(home, shape_file, checkpoint)
    try:
        running.wait_log(r"result \d+: \d+ triangles")
        yield running
    finally:
        running.close()


def _undo_to_block(app: App, steps: int) -> None:
    current = app.autosave()
    for _ in range(steps):
        app.key("ctrl+z")
        current = app.grid_after(current)
    assert np.array_equal(current, block())


def test_click_adds_a_voxel_where_the_cursor_is(app):
    before = block()
    app.key("q")
    for x, z in ((12, 12), (20, 9)):
        app.click(*top_face(x, z))
        after = app.grid_after(before)
        added = np.argwhere(after & ~before)
        assert added.tolist() == [[x, TOP, z]]  # the cell above the clicked face, nothing else
        assert not (before & ~after).any()
        before = after
    _undo_to_block(app, 2)


@pytest.mark.parametrize("key,size", [("w", 3), ("e", 5), ("r", 7), ("q", 1)])
def test_brush_keys_change_how_many_voxels_a_click_adds(app, key, size):
    app.key(key)
    app.click(*top_face(16, 16))
    after = app.grid_after(block())
    added = np.argwhere(after & ~block())
    assert len(added) == size ** 3
    assert added.min(axis=0).tolist() == [16 - size // 2, TOP, 16 - size // 2]
    assert added.max(axis=0).tolist() == [16 + size // 2, TOP + size - 1, 16 + size // 2]
    _undo_to_block(app, 1)


def test_right_click_removes_and_a_drag_paints_one_undoable_stroke(app):
    app.key("q")
    app.click(*top_face(10, 10), button=3)
    after = app.grid_after(block())
    assert np.argwhere(block() & ~after).tolist() == [[10, TOP - 1, 10]]
    _undo_to_block(app, 1)
    path = [top_face(x, 15) for x in np.linspace(9, 22, 12)]
    app.drag(path)
    after = app.grid_after(block())
    time.sleep(0.5)
    after = app.autosave()  # the whole stroke, saved when the button came up
    added = np.argwhere(after & ~block())
    assert len(added) >= 10
    assert set(added[:, 1]) == {TOP}  # slides over the top, never climbs onto itself
    _undo_to_block(app, 1)  # one stroke, one undo step


def test_redo_brings_an_undone_edit_back(app):
    app.key("w")
    app.click(*top_face(14, 18))
    edited = app.grid_after(block())
    _undo_to_block(app, 1)
    app.key("ctrl+y")
    assert np.array_equal(app.grid_after(block()), edited)
    app.key("ctrl+z")
    app.grid_after(edited)
    app.key("ctrl+shift+z")
    assert np.array_equal(app.grid_after(block()), edited)
    _undo_to_block(app, 1)
    app.key("q")


def test_numpad_keys_change_the_style_and_the_colour_of_the_result(app):
    detail = layout(W, H, editing=True).detail
    first = pane(app.screenshot(), detail)
    mark = app.mark()
    app.key("KP_Down")  # numpad 2 (NumLock off): the second style
    m = app.wait_log(r"style 1 for the whole shape \(request (\d+)\)", mark)
    app.wait_result(int(m.group(1)), mark)
    second = pane(app.screenshot(), detail)
    shape = np.abs(first - first[2, 2]).sum(axis=2) > 30  # the result, not the background
    assert shape.mean() > 0.05
    colour_change = np.abs(first[shape].mean(axis=0) - second[shape].mean(axis=0)).max()
    assert colour_change > 4.0
    mark = app.mark()
    app.key("KP_End")  # numpad 1: back to the first style
    m = app.wait_log(r"style 0 for the whole shape \(request (\d+)\)", mark)
    app.wait_result(int(m.group(1)), mark)


def test_paint_mode_paints_a_style_onto_the_sculpt(app):
    coarse = layout(W, H, editing=True).coarse
    before = pane(app.screenshot(), coarse)
    mark = app.mark()
    app.key("p")
    app.wait_log("brush: paint styles", mark)
    app.key("KP_Next")  # numpad 3 (NumLock off): the brush paints the third style
    app.wait_log("paint style 2", mark)
    app.key("w")
    app.click(*top_face(16, 16))
    m = app.wait_log(r"edit: \d+ voxels in (\(.*\))", mark)
    assert m.group(1) == f"((15, {TOP - 3}, 15), (18, {TOP}, 18))"
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # the autosave holds the painted labels
        shape = load_coarse(app.home / "autosave" / "building.npz")
        if (shape.labels[15:18, TOP - 3:TOP, 15:18] == 2).all():
            break
        time.sleep(0.1)
    assert np.array_equal(shape.occupancy, block())
    assert (shape.labels[shape.occupancy] == 2).sum() == 27  # the 3^3 brush, nothing else
    after = pane(app.screenshot(), coarse)
    assert (np.abs(after - before).sum(axis=2) > 40).sum() > 200  # the tint of style 3
    app.key("ctrl+z", "p", "q")
    app.wait_log("brush: sculpt", mark)


def test_space_switches_what_is_drawn_and_viewing_does_not_edit(app):
    area = (layout(W, H, True).coarse[0], 0, W - layout(W, H, True).coarse[0], H)
    editing = pane(app.screenshot(), area)
    mark = app.mark()
    app.key("space")
    app.wait_log("mode: viewing", mark)
    viewing = pane(app.screenshot(), area)
    changed = np.abs(viewing - editing).sum(axis=2) > 30
    assert changed.mean() > 0.1
    app.click(*top_face(16, 16))  # in viewing mode a click only looks
    time.sleep(1.0)
    assert np.array_equal(app.autosave(), block())
    mark = app.mark()
    app.key("space")
    app.wait_log("mode: editing", mark)
    again = pane(app.screenshot(), area)
    assert (np.abs(again - editing).sum(axis=2) > 30).mean() < 0.01


def test_orbit_on_empty_space_moves_the_view_and_home_resets_it(app):
    coarse = layout(W, H, True).coarse
    start = pane(app.screenshot(), coarse)
    x, y, w, _ = coarse
    app.drag([(x + w * 0.5 + dx, y + 30) for dx in range(0, 200, 25)])  # sky: no voxel there
    moved = pane(app.screenshot(), coarse)
    assert (np.abs(moved - start).sum(axis=2) > 30).mean() > 0.05
    assert np.array_equal(app.autosave(), block())
    app.move(x + w / 2, y + 40)
    app.key("Home")
    back = pane(app.screenshot(), coarse)
    assert (np.abs(back - start).sum(axis=2) > 30).mean() < 0.01


def test_a_bad_file_gets_a_message_not_a_crash(app, tmp_path):
    bad = tmp_path / "broken.vox"
    bad.write_bytes(b"VOX \x96\x00\x00\x00 not really")
    mark = app.mark()
    app.key("ctrl+o")
    time.sleep(0.5)
    xdo("type", "--delay", "20", str(bad))
    app.key("Return")
    app.wait_log(r"cannot open: .*broken\.vox", mark)
    app.key("Return")  # close the message
    app.wait_log("dialog closed: message", mark)
    assert app.proc.poll() is None
    app.key("q")
    app.click(*top_face(12, 12))  # still editing
    app.grid_after(block())
    _undo_to_block(app, 1)


def test_autosave_is_offered_back_and_quitting_with_changes_asks(app, shape_file, checkpoint):
    app.key("q")
    app.click(*top_face(11, 19))
    edited = app.grid_after(block())
    app.close()  # killed, as by a crash: the edit is in the autosave only
    second = App(app.home, shape_file, checkpoint)
    try:
        second.wait_log("offering the autosave back")
        mark = second.mark()
        second.key("Return")
        second.wait_log(f"restored the autosave: {int(edited.sum())} voxels", mark)
        second.wait_log("dialog closed: restore", mark)
        mark = second.mark()
        second.key("ctrl+q")
        second.wait_log("unsaved changes: asking before quitting", mark)
        time.sleep(0.5)
        assert second.proc.poll() is None  # still there, asking
        second.key("Escape")
        second.wait_log("dialog closed: unsaved", mark)
        mark = second.mark()
        second.key("ctrl+n")  # a new shape would replace the restored edit: asked too
        second.wait_log("unsaved changes: asking before a new shape", mark)
        second.key("Escape")
        second.wait_log("dialog closed: unsaved", mark)
        second.key("ctrl+z")  # undo the restore: back to the file as opened, nothing unsaved
        time.sleep(0.5)
        second.key("ctrl+q")
        assert second.proc.wait(15) == 0
        assert second.autosave() is None  # a clean exit leaves no autosave behind
    finally:
        second.close()
