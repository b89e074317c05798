"""``shaddr-core bench``: how long detailization takes on this machine, as JSON.

On a fixed set of coarse shapes (the category's bundled templates, else deterministic content
shapes) it times, through the same ``EditSession`` the app's worker runs:

- ``full_ms``: coarse grid to mesh, whole shape (``network_ms`` + ``mesh_ms``, and the K/2
  mesh shown first), in another style than the request before it, as after a style switch;
  every block of the mesh is redone, as on a new shape (until session 40 the mesher compared
  samples on a full regeneration too, and the bench's pass, in the style of the request
  before, left it only the blocks of one brush stroke to redo);
- ``half_ms``: coarse grid to the K/2 mesh that the app shows first (a model with the K/2
  output; ``progressive=False`` times whole shapes without it, to show what it costs);
- ``edit_ms``: one 3x3x3 brush stroke to the updated mesh, incremental;
- ``edit_full_ms``: the same edited grid regenerated in full, networks and every mesh block
  (until session 40 the mesher redid only the blocks the stroke changed);
- ``full_cpu_ms``, ``edit_cpu_ms``: the process's CPU time (all threads) in those passes, and
  ``load_average``: on a busy machine wall times grow, CPU times much less;
- ``cpu`` and ``cpu_bf16``: the CPU's model name and its native bf16 kernels ("amx",
  "avx512_bf16" or "none"), which set the speed more than the core count: the shipped model's
  whole shape took about 0.8 s with AMX before session 39, and takes 1.0-1.1 s with AVX-512
  BF16 alone, its K/2 result about 0.5 s (README);
- ``by_shape``: per shape, the median ``full_ms``, ``half_ms`` and ``edit_ms`` and the number
  of boxes the whole-shape pass ran the networks over (``Detailed.regions``): a shape with
  wings splits.

Each figure is the median over shapes and repeats, after one untimed warm-up per shape (the
first pass over a new input size prepares the convolution kernels). Timings do not depend on
the weights, so without a trained model an untrained one of the CPU preset is timed
(``--paper-size``: of the authors' network size; ``--preset``: of any preset), its output
biased to fill the generator mask so that meshing has a surface of a building's size.
"""

from __future__ import annotations

import logging
import os
import platform
import resource
import time
from pathlib import Path

import numpy as np
import torch

from shaddr_core.categories import get_category
from shaddr_core.detailize import Detailizer, EditSession, load_detailizer
from shaddr_core.errors import ShaddrError
from shaddr_core.paths import default_checkpoint_dir, templates_dir
from shaddr_core.surface import Box
from shaddr_core.voxels import bounding_box
from shaddr_core.worker import Request

log = logging.getLogger(__name__)

BRUSH = 3
"""Side of the brush stroke (coarse voxels)."""


def bench_shapes(category: str, count: int) -> list[tuple[str, np.ndarray]]:
    """The first ``count`` bundled templates by name, else deterministic content shapes."""
    from shaddr_core.formats import COARSE_SUFFIXES, load_coarse

    folder = templates_dir(category)
    files = sorted(p for p in folder.glob("*") if p.suffix.lower() in COARSE_SUFFIXES) \
        if folder.is_dir() else []
    if files:
        return [(p.stem, load_coarse(p, category).occupancy) for p in files[:count]]
    if category != "building":
        raise FileNotFoundError(f"no templates in {folder} to benchmark {category!r} on")
    from shaddr_core.content import coarse_shape, content_item

    log.info("no templates in %s: timing %d content shapes", folder, count)
    return [(f"content-{i}", coarse_shape(content_item(0, 4 * i))) for i in range(count)]


def brush_stroke(coarse: np.ndarray, size: int = BRUSH) -> tuple[np.ndarray, Box]:
    """A ``size``^3 stroke against the shape's +x side at mid-height, as a click on a wall
    adds it (the -x side if +x has no room; carved from the shape if neither has).

    coarse : (k, k, k) bool -> the edited grid and the stroke's box (lo, hi)
    """
    lo, hi = bounding_box(coarse)
    k = coarse.shape[0]
    if hi[0] + size <= k:
        x0, value, face = hi[0], True, hi[0] - 1
    elif lo[0] >= size:
        x0, value, face = lo[0] - size, True, lo[0]
    else:
        x0, value, face = hi[0] - size, False, hi[0] - 1
    layer = np.argwhere(coarse[face])  # (n, 2) occupied (y, z) in the outermost layer
    y, z = np.median(layer, axis=0).astype(int) - size // 2
    y = int(np.clip(y, 0, k - size))
    z = int(np.clip(z, 0, k - size))
    box = ((int(x0), y, z), (int(x0) + size, y + size, z + size))
    edited = coarse.copy()
    edited[x0:x0 + size, y:y + size, z:z + size] = value
    return edited, box


def cpu_description(cpuinfo: str) -> dict:
    """``cpu`` (model name) and ``cpu_bf16`` ("amx", "avx512_bf16" or "none") from the text of
    ``/proc/cpuinfo`` (empty where there is none: then the name is ``platform.processor()``)."""
    name, flags = "", set()
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name" and not name:
            name = value.strip()
        elif key.strip() == "flags" and not flags:
            flags = set(value.split())
    kind = ("amx" if "amx_bf16" in flags else "avx512_bf16" if "avx512_bf16" in flags
            else "none")
    return {"cpu": name or platform.processor() or "unknown", "cpu_bf16": kind}


def _cpuinfo() -> str:
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


def _untrained(category: str, preset_name: str, device: str | None) -> Detailizer:
    from shaddr_core.nets import GeometryGenerator, TextureGenerator
    from shaddr_core.train.presets import get_preset

    cat = get_category(category)
    try:
        preset = get_preset(preset_name)
    except ValueError as exc:
        raise ShaddrError(str(exc)) from None
    torch.manual_seed(0)
    codes = torch.randn(cat.n_styles, 8) * 0.1
    geometry = GeometryGenerator(preset.geometry)
    with torch.no_grad():  # occupancy ~1 inside the generator mask: a mesh of realistic size
        for out in geometry.outputs.values():  # at K and at K/2
            out.bias.fill_(1.0)
    return Detailizer(cat, geometry, TextureGenerator(preset.texture), codes, codes,
                      device=device)


def bench_model(category: str, checkpoint: Path | None, preset: str | None,
                device: str | None) -> tuple[Detailizer, str]:
    """The model to time and a line saying which it is (``preset``: an untrained one)."""
    if preset is not None:
        return _untrained(category, preset, device), f"untrained, {preset} preset"
    if checkpoint is None and (default_checkpoint_dir(category) / "model.pt").is_file():
        checkpoint = default_checkpoint_dir(category)
    if checkpoint is not None:
        return load_detailizer(category, checkpoint, device), str(checkpoint)
    return _untrained(category, "cpu", device), "untrained, cpu preset"


def run_bench(category: str, checkpoint: Path | None = None, preset: str | None = None,
              shapes: int = 4, repeats: int = 3, device: str | None = None,
              threads: int | None = None, progressive: bool = True) -> dict:
    """Median timings (ms) over ``shapes`` coarse shapes x ``repeats``; see the module doc.

    threads : torch threads (default: all cores; fewer helps on a machine that is busy)
    progressive : whole shapes show their K/2 result first, as in the app (``EditSession``)
    """
    from tqdm import tqdm

    detailizer, model = bench_model(category, checkpoint, preset, device)
    if threads:
        torch.set_num_threads(threads)
    session = EditSession(detailizer, progressive)
    keys = ("full_ms", "half_ms", "network_ms", "mesh_ms", "edit_ms", "edit_network_ms",
            "edit_mesh_ms", "edit_full_ms", "full_cpu_ms", "edit_cpu_ms")
    samples = {k: [] for k in keys if k != "half_ms" or session.progressive}
    faces = []
    by_shape: dict[str, dict] = {}
    todo = bench_shapes(category, shapes)
    with tqdm(total=len(todo) * (1 + repeats), desc="bench", unit="pass", leave=False) as bar:
        for name, coarse in todo:
            edited, box = brush_stroke(coarse)
            session.run(Request(coarse, 0, 0, None))  # warm-up: kernels for this size
            boxes = len(session.state.regions)
            session.run(Request(edited, 0, 0, box))
            bar.update()
            first = len(samples["full_ms"])
            for r in range(repeats):
                style = (r + 1) % min(2, detailizer.n_styles)  # another than the last request's
                c0 = time.process_time()
                full = session.run(Request(coarse, style, style, None)).timings
                c1 = time.process_time()
                edit = session.run(Request(edited, style, style, box))
                c2 = time.process_time()
                again = session.run(Request(edited, style, style, None)).timings
                samples["full_cpu_ms"].append(1000 * (c1 - c0))
                samples["edit_cpu_ms"].append(1000 * (c2 - c1))
                samples["full_ms"].append(full["total_ms"])
                if session.progressive:
                    samples["half_ms"].append(full["half_ms"])
                samples["network_ms"].append(full["network_ms"])
                samples["mesh_ms"].append(full["mesh_ms"])
                samples["edit_ms"].append(edit.timings["total_ms"])
                samples["edit_network_ms"].append(edit.timings["network_ms"])
                samples["edit_mesh_ms"].append(edit.timings["mesh_ms"])
                samples["edit_full_ms"].append(again["total_ms"])
                faces.append(len(edit.mesh.faces))
                bar.update()
            by_shape[name] = {k: round(float(np.median(samples[k][first:])), 1)
                              for k in ("full_ms", "half_ms", "edit_ms") if k in samples}
            by_shape[name]["boxes"] = boxes
    result: dict = {k: round(float(np.median(v)), 1) for k, v in samples.items()}
    result.update(
        edit_speedup=round(result["edit_full_ms"] / result["edit_ms"], 2),
        peak_rss_mb=round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        threads=torch.get_num_threads(),
        cpus=os.cpu_count(),
        load_average=round(os.getloadavg()[0], 2),
        device=str(detailizer.device),
        precision=detailizer.precision,
        progressive=session.progressive,
        **cpu_description(_cpuinfo()),
        model=model,
        halo=detailizer.halo,
        shapes=[name for name, _ in todo],
        repeats=repeats,
        median_faces=int(np.median(faces)),
        by_shape=by_shape,
        category=category,
    )
    return result

