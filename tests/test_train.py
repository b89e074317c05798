"""Training: a smoke run of both phases, exact resume after a kill, torchrun on CPU, errors."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from shaddr_core.categories import get_category
from shaddr_core.cli import main as cli_main
from shaddr_core.errors import CheckpointError, GridError, ShaddrError, VoxelFileError
from shaddr_core.formats.npz import save_coarse_npz, save_style
from shaddr_core.losses import reconstruction_loss
from shaddr_core.nets import GeometryGenerator, TextureGenerator
from shaddr_core.render import render, views_for
from shaddr_core.shapes import CoarseShape, StyleShape
from shaddr_core.train.checkpoint import (
    atomic_save,
    load_checkpoint,
    load_model,
    remove_stale_temporaries,
)
from shaddr_core.train.data import CropSampler, orient, prepare_style, share, style_coarse
from shaddr_core.train.presets import PRESETS, TrainPreset, override_preset
from shaddr_core.train.texture import image_masks, upsample2
from shaddr_core.train.trainer import load_contents, train_command
from shaddr_core.train.widen import widening_problem
from shaddr_core.voxels import downsample_max

REPO = Path(__file__).resolve().parent.parent
K = 64  # fine side of the synthetic styles (coarse 8)


def _style(pattern: int) -> StyleShape:
    """A box building, with window holes (0) or ledges (1), coloured by detail."""
    occ = np.zeros((K, K, K), bool)
    occ[12:52, 0:44, 16:48] = True
    colors = np.full((K, K, K, 3), (200, 180, 150), np.uint8)
    x, y, z = np.meshgrid(*(np.arange(K),) * 3, indexing="ij")
    if pattern == 0:
        holes = (y % 8 >= 3) & (y % 8 < 6) & (z % 8 >= 3) & (z % 8 < 6) & ((x < 14) | (x >= 50))
        occ &= ~holes
        colors[(x < 15) | (x >= 49)] = (60, 60, 90)
    else:
        ledges = (y % 8 == 0) & (x >= 10) & (x < 54) & (z >= 14) & (z < 50) & (y < 44)
        occ |= ledges
        colors[ledges] = (150, 40, 40)
    return StyleShape(f"style{pattern}", occ, colors)


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("train-data")
    (root / "styles").mkdir()
    (root / "content").mkdir()
    for p in range(2):
        save_style(root / "styles" / f"style{p}.npz", _style(p))
    rng = np.random.default_rng(0)
    for i in range(4):
        c = np.zeros((8, 8, 8), bool)
        lo = rng.integers(1, 3, 3)
        hi = np.minimum(lo + rng.integers(3, 6, 3), 7)
        c[lo[0]:hi[0], 0:hi[1], lo[2]:hi[2]] = True
        save_coarse_npz(root / "content" / f"c{i}.npz", CoarseShape(c), "building")
    return root


@pytest.fixture
def one_thread():
    """One thread: fast and deterministic on a loaded 2-core machine."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _env(tmp_path: Path) -> dict:
    return {**os.environ, "OMP_NUM_THREADS": "1", "SHADDR_HOME": str(tmp_path / "home"),
            "PYTHONPATH": str(REPO)}


def _train_args(data: Path, out: Path, steps: int, *extra: str) -> list[str]:
    return ["train", "--category", "building", "--preset", "smoke", "--steps", str(steps),
            "--out", str(out), "--data", str(data / "content"), "--styles",
            str(data / "styles"), *extra]


def _whole_style_crops(data: Path, halo: int) -> tuple[list, CropSampler]:
    styles = [prepare_style(_style(p)) for p in range(2)]
    sampler = CropSampler(styles, [s.coarse for s in styles], halo, None, 2, 1,
                          np.random.default_rng(0), torch.device("cpu"))
    return [sampler.style(i) for i in range(2)], sampler


def _geometry_recon(net: GeometryGenerator, codes: torch.Tensor, crops) -> float:
    with torch.no_grad():
        return sum(float(reconstruction_loss(net(c.coarse, codes[c.style])["fine"],
                                             c.target_fine)) for c in crops)


def _texture_recon(geo, gcodes, tex, tcodes, crops) -> float:
    total = 0.0
    with torch.no_grad():
        for c in crops:
            g = geo(c.coarse, gcodes[c.style])["fine"]
            rgb = upsample2(tex(c.coarse, gcodes[c.style], tcodes[c.style])["half"])
            for v in views_for(False):
                total += float(reconstruction_loss(render(g, rgb, v).rgb,
                                                   render(c.target_fine, c.colors, v).rgb))
    return total


def test_smoke_run_of_both_phases_reduces_reconstruction(data, tmp_path, one_thread):
    out = tmp_path / "run"
    ckpt_path = train_command("building", "all", "smoke", None, out, False, "cpu",
                              data / "content", data / "styles")
    smoke = PRESETS["smoke"]
    ckpt = load_checkpoint(ckpt_path)
    assert ckpt["phases"]["geometry"]["step"] == smoke.geometry_steps
    assert ckpt["phases"]["texture"]["step"] == smoke.texture_steps
    for name in ("losses_geometry.csv", "losses_texture.csv", "losses_geometry.png",
                 "losses_texture.png", "model.pt", "config.json"):
        assert (out / name).is_file(), name
    rows = (out / "losses_geometry.csv").read_text().splitlines()
    assert len(rows) == 1 + smoke.geometry_steps
    assert sorted(p.name for p in (out / "previews").iterdir()) == [
        f"geometry_{smoke.geometry_steps:06d}.png", f"texture_{smoke.texture_steps:06d}.png"]

    model = load_model(out / "model.pt")
    assert model.style_names == ["style0", "style1"]
    assert model.texture is not None
    torch.manual_seed(smoke.seed)  # the trainer's initial weights; codes start at zero
    geo0, tex0 = GeometryGenerator(smoke.geometry), TextureGenerator(smoke.texture)
    crops, _ = _whole_style_crops(data, max(geo0.halo, tex0.halo))
    zero = torch.zeros(2, 8)
    before = _geometry_recon(geo0, zero, crops)
    after = _geometry_recon(model.geometry, model.geometry_codes, crops)
    assert after < 0.7 * before
    before = _texture_recon(model.geometry, model.geometry_codes, tex0, zero, crops)
    after = _texture_recon(model.geometry, model.geometry_codes, model.texture,
                           model.texture_codes, crops)
    assert after < 0.7 * before


def test_single_resolution_ablation_trains_without_the_half_output(data, tmp_path, one_thread):
    from shaddr_core.train.trainer import TrainJob, train

    preset = replace(PRESETS["smoke"], multiresolution=False, geometry_steps=6,
                     texture_steps=2)
    job = TrainJob(get_category("building"), preset, "all", tmp_path / "run",
                   data / "content", data / "styles")
    train(job)
    rows = (tmp_path / "run" / "losses_geometry.csv").read_text().splitlines()
    header = rows[0].split(",")
    halves = [r.split(",")[header.index("recon_half")] for r in rows[1:]]
    assert len(halves) == 6 and all(h == "nan" for h in halves)
    model = load_model(tmp_path / "run" / "model.pt")
    assert "to_half" not in model.geometry.outputs and model.texture is not None
    ckpt = load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    d_keys = ckpt["phases"]["geometry"]["training"]["discriminators"].keys()
    assert d_keys and not any(k.startswith("coarser.") for k in d_keys)


def test_resuming_with_a_changed_preset_continues_with_new_discriminators(data, tmp_path,
                                                                          one_thread, caplog):
    from shaddr_core.nets.discriminators import DiscriminatorConfig
    from shaddr_core.train.trainer import TrainJob, train

    old = replace(PRESETS["smoke"], geometry_steps=4, texture_steps=2)
    run = tmp_path / "run"
    train(TrainJob(get_category("building"), old, "all", run, data / "content", data / "styles"))
    before = load_checkpoint(run / "checkpoint.pt")
    new = replace(old, geometry_discriminator=DiscriminatorConfig(width=8, max_channels=16),
                  augment=True, lr=old.lr / 2)
    train(TrainJob(get_category("building"), new, "geometry", run, data / "content",
                   data / "styles", steps=6, resume=True, preset_given=True))
    after = load_checkpoint(run / "checkpoint.pt")
    assert TrainPreset.from_dict(after["preset"]) == new
    for opt in ("opt_g", "opt_d"):
        assert after["phases"]["geometry"]["training"][opt]["param_groups"][0]["lr"] == new.lr
    geometry = after["phases"]["geometry"]
    assert geometry["step"] == 6
    widths = [v.shape[0] for k, v in geometry["training"]["discriminators"].items()
              if k.endswith("weight")]
    assert widths[:2] == [8, 16]  # the new, wider discriminator
    # the texture phase's discriminators were unchanged, so they were kept
    assert _all_tensors_equal(after["phases"]["texture"], before["phases"]["texture"])
    wider = replace(new, geometry=replace(new.geometry, backbone_channels=(16,)))
    with pytest.raises(CheckpointError, match="geometry networks changed"):
        train(TrainJob(get_category("building"), wider, "geometry", run, data / "content",
                       data / "styles", steps=8, resume=True, preset_given=True))
    assert load_checkpoint(run / "checkpoint.pt")["phases"]["geometry"]["step"] == 6
    # the texture phase then continues on the moved geometry, and says so
    with caplog.at_level("WARNING", logger="shaddr_core.train.trainer"):
        train(TrainJob(get_category("building"), new, "texture", run, data / "content",
                       data / "styles", steps=3, resume=True, preset_given=True))
    assert "geometry phase moved since the texture phase was saved (step 4 -> 6)" in caplog.text
    assert load_checkpoint(run / "checkpoint.pt")["phases"]["texture"]["geometry_step"] == 6


def _all_tensors_equal(a, b) -> bool:
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and torch.equal(a, b)
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_all_tensors_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_all_tensors_equal(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def test_resume_after_a_kill_equals_an_uninterrupted_run(data, tmp_path):
    steps = 12
    cmd = [sys.executable, "-m", "shaddr_core.cli"]
    env = _env(tmp_path)
    whole, broken = tmp_path / "whole", tmp_path / "broken"
    subprocess.run(cmd + _train_args(data, whole, steps), env=env, check=True,
                   capture_output=True, timeout=300)

    proc = subprocess.Popen(cmd + _train_args(data, broken, steps), env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while not (broken / "checkpoint.pt").exists() and time.time() < deadline:
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    killed = load_checkpoint(broken / "checkpoint.pt")
    assert "texture" not in killed["phases"]
    assert 0 < killed["phases"]["geometry"]["step"] < steps  # it died mid-phase
    # a kill while saving leaves the killed writer's temporary file (planted here, as the kill
    # does not always land in a save); the resumed run removes it
    assert all(p.name.endswith(f".{proc.pid}.tmp") for p in broken.glob(".*.tmp"))
    (broken / f".model.pt.{proc.pid}.tmp").write_bytes(b"half a file")

    subprocess.run(cmd + _train_args(data, broken, steps, "--resume"), env=env, check=True,
                   capture_output=True, timeout=300)
    a, b = load_checkpoint(whole / "checkpoint.pt"), load_checkpoint(broken / "checkpoint.pt")
    for phase in ("geometry", "texture"):
        assert a["phases"][phase]["step"] == b["phases"][phase]["step"] == steps
        assert _all_tensors_equal(a["phases"][phase]["models"], b["phases"][phase]["models"])
        assert _all_tensors_equal(a["phases"][phase]["training"],
                                  b["phases"][phase]["training"])
    steps_logged = [int(r.split(",")[0]) for r in
                    (broken / "losses_geometry.csv").read_text().splitlines()[1:]]
    assert steps_logged == list(range(steps))  # no duplicates from the replayed steps
    assert not list(broken.glob(".*.tmp"))


def test_a_packed_run_is_smaller_and_resumes_with_new_generator_optimizers(data, tmp_path,
                                                                         one_thread, caplog,
                                                                         capsys):
    from shaddr_core.train.trainer import TrainJob, train

    preset = replace(PRESETS["smoke"], geometry_steps=4, texture_steps=2, ema=0.9,
                     preview_every=2)
    run, packed = tmp_path / "run", tmp_path / "packed"
    train(TrainJob(get_category("building"), preset, "all", run, data / "content",
                   data / "styles"))
    (packed / "previews").mkdir(parents=True)
    (packed / "previews" / "geometry_000001.png").write_bytes(b"an older pack's")
    for name in ("checkpoint.pt", "model.pt"):  # an older pack, resumed there
        (packed / name).write_bytes(b"an older pack's")
    assert cli_main(["pack", str(run), str(packed)]) == 0
    full, slim = load_checkpoint(run / "checkpoint.pt"), load_checkpoint(packed / "checkpoint.pt")
    assert (packed / "checkpoint.pt").stat().st_size < (run / "checkpoint.pt").stat().st_size
    assert not (packed / "model.pt").exists()
    assert len(list((run / "previews").iterdir())) == 3  # geometry at 2 and 4, texture at 2
    assert sorted(p.name for p in (packed / "previews").iterdir()) == [
        "geometry_000004.png", "texture_000002.png"]
    for name in ("config.json", "losses_geometry.csv", "losses_texture.png"):
        assert (packed / name).read_bytes() == (run / name).read_bytes()
    for phase in ("geometry", "texture"):
        a, b = full["phases"][phase], slim["phases"][phase]
        assert a["step"] == b["step"] and _all_tensors_equal(a["models"], b["models"])
        for key in ("trained", "discriminators"):
            assert _all_tensors_equal(a["training"][key], b["training"][key])
        assert _all_tensors_equal(a["rng"], b["rng"])
        assert b["training"]["opt_g"] is None
        moments = b["training"]["opt_d"]["state"]
        assert moments and all(m["exp_avg"].dtype == m["exp_avg_sq"].dtype == torch.bfloat16
                               for m in moments.values())
        assert all(torch.allclose(m[key].float(), a["training"]["opt_d"]["state"][k][key],
                                  rtol=1e-2, atol=1e-12)
                   for k, m in moments.items() for key in ("exp_avg", "exp_avg_sq"))
    with caplog.at_level("WARNING", logger="shaddr_core.train.phase"):
        train(TrainJob(get_category("building"), preset, "geometry", packed, data / "content",
                       data / "styles", steps=6, resume=True))
    assert "geometry phase: a new generator optimizer" in caplog.text
    assert "new discriminators" not in caplog.text
    resumed = load_checkpoint(packed / "checkpoint.pt")["phases"]["geometry"]
    assert resumed["step"] == 6 and resumed["training"]["opt_g"] is not None
    before = slim["phases"]["geometry"]["training"]["opt_d"]["state"]
    assert all(m["exp_avg"].dtype == torch.float32 and m["step"] > before[k]["step"]
               for k, m in resumed["training"]["opt_d"]["state"].items())
    assert (packed / "model.pt").is_file()
    assert cli_main(["pack", str(packed), str(packed)]) == 1
    assert "another folder than the run's own" in capsys.readouterr().err
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    (shipped / "model.pt").write_bytes((run / "model.pt").read_bytes())
    assert cli_main(["pack", str(run), str(shipped)]) == 1
    assert "a model folder, not a packed run" in capsys.readouterr().err
    assert (shipped / "model.pt").read_bytes() == (run / "model.pt").read_bytes()
    assert cli_main(["pack", str(tmp_path / "nothing"), str(tmp_path / "out")]) == 1
    assert f"{tmp_path / 'nothing' / 'checkpoint.pt'}: no such file" in capsys.readouterr().err


def test_only_the_temporaries_of_writers_that_no_longer_run_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".model.pt.{dead.pid}.tmp"
    live = tmp_path / f".checkpoint.pt.{os.getpid()}.tmp"  # a save in progress
    other = tmp_path / "notes.tmp"
    for p in (stale, live, other):
        p.write_bytes(b"x")
    assert remove_stale_temporaries(tmp_path) == [stale]
    assert not stale.exists() and live.exists() and other.exists()


def test_torchrun_two_processes_on_cpu(data, tmp_path):
    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node",
           "2", "-m", "shaddr_core.cli", *_train_args(data, out, 3)]
    run = subprocess.run(cmd, env=_env(tmp_path), capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    ckpt = load_checkpoint(out / "checkpoint.pt")
    assert ckpt["world_size"] == 2
    assert ckpt["phases"]["geometry"]["step"] == ckpt["phases"]["texture"]["step"] == 3
    assert len(ckpt["phases"]["geometry"]["rng"]) == 2  # one random stream per rank
    assert ckpt["phases"]["geometry"]["rng"][0] != ckpt["phases"]["geometry"]["rng"][1]


def test_contents_of_a_prepared_folder_are_its_train_split(tmp_path):
    from shaddr_core.prepare import content_files, prepare

    folder = prepare("building", tmp_path / "prepared", count=8, progress=False)
    shapes = load_contents(get_category("building"), folder)
    assert len(shapes) == len(content_files(folder, "train")) > 0
    assert all(s.shape == (32, 32, 32) and s.dtype == bool for s in shapes)


def test_random_crops_hold_surface_and_their_masks_are_never_empty(data):
    styles = [prepare_style(_style(p)) for p in range(2)]
    box = np.zeros((8, 8, 8), bool)
    box[2:6, 0:5, 3:7] = True
    sampler = CropSampler(styles, [box], halo=4, crop=5, margin=2, mask_dilation=1,
                          rng=np.random.default_rng(1), device=torch.device("cpu"))
    for _ in range(20):
        c = sampler.content()
        assert c.coarse.shape == (1, 1, 13, 13, 13)
        assert c.coarse_box.any() and not c.coarse_box.all()  # the crop cuts the surface
        assert c.mask_half.sum() > 0 and c.mask_fine.sum() > 0
        s = sampler.style(1)
        assert s.target_fine.shape == (1, 1, 40, 40, 40) and s.colors.shape == (1, 3, 40, 40, 40)
        assert s.target_half.shape == (1, 1, 20, 20, 20)


def test_style_crops_come_from_any_of_a_styles_exemplars():
    styles = [prepare_style(_style(p)) for p in range(2)]
    box = np.zeros((8, 8, 8), bool)
    box[2:6, 0:5, 3:7] = True

    def sampler(alternatives):
        return CropSampler(styles, [box], halo=4, crop=None, margin=2, mask_dilation=1,
                           rng=np.random.default_rng(3), device=torch.device("cpu"),
                           alternatives=alternatives)

    # Style 0's other exemplar is style 1's shape, which has ledges where style 0 has holes.
    mixed = sampler([[styles[1]], []])
    seen = {bool(torch.equal(mixed.style(0).target_fine,
                             torch.from_numpy(styles[1].target_fine)[None, None]))
            for _ in range(12)}
    assert seen == {True, False}
    crops = [mixed.style(0) for _ in range(12)]
    assert {c.exemplar for c in crops} == {0, 1}
    assert all(torch.equal(c.target_fine, torch.from_numpy(styles[c.exemplar].target_fine)
                           [None, None]) for c in crops)  # style 0's exemplar 1 is styles[1]
    assert all(torch.equal(mixed.style(1).target_fine,
                           torch.from_numpy(styles[1].target_fine)[None, None])
               for _ in range(4))
    # Whole-shape crops draw no random numbers, and nor does a style with one exemplar, so
    # runs without alternatives keep their random stream (and resume exactly).
    plain = sampler(None)
    before = plain.rng.bit_generator.state
    plain.style(0)
    assert plain.rng.bit_generator.state == before
    before = mixed.rng.bit_generator.state
    mixed.style(0)
    assert mixed.rng.bit_generator.state != before  # it drew which exemplar
    before = mixed.rng.bit_generator.state  # (whole-shape crops, no augmentation: no draws)
    assert all(torch.equal(mixed.style(0, extras=False).target_fine,
                           torch.from_numpy(styles[0].target_fine)[None, None])
               for _ in range(6))
    assert mixed.rng.bit_generator.state == before  # the bundled exemplar alone: no draw
    with pytest.raises(GridError, match="one list per style"):
        sampler([[]])


def _whole_sampler(**kw) -> CropSampler:
    styles = [prepare_style(_style(p)) for p in range(2)]
    box = np.zeros((8, 8, 8), bool)
    box[2:6, 0:5, 3:7] = True
    return CropSampler(styles, [box], halo=4, crop=None, margin=2, mask_dilation=1,
                       rng=np.random.default_rng(5), device=torch.device("cpu"),
                       alternatives=[[styles[1]], []], **kw)


def test_whole_shape_style_crops_are_built_once_with_the_same_draws(monkeypatch):
    from shaddr_core.train import data

    kept = _whole_sampler()
    crops = [(i, kept.style(i)) for i in (0, 1, 0, 0, 1, 0, 0, 0)]
    assert len({id(c) for _, c in crops}) == 3  # style 0 from either exemplar, style 1
    monkeypatch.setattr(data, "WHOLE_CACHE_BYTES", 0)
    rebuilt = _whole_sampler()
    for i, c in crops:
        fresh = rebuilt.style(i)
        assert fresh is not rebuilt.style(i, extras=False)  # nothing kept
        assert fresh.exemplar == c.exemplar
        for name in ("coarse", "mask_fine", "mask_half", "target_fine", "target_half",
                     "colors", "style"):
            assert torch.equal(getattr(fresh, name), getattr(c, name)), name
    assert rebuilt.rng.bit_generator.state == kept.rng.bit_generator.state


def test_style_crops_leave_out_colours_where_the_phase_reads_none():
    with_colors, without = _whole_sampler(), _whole_sampler(colors=False)
    a, b = with_colors.style(1), without.style(1)
    assert a.colors.shape == (1, 3, *a.target_fine.shape[2:]) and b.colors is None
    assert torch.equal(a.target_fine, b.target_fine) and torch.equal(a.mask_fine, b.mask_fine)
    augmented = CropSampler(with_colors.styles, with_colors.contents, halo=4, crop=5, margin=2,
                            mask_dilation=1, rng=np.random.default_rng(1),
                            device=torch.device("cpu"), augment=True, colors=False)
    assert augmented.style(0).colors is None and augmented.style(0).target_fine is not None


def _arrays_equal(a, b) -> bool:
    """Two StyleData alike in every array."""
    return all(getattr(a, f).shape == getattr(b, f).shape
               and np.array_equal(getattr(a, f), getattr(b, f))
               for f in ("coarse", "occupancy", "colors", "target_fine", "target_half"))


def test_extra_exemplars_are_train_massings_built_in_each_procedural_style(tmp_path, caplog):
    from shaddr_core import content
    from shaddr_core.prepare import load_index, prepare
    from shaddr_core.train.data import extra_exemplars

    folder = prepare("building", tmp_path / "prepared", count=40, progress=False)
    box = _style(0)

    def library(name: str, style: str | None) -> StyleShape:
        meta = {"generator": "shaddr_core.procedural", "style": style} if style else {}
        return StyleShape(name, box.occupancy, box.colors, meta)

    # An imported shape named like a bundled style is no procedural style: it gets none.
    styles = [library("cabin", "cabin"), library("tudor", None), library("mine", "tudor")]
    extras = extra_exemplars(styles, folder, 1, margin=2, resolution=64, progress=False)
    assert [len(e) for e in extras] == [1, 0, 1]
    assert "'tudor' is no bundled procedural style" in caplog.text
    train = sorted(e["massing"] for e in load_index(folder)["items"]
                   if e["split"] == "train" and e["rotation"] == 0)
    want = content.ground_truth(content.content_item(0, 4 * train[0]), "tudor", 64)
    np.testing.assert_array_equal(extras[2][0].occupancy,  # every style: the first train massing
                                  prepare_style(want).occupancy)
    other = content.ground_truth(content.content_item(0, 4 * train[0]), "cabin", 64)
    np.testing.assert_array_equal(extras[0][0].occupancy, prepare_style(other).occupancy)
    assert extra_exemplars(styles[:1], tmp_path / "nowhere", 0, 2, 64) == [[]]
    with pytest.raises(VoxelFileError, match="prepare"):
        extra_exemplars(styles[:1], tmp_path / "nowhere", 1, 2, 64)
    with pytest.raises(VoxelFileError, match="train massings"):
        extra_exemplars(styles, folder, len(train) + 1, 2, 64)
    # two worker processes build the same shapes, in the same order
    two = extra_exemplars(styles, folder, 2, margin=2, resolution=64, progress=False, workers=2)
    assert [len(e) for e in two] == [2, 0, 2]
    assert _arrays_equal(two[2][0], extras[2][0]) and _arrays_equal(two[0][0], extras[0][0])
    assert not _arrays_equal(two[0][0], two[0][1])  # two massings


def test_the_multi_exemplar_presets_change_nothing_but_the_exemplars():
    assert PRESETS["cpu-multi"].extra_exemplars == 2 and PRESETS["cpu"].extra_exemplars == 0
    assert replace(PRESETS["cpu-multi"], name="cpu", extra_exemplars=0) == PRESETS["cpu"]
    assert not PRESETS["cpu-multi-single"].multiresolution
    assert replace(PRESETS["cpu-multi-recon"], name="cpu-multi",
                   extra_adversarial=True) == PRESETS["cpu-multi"]
    assert replace(PRESETS["cpu-multi-recon-fine"], name="cpu-multi-recon",
                   extra_half_recon=True) == PRESETS["cpu-multi-recon"]
    assert replace(PRESETS["cpu-multi-recon-single"], name="cpu-multi-recon",
                   multiresolution=True) == PRESETS["cpu-multi-recon"]
    old = {k: v for k, v in PRESETS["cpu"].to_dict().items()
           if k not in ("extra_exemplars", "extra_adversarial", "extra_half_recon")}
    assert TrainPreset.from_dict(old) == PRESETS["cpu"]  # checkpoints from before the field
    session8 = {k: v for k, v in PRESETS["cpu-multi"].to_dict().items()
                if k != "extra_adversarial"}  # a cpu-multi run from before extra_adversarial
    assert TrainPreset.from_dict(session8) == PRESETS["cpu-multi"]
    assert TrainPreset.from_dict(session8).extra_adversarial


def test_the_wide_recipe_is_the_shipped_recipe_on_the_wide_backbone():
    wide = PRESETS["cpu-wide-multi-recon-abx8-ema"]
    assert wide.geometry == PRESETS["cpu-wide"].geometry
    assert wide.geometry.dilations == (2, 2)
    assert replace(wide, name="cpu-multi-recon-abx8-ema",
                   geometry=PRESETS["cpu"].geometry) == PRESETS["cpu-multi-recon-abx8-ema"]
    assert replace(PRESETS["cpu-wide-multi-recon-abx8-ema-single"],
                   name=wide.name, multiresolution=True) == wide


def test_the_coarse2x_recipe_is_the_shipped_recipe_with_a_wider_coarse_half():
    shipped = PRESETS["cpu-multi-recon-abx8-ema"]
    broad = PRESETS["cpu-multi-recon-abx8-ema-coarse2x"]
    assert widening_problem(shipped.geometry, broad.geometry) is None
    assert broad.geometry.backbone_channels == (64, 256)
    assert broad.geometry.head_channels[0] == (128, 64)
    assert broad.geometry.head_channels[1:] == shipped.geometry.head_channels[1:]
    assert replace(broad, name=shipped.name, geometry=shipped.geometry) == shipped
    assert replace(PRESETS["cpu-multi-recon-abx8-ema-coarse2x-single"], name=broad.name,
                   multiresolution=True) == broad


def test_the_recipe_is_the_shipped_model_in_one_run():
    shipped = TrainPreset.from_dict(json.loads(
        (REPO / "checkpoints" / "building" / "config.json").read_text())["preset"])
    one = PRESETS["cpu-recipe"]
    assert one.geometry == PRESETS["cpu-multi-recon-abx8-ema"].geometry
    assert replace(one, name=shipped.name, geometry_steps=shipped.geometry_steps,
                   texture_steps=shipped.texture_steps) == shipped
    assert replace(PRESETS["cpu-recipe-single"], name=one.name, multiresolution=True) == one
    wide = PRESETS["cpu-backbone2x-height"]
    assert widening_problem(one.geometry, replace(wide.geometry, height_period=0)) is None
    assert replace(wide, name=one.name, geometry=one.geometry) == one
    assert wide.geometry == replace(one.geometry, backbone_channels=(64, 256), height_period=3)
    assert replace(PRESETS["cpu-backbone2x-height-single"], name=wide.name,
                   multiresolution=True) == wide


def _orientations(grid: np.ndarray) -> list[np.ndarray]:
    return [orient([grid], t, m)[0] for t in range(4) for m in (False, True)]


def test_a_procedural_style_is_coarsened_to_its_massing_not_its_relief():
    from shaddr_core.procedural.build import build
    from shaddr_core.procedural.catalog import EXEMPLARS, STYLES
    from shaddr_core.procedural.massing import envelope

    shape = build(EXEMPLARS["georgian"], STYLES["georgian"], 128)
    pooled = downsample_max(shape.occupancy, 8)
    plain = downsample_max(envelope(EXEMPLARS["georgian"], 128), 8)
    coarse = style_coarse(shape)
    assert np.array_equal(coarse, plain)
    # sills, cornices and eaves stand out of the massing: pooled, they add cells around it
    assert np.all(pooled[coarse]) and pooled.sum() > coarse.sum()
    data = prepare_style(shape)
    assert data.coarse.sum() == coarse.sum()
    assert data.occupancy.shape == tuple(8 * n for n in data.coarse.shape)
    other = StyleShape("scan", shape.occupancy, shape.colors)  # no massing: max-pooled
    assert np.array_equal(style_coarse(other), pooled)
    broken = StyleShape("broken", shape.occupancy, shape.colors,
                        {**shape.meta, "massing": {"parts": [{"x0": 1}]}})
    with pytest.raises(GridError, match="'broken': its massing cannot be rebuilt"):
        style_coarse(broken)


def test_orient_turns_about_the_vertical_and_commutes_with_upsampling():
    grid = np.zeros((3, 4, 3), bool)
    grid[0, 0, 0] = grid[1, 3, 0] = grid[2, 1, 1] = True  # no symmetry at all
    shapes = _orientations(grid)
    assert all(g.shape == (3, 4, 3) and g[:, 3].sum() == 1 for g in shapes)  # y stays up
    assert len({g.tobytes() for g in shapes}) == 8
    fine = grid.repeat(8, 0).repeat(8, 1).repeat(8, 2)
    for t in range(4):
        coarse, up = orient([grid, fine], t, True)
        assert np.array_equal(up, coarse.repeat(8, 0).repeat(8, 1).repeat(8, 2))


@pytest.mark.parametrize("symmetric,crop", [(False, 5), (True, 5), (False, None)])
def test_augmented_style_crops_are_the_plain_crops_in_one_orientation(symmetric, crop):
    rng = np.random.default_rng(0)
    occ = np.zeros((K, K, K), bool)
    occ[8:56, 0:40, 16:48] = rng.random((48, 40, 32)) < 0.7  # no symmetry to confuse
    style = prepare_style(StyleShape("noise", occ, rng.integers(0, 255, (K, K, K, 3), np.uint8)))
    kw = dict(halo=4, crop=crop, margin=2, mask_dilation=1, device=torch.device("cpu"),
              symmetric=symmetric)

    def grids(c):
        out = [c.coarse[0, 0], c.target_fine[0, 0], c.target_half[0, 0],
               c.colors[0].permute(1, 2, 3, 0)]
        if crop is not None:  # masks of cubes (whole shapes resize theirs unevenly)
            out += [c.mask_fine[0, 0], c.mask_half[0, 0]]
        return [g.numpy() for g in out] + [c.coarse_box]

    seen = set()
    for seed in range(12):
        plain, aug = (grids(CropSampler([style], [occ[::8, ::8, ::8]],
                                        rng=np.random.default_rng(seed), augment=augment,
                                        **kw).style(0)) for augment in (False, True))
        match = [(t, m) for t in range(4) for m in (False, True)
                 if all(np.array_equal(a, b) for a, b in zip(orient(plain, t, m), aug,
                                                             strict=True))]
        assert len(match) == 1, "the augmented crop is not one orientation of the plain one"
        seen.add(match[0])
    assert len(seen) > (1 if symmetric else 4)
    if symmetric:  # quarter turns would move the crop off the generated z half
        assert {t for t, _ in seen} == {0}


def test_symmetric_whole_shape_crops_start_at_the_mirror_plane(data):
    styles = [prepare_style(_style(0))]
    box = np.zeros((8, 8, 8), bool)
    box[1:7, 1:7, 1:7] = True
    kw = dict(halo=4, crop=None, margin=2, mask_dilation=1, rng=np.random.default_rng(0),
              device=torch.device("cpu"))
    whole = CropSampler(styles, [box], **kw).content(0).coarse_box
    half = CropSampler(styles, [box], symmetric=True, **kw).content(0).coarse_box
    assert whole.shape == (10, 10, 10)
    assert half.shape == (10, 10, 7)  # z from the middle (4) minus the margin
    assert np.array_equal(half, whole[:, :, 3:])


def test_shares_are_disjoint_and_complete():
    parts = [share(7, r, 3) for r in range(3)]
    assert sorted(sum(parts, [])) == list(range(7))
    assert all(parts)


def test_missing_data_is_a_clear_error(data, tmp_path, capsys):
    empty = tmp_path / "nothing"
    with pytest.raises(VoxelFileError, match="no content shapes"):
        train_command("building", "geometry", "smoke", 1, tmp_path / "o", False, "cpu",
                      empty, data / "styles")
    with pytest.raises(VoxelFileError, match="no style shapes"):
        train_command("building", "geometry", "smoke", 1, tmp_path / "o", False, "cpu",
                      data / "content", empty)
    code = cli_main(["train", "--category", "building", "--data", str(empty), "--styles",
                     str(data / "styles"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "prepare" in err


def test_override_preset_replaces_fields_and_names_bad_ones():
    cpu = PRESETS["cpu"]
    p = override_preset(cpu, ["geometry_beta=40", "warmup_steps=0", "geometry.dilations=(2, 2)",
                              "geometry.head_channels=[[64, 32], [32, 16], [16, 8]]",
                              "texture_recon=l1", "texture_recon_geometry='truth'"])
    assert (p.texture_recon, p.texture_recon_geometry) == ("l1", "truth")  # bare or quoted
    assert p.geometry_beta == 40.0 and isinstance(p.geometry_beta, float)
    assert p.warmup_steps == 0 and p.name == "cpu"
    assert p.geometry.dilations == (2, 2) and p.geometry.head_channels[2] == (16, 8)
    assert p.texture == cpu.texture and p.lr == cpu.lr
    assert TrainPreset.from_dict(p.to_dict()) == p  # what the checkpoint stores
    with pytest.raises(ValueError, match="texture_recon_geometry: 'mesh'"):
        replace(cpu, texture_recon_geometry="mesh")  # a preset is checked when it is made
    with pytest.raises(ValueError, match="texture_palette: -1 is below 0"):
        replace(cpu, texture_palette=-1)
    for bad, match in (("nope=1", "no such preset field"), ("warmup_steps=1.5", "expected int"),
                       ("augment=1", "expected bool"), ("lr", "FIELD=VALUE"),
                       ("geometry=1", "one of its fields"), ("geometry.nope=1", "no field"),
                       ("geometry.dilations=(2,)", "equal length"), ("ema=x", "literal"),
                       ("texture_recon_geometry=turth", "'generated', 'truth'"),
                       ("texture_recon=l3", "^--set texture_recon: 'l3' is not one of")):
        with pytest.raises(ValueError, match=match) as error:
            override_preset(cpu, [bad])
        assert str(error.value).count("--set") == 1


def test_train_set_is_stored_in_the_run_and_kept_on_resume(data, tmp_path, one_thread, capsys):
    out = tmp_path / "run"
    assert cli_main(_train_args(data, out, 3, "--phase", "geometry",
                                "--set", "warmup_steps=1000")) == 0
    assert load_checkpoint(out / "checkpoint.pt")["preset"]["warmup_steps"] == 1000
    resume = [a for a in _train_args(data, out, 5, "--phase", "geometry", "--resume")
              if a not in ("--preset", "smoke")]
    assert cli_main(resume) == 0
    rows = (out / "losses_geometry.csv").read_text().splitlines()
    header = rows[0].split(",")
    d = [r.split(",")[header.index("d")] for r in rows[1:]]
    assert len(d) == 5 and all(v == "nan" for v in d)  # reconstruction alone, all 5 steps
    capsys.readouterr()
    code = cli_main(_train_args(data, tmp_path / "o", 1, "--set", "geometry.nope=1"))
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "geometry.nope" in err


def test_resume_and_texture_need_a_checkpoint(data, tmp_path):
    with pytest.raises(CheckpointError, match="nothing to resume"):
        train_command("building", "all", "smoke", 1, tmp_path / "o", True, "cpu",
                      data / "content", data / "styles")
    with pytest.raises(CheckpointError, match="geometry"):
        train_command("building", "texture", "smoke", 1, tmp_path / "o", False, "cpu",
                      data / "content", data / "styles")


def test_checkpoint_files_are_checked(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_checkpoint(bad)
    atomic_save({"format": "something-else", "version": 1}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="expected"):
        load_model(tmp_path / "other.pt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.pt", "other.pt"]


def test_presets_round_trip_through_a_dict():
    for preset in PRESETS.values():
        assert TrainPreset.from_dict(preset.to_dict()) == preset
    # a preset saved before the height input and the geometry features existed reads as one
    # without them
    old = PRESETS["cpu-multi-recon-abx8-ema"].to_dict()
    for net in ("geometry", "texture"):
        del old[net]["height_period"], old[net]["geometry_features"]
    assert TrainPreset.from_dict(old) == PRESETS["cpu-multi-recon-abx8-ema"]


def test_init_fine_tunes_a_run_under_a_preset_with_the_same_weight_shapes(data, tmp_path,
                                                                          one_thread):
    from shaddr_core.train.trainer import TrainJob, train

    old = replace(PRESETS["smoke"], geometry_steps=4, texture_steps=2)
    src = tmp_path / "src"
    train(TrainJob(get_category("building"), old, "all", src, data / "content", data / "styles"))
    before = load_checkpoint(src / "checkpoint.pt")
    wide = replace(old, name="smoke-wide", geometry=replace(old.geometry, dilations=(2,)))
    new = tmp_path / "new"
    train(TrainJob(get_category("building"), wide, "geometry", new, data / "content",
                   data / "styles", steps=6, init=src))
    after = load_checkpoint(new / "checkpoint.pt")
    assert TrainPreset.from_dict(after["preset"]) == wide
    assert after["phases"]["geometry"]["step"] == 6
    # the texture phase came along untouched, and the loss log goes on from the source's
    assert _all_tensors_equal(after["phases"]["texture"], before["phases"]["texture"])
    steps = [r.split(",")[0] for r in (new / "losses_geometry.csv").read_text().splitlines()]
    assert steps[1:] == [str(s) for s in range(6)]
    model = load_model(new / "model.pt")
    assert model.geometry.halo == GeometryGenerator(wide.geometry).halo
    assert model.geometry.halo > GeometryGenerator(old.geometry).halo
    # the source run is left as it was
    assert load_checkpoint(src / "checkpoint.pt")["phases"]["geometry"]["step"] == 4

    other = replace(old, geometry=replace(old.geometry, backbone_channels=(4,)))
    with pytest.raises(CheckpointError, match="weights do not fit .* no layer may get narrower"):
        train(TrainJob(get_category("building"), other, "geometry", tmp_path / "bad",
                       data / "content", data / "styles", steps=6, init=src))
    assert not (tmp_path / "bad" / "checkpoint.pt").exists()
    with pytest.raises(ShaddrError, match="cannot resume"):
        train(TrainJob(get_category("building"), wide, "geometry", new, data / "content",
                       data / "styles", steps=8, resume=True, init=src))


def _init_at_rate_zero(data: Path, tmp_path: Path, old: TrainPreset, new: TrainPreset,
                       phase: str, steps: int) -> tuple[Path, dict, object]:
    """A run of ``old`` (both phases) in ``src``, then a run of ``new`` from it (``--init``) to
    ``steps`` at learning rate 0 with no average, training ``phase`` (``new``'s other phase is
    past ``steps``). Returns ``src``, its trained weights of ``phase`` and the new run's model."""
    from shaddr_core.train.trainer import TrainJob, train

    cat = get_category("building")
    src = tmp_path / "src"
    train(TrainJob(cat, old, "all", src, data / "content", data / "styles"))
    still = tmp_path / "still"
    train(TrainJob(cat, replace(new, lr=0.0, ema=0.0), "all" if phase == "texture" else phase,
                   still, data / "content", data / "styles", steps=steps, init=src))
    trained = load_checkpoint(src / "checkpoint.pt")["phases"][phase]["training"]["trained"]
    return src, trained, load_model(still / "model.pt")


def test_init_adds_a_height_input_that_starts_from_the_same_outputs(data, tmp_path, one_thread):
    from shaddr_core.train.trainer import TrainJob, train

    cat = get_category("building")
    old = replace(PRESETS["smoke"], name="smoke-ema", ema=0.9, geometry_steps=4, texture_steps=2)
    tall = replace(old, name="smoke-height", geometry=replace(old.geometry, height_period=3))
    # one iteration at learning rate 0, no average: the trained weights with a zero input
    src, trained, still = _init_at_rate_zero(data, tmp_path, old, tall, "geometry", 5)
    before = GeometryGenerator(old.geometry)
    before.load_state_dict(trained["geometry_generator"])
    after = still.geometry
    first = after.state_dict()["backbone_layers.0.conv.weight"]
    assert first.shape[1] == 4 and not first[:, 1:].any()
    crops, _ = _whole_style_crops(data, after.halo)
    assert [c.level for c in crops] == [-2 - after.halo] * 2  # standing on row 0, margin 2
    codes = trained["geometry_codes"]["table"]
    with torch.no_grad():
        for c in crops:
            code = codes[c.style]
            for row in (c.level, c.level + 1):  # any row: the new input has no weight yet
                torch.testing.assert_close(after(c.coarse, code, level=row)["fine"],
                                           before(c.coarse, code)["fine"])

    # training goes on from the widened weights, average and optimizer, and uses the input
    new = tmp_path / "new"
    train(TrainJob(cat, tall, "geometry", new, data / "content", data / "styles", steps=8,
                   init=src))
    model = load_model(new / "model.pt")
    assert model.geometry.cfg.height_period == 3
    assert model.geometry.state_dict()["backbone_layers.0.conv.weight"][:, 1:].abs().sum() > 0
    c = crops[0]
    code = model.geometry_codes[c.style]
    with torch.no_grad():
        a, b = (model.geometry(c.coarse, code, level=r)["fine"] for r in (c.level, c.level + 1))
    assert (a - b).abs().max() > 0
    # the texture phase runs the frozen geometry with its height input
    train(TrainJob(cat, tall, "texture", new, data / "content", data / "styles", steps=3,
                   resume=True))
    assert load_checkpoint(new / "checkpoint.pt")["phases"]["texture"]["step"] == 3


def test_init_lets_the_texture_generator_read_the_geometry_from_the_same_colours(
        data, tmp_path, one_thread):
    from shaddr_core.train.trainer import TrainJob, train

    cat = get_category("building")
    # the geometry phase past the runs' steps: --phase all goes on with the texture alone
    old = replace(PRESETS["smoke"], name="smoke-ema", ema=0.9, geometry_steps=8, texture_steps=2)
    # the reconstruction on the exemplars' own geometry: colours with a gradient, even where
    # 8 iterations of geometry show no surface yet
    guided = replace(old, name="smoke-guided", texture=replace(old.texture, geometry_features=8),
                     texture_recon_geometry="truth")
    # one iteration at learning rate 0, no average: the trained weights, zero on the features
    src, phase, model = _init_at_rate_zero(data, tmp_path, old, guided, "texture", 3)
    before = TextureGenerator(old.texture)
    before.load_state_dict(phase["texture_generator"])
    after = model.texture
    key = f"head_layers.{after.guide_layer}.conv.weight"
    assert after.state_dict()[key].shape[1] == 16 and not after.state_dict()[key][:, 8:].any()
    geometry, gcodes = model.geometry, model.geometry_codes
    crops, _ = _whole_style_crops(data, geometry.halo)
    tcodes = phase["texture_codes"]["table"]
    cut = geometry.halo - after.halo

    def colors(net, c, guide):
        x = c.coarse[:, :, cut:-cut, cut:-cut, cut:-cut] if cut else c.coarse
        return net(x, gcodes[c.style], tcodes[c.style], guide=guide)["half"]

    with torch.no_grad():
        guides = [after.align_guide(geometry, geometry.to_x4(c.coarse, gcodes[c.style])[1])
                  for c in crops]
        for c, guide in zip(crops, guides, strict=True):
            torch.testing.assert_close(colors(after, c, guide), colors(before, c, None))

    # training goes on from there and puts weight on the features
    new = tmp_path / "new"
    train(TrainJob(cat, guided, "all", new, data / "content", data / "styles", steps=6,
                   init=src))
    trained = load_model(new / "model.pt").texture
    assert trained.cfg.geometry_features == 8
    assert trained.state_dict()[key][:, 8:].abs().sum() > 0
    with torch.no_grad():
        c, guide = crops[0], guides[0]
        assert (colors(trained, c, guide) - colors(trained, c, torch.zeros_like(guide))
                ).abs().max() > 0

    # opened under a preset without the input, it is refused, and the error names the --set
    with pytest.raises(CheckpointError, match=r"pass --set texture\.geometry_features=8$"):
        train(TrainJob(cat, old, "all", tmp_path / "dropped", data / "content",
                       data / "styles", steps=7, init=new))


def test_init_widens_a_runs_generator_from_about_the_same_outputs(data, tmp_path, one_thread,
                                                                  caplog):
    from shaddr_core.train.trainer import WIDEN_NOISE, TrainJob, train
    from shaddr_core.train.widen import widen_state

    cat = get_category("building")
    old = replace(PRESETS["smoke"], name="smoke-ema", ema=0.9, geometry_steps=4, texture_steps=2)
    src = tmp_path / "src"
    train(TrainJob(cat, old, "all", src, data / "content", data / "styles"))
    wide = replace(old, name="smoke-broad", geometry=replace(
        old.geometry, backbone_channels=(12,), head_channels=((16, 8), (8, 8), (4, 4))))

    # at learning rate 0 the run keeps the widened trained weights: those of the source
    still = tmp_path / "still"
    with caplog.at_level("INFO"):
        train(TrainJob(cat, replace(wide, lr=0.0, ema=0.0), "geometry", still, data / "content",
                       data / "styles", steps=5, init=src))
    assert "generator widened from backbone (8,)" in caplog.text
    assert "a new generator optimizer" in caplog.text
    source = load_checkpoint(src / "checkpoint.pt")["phases"]["geometry"]
    trained = source["training"]["trained"]["geometry_generator"]
    kept = load_checkpoint(still / "checkpoint.pt")["phases"]["geometry"]
    expected = widen_state(trained, old.geometry, wide.geometry, WIDEN_NOISE, wide.seed)
    assert _all_tensors_equal(kept["models"]["geometry_generator"], expected)  # no average
    before = GeometryGenerator(old.geometry)
    before.load_state_dict(trained)
    after = load_model(still / "model.pt").geometry
    assert after.cfg == wide.geometry
    crops, _ = _whole_style_crops(data, after.halo)
    codes = source["training"]["trained"]["geometry_codes"]["table"]
    with torch.no_grad():
        for c in crops:
            a = before(c.coarse, codes[c.style])["fine"]
            b = after(c.coarse, codes[c.style])["fine"]
            assert 0 < (a - b).abs().mean() < 0.05 * a.abs().mean()

    # training goes on from the widened run, with a new generator optimizer that fits it
    new = tmp_path / "new"
    train(TrainJob(cat, wide, "geometry", new, data / "content", data / "styles", steps=7,
                   init=src))
    ckpt = load_checkpoint(new / "checkpoint.pt")
    assert ckpt["phases"]["geometry"]["step"] == 7
    model = load_model(new / "model.pt")
    assert model.geometry.cfg == wide.geometry
    assert model.texture is not None  # the texture phase came along


def test_init_from_a_model_file_brings_its_generators_with_new_discriminators(
        data, tmp_path, one_thread, caplog):
    import shutil

    from shaddr_core.train.checkpoint import NEW_TRAINING
    from shaddr_core.train.trainer import TrainJob, train

    preset = replace(PRESETS["smoke"], geometry_steps=4, texture_steps=2)
    src = tmp_path / "src"
    train(TrainJob(get_category("building"), preset, "all", src, data / "content",
                   data / "styles"))
    trained = load_checkpoint(src / "checkpoint.pt")

    # a shipped folder: the geometry phase's full state, the texture generator only in model.pt
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    shutil.copy(src / "model.pt", shipped / "model.pt")
    geometry_only = dict(trained, phases={"geometry": trained["phases"]["geometry"]})
    atomic_save(geometry_only, shipped / "checkpoint.pt")
    run = tmp_path / "run"
    with caplog.at_level("INFO", logger="shaddr_core.train.trainer"):
        train(TrainJob(get_category("building"), preset, "geometry", run, data / "content",
                       data / "styles", steps=6, init=shipped))
    assert f"texture phase: its generator from {shipped / 'model.pt'}" in caplog.text
    after = load_checkpoint(run / "checkpoint.pt")
    assert after["phases"]["geometry"]["step"] == 6
    texture = after["phases"]["texture"]
    assert texture["step"] == 2 and texture["training"] == NEW_TRAINING
    assert _all_tensors_equal(texture["models"], trained["phases"]["texture"]["models"])
    assert load_model(run / "model.pt").texture is not None  # scored with colours at once
    caplog.clear()
    with caplog.at_level("WARNING"):
        train(TrainJob(get_category("building"), preset, "texture", run, data / "content",
                       data / "styles", steps=4, resume=True))
    assert "texture phase: a new generator optimizer" in caplog.text
    assert "texture phase: new discriminators" in caplog.text
    resumed = load_checkpoint(run / "checkpoint.pt")["phases"]["texture"]
    assert resumed["step"] == 4 and resumed["training"]["discriminators"] is not None

    # with every phase at its target already, the new run holds the state it starts from
    as_is = tmp_path / "as-is"
    train(TrainJob(get_category("building"), preset, "all", as_is, data / "content",
                   data / "styles", steps=2, init=shipped))
    copied = load_checkpoint(as_is / "checkpoint.pt")
    assert {k: v["step"] for k, v in copied["phases"].items()} == {"geometry": 4, "texture": 2}
    assert _all_tensors_equal(copied["phases"]["geometry"], trained["phases"]["geometry"])
    assert load_model(as_is / "model.pt").texture is not None
    train(TrainJob(get_category("building"), preset, "texture", as_is, data / "content",
                   data / "styles", steps=3, resume=True))
    assert load_checkpoint(as_is / "checkpoint.pt")["phases"]["texture"]["step"] == 3

    # a folder with the model file alone (the shipped ablation): both generators
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(src / "model.pt", bare / "model.pt")
    train(TrainJob(get_category("building"), preset, "geometry", tmp_path / "from-bare",
                   data / "content", data / "styles", steps=5, init=bare))
    started = load_checkpoint(tmp_path / "from-bare" / "checkpoint.pt")
    assert started["phases"]["geometry"]["step"] == 5
    assert started["phases"]["geometry"]["training"]["discriminators"] is not None
    assert _all_tensors_equal(started["phases"]["texture"]["models"],
                              trained["phases"]["texture"]["models"])

    # --fresh texture: the trained geometry with a new texture generator (its first steps)
    caplog.clear()
    with caplog.at_level("INFO", logger="shaddr_core.train.trainer"):
        train(TrainJob(get_category("building"), preset, "all", tmp_path / "fresh",
                       data / "content", data / "styles", steps=4, init=shipped,
                       fresh=("texture",)))
    assert f"texture phase: starts anew (--fresh), not from {shipped}" in caplog.text
    renewed = load_checkpoint(tmp_path / "fresh" / "checkpoint.pt")["phases"]
    assert renewed["texture"]["step"] == 4
    # its optimizer took 4 iterations' updates, twice the 2 of the source run's texture phase
    # (a generator carried along from step 2 would have a new optimizer with 2 as well)
    def adam_steps(phase: dict) -> float:
        return float(phase["training"]["opt_g"]["state"][0]["step"])

    assert adam_steps(renewed["texture"]) == 2 * adam_steps(trained["phases"]["texture"])
    assert not _all_tensors_equal(renewed["texture"]["models"],
                                  trained["phases"]["texture"]["models"])
    assert _all_tensors_equal(renewed["geometry"], trained["phases"]["geometry"])
    with pytest.raises(ShaddrError, match="--fresh geometry texture leaves nothing of"):
        train(TrainJob(get_category("building"), preset, "all", tmp_path / "none",
                       data / "content", data / "styles", steps=4, init=shipped,
                       fresh=("geometry", "texture")))
    with pytest.raises(ShaddrError, match="--fresh needs --init"):
        train(TrainJob(get_category("building"), preset, "all", tmp_path / "no-init",
                       data / "content", data / "styles", steps=4, fresh=("texture",)))

    (tmp_path / "broken.pt").write_bytes((src / "model.pt").read_bytes()[:2000])
    with pytest.raises(CheckpointError, match="broken.pt.*truncated or corrupt"):
        train(TrainJob(get_category("building"), preset, "geometry", tmp_path / "x",
                       data / "content", data / "styles", steps=5, init=tmp_path / "broken.pt"))


def _recording_sampler(alternatives: bool = False) -> tuple[CropSampler, list[tuple[int, bool]]]:
    """A sampler of the two test styles that records each style crop's (index, extras); with
    ``alternatives``, each style has the other's shape as an extra exemplar."""
    styles = [prepare_style(_style(p)) for p in range(2)]
    calls: list[tuple[int, bool]] = []

    class Recording(CropSampler):
        def style(self, index, extras=True):
            calls.append((index, extras))
            return super().style(index, extras)

    sampler = Recording(styles, [s.coarse for s in styles], halo=3, crop=5, margin=2,
                        mask_dilation=1, rng=np.random.default_rng(0),
                        device=torch.device("cpu"),
                        alternatives=[[styles[1]], [styles[0]]] if alternatives else None)
    return sampler, calls


@pytest.mark.parametrize("adversarial", [False, True])
@pytest.mark.parametrize("phase_name", ["geometry", "texture"])
def test_extra_adversarial_decides_whether_the_discriminators_see_the_extras(
        phase_name, adversarial, one_thread):
    from shaddr_core.train.ddp import Dist
    from shaddr_core.train.geometry import GeometryPhase
    from shaddr_core.train.texture import TexturePhase

    sampler, calls = _recording_sampler(alternatives=True)
    preset = replace(PRESETS["smoke"], extra_adversarial=adversarial, warmup_steps=0)
    d, category = Dist(0, 1, torch.device("cpu")), get_category("building")
    geometry = GeometryPhase(preset, category, 2, d)
    phase = geometry if phase_name == "geometry" else TexturePhase(
        preset, category, 2, d, geometry.models_state())
    sampler.halo = phase.halo
    n = preset.recon_steps_at(0)
    phase.step(0, sampler)
    # the real patch, then the reconstruction pairs
    assert [extras for _, extras in calls] == [adversarial] + [True] * n


@pytest.mark.parametrize("half", [True, False], ids=["extras-k2", "extras-k-only"])
def test_ddp_trains_extras_whose_k2_term_is_left_out(half, one_thread, tmp_path):
    """``extra_half_recon`` False leaves ``to_half`` out of an extra's reconstruction update;
    DDP must be told, or the next update fails ("Expected to have finished reduction")."""
    import torch.distributed as dist
    from torch.nn.parallel import DistributedDataParallel

    from shaddr_core.train.ddp import Dist
    from shaddr_core.train.geometry import GeometryPhase

    sampler, _ = _recording_sampler(alternatives=True)
    preset = replace(PRESETS["smoke"], extra_exemplars=1, extra_half_recon=half,
                     warmup_steps=0)
    dist.init_process_group("gloo", init_method=f"file://{tmp_path / 'rendezvous'}", rank=0,
                            world_size=1)
    try:  # world 2 in Dist wraps the nets in DDP; the one-process group runs them here
        phase = GeometryPhase(preset, get_category("building"), 2, Dist(0, 2, sampler.device))
        sampler.halo = phase.halo
        losses = [phase.step(step, sampler) for step in range(3)]
    finally:
        dist.destroy_process_group()
    assert isinstance(phase.model_ddp, DistributedDataParallel)
    assert all(math.isfinite(step["g"]) and math.isfinite(step["recon_fine"]) for step in losses)


def _two_pass_iteration(phase, sampler) -> None:
    """One GAN iteration as it was before the D and the G step shared a generator pass: a
    no-grad pass for the D step, a fresh one for the G step; the same crops in the same order
    as ``phase.step``."""
    real = sampler.style(sampler.random_style(), extras=phase.preset.extra_adversarial)
    fake_in = sampler.content()
    if phase.name == "geometry":
        with torch.no_grad():
            fake = phase._fake(phase.model, fake_in, real.style)
        phase._d_step(real, fake_in, fake)
        phase._g_step(real, fake_in, phase._fake(phase.model_ddp, fake_in, real.style))
    else:
        masks = image_masks(real, phase.views), image_masks(fake_in, phase.views)
        with torch.no_grad():
            geo, rgb = phase._generate(phase.model, fake_in.coarse, fake_in.level, real.style)
        phase._d_step(real, geo, rgb, *masks)
        geo, rgb = phase._generate(phase.model_ddp, fake_in.coarse, fake_in.level, real.style)
        phase._g_step(real, geo, rgb, masks[1])
    for _ in range(phase.preset.recon_steps_at(0)):
        phase._recon_step(sampler.style(sampler.random_style()))


@pytest.mark.parametrize("phase_name", ["geometry", "texture"])
def test_the_d_and_the_g_step_share_one_generator_pass(phase_name, one_thread):
    """The D step moves only D, so reusing its fake for the G step (one pass fewer) ends the
    iteration with the weights that generating it again gives."""

    from shaddr_core.train.ddp import Dist
    from shaddr_core.train.geometry import GeometryPhase
    from shaddr_core.train.texture import TexturePhase

    preset = replace(PRESETS["smoke"], warmup_steps=0, bf16=False)
    d, category = Dist(0, 1, torch.device("cpu")), get_category("building")
    weights = []
    for run in ("shared", "two passes"):
        sampler, _ = _recording_sampler()
        torch.manual_seed(0)
        geometry = GeometryPhase(preset, category, 2, d)
        with torch.no_grad():  # untrained, it fills nothing: no surface for colours to be on
            geometry.generator.outputs["to_fine"].bias += 1.0
        phase = geometry if phase_name == "geometry" else TexturePhase(
            preset, category, 2, d, geometry.models_state())
        sampler.halo = phase.halo
        start = [t.detach().clone() for t in phase.model.parameters()]
        for _ in range(2):
            phase.step(0, sampler) if run == "shared" else _two_pass_iteration(phase, sampler)
        weights.append([t.detach().clone() for t in phase.model.parameters()]
                       + [t.detach().clone() for t in phase.dis.parameters()])
    assert not all(torch.equal(a, b) for a, b in zip(start, weights[0], strict=False))
    for a, b in zip(*weights, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


def _texture_start() -> tuple:
    """What a texture phase starts from in the tests below: the building category, one process,
    a crop sampler over two styles, and a smoke geometry generator's state that fills its
    whole output (untrained, it fills nothing: no surface for colours to be on)."""
    from shaddr_core.train.ddp import Dist
    from shaddr_core.train.geometry import GeometryPhase

    category = get_category("building")
    d = Dist(0, 1, torch.device("cpu"))
    styles = [prepare_style(_style(p)) for p in range(2)]
    sampler = CropSampler(styles, [s.coarse for s in styles], halo=3, crop=5, margin=2,
                          mask_dilation=1, rng=np.random.default_rng(0),
                          device=torch.device("cpu"))
    torch.manual_seed(0)
    geometry = GeometryPhase(PRESETS["smoke"], category, 2, d)
    with torch.no_grad():
        geometry.generator.outputs["to_fine"].bias += 1.0
    sampler.halo = geometry.halo
    return category, d, sampler, geometry.models_state()


def test_a_preset_can_replace_the_categorys_texture_weights(one_thread):
    from shaddr_core.train.texture import TexturePhase, image_masks

    category, d, sampler, state = _texture_start()
    real, fake_in = sampler.style(1), sampler.content()

    def weighted_losses(alpha: float | None, beta: float | None) -> tuple[float, float]:
        """The generator and reconstruction losses that one G step and one reconstruction
        step hand to the optimizer, from the same weights and crops."""
        preset = replace(PRESETS["smoke"], texture_alpha=alpha, texture_beta=beta)
        torch.manual_seed(1)
        phase = TexturePhase(preset, category, 2, d, state)
        seen = []
        phase.update = lambda optimizer, loss: seen.append(float(loss.detach()))
        geo, rgb = phase._generate(phase.model_ddp, fake_in.coarse, fake_in.level, real.style)
        phase._g_step(real, geo, rgb, image_masks(fake_in, phase.views))
        phase._recon_step(real)
        return seen[0], seen[1]

    assert weighted_losses(None, None) == weighted_losses(category.alpha_texture, category.beta)
    g0, r10 = weighted_losses(0.0, 10.0)
    g1, r20 = weighted_losses(1.0, 20.0)
    g2, _ = weighted_losses(2.0, 10.0)
    assert g1 != g0 and g2 - g0 == pytest.approx(2 * (g1 - g0), rel=1e-4)  # global + alpha style
    assert r10 > 0 and r20 == pytest.approx(2 * r10, rel=1e-5)


def test_a_preset_can_replace_the_categorys_k2_weight(one_thread):
    from shaddr_core.train.geometry import GeometryPhase

    category, d, sampler, _ = _texture_start()
    real, fake_in = sampler.style(1), sampler.content()

    def g_loss(gamma: float | None) -> float:
        """The loss one geometry G step hands to the optimizer, from the same weights."""
        torch.manual_seed(0)
        phase = GeometryPhase(replace(PRESETS["smoke"], geometry_gamma=gamma), category, 2, d)
        seen = []
        phase.update = lambda optimizer, loss: seen.append(float(loss.detach()))
        phase._g_step(real, fake_in, phase._fake(phase.model_ddp, fake_in, real.style))
        return seen[0]

    assert g_loss(None) == g_loss(category.gamma)
    k, half, whole = g_loss(0.0), g_loss(0.5), g_loss(1.0)
    assert half > k and whole - k == pytest.approx(2 * (half - k), rel=1e-4)  # K + gamma K/2


def test_texture_reconstruction_renders_on_the_chosen_geometry(one_thread):
    from shaddr_core.losses import reconstruction_loss
    from shaddr_core.render import render
    from shaddr_core.train.texture import TexturePhase

    category, d, sampler, state = _texture_start()  # a full geometry, unlike the exemplar's
    crop = sampler.style(1)

    def loss_and_expected(on: str) -> tuple[float, dict[str, float]]:
        preset = replace(PRESETS["smoke"], texture_recon_geometry=on)
        torch.manual_seed(1)
        phase = TexturePhase(preset, category, 2, d, state)
        geo, rgb = phase._generate(phase.model_ddp, crop.coarse, crop.level, crop.style)
        expected = {}
        with torch.no_grad():
            for name, shape in (("generated", geo), ("truth", crop.target_fine)):
                expected[name] = float(sum(
                    reconstruction_loss(render(shape, rgb, v).rgb,
                                        render(crop.target_fine, crop.colors, v).rgb,
                                        preset.texture_recon) for v in phase.views))
        phase.update = lambda optimizer, loss: None
        return phase._recon_step(crop)[0], expected

    generated, expected = loss_and_expected("generated")
    truth, _ = loss_and_expected("truth")
    assert expected["generated"] != pytest.approx(expected["truth"])  # the geometries differ
    assert generated == pytest.approx(expected["generated"], rel=1e-5)
    assert truth == pytest.approx(expected["truth"], rel=1e-5)


@pytest.mark.parametrize("on", ["generated", "truth"])
def test_the_palette_term_joins_the_texture_reconstruction_at_its_weight(on, one_thread):
    from shaddr_core.losses import palette_loss
    from shaddr_core.train.texture import TexturePhase

    category, d, sampler, state = _texture_start()
    crop = sampler.style(1)

    def step(weight: float) -> tuple[tuple[float, float], float, tuple[str, ...], float]:
        """The recon step's terms, the loss it hands to the optimizer, the phase's loss
        names, and the palette term computed here from the same colours, over the pixels
        that both the render on the chosen geometry and the exemplar's show."""
        preset = replace(PRESETS["smoke"], texture_palette=weight, texture_recon_geometry=on)
        torch.manual_seed(1)
        phase = TexturePhase(preset, category, 2, d, state)
        seen = []
        phase.update = lambda optimizer, loss: seen.append(float(loss.detach()))
        with torch.no_grad():
            geo, rgb = phase._generate(phase.model_ddp, crop.coarse, crop.level, crop.style)
            geo = crop.target_fine if on == "truth" else geo
            views = [(render(geo, rgb, v), render(crop.target_fine, crop.colors, v))
                     for v in phase.views]
            palette = float(sum(palette_loss(o.rgb, t.rgb, o.alpha * t.alpha) for o, t in views))
            if on == "generated":  # the two renders show different pixels
                assert any(not torch.equal(o.alpha, t.alpha) for o, t in views)
        return phase._recon_step(crop), seen[0], phase.loss_names, palette

    (recon0, pal0), handed0, names0, palette = step(0.0)
    (recon2, pal2), handed2, names2, _ = step(2.0)
    assert names0 == ("d", "g", "recon") and names2 == ("d", "g", "recon", "palette")
    assert pal0 == 0.0 and handed0 == pytest.approx(category.beta * recon0, rel=1e-6)
    assert recon2 == recon0 and palette > 0 and pal2 == pytest.approx(palette, rel=1e-5)
    assert handed2 == pytest.approx(category.beta * (recon2 + 2.0 * pal2), rel=1e-5)


def test_a_run_that_gains_a_loss_term_keeps_its_earlier_rows(data, tmp_path, one_thread):
    out = tmp_path / "run"
    assert cli_main(_train_args(data, out, 3)) == 0  # both phases, 3 iterations each
    more = _train_args(data, out, 6, "--phase", "texture", "--resume", "--set",
                       "texture_palette=1", "--set", "texture_recon_geometry=truth")
    assert cli_main(more) == 0
    rows = (out / "losses_texture.csv").read_text().splitlines()
    header = rows[0].split(",")
    palette = [r.split(",")[header.index("palette")] for r in rows[1:]]
    assert len(palette) == 6 and palette[:3] == ["nan"] * 3
    assert all(float(v) > 0 for v in palette[3:])
    recon = [r.split(",")[header.index("recon")] for r in rows[1:]]
    assert all(math.isfinite(float(v)) for v in recon)  # the earlier rows' terms are kept


def test_a_loss_log_keeps_its_rows_and_plots_when_its_columns_change(tmp_path, caplog):
    from shaddr_core.train.monitor import LossLog

    path = tmp_path / "losses_texture.csv"
    old = LossLog(path, ("d", "recon"), 0)
    for step in range(500):
        old.append(step, 0.1, {"d": 1.0, "recon": 0.5})
    more = LossLog(path, ("d", "recon", "palette"), 500)  # a run that gains a term
    for step in range(500, 505):
        more.append(step, 0.1, {"d": 1.0, "recon": 0.5, "palette": 0.3})
    rows = more.read()
    assert len(rows) == 505 and rows[0]["palette"] == "nan" and rows[-1]["palette"] == "0.3"
    more.plot(tmp_path / "more.png", "gained")  # 5 palette values under 505 rows
    assert (tmp_path / "more.png").stat().st_size > 0
    with caplog.at_level("WARNING", logger="shaddr_core.train.monitor"):
        fewer = LossLog(path, ("d", "recon"), 505)  # and one that drops it again
    assert len(fewer.read()) == 505 and "palette" in caplog.text
    assert rows[0]["recon"] == fewer.read()[0]["recon"] == "0.5"


@pytest.mark.parametrize("half_recon", [False, True])
def test_extra_half_recon_decides_whether_the_extras_train_the_half_output(half_recon,
                                                                           one_thread):
    from shaddr_core.train.ddp import Dist
    from shaddr_core.train.geometry import GeometryPhase

    styles = [prepare_style(_style(p)) for p in range(2)]
    sampler = CropSampler(styles, [s.coarse for s in styles], halo=3, crop=5, margin=2,
                          mask_dilation=1, rng=np.random.default_rng(0),
                          device=torch.device("cpu"), alternatives=[[styles[1]], [styles[0]]])
    preset = replace(PRESETS["smoke"], extra_half_recon=half_recon)
    phase = GeometryPhase(preset, get_category("building"), 2, Dist(0, 1, torch.device("cpu")))
    sampler.halo = phase.halo
    to_half = phase.generator.outputs["to_half"].weight

    def changed(crop) -> tuple[bool, float]:
        before = to_half.detach().clone()
        _, half = phase._recon_step(crop)
        return not torch.equal(before, to_half.detach()), half

    extra = next(c for c in (sampler.style(0) for _ in range(50)) if c.exemplar == 1)
    bundled = sampler.style(0, extras=False)
    moved, half = changed(extra)
    assert moved == half_recon and math.isnan(half) != half_recon  # NaN when not used
    moved, half = changed(bundled)
    assert moved and not math.isnan(half)  # the bundled exemplar always trains the K/2 output


def test_random_style_other_than_never_draws_that_style():
    styles = [prepare_style(_style(p)) for p in range(2)] * 2  # 4 styles
    sampler = CropSampler(styles, [s.coarse for s in styles], halo=3, crop=5, margin=2,
                          mask_dilation=1, rng=np.random.default_rng(0),
                          device=torch.device("cpu"))
    drawn = {sampler.random_style(other_than=2) for _ in range(200)}
    assert drawn == {0, 1, 3}


def _style_branch_gap(weight: float, steps: int) -> tuple[list[int], int, float]:
    """Draw one iteration's crops under ``style_negatives`` = weight, then train only the
    discriminator on style 0 (real) with style 1's crops as negatives (when weight > 0) and
    return the style indices drawn, the reconstruction steps and how much higher style 0's
    branch scores its own crop than style 1's."""

    from shaddr_core.losses import branches
    from shaddr_core.train.ddp import Dist
    from shaddr_core.train.geometry import GeometryPhase

    sampler, calls = _recording_sampler()
    preset = replace(PRESETS["smoke"], style_negatives=weight, warmup_steps=0)
    torch.manual_seed(0)
    phase = GeometryPhase(preset, get_category("building"), 2, Dist(0, 1, torch.device("cpu")))
    sampler.halo = phase.halo
    phase.step(0, sampler)
    drawn = [index for index, _ in calls]
    own, other = sampler.style(0, extras=False), sampler.style(1, extras=False)
    for _ in range(steps):
        fake_in = sampler.content()
        with torch.no_grad():
            fake = phase._fake(phase.model, fake_in, own.style)
        phase._d_step(own, fake_in, fake, other if weight else None)

    def score(crop) -> float:
        with torch.no_grad():
            d_fine, _ = phase.dis(crop.target_fine, crop.target_half)
        mask = crop.mask_fine.to(d_fine.dtype)
        return float((branches(d_fine.float(), own.style)[1] * mask).sum() / mask.sum())

    return drawn, preset.recon_steps_at(0), score(own) - score(other)


def test_style_negatives_teach_a_style_branch_to_reject_the_other_styles(one_thread):
    drawn, n, gap_without = _style_branch_gap(0.0, 120)
    assert len(drawn) == 1 + n  # the real crop, then the reconstruction pairs
    drawn, n, gap_with = _style_branch_gap(1.0, 120)
    assert len(drawn) == 2 + n and drawn[1] != drawn[0]  # then another style's crop
    assert gap_with > gap_without + 0.15, (gap_without, gap_with)


def test_a_preset_can_replace_the_categorys_geometry_weights(one_thread):
    from shaddr_core.train.ddp import Dist
    from shaddr_core.train.geometry import GeometryPhase

    category = get_category("building")
    styles = [prepare_style(_style(p)) for p in range(2)]
    sampler = CropSampler(styles, [s.coarse for s in styles], halo=3, crop=5, margin=2,
                          mask_dilation=1, rng=np.random.default_rng(0),
                          device=torch.device("cpu"))

    def weighted_losses(alpha: float | None, beta: float | None) -> tuple[float, float]:
        """The generator and reconstruction losses that one G step and one reconstruction
        step hand to the optimizer, from the same weights and crops."""
        preset = replace(PRESETS["smoke"], geometry_alpha=alpha, geometry_beta=beta)
        torch.manual_seed(0)
        phase = GeometryPhase(preset, category, 2, Dist(0, 1, torch.device("cpu")))
        seen = []
        phase.update = lambda optimizer, loss: seen.append(float(loss.detach()))
        phase._g_step(real, fake_in, phase._fake(phase.model, fake_in, real.style))
        phase._recon_step(real)
        return seen[0], seen[1]

    sampler.halo = GeometryPhase(PRESETS["smoke"], category, 2,
                                 Dist(0, 1, torch.device("cpu"))).halo
    real, fake_in = sampler.style(1), sampler.content()
    assert weighted_losses(None, None) == weighted_losses(category.alpha_geometry, category.beta)
    g0, r10 = weighted_losses(0.0, 10.0)
    g1, r20 = weighted_losses(1.0, 20.0)
    g2, _ = weighted_losses(2.0, 10.0)
    assert g1 != g0 and g2 - g0 == pytest.approx(2 * (g1 - g0), rel=1e-4)  # global + alpha style
    assert r20 == pytest.approx(2 * r10, rel=1e-5)

    ab = PRESETS["cpu-multi-recon-ab"]
    assert (ab.geometry_alpha, ab.geometry_beta) == (2.0, 20.0)
    assert replace(ab, name="cpu-multi-recon", geometry_alpha=None,
                   geometry_beta=None) == PRESETS["cpu-multi-recon"]
    assert replace(PRESETS["cpu-multi-recon-ab-single"], name=ab.name,
                   multiresolution=True) == ab
    abx4 = PRESETS["cpu-multi-recon-abx4"]
    assert (abx4.extra_exemplars, ab.extra_exemplars) == (4, 2)
    assert replace(abx4, name=ab.name, extra_exemplars=2) == ab
    assert replace(PRESETS["cpu-multi-recon-abx4-single"], name=abx4.name,
                   multiresolution=True) == abx4
    x8 = PRESETS["cpu-multi-recon-abx8-ema"]
    assert (x8.extra_exemplars, x8.ema, abx4.ema) == (8, 0.999, 0.0)
    assert replace(x8, name=abx4.name, extra_exemplars=4, ema=0.0) == abx4
    assert replace(PRESETS["cpu-multi-recon-abx8-ema-single"], name=x8.name,
                   multiresolution=True) == x8
    old = {k: v for k, v in PRESETS["cpu-multi-recon"].to_dict().items()
           if k not in ("geometry_alpha", "geometry_beta", "texture_alpha", "texture_beta",
                        "texture_recon_geometry")}
    assert TrainPreset.from_dict(old) == PRESETS["cpu-multi-recon"]  # from before the fields


def test_a_moving_average_of_the_generator_is_what_the_model_file_gets(data, tmp_path,
                                                                        one_thread):
    from shaddr_core.train.ddp import Dist
    from shaddr_core.train.geometry import GeometryPhase
    from shaddr_core.train.phase import average_decay
    from shaddr_core.train.trainer import TrainJob, train

    preset = replace(PRESETS["smoke"], name="smoke-ema", ema=0.9)
    phase = GeometryPhase(preset, get_category("building"), 2, Dist(0, 1, torch.device("cpu")))
    before = [p.detach().clone() for p in phase.average.parameters()]
    with torch.no_grad():
        for p in phase.model.parameters():
            p.add_(1.0)
    phase.update_average(10**6)
    for avg, old in zip(phase.average.parameters(), before, strict=True):
        assert torch.allclose(avg, old + 0.1, atol=1e-6)  # 10% of the way to the new weights
    phase.update_average(0)  # the first iteration: decay 0.1, not 0.9
    for avg, old in zip(phase.average.parameters(), before, strict=True):
        assert torch.allclose(avg, old + 0.1 + 0.9 * 0.9, atol=1e-5)
    assert [average_decay(0.999, s) for s in (0, 90, 8000, 8990, 10**5)] == pytest.approx(
        [0.1, 0.91, 8001 / 8010, 0.999, 0.999])

    def run(out: Path, steps: int, resume: bool = False) -> dict:
        train(TrainJob(get_category("building"), preset, "geometry", out, data / "content",
                       data / "styles", steps=steps, resume=resume))
        return load_checkpoint(out / "checkpoint.pt")["phases"]["geometry"]

    whole = run(tmp_path / "whole", 6)
    run(tmp_path / "split", 3)
    split = run(tmp_path / "split", 6, resume=True)
    assert _all_tensors_equal(whole["models"], split["models"])  # the average resumes exactly
    assert _all_tensors_equal(whole["training"], split["training"])
    averaged = whole["models"]["geometry_generator"]
    trained = whole["training"]["trained"]["geometry_generator"]
    assert any(not torch.equal(averaged[k], trained[k]) for k in averaged)
    shipped = load_model(tmp_path / "whole" / "model.pt").geometry.state_dict()
    assert all(torch.equal(shipped[k], averaged[k]) for k in averaged)


@pytest.mark.parametrize("native,forced,expect", [(False, None, False), (False, True, True),
                                                  (True, None, True)])
def test_a_bf16_preset_trains_in_fp32_where_bf16_is_not_native(data, tmp_path, one_thread,
                                                               monkeypatch, caplog, native,
                                                               forced, expect):
    import json

    from shaddr_core.train import trainer

    monkeypatch.setattr(trainer, "bf16_supported", lambda device: native)
    preset = replace(PRESETS["smoke"], geometry_steps=1)
    assert preset.bf16
    job = trainer.TrainJob(get_category("building"), preset, "geometry", tmp_path / "run",
                           data / "content", data / "styles", bf16=forced)
    with caplog.at_level("WARNING", logger="shaddr_core.train.trainer"):
        trainer.train(job)
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["preset"]["bf16"] is expect
    warned = any("no native bf16" in r.getMessage() for r in caplog.records)
    assert warned is (not expect)
