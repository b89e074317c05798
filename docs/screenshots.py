"""Retake the README's screenshots of the app: ``xvfb-run -a -s "-screen 0 1920x1200x24"
.venv/bin/python docs/screenshots.py`` (needs xdotool and ImageMagick, as the window tests do).

It opens a bundled template in the app with the bundled model, once as it is and once painted
in two styles (one half of the building in each), and saves the editing and viewing modes of
each under docs/.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from shaddr_core.formats import load_coarse, save_coarse  # noqa: E402
from shaddr_core.shapes import CoarseShape  # noqa: E402
from shaddr_core.voxels import bounding_box  # noqa: E402

SIZE = (1400, 860)
TEMPLATE = REPO / "assets" / "templates" / "building" / "corner-block.npz"
PAINTED_STYLES = (2, 6)
"""The two styles of the painted building (0-based: georgian and office)."""


def painted(path: Path) -> Path:
    """The template with its x < middle half in one style and the rest in the other."""
    shape = load_coarse(TEMPLATE, "building")
    lo, hi = bounding_box(shape.occupancy)
    labels = np.full(shape.occupancy.shape, PAINTED_STYLES[1], np.uint8)
    labels[: (lo[0] + hi[0]) // 2] = PAINTED_STYLES[0]
    save_coarse(path, CoarseShape(shape.occupancy, labels), "building")
    return path


class App:
    def __init__(self, shape: Path, home: Path) -> None:
        env = {**os.environ, "SHADDR_HOME": str(home), "PYTHONUNBUFFERED": "1"}
        cmd = [sys.executable, "-m", "app.main", "--category", "building", "--open",
               str(shape), "--size", f"{SIZE[0]}x{SIZE[1]}", "-v"]
        self.proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.window = self._xdo("search", "--sync", "--onlyvisible", "--pid",
                                str(self.proc.pid), "--name", "ShaDDR Studio").split()[0]

    @staticmethod
    def _xdo(*args: str) -> str:
        return subprocess.run(["xdotool", *args], check=True, capture_output=True, text=True,
                              timeout=60).stdout

    def wait(self, pattern: str, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        for line in self.proc.stdout:
            if re.search(pattern, line):
                return
            if time.monotonic() > deadline:
                break
        raise SystemExit(f"the app never logged {pattern!r}")

    def shot(self, path: Path) -> None:
        self._xdo("mousemove", "--window", self.window, str(SIZE[0] - 5), str(SIZE[1] - 5))
        time.sleep(1.5)
        subprocess.run(["import", "-window", self.window, str(path)], check=True, timeout=60)
        print(f"wrote {path}")

    def key(self, key: str) -> None:
        self._xdo("key", "--window", self.window, key)

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=30)


def take(shape: Path, name: str) -> None:
    with tempfile.TemporaryDirectory() as home:
        app = App(shape, Path(home))
        try:
            app.wait(r"result \d+: \d+ triangles")
            app.shot(REPO / "docs" / f"{name}-editing.png")
            app.key("space")
            app.wait("mode: viewing")
            app.shot(REPO / "docs" / f"{name}-viewing.png")
        finally:
            app.close()


def main() -> None:
    take(TEMPLATE, "app")
    with tempfile.TemporaryDirectory() as folder:
        take(painted(Path(folder) / "painted.npz"), "local-style")


if __name__ == "__main__":
    main()
