"""The inference worker: one thread owns the models; the newest request always wins.

The app calls ``submit`` (never blocks) on every edit and ``poll`` once a frame. The worker
thread builds its engine (the models) itself, through the factory it was given, so torch state
lives in that thread only. While it computes one request, newer ones replace the waiting one:
a burst of edits costs one computation after the current one, not one per edit. A request may
have an early result before its final one (the K/2 result of a full regeneration); when a full
regeneration is waiting by then, the worker drops the rest and starts on it. Every failure
comes back as a ``WorkerError`` message and the thread goes on with the next request.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from shaddr_core.errors import GridError, ShaddrError
from shaddr_core.shapes import Mesh, check_grid
from shaddr_core.style_field import StyleField
from shaddr_core.surface import Box, union_box

log = logging.getLogger(__name__)

@dataclass
class Request:
    """What the app asks for: detailize this coarse grid in these styles.

    coarse : (k, k, k) bool, copied on construction (the app may go on editing its own grid)
    geometry_style, texture_style : the styles of the whole shape, unless ``styles`` is given
    changed : coarse voxels ``(lo, hi)`` edited since the previous request, or None to ask for
        a full regeneration (a new shape, a reset)
    styles : a style per coarse voxel (local style control), copied too
    """

    coarse: np.ndarray
    geometry_style: int = 0
    texture_style: int = 0
    changed: Box | None = None
    request_id: int = 0
    submitted: float = field(default=0.0, compare=False)
    styles: StyleField | None = None

    def __post_init__(self) -> None:
        check_grid(np.asarray(self.coarse), "coarse", cube=True)
        if np.asarray(self.coarse).dtype != np.bool_:
            raise GridError(f"coarse: expected dtype bool, got {np.asarray(self.coarse).dtype}")
        self.coarse = np.array(self.coarse, copy=True)
        if self.styles is not None:
            self.styles = self.styles.copy()


@dataclass
class Result:
    """A finished request: the mesh to show and where the time went (milliseconds).

    final : False for an early, coarser result of a request whose final one follows (the K/2
        result of a full regeneration)
    """

    request_id: int
    mesh: Mesh
    timings: dict[str, float]
    final: bool = True


@dataclass
class WorkerError:
    """A request (or, with request_id -1, the loading of the models) failed: one line."""

    request_id: int
    message: str


class Engine(Protocol):
    """What the worker drives: ``shaddr_core.detailize.EditSession`` in the app. ``steps``
    yields a request's results, the final one last; the worker may close it after an earlier
    one."""

    def steps(self, request: Request) -> Generator[Result, None, None]: ...


def merge(older: Request, newer: Request) -> Request:
    """The request that replaces ``older`` when ``newer`` arrives before it was started.

    The newer grid and styles win; the changed boxes are united so the edits of the dropped
    request are not lost to an incremental update (None, a full regeneration, is contagious).
    """
    changed = None
    if older.changed is not None and newer.changed is not None:
        changed = union_box(older.changed, newer.changed)
    return dataclasses.replace(newer, changed=changed, submitted=older.submitted)


def _message(exc: BaseException) -> str:
    if isinstance(exc, ShaddrError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


class InferenceWorker:
    """A daemon thread that runs an ``Engine`` on the newest request.

    engine_factory : builds the engine inside the worker thread (loads the models); if it
        raises, a ``WorkerError(-1, ...)`` is queued and every request is answered with it.
    """

    def __init__(self, engine_factory: Callable[[], Engine],
                 name: str = "shaddr-inference") -> None:
        self._factory = engine_factory
        self._cond = threading.Condition()
        self._pending: Request | None = None
        self._results: list[Result | WorkerError] = []
        self._stopping = False
        self._busy = False
        self.dropped = 0
        """Requests replaced by a newer one before they were started."""
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    # ----- the app's side ---------------------------------------------------------------------

    def submit(self, request: Request) -> None:
        """Queue ``request``, replacing a request still waiting; returns at once."""
        request.submitted = request.submitted or time.perf_counter()
        with self._cond:
            if self._stopping:
                raise RuntimeError("submit after shutdown")
            if self._pending is not None:
                request = merge(self._pending, request)
                self.dropped += 1
            self._pending = request
            self._cond.notify()

    def poll(self) -> list[Result | WorkerError]:
        """Everything finished since the last poll, oldest first (never blocks)."""
        with self._cond:
            out, self._results = self._results, []
        return out

    @property
    def idle(self) -> bool:
        """Nothing running and nothing waiting."""
        with self._cond:
            return not self._busy and self._pending is None

    def shutdown(self, timeout: float = 10.0) -> bool:
        """Stop after the request in flight, or after its early result if it has one (a
        waiting request is dropped); True if the thread ended.

        The thread is a daemon: if the request in flight outlasts ``timeout``, the process can
        still exit.
        """
        with self._cond:
            self._stopping = True
            self._pending = None
            self._cond.notify()
        self._thread.join(timeout)
        return not self._thread.is_alive()

    # ----- the worker thread -------------------------------------------------------------------

    def _post(self, item: Result | WorkerError) -> None:
        with self._cond:
            self._results.append(item)

    def _regenerating(self) -> bool:
        """Whether a full regeneration (or the shutdown) waits: it replaces all of the result
        in flight, so a request between its early and final results may stop there."""
        with self._cond:
            return self._stopping or (self._pending is not None and self._pending.changed is None)

    def _loop(self) -> None:
        engine: Engine | None = None
        load_error = None
        try:
            engine = self._factory()
        except Exception as exc:  # any failure becomes a message
            log.exception("loading the inference engine failed")
            load_error = f"the model could not be loaded: {_message(exc)}"
            self._post(WorkerError(-1, load_error))
        while True:
            with self._cond:
                while self._pending is None and not self._stopping:
                    self._cond.wait()
                if self._stopping:
                    return
                request, self._pending = self._pending, None
                self._busy = True
            try:
                if engine is None:
                    self._post(WorkerError(request.request_id, load_error or "no engine"))
                    continue
                start = time.perf_counter()
                results = engine.steps(request)
                try:
                    for result in results:
                        result.timings["wait_ms"] = 1000 * (start - request.submitted)
                        self._post(result)
                        if not result.final and self._regenerating():
                            break  # the rest of this request would be thrown away at once
                finally:
                    results.close()
            except Exception as exc:  # the worker outlives a failed request
                log.exception("request %d failed", request.request_id)
                self._post(WorkerError(request.request_id, _message(exc)))
            finally:
                with self._cond:
                    self._busy = False
