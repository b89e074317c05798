"""Where things sit in the window: the panel on the left, the 3D panes to its right.

Editing mode splits the 3D area in two, the coarse grid (left, where the brush works) and the
latest detailed result (right), both seen by the one camera; viewing mode gives the detailed
result the whole area. Rectangles are ``(x, y, w, h)`` in window pixels from the top-left.
"""

from __future__ import annotations

from dataclasses import dataclass

PANEL_WIDTH = 330

Rect = tuple[int, int, int, int]


@dataclass(frozen=True)
class Layout:
    """The panes of one frame; ``coarse`` is None in viewing mode."""

    panel: Rect
    coarse: Rect | None
    detail: Rect


def layout(width: int, height: int, editing: bool, panel_width: int = PANEL_WIDTH) -> Layout:
    """Split a ``width x height`` window for the mode."""
    panel_width = min(panel_width, max(width - 2, 0))
    x0, area = panel_width, max(width - panel_width, 2)
    if not editing:
        return Layout((0, 0, panel_width, height), None, (x0, 0, area, height))
    half = area // 2
    return Layout((0, 0, panel_width, height), (x0, 0, half, height),
                  (x0 + half, 0, area - half, height))


def contains(rect: Rect | None, x: float, y: float) -> bool:
    """Whether window pixel ``(x, y)`` lies in ``rect``."""
    if rect is None:
        return False
    rx, ry, rw, rh = rect
    return rx <= x < rx + rw and ry <= y < ry + rh
