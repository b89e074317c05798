"""``shaddr-core``: the command-line twin of everything the app does.

Each subcommand is declared here and implemented in the module named for its job; the
implementing module is imported only when its subcommand runs, so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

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


def _add_import_style(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        from shaddr_core.import_style import import_style

        out = import_style(args.mesh, args.category, args.name, args.resolution, args.up,
                           args.close_gaps, args.force)
        print(f"saved style {args.name!r}: {out}")

    p = sub.add_parser("import-style", help="voxelize a textured mesh into a user style shape")
    p.add_argument("mesh", type=Path, help=".obj (+ .mtl, textures), .glb / .gltf or .ply")
    p.add_argument("--category", required=True, choices=sorted(CATEGORIES))
    p.add_argument("--name", required=True, help="style name (letters, digits, _ - .)")
    p.add_argument("--resolution", type=int, default=None,
                   help="fine grid side (default: the category's, 256 for buildings)")
    p.add_argument("--up", choices=("y", "z"), default="y", help="the mesh's up axis")
    p.add_argument("--close-gaps", type=int, default=1, metavar="N",
                   help="seal cracks up to 2N+1 voxels wide before filling the inside")
    p.add_argument("--force", action="store_true", help="replace a user style of that name")
    p.set_defaults(func=run)


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH such as 640x480, got {text!r}") from None
    if w < 1 or h < 1 or w > 8192 or h > 8192:
        raise argparse.ArgumentTypeError(f"expected sides from 1 to 8192, got {text!r}")
    return w, h


def _add_show(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        from shaddr_core.preview import View, show

        show(args.file, args.output, args.size, View(args.azimuth, args.elevation))
        print(f"wrote {args.output}")

    p = sub.add_parser("show", help="render a shape or mesh file to a PNG (offscreen)")
    p.add_argument("file", type=Path, help=".vox, .binvox, .npz (coarse or style), "
                                           ".glb / .gltf / .ply / .obj")
    p.add_argument("-o", "--output", type=Path, required=True, help="PNG to write")
    p.add_argument("--size", type=_parse_size, default=(512, 512), metavar="WxH")
    p.add_argument("--azimuth", type=float, default=45.0, help="degrees, 0 = from the front (+x)")
    p.add_argument("--elevation", type=float, default=30.0, help="degrees above the horizon")
    p.set_defaults(func=run)


def _add_train(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        from shaddr_core.train.trainer import train_command

        ckpt = train_command(args.category, args.phase, args.preset, args.steps, args.out,
                             args.resume, args.device, args.data, args.styles, args.precision,
                             args.init, args.set, args.fresh)
        print(f"checkpoint: {ckpt}")

    p = sub.add_parser("train", help="train the geometry, then the texture generator")
    p.add_argument("--category", required=True, choices=sorted(CATEGORIES))
    p.add_argument("--phase", choices=("geometry", "texture", "all"), default="all")
    p.add_argument("--preset", default=None,
                   help="a name from shaddr_core/train/presets.py: paper, cpu, cpu-single, "
                        "cpu-multi-recon-abx8-ema (the shipped model's last), smoke or another "
                        "there (default: cpu on CPU, paper on CUDA); with --resume: continue with "
                        "the run's preset as defined now (changed discriminators start anew)")
    p.add_argument("--steps", type=int, default=None, help="iterations per phase")
    p.add_argument("--out", type=Path, default=None,
                   help="run folder (default: <user folder>/runs/<category>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--init", type=Path, default=None, metavar="RUN",
                   help="start a new run from another run's checkpoint (weights, optimizers, "
                        "steps) under --preset, whose weight shapes must match: a fine-tune, "
                        "e.g. cpu -> cpu-wide; or be wider (its generator's channels copied, "
                        "a new generator optimizer), e.g. cpu-multi-recon-abx8-ema -> "
                        "cpu-multi-recon-abx8-ema-coarse2x; or from a model file (generators "
                        "only, new discriminators and optimizers), e.g. "
                        "checkpoints/building/ablation; "
                        "a folder's model.pt adds the phases its checkpoint.pt lacks")
    p.add_argument("--fresh", action="append", default=[], choices=("geometry", "texture"),
                   help="with --init: start this phase anew instead of taking it from RUN, "
                        "e.g. --fresh texture for a new texture generator on its geometry "
                        "(repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="replace one field of the preset, a Python literal, e.g. "
                        "geometry_beta=40 or geometry.dilations=(2,2) (repeatable; stored in "
                        "the checkpoint, so --resume without --preset keeps it; with "
                        "--resume or --init, name the run's --preset too)")
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu")
    p.add_argument("--data", type=Path, default=None,
                   help="content shapes folder (default: what `prepare` writes)")
    p.add_argument("--styles", type=Path, default=None,
                   help="train on the style shapes in this folder instead of the library")
    p.add_argument("--precision", choices=("bf16", "fp32"), default=None,
                   help="override the preset's (default: the preset's, but fp32 where the "
                        "device has no native bf16, such as a CPU without AMX)")
    p.set_defaults(func=run)


def _add_pack(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        from shaddr_core.train.pack import pack_run

        for path in pack_run(args.run, args.dest):
            print(f"wrote {path}")

    p = sub.add_parser("pack", help="copy a run folder small enough to commit, still resumable "
                                    "(the generators' optimizers left out, the discriminators' "
                                    "in bf16)")
    p.add_argument("run", type=Path, help="the run folder (`train --out`)")
    p.add_argument("dest", type=Path, help="the folder to write, e.g. checkpoints/in-progress/NAME")
    p.set_defaults(func=run)


def _add_prepare(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        from shaddr_core.prepare import prepare

        out = prepare(args.category, args.out, args.count, args.seed)
        print(f"wrote content shapes to {out}")

    p = sub.add_parser("prepare", help="generate the coarse content shapes to train on")
    p.add_argument("--category", required=True, choices=sorted(CATEGORIES))
    p.add_argument("--out", type=Path, default=None,
                   help="data folder (default: <user folder>/data/<category>)")
    p.add_argument("--count", type=int, default=None,
                   help="number of content shapes (default 2400: 600 buildings x 4 turns)")
    p.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    p.set_defaults(func=run)


def _add_build_styles(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        from shaddr_core.procedural.bundle import build_assets

        written = build_assets(args.styles_dir, args.templates_dir, args.resolution)
        print(f"wrote {len(written)} shape files")

    p = sub.add_parser("build-styles",
                       help="rebuild the bundled building styles and templates (procedural)")
    p.add_argument("--styles-dir", type=Path, default=None,
                   help="default: assets/styles/building")
    p.add_argument("--templates-dir", type=Path, default=None,
                   help="default: assets/templates/building")
    p.add_argument("--resolution", type=int, default=256, help="fine grid side (default 256)")
    p.set_defaults(func=run)


def _add_detailize(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        from shaddr_core.detailize import detailize_file

        geometry = args.style if args.geometry_style is None else args.geometry_style
        texture = args.style if args.texture_style is None else args.texture_style
        if not 0.0 <= args.blend <= 1.0:
            raise ShaddrError(f"--blend: expected 0 .. 1, got {args.blend}")
        timings = detailize_file(args.input, args.output, args.category, geometry, texture,
                                 args.checkpoint, args.device, args.blend_style, args.blend)
        print(f"wrote {args.output} (network {timings['network_ms']:.0f} ms)")

    p = sub.add_parser("detailize", help="coarse voxels -> detailed, coloured mesh")
    p.add_argument("input", type=Path, help="coarse shape: .vox, .binvox or .npz")
    p.add_argument("--category", required=True, choices=sorted(CATEGORIES))
    p.add_argument("--style", type=int, default=None, metavar="N",
                   help="style index for geometry and texture of the whole shape (default: "
                        "the file's style labels, else 0)")
    p.add_argument("--geometry-style", type=int, default=None, metavar="N",
                   help="geometry style index (default: --style)")
    p.add_argument("--texture-style", type=int, default=None, metavar="N",
                   help="texture style index (default: --style)")
    p.add_argument("--blend-style", type=int, default=None, metavar="N",
                   help="mix every voxel's styles with this style ...")
    p.add_argument("--blend", type=float, default=0.5, metavar="W",
                   help="... by this weight, 0 .. 1 (default 0.5)")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help=".glb, .ply or .obj mesh, or .npz (the fine result as a style shape)")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="model file or folder (default: the bundled checkpoints/<category>)")
    p.add_argument("--device", choices=("cpu", "cuda"), default=None,
                   help="default: CUDA when available")
    p.set_defaults(func=run)


def _add_bench(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        import json

        from shaddr_core.bench import run_bench

        preset = "paper" if args.paper_size else args.preset
        result = run_bench(args.category, args.checkpoint, preset, args.shapes,
                           args.repeats, args.device, args.threads, not args.no_progressive)
        if args.json:
            print(json.dumps(result, indent=2))
        else:
            for key, value in result.items():
                print(f"{key}: {value}")

    p = sub.add_parser("bench", help="time detailization, meshing and incremental edits")
    p.add_argument("--category", required=True, choices=sorted(CATEGORIES))
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--paper-size", action="store_true",
                   help="time an untrained model of the authors' network size")
    p.add_argument("--preset", default=None,
                   help="time an untrained model of this training preset's network size")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="model to time (default: the bundled one, else an untrained CPU preset)")
    p.add_argument("--shapes", type=int, default=4, help="coarse shapes to time (default 4)")
    p.add_argument("--repeats", type=int, default=3, help="timed passes per shape (default 3)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads (default: all cores)")
    p.add_argument("--device", choices=("cpu", "cuda"), default=None,
                   help="default: CUDA when available")
    p.add_argument("--no-progressive", action="store_true",
                   help="whole shapes without the K/2 result first (what showing it costs)")
    p.set_defaults(func=run)


def _metric_list(text: str) -> tuple[str, ...]:
    """``--by-style`` and ``--metrics``: comma-separated names of ``evaluate.METRICS``."""
    from shaddr_core.evaluate import METRICS

    chosen = tuple(m for m in text.split(",") if m)
    unknown = [m for m in chosen if m not in METRICS]
    if unknown or not chosen:
        raise argparse.ArgumentTypeError(
            f"unknown metric {', '.join(unknown) or repr(text)}; one of {', '.join(METRICS)}")
    return chosen


def _add_evaluate(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        import json

        from shaddr_core.evaluate import (
            EvalSettings,
            evaluate,
            format_table,
            inside_level,
            load_result,
        )
        from shaddr_core.surface import LEVEL

        if args.saved is not None:
            scoring = [f"--{k.replace('_', '-')}"
                       for k in ("checkpoint", "ablation", "content", "limit", "patches",
                                 "candidates", "seed", "level", "carve_level", "device")
                       if getattr(args, k) != p.get_default(k)]
            if scoring:
                p.error(f"--from shows a saved result; {', '.join(scoring)} would score anew")
            result = load_result(args.saved, args.category)
        else:
            level = LEVEL if args.level is None else args.level
            carve = args.carve_level  # None: each model at its own
            if carve is not None and (inside := inside_level(level, carve)) >= 1.0:
                p.error(f"--level {level:g} with --carve-level {carve:g} reads the inside of "
                        f"the coarse shape at {inside:g}: nothing is solid there")
            settings = EvalSettings(n_patches=args.patches, n_facade=args.patches,
                                    n_candidates=args.candidates, seed=args.seed, level=level,
                                    carve_level=carve)
            result = evaluate(args.category, args.checkpoint, args.ablation, args.content,
                              args.limit, settings, args.device)
        if args.out is not None:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(result, indent=1))
        if args.json:
            print(json.dumps({k: v for k, v in result.items() if k != "outputs"}, indent=2))
        else:
            print(format_table(result, args.by_style))

    def occupancy_level(text: str) -> float:
        level = float(text)
        if not 0.0 < level < 1.0:
            raise argparse.ArgumentTypeError(f"{text} is not between 0 and 1")
        return level

    p = sub.add_parser("evaluate", help="metrics of the model, the baselines and the ground "
                                        "truth over the test content shapes")
    _add_model_args(p)
    p.add_argument("--ablation", type=Path, default=None,
                   help="a second model, e.g. the single-resolution ablation")
    p.add_argument("--limit", type=int, default=None, metavar="N",
                   help="evaluate the first N test shapes only")
    p.add_argument("--patches", type=int, default=1000, metavar="N",
                   help="surface (and facade) patches per output (default 1000)")
    p.add_argument("--candidates", type=int, default=2000, metavar="N",
                   help="sampled patches per style for the F-score and the plain walls, on "
                        "its surface and on its walls each (default 2000; IoU uses every "
                        "distinct surface patch)")
    p.add_argument("--seed", type=int, default=0, help="patch sampling seed (default 0)")
    p.add_argument("--level", type=occupancy_level, default=None, metavar="L",
                   help="occupancy above which a model's voxel outside the coarse shape is "
                        "solid, in (0, 1); inside it the carve level moves by as much "
                        "(default: the mesh surface's level; the result records it)")
    p.add_argument("--carve-level", type=occupancy_level, default=None, metavar="L",
                   help="the occupancy a voxel inside the coarse shape needs to stay solid "
                        "at the default --level, for every model (default: each model's "
                        "own, which `calibrate --write` stores, else the detailizer's; the "
                        "mesh surface's level reads the output at one level, as the paper does)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--out", type=Path, default=None,
                   help="also write the full result (with every output's figures) as JSON")
    p.add_argument("--from", dest="saved", type=Path, default=None, metavar="FILE",
                   help="show a result that --out wrote, without scoring again")
    p.add_argument("--by-style", type=_metric_list, default=(), metavar="METRIC[,METRIC]",
                   help="also print these metrics taken apart by style (e.g. "
                        "div_iou,detail_recall,style_recall)")
    p.add_argument("--device", choices=("cpu", "cuda"), default=None,
                   help="default: CUDA when available")
    p.set_defaults(func=run)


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
    _add_import_style(sub)
    _add_show(sub)
    _add_train(sub)
    _add_pack(sub)
    _add_prepare(sub)
    _add_build_styles(sub)
    _add_detailize(sub)
    _add_bench(sub)
    _add_evaluate(sub)
    _add_compare(sub)
    _add_calibrate(sub)
    _add_gallery(sub)
    _add_error_maps(sub)
    return parser


def _add_model_args(p: argparse.ArgumentParser) -> None:
    """The options of the commands that run a model on prepared content shapes."""
    p.add_argument("--category", required=True, choices=sorted(CATEGORIES))
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="model file or folder (default: the bundled checkpoints/<category>)")
    p.add_argument("--content", type=Path, default=None,
                   help="prepared content folder (default: what `prepare` writes)")


def _add_picture_args(p: argparse.ArgumentParser, output_help: str) -> None:
    """The options of the commands that picture a model on the test shapes."""
    _add_model_args(p)
    p.add_argument("-o", "--output", type=Path, required=True, help=output_help)


def _add_compare(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        import json

        from shaddr_core.compare import format_paired, load_side, paired_differences, paired_json
        from shaddr_core.evaluate import METRICS

        base, other = load_side(args.base, args.category), load_side(args.other, args.category)
        pairs = paired_differences(base, other, args.metrics or METRICS)
        missing = [m for m in args.metrics or () if m not in {p.metric for p in pairs}]
        if missing:
            raise ShaddrError(f"{base.label} and {other.label} do not both report "
                              f"{', '.join(missing)} for every shared output")
        if args.json:
            print(json.dumps(paired_json(pairs, base, other), indent=2))
        else:
            print(format_paired(pairs, base, other))

    p = sub.add_parser("compare", help="paired differences between two evaluated models, "
                                       "output by output, with standard errors")
    p.add_argument("--category", required=True, choices=sorted(CATEGORIES))
    p.add_argument("base", metavar="BASE[:METHOD]",
                   help="a result that `evaluate --out` wrote; METHOD is model (the default), "
                        "ablation, nearest, wrong_style or ground_truth")
    p.add_argument("other", metavar="OTHER[:METHOD]",
                   help="the result to set against it (the same file, with another METHOD, "
                        "compares two methods of one run)")
    p.add_argument("--metrics", type=_metric_list, default=None, metavar="METRIC[,METRIC]",
                   help="the metrics to compare (default: every one both report)")
    p.add_argument("--json", action="store_true", help="print the differences as JSON")
    p.set_defaults(func=run)


def _add_calibrate(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        import json
        from dataclasses import asdict

        from shaddr_core import paths
        from shaddr_core.calibrate import calibrate, format_calibration
        from shaddr_core.detailize import model_path
        from shaddr_core.evaluate import bundled_checkpoint
        from shaddr_core.train.checkpoint import load_model_file, write_carve_level

        checkpoint = args.checkpoint or bundled_checkpoint(args.category)
        if checkpoint is None:
            p.error(f"no --checkpoint and no bundled {args.category} model to calibrate")
        if args.write:
            load_model_file(model_path(checkpoint))  # a file it cannot write: before the work
        folder = args.content or paths.default_data_dir(args.category)
        result = calibrate(args.category, checkpoint, folder, args.shapes, args.device)
        print(json.dumps(asdict(result), indent=2) if args.json else format_calibration(result))
        if args.write:
            write_carve_level(Path(result.checkpoint), result.level)
            print(f"wrote carve level {result.level:g} into {result.checkpoint}", file=sys.stderr)

    def positive(text: str) -> int:
        if not text.isdigit() or int(text) < 1:
            raise argparse.ArgumentTypeError(f"{text} is not a positive whole number")
        return int(text)

    p = sub.add_parser("calibrate", help="choose the level a model's output is read at inside "
                                         "the coarse shape, on train massings whose truth it "
                                         "never saw")
    _add_model_args(p)
    p.add_argument("--shapes", type=positive, default=6, metavar="N",
                   help="train massings, each in every style (default 6)")
    p.add_argument("--write", action="store_true",
                   help="store the chosen level in the model file, where the app, "
                        "`detailize` and `evaluate` read it")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--device", choices=("cpu", "cuda"), default=None,
                   help="default: CUDA when available")
    p.set_defaults(func=run)


def _add_gallery(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        from shaddr_core.gallery import gallery

        path = gallery(args.category, args.output, args.checkpoint, args.content, args.shapes,
                       args.size)
        print(f"wrote {path}")

    p = sub.add_parser("gallery", help="a PNG grid of detailized test shapes (rows) in every "
                                       "style (columns)")
    _add_picture_args(p, "PNG to write")
    p.add_argument("--shapes", type=int, default=4, help="test shapes, one per row (default 4)")
    p.add_argument("--size", type=int, default=256, help="pixels per cell (default 256)")
    p.set_defaults(func=run)


def _add_error_maps(sub) -> None:
    def run(args: argparse.Namespace) -> None:
        from shaddr_core.error_maps import error_maps

        styles = [n.strip() for n in args.styles.split(",")] if args.styles else None
        for path in error_maps(args.category, args.output, args.checkpoint, args.content,
                               args.shapes, styles, args.size, args.device):
            print(f"wrote {path}")

    p = sub.add_parser("error-maps", help="PNGs of where the model's detail disagrees with the "
                                          "ground truth, per test shape")
    _add_picture_args(p, "folder to write PNGs to")
    p.add_argument("--shapes", type=int, default=1, help="test shapes, one PNG each (default 1)")
    p.add_argument("--styles", default=None, metavar="A,B",
                   help="comma-separated style names (default: every style with a ground truth)")
    p.add_argument("--size", type=int, default=320, help="pixels per picture (default 320)")
    p.add_argument("--device", choices=("cpu", "cuda"), default=None,
                   help="default: CUDA when available")
    p.set_defaults(func=run)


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
