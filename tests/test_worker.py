"""The inference worker, headless (tests/test_worker.py).

The threading tests drive a small stand-in engine that sleeps, records and raises; one test
runs the real engine (an untrained small model) end to end.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Generator

import numpy as np
import pytest

from shaddr_core.errors import GridError
from shaddr_core.shapes import Mesh
from shaddr_core.worker import InferenceWorker, Request, Result, WorkerError, merge


class RecordingEngine:
    """Records what it saw, raises for a negative style.

    With a ``gate``, each request waits for it to be set: a test holds the engine busy for as
    long as it needs, whatever the machine's speed. With ``early``, a full regeneration yields
    an early result (``final`` False) before its final one, as a progressive EditSession does,
    and ``closed`` lists the requests whose final result the worker did not ask for.
    """

    def __init__(self, gate: threading.Event | None = None, early: bool = False) -> None:
        self.gate = gate
        self.early = early
        self.seen: list[Request] = []
        self.closed: list[int] = []
        self.started = threading.Event()
        self.thread: threading.Thread | None = None

    def steps(self, request: Request) -> Generator[Result, None, None]:
        self.thread = threading.current_thread()
        self.started.set()
        if self.gate is not None:
            assert self.gate.wait(10), "the test never opened the gate"
        if request.geometry_style < 0:
            raise ValueError(f"no style {request.geometry_style}")
        self.seen.append(request)
        n = int(request.coarse.sum())
        mesh = Mesh(np.zeros((n, 3), np.float32), np.zeros((0, 3), np.int32),
                    np.zeros((n, 3), np.uint8))
        if self.early and request.changed is None:
            try:
                yield Result(request.request_id, mesh, {"total_ms": 0.0}, final=False)
            except GeneratorExit:
                self.closed.append(request.request_id)
                raise
        yield Result(request.request_id, mesh, {"total_ms": 0.0})


def _grid(n: int) -> np.ndarray:
    g = np.zeros((8, 8, 8), bool)
    g.flat[:n] = True
    return g


def _collect(worker: InferenceWorker, count: int, timeout: float = 10.0) -> list:
    out: list = []
    end = time.monotonic() + timeout
    while len(out) < count and time.monotonic() < end:
        out += worker.poll()
        time.sleep(0.002)
    return out


def _wait_idle(worker: InferenceWorker, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while not worker.idle and time.monotonic() < end:
        time.sleep(0.002)
    assert worker.idle


def test_results_come_back_in_order_from_the_worker_thread():
    engine = RecordingEngine()
    worker = InferenceWorker(lambda: engine)
    try:
        for i in range(5):
            worker.submit(Request(_grid(i + 1), 0, 0, None, request_id=i))
            _wait_idle(worker)
        results = _collect(worker, 5)
        assert [r.request_id for r in results] == list(range(5))
        assert all(isinstance(r, Result) for r in results)
        assert [len(r.mesh.vertices) for r in results] == [1, 2, 3, 4, 5]
        assert "wait_ms" in results[0].timings and results[0].timings["wait_ms"] >= 0
        assert engine.thread is not threading.current_thread()
    finally:
        assert worker.shutdown()


def test_submit_never_blocks_and_the_latest_of_a_burst_wins():
    gate = threading.Event()
    engine = RecordingEngine(gate=gate)
    worker = InferenceWorker(lambda: engine)

    def request(i: int) -> Request:
        return Request(_grid(i % 50), i % 8, i % 8, ((i % 8, 0, 0), (i % 8 + 1, 1, 1)),
                       request_id=i)

    def burst() -> None:
        for i in range(1, 100):
            worker.submit(request(i))

    try:
        worker.submit(request(0))
        assert engine.started.wait(5)  # request 0 is in flight, held by the gate
        submitter = threading.Thread(target=burst)
        submitter.start()
        submitter.join(5)
        assert not submitter.is_alive()  # 99 submits returned while the engine was busy
        gate.set()
        _wait_idle(worker)
        results = _collect(worker, 2)
        assert [r.request_id for r in results] == [0, 99]  # stale requests dropped, not queued
        assert worker.dropped == 98
        assert [r.request_id for r in engine.seen] == [0, 99]
        # the dropped requests' edits reached the engine as one united box, on the newest grid
        assert engine.seen[-1].changed == ((0, 0, 0), (8, 1, 1))
        assert engine.seen[-1].coarse.sum() == 99 % 50
        assert engine.seen[-1].geometry_style == 99 % 8
    finally:
        gate.set()
        assert worker.shutdown()


def test_a_full_regeneration_in_a_dropped_request_is_not_lost():
    a = Request(_grid(3), 1, 1, None, request_id=1)
    b = Request(_grid(4), 2, 3, ((1, 1, 1), (2, 2, 2)), request_id=2)
    merged = merge(a, b)
    assert merged.changed is None and merged.request_id == 2
    assert (merged.geometry_style, merged.texture_style) == (2, 3)
    np.testing.assert_array_equal(merged.coarse, b.coarse)


def test_an_error_does_not_kill_the_worker():
    engine = RecordingEngine()
    worker = InferenceWorker(lambda: engine)
    try:
        worker.submit(Request(_grid(2), -1, 0, request_id=7))
        _wait_idle(worker)
        worker.submit(Request(_grid(2), 1, 0, request_id=8))
        _wait_idle(worker)
        first, second = _collect(worker, 2)
        assert isinstance(first, WorkerError) and first.request_id == 7
        assert "no style -1" in first.message and "\n" not in first.message
        assert isinstance(second, Result) and second.request_id == 8
    finally:
        assert worker.shutdown()


def test_a_failed_model_load_is_reported_for_every_request():
    def factory():
        raise FileNotFoundError("checkpoints/building/model.pt")

    worker = InferenceWorker(factory)
    try:
        worker.submit(Request(_grid(1), 0, 0, request_id=3))
        _wait_idle(worker)
        errors = _collect(worker, 2)
        assert [e.request_id for e in errors] == [-1, 3]
        assert all(isinstance(e, WorkerError) and "model.pt" in e.message for e in errors)
    finally:
        assert worker.shutdown()


def test_shutdown_with_work_in_flight():
    gate = threading.Event()
    engine = RecordingEngine(gate=gate)
    worker = InferenceWorker(lambda: engine)
    worker.submit(Request(_grid(1), 0, 0, request_id=1))
    assert engine.started.wait(5)
    worker.submit(Request(_grid(2), 0, 0, request_id=2))  # waiting behind the one in flight
    threading.Timer(1.0, gate.set).start()  # request 1 finishes while shutdown waits for it
    assert worker.shutdown(timeout=5)
    assert [r.request_id for r in engine.seen] == [1]  # the waiting request was dropped
    with pytest.raises(RuntimeError):
        worker.submit(Request(_grid(1), 0, 0, request_id=3))


def test_request_copies_and_checks_its_grid():
    grid = _grid(5)
    request = Request(grid, 0, 0)
    grid[:] = False
    assert request.coarse.sum() == 5
    with pytest.raises(GridError):
        Request(np.zeros((4, 4, 4), np.uint8), 0, 0)


def test_the_real_engine_behind_the_worker():
    import torch

    from shaddr_core.categories import Category
    from shaddr_core.detailize import Detailizer, EditSession
    from shaddr_core.nets import GeneratorConfig, GeometryGenerator, TextureGenerator

    def factory() -> EditSession:  # runs in the worker thread: the models live there
        torch.manual_seed(0)
        cfg = GeneratorConfig(backbone_channels=(8,), dilations=(1,),
                              head_channels=((8, 8), (8, 8), (8, 8)))
        geometry = GeometryGenerator(cfg)
        with torch.no_grad():
            for out in geometry.outputs.values():  # occupancy ~1 inside the mask
                out.bias.fill_(1.0)
        codes = torch.zeros(2, 8)
        return EditSession(Detailizer(Category("tiny", coarse=8), geometry,
                                      TextureGenerator(cfg), codes, codes, device="cpu"))

    worker = InferenceWorker(factory)
    try:
        grid = np.zeros((8, 8, 8), bool)
        grid[2:6, 0:4, 2:6] = True
        worker.submit(Request(grid, 0, 0, None, request_id=1))
        _wait_idle(worker, timeout=60)
        for i in range(5):  # a quick brush drag: most of it is dropped, the last one wins
            grid = grid.copy()
            grid[6, i % 4, 3] = True
            worker.submit(Request(grid, 0, 0, ((6, i % 4, 3), (7, i % 4 + 1, 4)), 2 + i))
        _wait_idle(worker, timeout=60)
        worker.submit(Request(grid, 5, 0, request_id=9))  # no such style: an error message
        _wait_idle(worker, timeout=60)
        results = _collect(worker, 4, timeout=60)
        half, first, last, error = results[0], results[1], results[-2], results[-1]
        assert (half.request_id, half.final, first.request_id, first.final) == (1, False, 1, True)
        assert 0 < len(half.mesh.faces) < len(first.mesh.faces)  # K/2 first, then K
        assert first.timings["half_ms"] <= first.timings["total_ms"]
        assert first.request_id == 1 and first.timings["incremental"] == 0
        assert last.request_id == 6 and last.timings["incremental"] == 1
        assert len(last.mesh.faces) > len(first.mesh.faces) > 0  # the stroke added surface
        assert isinstance(error, WorkerError) and error.request_id == 9
        assert "geometry style" in error.message
    finally:
        assert worker.shutdown()


def _early_run(pending_changed: tuple | None) -> tuple[RecordingEngine, list]:
    """A full regeneration with an early result, and a second request waiting behind it by
    the time that early result is posted."""
    gate = threading.Event()
    engine = RecordingEngine(gate=gate, early=True)
    worker = InferenceWorker(lambda: engine)
    try:
        worker.submit(Request(_grid(1), 0, 0, None, request_id=1))
        assert engine.started.wait(5)
        worker.submit(Request(_grid(2), 0, 0, pending_changed, request_id=2))
        gate.set()
        _wait_idle(worker)
        return engine, [(r.request_id, r.final) for r in _collect(worker, 1)]
    finally:
        assert worker.shutdown()


def test_a_waiting_regeneration_stops_a_request_after_its_early_result():
    engine, results = _early_run(None)
    assert results == [(1, False), (2, False), (2, True)]
    assert engine.closed == [1]


def test_a_waiting_edit_lets_the_request_finish():
    engine, results = _early_run(((0, 0, 0), (1, 1, 1)))
    assert results == [(1, False), (1, True), (2, True)]
    assert engine.closed == []


def test_shutdown_after_an_early_result_stops_the_request_there():
    gate = threading.Event()
    engine = RecordingEngine(gate=gate, early=True)
    worker = InferenceWorker(lambda: engine)
    worker.submit(Request(_grid(1), 0, 0, None, request_id=1))
    assert engine.started.wait(5)
    threading.Timer(0.5, gate.set).start()  # the early result comes while shutdown waits
    assert worker.shutdown(timeout=5)
    assert engine.closed == [1]
    assert [(r.request_id, r.final) for r in worker.poll()] == [(1, False)]
