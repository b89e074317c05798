"""``shaddr-gui``: command-line entry of the desktop app."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from shaddr_core import paths
from shaddr_core.categories import CATEGORIES, Category, get_category
from shaddr_core.style_library import list_styles


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shaddr-gui",
        description="ShaDDR Studio: sculpt coarse voxels, watch them detailized live.",
    )
    parser.add_argument("--category", default="building", choices=sorted(CATEGORIES))
    parser.add_argument("--checkpoint", default=None, help="model folder (default: bundled)")
    parser.add_argument("--open", dest="open_file", default=None, help=".vox/.binvox/.npz to open")
    parser.add_argument("--size", default="1600x1000", help="window size WxH")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="log every edit, result and frame-rate figure to stderr")
    return parser


def parse_size(text: str) -> tuple[int, int]:
    """'1600x1000' -> (1600, 1000); ValueError naming the text otherwise."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size: expected WxH such as 1600x1000, got {text!r}") from None
    if width < 400 or height < 300:
        raise ValueError(f"--size: the window must be at least 400x300, got {text!r}")
    return width, height


def style_choices(category: Category) -> tuple[list[str], list[Path | None]]:
    """Names and preview pictures of the styles the style keys and buttons choose from."""
    styles = list_styles(category.name)
    if styles:
        return [s.name for s in styles], [s.preview for s in styles]
    return [f"style {i + 1}" for i in range(category.n_styles)], [None] * category.n_styles


def engine_factory(category: Category, checkpoint: Path):
    """What the inference worker calls, in its own thread, to load the model."""
    from shaddr_core.detailize import Detailizer, EditSession

    return EditSession(Detailizer.from_checkpoint(checkpoint, category.name))


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``shaddr-gui``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        width, height = parse_size(args.size)
    except ValueError as exc:
        parser.error(str(exc))
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if args.verbose:
        logging.getLogger("app").setLevel(logging.DEBUG)
        logging.getLogger("shaddr_core").setLevel(logging.INFO)
    category = get_category(args.category)
    checkpoint = (Path(args.checkpoint) if args.checkpoint
                  else paths.default_checkpoint_dir(category.name))
    names, previews = style_choices(category)

    # the window stack is imported only now, so that --help works without a display
    from app import window
    from shaddr_core.worker import InferenceWorker

    worker = InferenceWorker(lambda: engine_factory(category, checkpoint))
    opts = window.Options(category, checkpoint,
                          Path(args.open_file) if args.open_file else None, width, height)
    try:
        return window.run(opts, worker, names, previews)
    except RuntimeError as exc:  # no display, no OpenGL 3.3
        print(f"shaddr-gui: error: {exc}", file=sys.stderr)
        return 1
    finally:
        worker.shutdown(timeout=2.0)


if __name__ == "__main__":
    sys.exit(main())
