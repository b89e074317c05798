"""``shaddr-core``: the command-line twin of everything the app does.

Each subcommand is declared here and implemented in the module named for its job; the
implementing module is imported only when its subcommand runs, so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import logging
import sys

from shaddr_core import __version__
from shaddr_core.categories import CATEGORIES
from shaddr_core.errors import ShaddrError


def _cmd_info(args: argparse.Namespace) -> None:
    from shaddr_core import paths

    print(f"shaddr-core {__version__}")
    for cat in CATEGORIES.values():
        sym = "symmetric" if cat.symmetric else "whole shape"
        print(f"  {cat.name}: {cat.coarse}^3 -> {cat.fine}^3, {sym}, {cat.n_styles} styles")
    print(f"assets: {paths.ASSETS_DIR}")
    print(f"user folder: {paths.user_dir()}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shaddr-core",
        description="ShaDDR Studio core: prepare data, train, detailize, evaluate, benchmark.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("info", help="categories, paths and version")
    p.set_defaults(func=_cmd_info)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``shaddr-core``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        args.func(args)
    except ShaddrError as exc:
        print(f"shaddr-core {args.command}: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
