"""Checkpoint -> Detailizer: coarse voxels + styles -> fine occupancy and colours.

A full pass runs the generators over the generator mask only (the coarse grid dilated by one
voxel): over its bounding box, or over a few disjoint boxes where the mask has wings with empty
space between them and the boxes' extra halos cost less than that space (``_boxes``), each
padded by the networks' halo. An incremental pass, after an edit of a few coarse voxels, reruns
them over the mask inside the edit's box widened by the halo (the farthest any output depends
on an input) and pastes that into the previous result. The convolutions are valid (no
padding), so every pass computes the same numbers for every output voxel in the mask. A full
pass may also be progressive (``detailize_progressive``): the geometry generator's K/2 output
and the colours first, at about half the cost, then the x8 layers from where that stopped.

Symmetric categories generate the upper half along z (``z >= k / 2``) and mirror it.

The occupancy is read at two levels (``CARVE_LEVEL``): inside the coarse shape a voxel stays
solid only above ``carve_level``, outside it above the surface's ``LEVEL``. The state holds
the generator's output lowered by their difference inside the coarse shape, so that one iso
level, ``LEVEL``, reads it everywhere: in the mesh, the evaluation and the pictures alike.

``EditSession`` chains a Detailizer and a ``surface.BlockMesher``: the engine the inference
worker runs (a new shape's K/2 mesh first), and what ``shaddr-core bench`` times.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from shaddr_core.categories import CATEGORIES, Category
from shaddr_core.errors import CheckpointError, GridError
from shaddr_core.nets import GeometryGenerator, TextureGenerator, bf16_supported
from shaddr_core.nets.generator import pass_cost
from shaddr_core.nets.layers import CODE_DIM
from shaddr_core.shapes import Mesh, check_grid
from shaddr_core.style_field import StyleField
from shaddr_core.surface import LEVEL, BlockMesher, Box, extract_mesh, union_box
from shaddr_core.voxels import bounding_box, crop_box, dilate, ground_row, split_boxes
from shaddr_core.worker import Request, Result

log = logging.getLogger(__name__)

@dataclass
class Detailed:
    """A detailized shape and what it was made from.

    occupancy : (K/r)^3 float32, the masked generator output (r = ``factor``), lowered by
        ``carve_level - LEVEL`` inside the coarse shape; the surface is at ``LEVEL`` (0.4)
    colors : (K/f, K/f, K/f, 3) uint8 (f = ``Detailizer.color_factor``); only the colours of
        occupied voxels are meaningful (the texture generator is not masked)
    coarse : (k, k, k) bool, the input
    styles : the styles of every coarse voxel it was made in
    box : fine voxels ``(lo, hi)`` written by the pass that made this state; outside it the
        arrays equal those of the previous state (an update) or are zero (a full pass)
    regions : the coarse boxes that pass ran the networks over (``Detailizer._boxes``)
    factor : fine voxels a side per voxel of ``occupancy``: 1 (the result at K), or 2 for the
        K/2 result that ``Detailizer.detailize_progressive`` gives first (the geometry
        generator's intermediate output, with the final colours)
    """

    occupancy: np.ndarray
    colors: np.ndarray
    coarse: np.ndarray
    styles: StyleField
    box: Box
    regions: list[Box] = field(default_factory=list)
    factor: int = 1


@dataclass
class BoxInputs:
    """What the networks read for one box (``Detailizer._inputs``): torch tensors on the device.

    x : (1, 1, n + 2h, ...) float, the coarse crop padded by the detailizer's halo h
    gcode, tcode : geometry and texture codes, (1, 8) or fields aligned with ``x``
    first_level : the level of ``x``'s first row above the shape's ground
    halo : h
    """

    x: torch.Tensor
    gcode: torch.Tensor
    tcode: torch.Tensor
    first_level: int
    halo: int

    def cut(self, net: torch.nn.Module, t: torch.Tensor) -> torch.Tensor:
        """``x`` (or a code field) with that net's own halo."""
        c = self.halo - net.halo
        if t.dim() == 2 or c == 0:
            return t
        return t[:, :, c:t.shape[2] - c, c:t.shape[3] - c, c:t.shape[4] - c]

    def level(self, net: torch.nn.Module) -> int:
        """The level of that net's first input row above the ground (its height input)."""
        return self.first_level + self.halo - net.halo


CARVE_LEVEL = 0.6
"""The occupancy a fine voxel inside the coarse shape needs to stay solid (outside it:
``LEVEL``). Where a generator cannot tell where a window or a recess goes, its reconstruction
term leaves the voxels there between solid and empty, and most of the coarse shape is solid,
so at 0.4 it carves too little (carved recall 0.45 against added 0.52). On 6 train massings
that train nothing, in 8 styles, the detail F1 of the shipped model peaks at 0.60-0.65 inside
(0.40 outside): precision / recall 0.725 / 0.604 at 0.4, 0.693 / 0.659 at 0.6, 0.590 / 0.705
at 0.7 (checkpoints/README.md, "Session 52"). A model file may carry its own, which
``shaddr-core calibrate --write`` chooses the same way (``calibrate``); this is the level of one
that does not."""


def model_path(path: str | Path) -> Path:
    """The model file a checkpoint argument names: the file itself, or in a folder its
    ``model.pt``, else its ``checkpoint.pt``."""
    from shaddr_core.train.checkpoint import CHECKPOINT_NAME, MODEL_NAME

    path = Path(path)
    if path.is_dir():
        path = next((path / n for n in (MODEL_NAME, CHECKPOINT_NAME) if (path / n).is_file()),
                    path / MODEL_NAME)
    return path


def stored_carve_level(path: str | Path) -> float:
    """The level the model in ``path`` is read at inside the coarse shape: its own
    (``calibrate --write``), else ``CARVE_LEVEL``."""
    from shaddr_core.train.checkpoint import load_model

    level = load_model(model_path(path)).carve_level
    return CARVE_LEVEL if level is None else level


def _checked_carve_level(level: float) -> float:
    if not 0.0 < level < 1.0:
        raise ValueError(f"carve_level: expected a level between 0 and 1, got {level}")
    return float(level)


def _numpy(occ: torch.Tensor) -> np.ndarray:
    """(1, 1, D, H, W) network occupancy -> (D, H, W) float32."""
    return occ[0, 0].float().cpu().numpy()


def _box(lo: np.ndarray, hi: np.ndarray) -> Box:
    return tuple(int(v) for v in lo), tuple(int(v) for v in hi)  # type: ignore[return-value]


def default_threads() -> int:
    """The CPU cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


CODE_FIELDS = (("geometry", "geometry_blend"), ("texture", "texture_blend"))
"""The StyleField arrays behind the geometry code and the texture code."""


def _uniform_codes(styles: StyleField) -> list[tuple | None]:
    """Per code (geometry, texture): (style, partner, weight) when the whole field has one,
    else None."""
    everywhere = (slice(None),) * 3
    return [styles.uniform_styles(everywhere, (a, b, "weight")) for a, b in CODE_FIELDS]


BOX_COST = 3e8
"""What one more box costs a pass beyond its layers' work, in ``pass_cost``'s units
(multiply-adds): the calls, copies and pastes of a ``_run`` (about 3 ms on a 2-core CPU)."""

SLAB_ROWS = 3
"""Coarse rows of output that a pass's x8 layers compute at a time (``from_x4``). On a 2-core
CPU, against the whole box at once (medians of 5), the castle template's x8 layers took 641
against 751 ms and the corner block's 253 against 316 (the cabin's small boxes were level),
and the castle's pass peaked 178 MB lower (557 against 735 MB RSS). Slabs of 2 or 4 rows did
about as well, single rows worse (they pay their margins again)."""

UNTEXTURED = (178, 178, 178)
"""The colour of every voxel when a model has no texture generator yet."""


class Detailizer:
    """Trained generators + style codes -> ``detailize`` (full) and ``update`` (incremental).

    geometry_codes, texture_codes : (n_styles, 8) the learnt code tables; ``texture`` and
        ``texture_codes`` are None for a model trained for geometry only (grey colours).
    device : "cpu", "cuda" or None (CUDA when available).
    precision : "bf16" (autocast; the default where the hardware has it) or "fp32".
    carve_level : the occupancy above which a voxel inside the coarse shape stays solid
        (``CARVE_LEVEL``; ``LEVEL`` reads the output as the paper does, at one level)
    """

    def __init__(self, category: Category, geometry: GeometryGenerator,
                 texture: TextureGenerator | None, geometry_codes: torch.Tensor,
                 texture_codes: torch.Tensor | None, device: str | torch.device | None = None,
                 precision: str | None = None, style_names: list[str] | None = None,
                 carve_level: float = CARVE_LEVEL) -> None:
        self.carve_level = _checked_carve_level(carve_level)
        if device is None:
            device = "cuda" if torch.cuda.is_available() else "cpu"
        self.device = torch.device(device)
        if precision is None:
            precision = "bf16" if bf16_supported(self.device) else "fp32"
        if precision not in ("bf16", "fp32"):
            raise ValueError(f"precision: expected 'bf16' or 'fp32', got {precision!r}")
        self.precision = precision
        self.category = category
        if self.device.type == "cpu":
            torch.set_num_threads(default_threads())
            # Denormal activations cost about 15% of a pass with trained weights; threads that
            # this one starts (torch's pool) inherit the setting.
            torch.set_flush_denormal(True)
        if texture is not None and texture.guide_layer is not None:
            texture.guide_crop(geometry)  # ValueError if it cannot read this geometry
        self.geometry = self._prepare(geometry)
        self.texture = None if texture is None else self._prepare(texture)
        self.geometry_codes = geometry_codes.detach().float().to(self.device)
        self.texture_codes = (self.geometry_codes if texture_codes is None
                              else texture_codes.detach().float().to(self.device))
        self.style_names = list(style_names or [])
        terms = [geometry.cost_terms(("fine",))] + ([] if texture is None
                                                    else [texture.cost_terms()])
        self.cost_terms = np.concatenate(terms)
        """What a pass over a box costs, by ``nets.generator.pass_cost`` (``_boxes``)."""
        self.halo = geometry.halo if texture is None else max(geometry.halo, texture.halo)
        """Coarse voxels an output depends on in every direction (the receptive field)."""
        self.heights = any(net is not None and net.cfg.height_period
                           for net in (geometry, texture))
        """Whether a net sees each row's level above the ground (``height_period``): then
        moving the ground redoes the whole shape."""
        self.slab_rows = SLAB_ROWS if self.device.type == "cpu" else None
        """Coarse rows per slab of the x8 layers (``SLAB_ROWS``); None on a GPU, where memory
        is plentiful and one launch per layer keeps it busier."""
        if texture is None:
            self.color_factor = 8
        else:
            self.color_factor = 8 // texture.tap_scale[self.texture.output_name]
        """Fine resolution / colour resolution: 1 (colours at K), 2 (at K/2), 8 (untextured)."""

    @classmethod
    def from_checkpoint(cls, path: str | Path, category: str | None = None,
                        device: str | torch.device | None = None,
                        precision: str | None = None,
                        carve_level: float | None = None) -> Detailizer:
        """Load a model file (``model.pt``), a training checkpoint, or a folder holding one.

        carve_level : None: the file's own level (``calibrate --write``), or ``CARVE_LEVEL``
        if it has none; else that level.

        Raises CheckpointError naming the file if it is missing, unreadable, of another format
        version, made for another category than ``category``, or its shapes do not fit.
        """
        from shaddr_core.train.checkpoint import load_model

        if carve_level is not None:
            _checked_carve_level(carve_level)  # a bad level is the caller's, not the file's
        path = model_path(path)
        model = load_model(path)
        if carve_level is None:
            carve_level = CARVE_LEVEL if model.carve_level is None else model.carve_level
        name = model.category.name
        if category is not None and name != category:
            raise CheckpointError(path, f"is a {name!r} model, not {category!r}")
        known = CATEGORIES.get(name)
        if known is not None and (known.coarse, known.fine) != (model.category.coarse,
                                                                 model.category.fine):
            raise CheckpointError(path, f"grid {model.category.coarse}^3 -> "
                                        f"{model.category.fine}^3 does not match {name!r} "
                                        f"({known.coarse}^3 -> {known.fine}^3)")
        tables = [("geometry codes", model.geometry_codes)]
        if model.texture_codes is not None:
            tables.append(("texture codes", model.texture_codes))
        n = len(model.style_names)
        for label, table in tables:
            if table.dim() != 2 or table.shape[1] != CODE_DIM or table.shape[0] != n:
                raise CheckpointError(path, f"{label}: expected ({n}, {CODE_DIM}) for "
                                            f"{n} styles, got {tuple(table.shape)}")
        log.info("loaded %s (%s, %d styles, steps %s)", path, name, n, model.steps)
        try:
            return cls(model.category, model.geometry, model.texture, model.geometry_codes,
                       model.texture_codes, device, precision, model.style_names, carve_level)
        except ValueError as exc:
            raise CheckpointError(path, str(exc)) from None

    def _prepare(self, net: torch.nn.Module) -> torch.nn.Module:
        net = net.to(self.device).eval().to(memory_format=torch.channels_last_3d)
        for p in net.parameters():
            p.requires_grad_(False)
        return net

    @property
    def n_styles(self) -> int:
        return len(self.geometry_codes)

    # ----- checks ------------------------------------------------------------------------------

    def _check(self, coarse: np.ndarray) -> np.ndarray:
        coarse = np.asarray(coarse)
        check_grid(coarse, "coarse", cube=True)
        k = self.category.coarse
        if coarse.shape != (k, k, k) or coarse.dtype != np.bool_:
            raise GridError(f"coarse: expected bool {(k, k, k)} for {self.category.name}, "
                            f"got {coarse.dtype} {coarse.shape}")
        return coarse

    def check_style(self, label: str, style: int) -> None:
        """GridError unless ``style`` is one of the model's style indices."""
        if not 0 <= int(style) < self.n_styles:
            names = f" ({', '.join(self.style_names)})" if self.style_names else ""
            raise GridError(f"{label}: expected 0 .. {self.n_styles - 1}{names}, got {style}")

    def style_field(self, geometry_style: int | StyleField,
                    texture_style: int | None = None) -> StyleField:
        """A checked field: ``geometry_style`` as it is, or the uniform field of two styles."""
        if isinstance(geometry_style, StyleField):
            styles = geometry_style
        else:
            texture_style = geometry_style if texture_style is None else texture_style
            for label, s in (("geometry style", geometry_style), ("texture style", texture_style)):
                self.check_style(label, s)
            styles = StyleField.uniform(self.category.coarse, int(geometry_style),
                                        int(texture_style))
        k = self.category.coarse
        if styles.geometry.shape != (k, k, k):
            raise GridError(f"style field: expected {(k, k, k)} for {self.category.name}, "
                            f"got {styles.geometry.shape}")
        styles.check(self.n_styles)
        return styles

    # ----- the networks over one box -----------------------------------------------------------

    def _codes(self, styles: StyleField, lo: np.ndarray, hi: np.ndarray
               ) -> tuple[torch.Tensor, torch.Tensor]:
        """Geometry and texture codes of the coarse voxels ``[lo - halo, hi + halo)``: (1, 8)
        vectors when the whole field has one code (the fast path), else (1, 8, D, H, W)
        fields. Outside the grid a field repeats its border voxels.

        The choice is made for the whole grid, not per box: a vector code is folded into the
        conv bias and a field added after the conv, which round differently in bf16, so an
        incremental pass must take the path the full pass took."""
        k = self.category.coarse
        index = np.ix_(*(np.clip(np.arange(a - self.halo, b + self.halo), 0, k - 1)
                         for a, b in zip(lo, hi, strict=True)))
        out = []
        tables = (self.geometry_codes, self.texture_codes)
        for table, (first, second), same in zip(tables, CODE_FIELDS, _uniform_codes(styles),
                                                strict=True):
            if same is not None:
                a, b, w = same
                out.append(((1 - w) * table[a] + w * table[b])[None])
                continue
            a = torch.from_numpy(getattr(styles, first)[index].astype(np.int64))
            b = torch.from_numpy(getattr(styles, second)[index].astype(np.int64))
            w = torch.from_numpy(styles.weight[index])[..., None].to(self.device)
            code = (1 - w) * table[a.to(self.device)] + w * table[b.to(self.device)]
            out.append(code.permute(3, 0, 1, 2)[None].contiguous())  # (1, 8, D, H, W)
        return out[0], out[1]

    def _inputs(self, coarse: np.ndarray, lo: np.ndarray, hi: np.ndarray, styles: StyleField
                ) -> BoxInputs:
        """What the networks read to compute the coarse voxels ``[lo, hi)``."""
        block, offset = crop_box(coarse, lo, hi, pad=self.halo)
        x = torch.from_numpy(block.astype(np.float32))[None, None].to(self.device)
        x = x.contiguous(memory_format=torch.channels_last_3d)  # (1, 1, n + 2h, ...)
        gcode, tcode = self._codes(styles, lo, hi)
        return BoxInputs(x, gcode, tcode, int(offset[1]) - ground_row(coarse), self.halo)

    @contextlib.contextmanager
    def _mode(self) -> Iterator[None]:
        """Inference mode, in the detailizer's precision."""
        with torch.inference_mode(), torch.autocast(self.device.type, dtype=torch.bfloat16,
                                                    enabled=self.precision == "bf16"):
            yield

    def _colors(self, inp: BoxInputs, lo: np.ndarray, hi: np.ndarray, x4: torch.Tensor
                ) -> np.ndarray:
        """Colours of the coarse voxels ``[lo, hi)``: (8 n0 / f, ..., 3) uint8 (in ``_mode``);
        ``x4``: the geometry generator's x4 activation of the box (``to_x4``)."""
        if self.texture is None:
            rgb = np.empty((*(hi - lo), 3), np.uint8)
            rgb[...] = UNTEXTURED
            return rgb
        t = self.texture
        rgb = t(inp.cut(t, inp.x), inp.cut(t, inp.gcode), inp.cut(t, inp.tcode),
                inp.level(t), t.align_guide(self.geometry, x4))[t.output_name][0]
        # (3, D, H, W) channels-last in memory -> (D, H, W, 3) in memory order, then uint8
        rgb = (rgb.permute(1, 2, 3, 0).float().clamp(0, 1) * 255).round().to(torch.uint8)
        return rgb.cpu().numpy()

    def _occupancy(self, occ: torch.Tensor, coarse: np.ndarray, lo: np.ndarray,
                   hi: np.ndarray) -> np.ndarray:
        """A network occupancy of the coarse voxels ``[lo, hi)`` (fine or "half") as float32,
        lowered by ``carve_level - LEVEL`` inside the coarse shape (see the module doc)."""
        out = np.ascontiguousarray(_numpy(occ))  # a channels-last output is strided
        shift = np.float32(self.carve_level - LEVEL)
        if shift:
            n = hi - lo
            s = out.shape[0] // n[0]  # output voxels a side per coarse voxel
            inside = coarse[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
            blocks = out.reshape(n[0], s, n[1], s, n[2], s)  # a view of out
            blocks -= shift * inside[:, None, :, None, :, None]
        return out

    def _run(self, coarse: np.ndarray, lo: np.ndarray, hi: np.ndarray, styles: StyleField
             ) -> tuple[np.ndarray, np.ndarray]:
        """Outputs for the coarse voxels ``[lo, hi)``, n = hi - lo.

        Returns occupancy (8 n0, 8 n1, 8 n2) float32 and colours (8 n0 / f, ..., 3) uint8.
        """
        inp = self._inputs(coarse, lo, hi, styles)
        g = self.geometry
        x, code = inp.cut(g, inp.x), inp.cut(g, inp.gcode)
        with self._mode():
            _, x4 = g.to_x4(x, code, level=inp.level(g))
            rgb = self._colors(inp, lo, hi, x4)
            occ = g.from_x4(x, code, x4, self.slab_rows)
        return self._occupancy(occ, coarse, lo, hi), rgb

    # ----- full and incremental passes ---------------------------------------------------------

    def _pass_cost(self, sizes: np.ndarray) -> np.ndarray:
        """The estimated work of ``_run`` over boxes of ``sizes`` (m, 3) coarse voxels."""
        return pass_cost(self.cost_terms, sizes) + BOX_COST

    def _boxes(self, mask: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> list[Box]:
        """The boxes a pass runs the networks over to redo the coarse voxels of ``mask`` (the
        generator mask) inside ``[lo, hi)`` (and the generated half): ``voxels.split_boxes``
        by ``_pass_cost``, so empty space between a shape's wings costs nothing, while every
        box pays the networks' halo again."""
        k = self.category.coarse
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, k)
        if self.category.symmetric:
            lo[2] = max(lo[2], k // 2)
        if np.any(hi <= lo):
            return []
        inside = mask[tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))]
        return [_box(lo + a, lo + b) for a, b in split_boxes(inside, self._pass_cost)]

    def _paste_all(self, state: Detailed, coarse: np.ndarray, boxes: list[Box]) -> Box:
        """``_paste`` each box; returns the fine box holding all that was written."""
        written: Box = ((0, 0, 0), (0, 0, 0))
        for region in boxes:
            written = union_box(written, self._paste(state, coarse, region))
        return written

    def _paste(self, state: Detailed, coarse: np.ndarray, region: Box) -> Box:
        """Compute ``region`` (coarse) into ``state``'s arrays; returns the fine box written."""
        lo, hi = np.array(region[0]), np.array(region[1])
        occ, rgb = self._run(coarse, lo, hi, state.styles)
        self._put(state.occupancy, occ, lo, hi, 1)
        self._put(state.colors, rgb, lo, hi, self.color_factor)
        return self._written(lo, hi)

    def _put(self, arr: np.ndarray, values: np.ndarray, lo: np.ndarray, hi: np.ndarray,
             r: int) -> None:
        """Write the outputs ``values`` of the coarse box ``[lo, hi)`` into ``arr``, an array
        of ``r`` fine voxels a side per voxel, and mirror them into the lower half of a
        symmetric category (it generates ``z >= k / 2`` only)."""
        flo, fhi = 8 * lo // r, 8 * hi // r
        xs, ys = slice(flo[0], fhi[0]), slice(flo[1], fhi[1])
        arr[xs, ys, flo[2]:fhi[2]] = values
        if self.category.symmetric:
            side = self.category.fine // r
            arr[xs, ys, side - fhi[2]:side - flo[2]] = arr[xs, ys, flo[2]:fhi[2]][:, :, ::-1]

    def _written(self, lo: np.ndarray, hi: np.ndarray) -> Box:
        """The fine box that ``_put`` writes for the coarse box ``[lo, hi)``, mirror included."""
        flo, fhi = 8 * lo, 8 * hi
        if self.category.symmetric:
            flo[2] = self.category.fine - fhi[2]
        return _box(flo, fhi)

    def empty(self) -> Detailed:
        """The state of an empty grid: nothing generated."""
        k, big = self.category.coarse, self.category.fine
        side = big // self.color_factor
        return Detailed(np.zeros((big, big, big), np.float32),
                        np.zeros((side, side, side, 3), np.uint8), np.zeros((k, k, k), bool),
                        StyleField.uniform(k, 0), ((0, 0, 0), (0, 0, 0)))

    def _start(self, coarse: np.ndarray, geometry_style: int | StyleField,
               texture_style: int | None) -> Detailed:
        """The empty state of a full pass over ``coarse``, with its checked grid and styles,
        and the boxes it will run the networks over as its ``regions``."""
        coarse = self._check(coarse)
        state = self.empty()
        state.coarse = coarse.copy()
        state.styles = self.style_field(geometry_style, texture_style).copy()
        if coarse.any():
            k = self.category.coarse
            state.regions = self._boxes(dilate(coarse, 1), np.zeros(3, int), np.full(3, k))
        return state

    def detailize(self, coarse: np.ndarray, geometry_style: int | StyleField,
                  texture_style: int | None = None) -> Detailed:
        """The whole shape, in one geometry and one texture style or in a ``StyleField``.

        coarse : (k, k, k) bool -> Detailed with occupancy (8k)^3 and colours
        """
        state = self._start(coarse, geometry_style, texture_style)
        state.box = self._paste_all(state, state.coarse, state.regions)
        return state

    @property
    def progressive(self) -> bool:
        """Whether the geometry generator has the K/2 output that ``detailize_progressive``
        gives first (the single-resolution ablation has none)."""
        return "to_half" in self.geometry.outputs

    def detailize_progressive(self, coarse: np.ndarray, geometry_style: int | StyleField,
                              texture_style: int | None = None
                              ) -> Generator[Detailed, None, None]:
        """``detailize`` in two steps: first the K/2 result (``Detailed.factor`` 2: the
        geometry generator's intermediate output and the final colours, which the same arrays
        hold in the second state), then, from where that pass stopped, the result at K, equal
        to ``detailize``'s. The first costs about half a pass, the second the rest: a picture
        to show early. A model without the K/2 output (``progressive``) gives only the second.
        """
        state = self._start(coarse, geometry_style, texture_style)
        if not self.progressive or not state.regions:
            state.box = self._paste_all(state, state.coarse, state.regions)
            yield state
            return
        side = self.category.fine // 2
        half = Detailed(np.zeros((side,) * 3, np.float32), state.colors, state.coarse,
                        state.styles, ((0, 0, 0), (0, 0, 0)), state.regions, factor=2)
        g = self.geometry
        rest = []
        for region in state.regions:
            lo, hi = np.array(region[0]), np.array(region[1])
            inp = self._inputs(state.coarse, lo, hi, state.styles)
            with self._mode():
                out, x4 = g.to_x4(inp.cut(g, inp.x), inp.cut(g, inp.gcode), ("half",),
                                  inp.level(g))
                self._put(half.occupancy, self._occupancy(out["half"], state.coarse, lo, hi),
                          lo, hi, 2)
                self._put(state.colors, self._colors(inp, lo, hi, x4), lo, hi,
                          self.color_factor)
            rest.append((lo, hi, inp, x4))
            half.box = union_box(half.box, self._written(lo, hi))
        yield half
        for lo, hi, inp, x4 in rest:
            with self._mode():
                occ = g.from_x4(inp.cut(g, inp.x), inp.cut(g, inp.gcode), x4,
                                self.slab_rows)
            self._put(state.occupancy, self._occupancy(occ, state.coarse, lo, hi), lo, hi, 1)
        state.box = half.box
        yield state

    def update(self, state: Detailed, coarse: np.ndarray, changed: Box | None = None,
               styles: StyleField | None = None) -> Detailed:
        """``state`` after its coarse grid became ``coarse`` (and its styles ``styles``, if
        given), recomputing only what can change.

        Modifies ``state``'s arrays in place and returns it with the new coarse grid and the
        fine box that was rewritten. The edited voxels are found by comparing the grids and
        the fields; ``changed`` (coarse ``(lo, hi)``), when given, is recomputed as well.
        """
        coarse = self._check(coarse)
        styles = state.styles if styles is None else self.style_field(styles)
        either = coarse | state.coarse
        # a code farther than the halo from the generator mask reaches no output there
        restyled = styles.differs(state.styles) & dilate(either, self.halo + 1)
        diff = (coarse != state.coarse) | restyled
        boxes = [bounding_box(diff)] if diff.any() else []
        if changed is not None:
            boxes.append((np.asarray(changed[0]), np.asarray(changed[1])))
        paths = [[u is None for u in _uniform_codes(f)] for f in (styles, state.styles)]
        if paths[0] != paths[1]:  # vector <-> field codes: everything rounds anew (see _codes)
            boxes.append((np.zeros(3, int), np.full(3, self.category.coarse)))
        if self.heights and ground_row(coarse) != ground_row(state.coarse):
            boxes.append((np.zeros(3, int), np.full(3, self.category.coarse)))  # new levels
        state.box = ((0, 0, 0), (0, 0, 0))
        state.regions = []
        state.coarse = coarse.copy()
        state.styles = styles.copy()
        if not boxes or not either.any():
            return state
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        # outputs within the halo of an edit can change, and only inside the mask of either grid
        # (a symmetric category's lower half mirrors the upper one, so only that is redone)
        state.regions = self._boxes(dilate(either, 1), lo - self.halo, hi + self.halo)
        state.box = self._paste_all(state, coarse, state.regions)
        return state


def half_mesh(state: Detailed) -> Mesh:
    """The mesh of a K/2 result (``Detailed.factor`` 2) in fine units, as the final one's."""
    if state.factor != 2:
        raise ValueError(f"half_mesh: expected a K/2 result (factor 2), got factor "
                         f"{state.factor}")
    occ, colors = state.occupancy, state.colors
    if colors.shape[0] > occ.shape[0]:  # colours at K: one per K/2 voxel
        r = colors.shape[0] // occ.shape[0]
        colors = colors[::r, ::r, ::r]
    f = occ.shape[0] // colors.shape[0]
    lo = np.array(state.box[0]) // 2 // f * f  # on the colour grid too; nothing outside
    hi = -(-np.array(state.box[1]) // 2 // f) * f
    part = extract_mesh(occ[tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))],
                        colors[tuple(slice(a // f, b // f) for a, b in zip(lo, hi, strict=True))])
    return Mesh(((part.vertices + lo) * 2).astype(np.float32), part.faces, part.colors)


class EditSession:
    """Coarse grid in, coloured mesh out, incrementally where it can: the worker's engine.

    A request with a ``changed`` box is an edit: the detailizer updates its previous result
    where the grid or the style field changed (and inside the box), and the mesher redoes only
    the blocks that changed. ``changed`` None, or the first request, is a full regeneration:
    with ``progressive`` (and a model with a K/2 output), its K/2 result comes first.
    """

    def __init__(self, detailizer: Detailizer, progressive: bool = True) -> None:
        self.detailizer = detailizer
        self.progressive = progressive and detailizer.progressive
        big = detailizer.category.fine
        self.mesher = BlockMesher((big, big, big), color_factor=detailizer.color_factor)
        self.state: Detailed | None = None
        self._extent: Box = ((0, 0, 0), (0, 0, 0))  # fine box holding everything non-zero

    def run(self, request: Request) -> Result:
        """The final result of ``steps``."""
        *_, result = self.steps(request)
        return result

    def steps(self, request: Request) -> Generator[Result, None, None]:
        """Detailize and mesh ``request``; timings in milliseconds.

        Yields the final result, after the K/2 one (``Result.final`` False) for a progressive
        full regeneration. Closing the iterator after that abandons the request and leaves
        the session as it was before it.
        """
        t0 = time.perf_counter()
        previous = self.state
        styles = self.detailizer.style_field(
            request.styles if request.styles is not None else request.geometry_style,
            request.texture_style)
        incremental = previous is not None and request.changed is not None
        timings = {"incremental": float(incremental)}
        meshing = 0.0  # seconds spent on the K/2 mesh, not the networks
        if incremental:
            state = self.detailizer.update(previous, request.coarse, request.changed, styles)
            box = state.box
            self._extent = union_box(self._extent, box)
        else:
            if self.progressive:
                steps = self.detailizer.detailize_progressive(request.coarse, styles)
                state = next(steps)
                if state.factor == 2:
                    t1 = time.perf_counter()
                    mesh = half_mesh(state)
                    t2 = time.perf_counter()
                    meshing = t2 - t1
                    timings["half_ms"] = 1000 * (t2 - t0)
                    yield Result(request.request_id, mesh, {
                        "network_ms": 1000 * (t1 - t0), "mesh_ms": 1000 * meshing,
                        "total_ms": 1000 * (t2 - t0), "incremental": 0.0}, final=False)
                    state = next(steps)
            else:
                state = self.detailizer.detailize(request.coarse, styles)
            box = union_box(self._extent, state.box)  # also clears what the last shape left
            self._extent = state.box
        self.state = state
        t1 = time.perf_counter()
        mesh = self.mesher.update(state.occupancy, state.colors, box, compare=incremental)
        t2 = time.perf_counter()
        timings.update(network_ms=1000 * (t1 - t0 - meshing), mesh_ms=1000 * (t2 - t1),
                       total_ms=1000 * (t2 - t0))
        yield Result(request.request_id, mesh, timings)


def load_detailizer(category: str, checkpoint: str | Path | None = None,
                    device: str | None = None) -> Detailizer:
    """The model in ``checkpoint`` (a file or folder), else the category's bundled one."""
    from shaddr_core.paths import default_checkpoint_dir

    return Detailizer.from_checkpoint(
        checkpoint if checkpoint is not None else default_checkpoint_dir(category),
        category=category, device=device)


def detailize_file(source: str | Path, target: str | Path, category: str,
                   geometry_style: int | None = None, texture_style: int | None = None,
                   checkpoint: str | Path | None = None, device: str | None = None,
                   blend_style: int | None = None, blend: float = 0.0) -> dict[str, float]:
    """``shaddr-core detailize``: a coarse file (.vox, .binvox, .npz) -> a mesh (.glb, .ply,
    .obj) or the fine result as a style shape (.npz); returns timings in milliseconds.

    The file's style labels (a labelled .npz or .vox, else style 0) style each voxel, unless
    ``geometry_style`` / ``texture_style`` name one style for the whole shape; ``blend_style``
    mixes every voxel with that style by ``blend`` (0 .. 1).
    """
    from tqdm import tqdm

    from shaddr_core.errors import VoxelFileError
    from shaddr_core.formats import load_coarse
    from shaddr_core.formats.files import resolved
    from shaddr_core.formats.mesh import MESH_SUFFIXES, export_mesh
    from shaddr_core.formats.npz import save_style
    from shaddr_core.shapes import StyleShape
    from shaddr_core.surface import LEVEL
    from shaddr_core.voxels import upsample_nearest

    source, target = Path(source), Path(target)
    suffix = target.suffix.lower()
    if suffix not in (*MESH_SUFFIXES, ".npz"):
        raise VoxelFileError(target, f"unsupported output {suffix or '(none)'}; expected one "
                                     f"of {', '.join((*MESH_SUFFIXES, '.npz'))}")
    if resolved(target) == resolved(source):
        raise VoxelFileError(target, "is the input: writing the result there would replace "
                                     "the coarse shape; choose another output")
    if not target.parent.is_dir():
        raise VoxelFileError(target, f"cannot write: no folder {target.parent}")
    timings: dict[str, float] = {}
    with tqdm(total=4, desc="detailize", unit="step", leave=False) as bar:
        t = time.perf_counter()
        shape = load_coarse(source, category)
        coarse = shape.occupancy
        detailizer = load_detailizer(category, checkpoint, device)
        for label, s in (("geometry style", geometry_style), ("texture style", texture_style),
                         ("blend style", blend_style)):
            if s is not None:
                detailizer.check_style(label, s)
        labels = shape.labels if shape.labels is not None else np.zeros(coarse.shape, np.uint8)
        mix = None if blend_style is None else {int(v): (blend_style, blend)
                                                 for v in np.unique(labels)}
        styles = StyleField.from_labels(coarse, labels, geometry_style, texture_style, mix)
        if shape.labels is not None and int(labels[coarse].max(initial=0)) >= \
                detailizer.n_styles and (geometry_style is None or texture_style is None):
            raise VoxelFileError(source, f"style label {int(labels[coarse].max())} (a .vox "
                                         f"palette index - 1) is not one of the model's "
                                         f"{detailizer.n_styles} styles; pass --style N to "
                                         "ignore the labels")
        styles = detailizer.style_field(styles)
        bar.update()
        t1 = time.perf_counter()
        state = detailizer.detailize(coarse, styles)
        bar.update()
        t2 = time.perf_counter()
        if suffix == ".npz":
            f = detailizer.color_factor
            colors = state.colors if f == 1 else np.stack(
                [upsample_nearest(state.colors[..., c], f) for c in range(3)], axis=-1)
            names = detailizer.style_names
            meta = {"source": source.name, "category": category,
                    "geometry_styles": sorted(int(v) for v in np.unique(styles.geometry)),
                    "texture_styles": sorted(int(v) for v in np.unique(styles.texture)),
                    "blend": float(styles.weight.max()), "style_names": names}
            occupied = state.occupancy > LEVEL
            if not occupied.any():
                raise GridError(f"{source}: the detailized shape is empty")
            bar.update()
            save_style(target, StyleShape(target.stem, occupied, colors, meta))
        else:
            mesh = extract_mesh(state.occupancy, state.colors)
            bar.update()
            export_mesh(target, mesh)
        bar.update()
        t3 = time.perf_counter()
    timings.update(load_ms=1000 * (t1 - t), network_ms=1000 * (t2 - t1),
                   output_ms=1000 * (t3 - t2))
    return timings
