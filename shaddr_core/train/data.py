"""Training data: style shapes prepared once, then crops of styles and content shapes.

A crop is a box of coarse voxels ``[lo, lo + n)`` (random and containing surface, or a whole
shape's bounding box plus a margin), padded by the generator's halo for the generator input.
The matching fine blocks of a style (targets, colours) are ``[8 lo, 8 (lo + n))``. Everything
outside a grid counts as empty.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from shaddr_core.errors import GridError, VoxelFileError
from shaddr_core.masks import discriminator_mask
from shaddr_core.nets.discriminators import output_size
from shaddr_core.shapes import StyleShape
from shaddr_core.voxels import (
    bounding_box,
    crop_box,
    downsample_max,
    gaussian_smooth,
    ground_row,
    surface_voxels,
)

log = logging.getLogger(__name__)

UPSAMPLE = 8
"""Fine voxels per coarse voxel (K / k)."""

MASK_MARGIN = {"fine": 1, "half": 2}
"""Coarse voxels the rf18 discriminator masks drop per side at K and K/2 (see masks.py)."""

WHOLE_CACHE_BYTES = 8 << 30
"""The most a sampler keeps of whole-shape style crops on its device (``CropSampler``)."""


@dataclass
class StyleData:
    """A style shape cut to its bounding box (plus a margin), with its training targets.

    coarse : (k0, k1, k2) bool, ``style_coarse`` cut the same way
    occupancy : (8 k0, 8 k1, 8 k2) bool
    colors : (8 k0, 8 k1, 8 k2, 3) uint8
    target_fine : (8 k0, ...) float32, occupancy after a Gaussian filter, sigma 1
    target_half : (4 k0, ...) float32, occupancy max-pooled x2, then sigma 1
    """

    name: str
    coarse: np.ndarray
    occupancy: np.ndarray
    colors: np.ndarray
    target_fine: np.ndarray
    target_half: np.ndarray


def style_coarse(style: StyleShape) -> np.ndarray:
    """The coarse shape of an exemplar, made the way content shapes are: (R/8)^3 bool.

    Content shapes are plain massings max-pooled (``content.massing_coarse``), with walls on
    coarse voxel faces, as an artist blocks them out. Max-pooling a detailed exemplar instead
    gives every wall with a sill, a cornice or a one-voxel skin an extra layer of cells, and a
    generator trained on that sinks walls 6-7 voxels behind a sculpt's faces. So a procedural
    exemplar (its massing in ``meta``) uses its massing's envelope; any other exemplar its fine
    grid max-pooled, as in the paper.
    """
    if style.meta.get("generator") != "shaddr_core.procedural" or "massing" not in style.meta:
        return downsample_max(style.occupancy, UPSAMPLE)
    from shaddr_core.procedural.massing import Massing, envelope

    try:
        solid = envelope(Massing.from_dict(style.meta["massing"]), style.resolution)
    except (KeyError, TypeError, ValueError) as exc:
        raise GridError(f"style {style.name!r}: its massing cannot be rebuilt "
                        f"({type(exc).__name__}: {exc})") from None
    return downsample_max(solid, UPSAMPLE)


def prepare_style(style: StyleShape, margin: int = 2) -> StyleData:
    """Cut ``style`` to its coarse bounding box plus ``margin`` coarse voxels and smooth it.

    The margin (16 fine voxels for 2) is wider than the Gaussian's reach (4 sigma) and than
    relief standing out of the massing, so the targets equal those of the whole grid.
    """
    if style.resolution % UPSAMPLE:
        raise GridError(f"style {style.name!r}: resolution {style.resolution} is not a "
                        f"multiple of {UPSAMPLE}")
    full = style_coarse(style)
    lo, hi = bounding_box(full)
    lo, hi = lo - margin, hi + margin
    occ, _ = crop_box(style.occupancy, UPSAMPLE * lo, UPSAMPLE * hi)
    colors, _ = crop_box(style.colors, UPSAMPLE * lo, UPSAMPLE * hi)
    coarse, _ = crop_box(full, lo, hi)
    return StyleData(
        name=style.name,
        coarse=coarse,
        occupancy=occ,
        colors=colors,
        target_fine=gaussian_smooth(occ, 1.0),
        target_half=gaussian_smooth(downsample_max(occ, 2), 1.0),
    )


def _build_extra(data_dir: Path, index: int, style: str, resolution: int, margin: int
                 ) -> StyleData:
    """One extra exemplar (``extra_exemplars``): a worker process's job."""
    from shaddr_core import prepare

    return prepare_style(prepare.ground_truth(data_dir, index, style, resolution=resolution),
                         margin)


def extra_exemplars(styles: list[StyleShape], data_dir: Path, n: int, margin: int,
                    resolution: int, progress: bool = True, workers: int = 1
                    ) -> list[list[StyleData]]:
    """``n`` more exemplars for each style: train-split massings of the prepared folder
    ``data_dir`` (unturned, never a test massing) built in the style by its procedural
    generator. Every style takes the same first ``n`` train massings in index order, so that
    only the style tells two crops of a massing apart (with a pair of its own per style, Div-IoU
    fell twice as far: checkpoints/README.md). A style shape that is not a bundled procedural
    style (an imported or edited one) gets none, with a warning.

    workers : processes that build them side by side (each shape about 1.3 s of one core at
        256^3; the same shapes whatever the number)
    returns : per style, its extra exemplars prepared for training
    """
    from tqdm import tqdm

    from shaddr_core import prepare
    from shaddr_core.procedural.catalog import STYLES

    if n < 0:
        raise ValueError(f"extra exemplars: expected n >= 0, got {n}")
    if n == 0:
        return [[] for _ in styles]
    try:
        index = prepare.load_index(data_dir)
    except VoxelFileError as exc:
        raise VoxelFileError(exc.path, f"{exc.problem} (extra exemplars are built from the "
                                       "train massings of a `shaddr-core prepare` folder)"
                             ) from None
    items = prepare.train_massings(index)
    if len(items) < n:
        raise VoxelFileError(Path(data_dir) / prepare.INDEX,
                             f"{len(items)} train massings, {n} extra exemplars need {n}")
    todo = []
    for i, s in enumerate(styles):
        if s.meta.get("generator") == "shaddr_core.procedural" and s.meta.get("style") in STYLES:
            todo.append(i)
        else:
            log.warning("style %r is no bundled procedural style: no extra exemplars", s.name)
    jobs = [(i, (data_dir, item["index"], styles[i].meta["style"], resolution, margin))
            for i in todo for item in items[:n]]
    extras: list[list[StyleData]] = [[] for _ in styles]
    with contextlib.ExitStack() as stack:
        bar = stack.enter_context(tqdm(total=len(jobs), desc="extra exemplars", unit="shape",
                                       disable=not progress))
        if workers > 1 and len(jobs) > 1:
            # spawned, not forked: the parent's torch thread pool does not survive a fork
            pool = stack.enter_context(ProcessPoolExecutor(
                min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn")))
            built = pool.map(_build_extra, *zip(*(args for _, args in jobs), strict=True))
        else:
            built = (_build_extra(*args) for _, args in jobs)
        for (i, _), data in zip(jobs, built, strict=True):  # in job order, either way
            extras[i].append(data)
            bar.update()
    return extras


@dataclass
class Crop:
    """One training sample (batch of one), as tensors on the training device.

    coarse : (1, 1, n0 + 2h, ...) float, the generator input
    level : the level of ``coarse``'s first row above its shape's ground (``ground_row``):
        the generators' height input
    coarse_box : (n0, n1, n2) bool numpy, the crop itself (for image masks)
    mask_fine, mask_half : (1, 1, o0, ...) float, discriminator masks at K and K/2
    style : (1,) long; for a style crop also target_fine (1, 1, 8n0, ...), target_half
        (1, 1, 4n0, ...) and colors (1, 3, 8n0, ...) float in [0, 1] (None from a sampler
        without ``colors``); None for content
    exemplar : which of its style's exemplars a style crop comes from (0 = the bundled one,
        then the extras in order)
    """

    coarse: torch.Tensor
    level: int
    coarse_box: np.ndarray
    mask_fine: torch.Tensor
    mask_half: torch.Tensor
    style: torch.Tensor | None = None
    target_fine: torch.Tensor | None = None
    target_half: torch.Tensor | None = None
    colors: torch.Tensor | None = None
    exemplar: int = 0


def orient(arrays: list[np.ndarray], turns: int, mirror: bool) -> list[np.ndarray]:
    """The same symmetry applied to grids whose first three axes are (x, y, z), y up:
    ``turns`` quarter turns about y, then a mirror of x when ``mirror``."""
    out = []
    for a in arrays:
        a = np.rot90(a, turns, axes=(0, 2))
        out.append(np.ascontiguousarray(a[::-1] if mirror else a))
    return out


def share(n: int, rank: int, world: int) -> list[int]:
    """The indices of ``n`` items that DDP rank ``rank`` of ``world`` trains on (disjoint,
    together all of them; every rank gets at least one when ``n >= world``)."""
    return list(range(rank, n, world))


class CropSampler:
    """Random crops of styles and content shapes, from one seeded numpy generator.

    styles : prepared style shapes; contents : coarse (k, k, k) bool grids (this rank's share)
    halo : the generator's halo (coarse voxels of context around a crop)
    crop : side of random crops with surface, or None for whole shapes plus ``margin``
    mask_dilation : cube radius of the K discriminator mask's dilation (1 at 32 -> 256)
    symmetric : crops cover only the upper half along z (z >= the middle of the shape's
        bounding box, its mirror plane), which is the half a symmetric category generates
    augment : style crops in a random orientation (``_orientation``), so that the generator
        learns detail from local form rather than recognising an exemplar by its whole form
    alternatives : per style, more exemplars of it (``extra_exemplars``); a style crop then
        comes from any of the style's shapes, uniformly, unless ``style(extras=False)``
    colors : whether style crops carry their colours (only the texture phase reads them)

    Whole-shape style crops without augmentation are the same at every step, so the sampler
    builds each once and keeps it on its device (up to ``WHOLE_CACHE_BYTES``): rebuilt, one
    took 40-430 ms of the CPU and a few hundred MB of copies to the device, five times per
    iteration under the ``paper`` preset. The random streams are drawn as without the cache.
    """

    def __init__(
        self,
        styles: list[StyleData],
        contents: list[np.ndarray],
        halo: int,
        crop: int | None,
        margin: int,
        mask_dilation: int,
        rng: np.random.Generator,
        device: torch.device,
        symmetric: bool = False,
        augment: bool = False,
        alternatives: list[list[StyleData]] | None = None,
        colors: bool = True,
    ) -> None:
        if not styles or not contents:
            raise GridError("training needs at least one style shape and one content shape")
        low = 2 * MASK_MARGIN["half"] + 1
        if crop is not None and crop < low:
            raise GridError(f"crop: expected a side >= {low} (the K/2 discriminator mask)")
        self.styles = styles
        self.contents = contents
        self.halo = halo
        self.crop = crop
        self.margin = margin
        self.mask_dilation = mask_dilation
        self.rng = rng
        self.device = device
        self.symmetric = symmetric
        self.augment = augment
        self.colors = colors
        self._whole: dict[tuple[int, int], Crop] | None = (
            {} if crop is None and not augment else None)
        self._whole_bytes = 0
        self._whole_full = False
        alternatives = alternatives or [[] for _ in styles]
        if len(alternatives) != len(styles):
            raise GridError(f"alternatives: expected one list per style ({len(styles)}), "
                            f"got {len(alternatives)}")
        self._shapes = [[(s, self._surface_of(s.coarse)) for s in (first, *more)]
                        for first, more in zip(styles, alternatives, strict=True)]
        self._content_surface = [self._surface_of(c) for c in contents]

    def _middle(self, coarse: np.ndarray) -> int:
        lo, hi = bounding_box(coarse)
        return int(lo[2] + hi[2]) // 2

    def _surface_of(self, coarse: np.ndarray) -> np.ndarray:
        """(n, 3) coarse surface voxels a random crop may be centred on."""
        surface = np.argwhere(surface_voxels(coarse))
        if self.symmetric:
            surface = surface[surface[:, 2] >= self._middle(coarse)]
        return surface

    def _box(self, coarse: np.ndarray, surface: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.crop is None:
            lo, hi = bounding_box(coarse)
            if self.symmetric:
                lo[2] = self._middle(coarse)
            lo, hi = lo - self.margin, hi + self.margin
            low = 2 * MASK_MARGIN["half"] + 1  # small shapes still need a usable mask
            grow = np.maximum(low - (hi - lo), 0)
            return lo - grow // 2, hi + grow - grow // 2
        # A surface voxel inside the part both discriminator masks keep, so that they are
        # never empty.
        voxel = surface[self.rng.integers(len(surface))]
        m = MASK_MARGIN["half"]
        lo = voxel - self.rng.integers(m, self.crop - m, size=3)
        return lo, lo + self.crop

    def _tensor(self, a: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(a, np.float32)).to(self.device)

    def _masks(self, box: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        out = []
        for name, scale, dil in (("fine", 8, self.mask_dilation), ("half", 4, 0)):
            shape = tuple(output_size(scale * s) for s in box.shape)
            m = discriminator_mask(box, shape, margin=MASK_MARGIN[name], dilation=dil)
            out.append(self._tensor(m)[None, None])
        return out[0], out[1]

    def _crop(self, box: np.ndarray, padded: np.ndarray, level: int) -> Crop:
        """A crop from its coarse box, the same padded by the halo, and the level of the
        box's first row above the ground."""
        mask_fine, mask_half = self._masks(box)
        return Crop(self._tensor(padded)[None, None], level - self.halo, box, mask_fine,
                    mask_half)

    def _coarse(self, coarse: np.ndarray, lo: np.ndarray, hi: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """The crop ``[lo, hi)`` of a coarse grid, and the same padded by the halo."""
        return crop_box(coarse, lo, hi)[0], crop_box(coarse, lo, hi, pad=self.halo)[0]

    def _orientation(self) -> tuple[int, bool]:
        """A random symmetry of a building for style crops: quarter turns about the vertical
        axis and a mirror of x (a symmetric category keeps its z half: the mirror only)."""
        turns = 0 if self.symmetric else int(self.rng.integers(4))
        return turns, bool(self.rng.integers(2))

    def content(self, index: int | None = None) -> Crop:
        """A crop of a content shape (random one unless ``index``)."""
        if index is None:
            index = int(self.rng.integers(len(self.contents)))
        coarse = self.contents[index]
        lo, hi = self._box(coarse, self._content_surface[index])
        return self._crop(*self._coarse(coarse, lo, hi), int(lo[1]) - ground_row(coarse))

    def random_style(self, other_than: int | None = None) -> int:
        """A random style index; with ``other_than``, any style but that one."""
        if other_than is None:
            return int(self.rng.integers(len(self.styles)))
        index = int(self.rng.integers(len(self.styles) - 1))
        return index + (index >= other_than)

    def style(self, index: int, extras: bool = True) -> Crop:
        """A crop of style ``index``: its coarse input, targets, colours and masks (in a
        random orientation when the sampler augments); from its first (bundled) exemplar
        alone unless ``extras``."""
        shapes = self._shapes[index] if extras else self._shapes[index][:1]
        exemplar = int(self.rng.integers(len(shapes))) if len(shapes) > 1 else 0
        if self._whole is not None and (index, exemplar) in self._whole:
            return self._whole[index, exemplar]
        s, surface = shapes[exemplar]
        lo, hi = self._box(s.coarse, surface)
        arrays = [*self._coarse(s.coarse, lo, hi),
                  crop_box(s.target_fine, UPSAMPLE * lo, UPSAMPLE * hi)[0],
                  crop_box(s.target_half, 4 * lo, 4 * hi)[0]]
        if self.colors:
            arrays.append(crop_box(s.colors, UPSAMPLE * lo, UPSAMPLE * hi)[0])
        if self.augment:
            arrays = orient(arrays, *self._orientation())
        box, padded, fine, half = arrays[:4]
        crop = self._crop(box, padded, int(lo[1]) - ground_row(s.coarse))  # turns keep y
        crop.style = torch.tensor([index], device=self.device)
        crop.target_fine = self._tensor(fine)[None, None]
        crop.target_half = self._tensor(half)[None, None]
        if self.colors:
            crop.colors = self._tensor(arrays[4] / 255.0).permute(3, 0, 1, 2)[None]
        crop.exemplar = exemplar
        if self._whole is not None:
            self._keep(index, exemplar, crop)
        return crop

    def _keep(self, index: int, exemplar: int, crop: Crop) -> None:
        """Keep a whole-shape style crop for the next steps, while the budget allows."""
        tensors = (crop.coarse, crop.mask_fine, crop.mask_half, crop.target_fine,
                   crop.target_half, crop.colors)
        size = sum(t.numel() * t.element_size() for t in tensors if t is not None)
        if self._whole_bytes + size > WHOLE_CACHE_BYTES:
            if not self._whole_full:
                log.info("whole-shape style crops: %d kept (%.1f GB); the others are rebuilt "
                         "at each step", len(self._whole), self._whole_bytes / 1e9)
                self._whole_full = True
            return
        self._whole[index, exemplar] = crop
        self._whole_bytes += size
