"""App state without a window: inference round trips, failures, autosave, files."""

import threading
import time

import numpy as np
import pytest

from app import state as st
from app.camera import OrbitCamera
from app.editor import Editor
from app.picking import Hit
from shaddr_core.categories import get_category
from shaddr_core.formats import load_coarse, save_coarse
from shaddr_core.shapes import CoarseShape, Mesh
from shaddr_core.worker import InferenceWorker, Result

K = 32


class CubesEngine:
    """A stand-in model: one triangle per occupied coarse voxel, coloured by its texture
    style."""

    def steps(self, request):
        cells = np.argwhere(request.coarse).astype(np.float32) * 8
        n = len(cells)
        vertices = np.concatenate([cells, cells + [8, 0, 0], cells + [0, 8, 0]])
        faces = np.arange(3 * n, dtype=np.int32).reshape(3, n).T
        texture = request.styles.texture[request.coarse].astype(np.uint8)
        colors = np.repeat(np.tile(40 * texture, 3)[:, None], 3, axis=1)
        yield Result(request.request_id, Mesh(vertices, faces, colors), {"total_ms": 1.0})


class FailingEngine:
    def steps(self, request):
        raise RuntimeError("out of memory, say")


def _state(tmp_path, monkeypatch, engine=CubesEngine):
    monkeypatch.setenv("SHADDR_HOME", str(tmp_path / "home"))
    grid = st.default_grid(K)
    worker = InferenceWorker(engine)
    s = st.AppState(category=get_category("building"), editor=Editor(grid),
                    camera=OrbitCamera.framing(K), worker=worker,
                    style_names=[f"s{i}" for i in range(4)])
    return s


def _wait(s, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if st.poll(s) and not s.figures.busy:
            return
        time.sleep(0.01)
    raise AssertionError("no answer from the worker")


@pytest.fixture
def state(tmp_path, monkeypatch):
    s = _state(tmp_path, monkeypatch)
    yield s
    s.worker.shutdown()


def test_a_request_comes_back_as_the_mesh_with_figures(state):
    st.submit(state, None)
    assert state.figures.busy
    _wait(state)
    assert state.mesh is not None and state.mesh_changed
    assert state.figures.triangles == int(state.editor.grid.sum())
    assert state.figures.latency_ms > 0 and state.figures.error is None
    assert not state.sent_at


class HalfFirstEngine:
    """Yields a K/2 result (one triangle) first, then waits for ``gate`` to yield the final
    (or to fail, for a texture style of 3)."""

    def __init__(self) -> None:
        self.gate = threading.Event()

    def steps(self, request):
        tri = Mesh(np.eye(3, dtype=np.float32), np.array([[0, 1, 2]], np.int32),
                   np.zeros((3, 3), np.uint8))
        yield Result(request.request_id, tri, {"total_ms": 1.0}, final=False)
        assert self.gate.wait(10), "the test never opened the gate"
        if (request.styles.texture[request.coarse] == 3).any():
            raise RuntimeError("out of memory at K, say")
        yield from CubesEngine().steps(request)


def _half_first_state(tmp_path, monkeypatch):
    engine = HalfFirstEngine()
    return engine, _state(tmp_path, monkeypatch, lambda: engine)


def _wait_for_half(s) -> None:
    deadline = time.monotonic() + 10
    while not (st.poll(s) and s.figures.half_shown) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert s.figures.half_shown


def test_a_half_result_is_shown_while_the_final_one_is_coming(tmp_path, monkeypatch):
    engine, s = _half_first_state(tmp_path, monkeypatch)
    try:
        st.submit(s, None)
        _wait_for_half(s)
        assert s.figures.half_shown and s.figures.busy and s.figures.triangles == 1
        assert not st.export_result(s, tmp_path / "half.glb")  # not the K/2 one, silently
        assert "K/2" in s.messages[-1] and not (tmp_path / "half.glb").exists()
        assert s.figures.half_latency_ms > 0 and s.figures.latency_ms is None
        assert s.sent_at  # the final result is still awaited
        engine.gate.set()
        _wait(s)
        assert not s.figures.half_shown and s.figures.latency_ms >= s.figures.half_latency_ms
        assert s.figures.triangles == int(s.editor.grid.sum()) and not s.sent_at
        assert st.export_result(s, tmp_path / "final.glb")
    finally:
        s.worker.shutdown()


def test_a_failure_after_the_half_result_leaves_it_marked(tmp_path, monkeypatch):
    engine, s = _half_first_state(tmp_path, monkeypatch)
    try:
        engine.gate.set()
        st.set_texture_style(s, 3)
        _wait(s)
        assert "out of memory at K" in s.figures.error and not s.figures.busy
        assert s.figures.half_shown and s.figures.triangles == 1  # the K/2 mesh, and said so
        assert not st.export_result(s, tmp_path / "half.glb")
    finally:
        s.worker.shutdown()


def test_a_regeneration_sent_during_the_refinement_wins(tmp_path, monkeypatch):
    engine, s = _half_first_state(tmp_path, monkeypatch)
    try:
        first = st.submit(s, None)
        _wait_for_half(s)
        st.pick_style(s, 2)  # a full regeneration: the worker stops the first after its K/2
        engine.gate.set()
        _wait(s)
        assert not s.figures.busy and not s.figures.half_shown and not s.sent_at
        assert s.latest_sent > first and np.all(s.mesh.colors == 80)  # the new style's mesh
    finally:
        s.worker.shutdown()


def test_style_change_regenerates_with_the_new_style(state):
    st.pick_style(state, 2)
    st.set_texture_style(state, 3)
    _wait(state)
    assert state.editor.style == 2 and (state.editor.labels == 2).all()
    assert np.all(state.mesh.colors == 120)
    st.set_texture_style(state, None)
    _wait(state)
    assert np.all(state.mesh.colors == 80)
    st.pick_style(state, 99)  # clamped to the styles there are
    assert state.editor.style == 3
    state.editor.undo()  # a whole-shape style is an edit like any other
    assert (state.editor.labels == 2).all()


def test_painted_labels_reach_the_worker_blend_and_survive_save_and_open(state, tmp_path):
    st.pick_style(state, 1)
    st.set_painting(state, True)
    st.pick_style(state, 3)  # in paint mode: the brush only
    assert (state.editor.labels == 1).all()
    state.editor.click(Hit((12, K // 3 - 1, 12), (0, 1, 0)), "paint")
    painted = state.editor.grid & (state.editor.labels == 3)
    assert painted.sum() == 1
    st.submit(state, ((12, K // 3 - 1, 12), (13, K // 3, 13)))
    _wait(state)
    assert sorted(set(state.mesh.colors[:, 0].tolist())) == [40, 120]
    assert st.style_caption(state) == "s1 + s3"
    sent = state.latest_sent
    st.set_blend(state, 0, 0.25)
    assert state.blends == {3: (0, 0.25)} and state.latest_sent == sent + 1
    assert "blend s3 25% s0" in st.style_caption(state)
    field = st.StyleField.from_labels(state.editor.grid, state.editor.labels,
                                      blend=state.blends)
    others = state.editor.grid & ~painted
    assert field.weight[painted].tolist() == [0.25] and (field.weight[others] == 0).all()
    st.set_blend(state, 0, 0.0)
    assert state.blends == {}
    st.set_blend(state, 2, 0.0)  # the panel picks a partner first, then drags the slider
    assert state.blend_partner == 2 and state.blends == {}
    st.set_blend(state, state.blend_partner, 0.5)
    assert state.blends == {3: (2, 0.5)}
    st.set_blend(state, 2, 0.0)
    for suffix in (".npz", ".vox"):
        out = tmp_path / f"painted{suffix}"
        assert st.save_shape(state, out)
        loaded = load_coarse(out, "building")
        assert (loaded.labels[loaded.occupancy] == state.editor.labels[state.editor.grid]).all()
    st.new_shape(state)
    assert st.open_shape(state, tmp_path / "painted.vox")
    assert state.editor.labels[painted].tolist() == [3]


def test_labels_the_model_lacks_are_replaced_with_a_message(state, tmp_path):
    grid = np.zeros((K, K, K), bool)
    grid[4:8, 0:4, 4:8] = True
    path = tmp_path / "colourful.vox"
    save_coarse(path, CoarseShape(grid, np.full((K, K, K), 77, np.uint8)))
    st.pick_style(state, 2)
    assert st.open_shape(state, path)
    assert (state.editor.labels[grid] == 2).all()
    assert "colourful.vox" in state.messages[-1] and "style labels" in state.messages[-1]


def test_a_failing_inference_shows_an_error_and_keeps_the_sculpt(tmp_path, monkeypatch):
    s = _state(tmp_path, monkeypatch, FailingEngine)
    try:
        s.editor.click(Hit((10, 10, 10), (0, 1, 0)), "add")
        grid = s.editor.grid.copy()
        st.submit(s, None)
        _wait(s)
        assert "out of memory" in s.figures.error
        assert s.mesh is None and not s.figures.busy
        assert np.array_equal(s.editor.grid, grid)
    finally:
        s.worker.shutdown()


def test_stroke_end_and_undo_write_the_autosave(state):
    hit = Hit((12, K // 3 - 1, 12), (0, 1, 0))
    state.editor.begin_stroke("add")
    st.submit(state, state.editor.dab(hit))
    assert not state.autosave_path.exists()  # mid-stroke: not yet
    st.stroke_done(state, state.editor.end_stroke())
    saved = load_coarse(state.autosave_path).occupancy
    assert np.array_equal(saved, state.editor.grid)
    st.undo(state)
    assert np.array_equal(load_coarse(state.autosave_path).occupancy, st.default_grid(K))
    st.redo(state)
    assert np.array_equal(load_coarse(state.autosave_path).occupancy, saved)


def test_autosave_is_read_back_only_when_it_differs(state):
    assert st.read_autosave(state) is None
    st.autosave(state)
    assert st.read_autosave(state) is None  # the same as what is open
    other = np.zeros((K, K, K), bool)
    other[0, 0, 0] = True
    save_coarse(state.autosave_path, CoarseShape(other))
    got = st.read_autosave(state)
    assert np.array_equal(got.occupancy, other)
    st.restore_autosave(state, got)
    assert np.array_equal(state.editor.grid, other) and state.editor.dirty
    st.drop_autosave(state)
    assert not state.autosave_path.exists()


def test_open_save_and_bad_files(state, tmp_path):
    good = tmp_path / "tower.npz"
    tower = np.zeros((K, K, K), bool)
    tower[14:18, 0:20, 14:18] = True
    save_coarse(good, CoarseShape(tower))
    assert st.open_shape(state, good)
    assert np.array_equal(state.editor.grid, tower) and state.document == good
    assert not state.editor.dirty
    state.editor.undo()
    assert np.array_equal(state.editor.grid, st.default_grid(K))  # opening is undoable
    state.editor.redo()

    bad = tmp_path / "bad.vox"
    bad.write_bytes(b"VOX garbage")
    assert not st.open_shape(state, bad)
    assert np.array_equal(state.editor.grid, tower)
    assert "bad.vox" in state.messages[-1]
    assert not st.open_shape(state, tmp_path / "missing.binvox")
    assert "no such file" in state.messages[-1]

    state.editor.click(Hit((15, 19, 15), (0, 1, 0)), "add")
    assert state.editor.dirty
    out = tmp_path / "out.vox"
    assert st.save_shape(state, out)
    assert not state.editor.dirty and state.document == out
    assert np.array_equal(load_coarse(out, "building").occupancy, state.editor.grid)
    assert not st.save_shape(state, tmp_path / "no" / "folder.npz")
    assert "cannot save" in state.messages[-1]


def test_export_needs_a_result_and_writes_the_mesh(state, tmp_path):
    assert not st.export_result(state, tmp_path / "x.glb")
    assert "nothing to export" in state.messages[-1]
    st.submit(state, None)
    _wait(state)
    for suffix in (".glb", ".ply", ".obj"):
        assert st.export_result(state, tmp_path / f"result{suffix}")
        assert (tmp_path / f"result{suffix}").stat().st_size > 0
    assert not st.export_result(state, tmp_path / "result.stl")


def test_templates_are_listed_sorted():
    found = st.templates("building")
    assert found == sorted(found)
    assert all(p.suffix in (".vox", ".binvox", ".npz") for p in found)
