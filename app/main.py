"""``shaddr-gui``: command-line entry of the desktop app."""

from __future__ import annotations

import argparse
import sys

from shaddr_core.categories import CATEGORIES


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shaddr-gui",
        description="ShaDDR Studio: sculpt coarse voxels, watch them detailized live.",
    )
    parser.add_argument("--category", default="building", choices=sorted(CATEGORIES))
    parser.add_argument("--checkpoint", default=None, help="model folder (default: bundled)")
    parser.add_argument("--open", dest="open_file", default=None, help=".vox/.binvox/.npz to open")
    parser.add_argument("--size", default="1600x1000", help="window size WxH")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``shaddr-gui``."""
    build_parser().parse_args(argv)
    print("shaddr-gui: the desktop app is not built yet (see issue 'The desktop app').",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
