"""What a person watching a training run sees: a CSV of losses, its plot, preview images."""

from __future__ import annotations

import csv
import logging
import math
from pathlib import Path

import numpy as np
import torch

from shaddr_core.render import render, to_view

log = logging.getLogger(__name__)


class LossLog:
    """``losses_<phase>.csv``: one row per iteration (step, seconds, then each loss).

    On resume, rows past the checkpoint's step are dropped: they are about to be redone. A
    run that goes on with a loss term more or less (a preset field set) keeps its earlier
    rows: a new term reads "nan" in them, a dropped one is left out (with a warning).
    """

    def __init__(self, path: Path, loss_names: tuple[str, ...], resume_step: int) -> None:
        self.path = Path(path)
        self.columns = ["step", "seconds", *loss_names]
        rows = self.read() if self.path.is_file() else []
        rows = [r for r in rows if int(r["step"]) < resume_step]
        with open(self.path, "w", newline="") as f:
            writer = csv.DictWriter(f, self.columns)
            writer.writeheader()
            writer.writerows(rows)

    def read(self) -> list[dict[str, str]]:
        """The file's rows in this log's columns ("nan" where a row has none)."""
        with open(self.path, newline="") as f:
            reader = csv.DictReader(f)
            dropped = [c for c in reader.fieldnames or [] if c not in self.columns]
            rows = [{c: r.get(c) or "nan" for c in self.columns} for r in reader if r.get("step")]
        if dropped:
            log.warning("%s: the columns %s are no longer logged; their values are dropped",
                        self.path, ", ".join(dropped))
        return rows

    def append(self, step: int, seconds: float, losses: dict[str, float]) -> None:
        row = {"step": step, "seconds": f"{seconds:.4f}"}
        row.update({k: f"{losses[k]:.6g}" for k in self.columns[2:]})
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, self.columns).writerow(row)

    def plot(self, path: Path, title: str) -> None:
        """A PNG of every loss against the step, raw and smoothed (log scale)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        rows = self.read()
        if not rows:
            return
        steps = np.array([int(r["step"]) for r in rows])
        names = self.columns[2:]
        fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.2 * len(names)), sharex=True,
                                 squeeze=False)
        for ax, name in zip(axes[:, 0], names, strict=True):
            values = np.array([float(r[name]) for r in rows])
            ok = np.isfinite(values) & (values > 0)
            window = max(1, int(ok.sum()) // 50)  # over this column's values alone
            if ok.any():
                ax.plot(steps[ok], values[ok], lw=0.5, alpha=0.4)
                smooth = np.convolve(values[ok], np.ones(window) / window, mode="valid")
                ax.plot(steps[ok][window - 1:], smooth, lw=1.5)
                ax.set_yscale("log")
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("iteration")
        axes[0, 0].set_title(title)
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)


def view_image(geometry: torch.Tensor, colors: torch.Tensor | None, view: str) -> np.ndarray:
    """One view as an (H, W, 3) uint8 picture: the colours (or grey) shaded by depth.

    geometry : (1, 1, X, Y, Z); colors : (1, 3, X, Y, Z) in [0, 1] or None.
    """
    r = render(geometry, colors, view)
    length = to_view(geometry, view).shape[2]  # voxels along the view
    shade = 1.0 - 0.6 * r.depth[0, 0].float() / max(1, length)  # nearer is brighter
    base = r.rgb[0] if colors is not None else torch.full_like(r.rgb[0], 0.8)
    pic = base * (0.35 + 0.65 * shade) * r.alpha[0] + (1 - r.alpha[0]) * 0.12
    return (pic.clamp(0, 1).permute(1, 2, 0).cpu().numpy() * 255).astype(np.uint8)


def save_preview(cells: list[list[np.ndarray]], path: Path, min_side: int = 160) -> None:
    """A grid of pictures (rows x columns, each (H, W, 3) uint8) as one PNG."""
    from PIL import Image

    h = max(c.shape[0] for row in cells for c in row)
    w = max(c.shape[1] for row in cells for c in row)
    zoom = max(1, math.ceil(min_side / max(h, w)))
    pad = 4
    sheet = Image.new("RGB", (len(cells[0]) * (w * zoom + pad) + pad,
                              len(cells) * (h * zoom + pad) + pad), (255, 255, 255))
    for i, row in enumerate(cells):
        for j, cell in enumerate(row):
            im = Image.fromarray(cell).resize((cell.shape[1] * zoom, cell.shape[0] * zoom),
                                              Image.NEAREST)
            sheet.paste(im, (pad + j * (w * zoom + pad), pad + i * (h * zoom + pad)))
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
