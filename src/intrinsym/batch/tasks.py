"""What a worker runs: one shape loaded, detected and written (or its error), as ``intrinsym detect`` does."""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

from .._log import logger
from .._version import __version__
from ..errors import IntrinsymError
from .records import SETTINGS_FILE, BatchSettings, Item, ShapeRecord, complete, recorded


class _Notes(logging.Handler):
    """The package's log messages of one task (the thread it runs in), kept for the summary."""

    def __init__(self) -> None:
        import threading

        super().__init__(logging.INFO)
        self.thread = threading.get_ident()
        self.lines: list[str] = []

    def emit(self, record) -> None:
        if record.thread == self.thread:
            self.lines.append(record.getMessage())


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return ""


def _worker_memory() -> float | None:
    """What a shape may take in this worker: 90% of its memory limit (its nanny kills it at 95%)."""
    try:
        from distributed import get_worker

        limit = get_worker().memory_manager.memory_limit
    except (ImportError, ValueError, AttributeError):
        return None
    return 0.9 * limit if limit else None


def cores() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _task_threads(host_threads: dict | None) -> int:
    """Cores for one task: the cores this process may use shared among the task slots on its host."""
    here = cores()
    if not host_threads:
        return here
    from urllib.parse import urlparse

    host = urlparse(_worker_name()).hostname
    return max(1, here // max(1, host_threads.get(host, 1)))


def _detect_shape(path: str, settings: BatchSettings, threads: int):
    """Load and detect one shape as ``intrinsym detect`` does; the shape and its result."""
    from .._resources import memory_cap
    from .._threads import using_threads
    from ..distances import distance_options
    from ..pipeline import detect
    from ..shapes import load_shape

    shape = load_shape(path, largest_blob=settings.largest_blob)
    offers = distance_options(shape)  # a mixed collection: mesh-only options leave the others alone
    method = settings.distance_method if settings.distance_method in offers.methods else "auto"
    # refused with the numbers, not killed by the nanny half way
    with using_threads(threads), memory_cap(_worker_memory(), "90% of this Dask worker's memory limit"):
        result = detect(shape, n_samples=settings.n_samples, rng=settings.seed,
                        distance_method=method, workers=threads, cache=settings.cache,
                        prepare=settings.prepare if offers.preprocessing else None, **settings.parameters)
    return shape, result


def detect_task(path: str, settings: BatchSettings, host_threads: dict | None = None):
    """A task: the :class:`~intrinsym.results.DetectionResult` of one shape (errors raised)."""
    from .._log import set_progress

    set_progress(False)
    return _detect_shape(path, settings, _task_threads(host_threads))[1]


def shape_task(path: str, folder: str, key: str, settings: BatchSettings,
               host_threads: dict | None = None) -> ShapeRecord:
    """A task: detect one shape and write ``folder`` (result, pictures asked for, batch.json) as one
    atomic step; every error the shape causes becomes its record instead of leaving the task."""
    from .._log import set_progress

    item = Item(name=Path(folder).name, path=Path(path))
    if complete(Path(folder), key):
        # already written: Dask reruns a finished task whose result died with its worker
        return recorded(item, Path(folder), "ok")
    set_progress(False)  # a worker's bars would interleave with the batch's
    t0 = time.perf_counter()
    notes = _Notes()
    logger.addHandler(notes)
    level = logger.level
    if logger.getEffectiveLevel() > logging.INFO:
        logger.setLevel(logging.INFO)
    worker = _worker_name()
    try:
        shape, result = _detect_shape(path, settings, _task_threads(host_threads))
        _write_shape(shape, result, Path(folder), settings,
                     {"key": key, "input": os.path.abspath(path), "settings": settings.as_json(),
                      "version": __version__, "worker": worker, "notes": notes.lines}, t0)
        return recorded(item, Path(folder), "ok")
    except Exception as exc:  # noqa: BLE001 - a shape's failure is its record
        return ShapeRecord(name=item.name, input=path, status="error", seconds=time.perf_counter() - t0,
                           worker=worker, error=task_error(exc), notes=tuple(notes.lines))
    finally:
        logger.removeHandler(notes)
        logger.setLevel(level)


def _write_shape(shape, result, folder: Path, settings: BatchSettings, done: dict, t0: float) -> None:
    from ..outputs import write_result

    pictures = None
    if settings.figures or settings.report:
        from ..render import pictures as make_pictures

        pictures = make_pictures(figures=True, report=settings.report, up=settings.up)

    def extra(shape, result, labels, tmp):
        names = list(pictures(shape, result, labels, tmp)) if pictures is not None else []
        # the task's time up to here; the last writes (npz, the renames) are not in it
        (Path(tmp) / SETTINGS_FILE).write_text(json.dumps({**done, "seconds": time.perf_counter() - t0}, indent=1))
        return names + [SETTINGS_FILE]

    (folder / SETTINGS_FILE).unlink(missing_ok=True)  # an old folder stops being complete before it changes
    write_result(result, folder, shape=shape, extra=extra)


def task_error(exc: BaseException) -> str:
    """The one line a shape's failure is recorded as."""
    if isinstance(exc, IntrinsymError):
        return str(exc)
    if isinstance(exc, MemoryError):
        return "out of memory; try fewer samples"
    if type(exc).__name__ == "KilledWorker":  # distributed's: the scheduler gave up on the task
        return "its worker died running it, twice (killed, crashed or out of memory)"
    return f"internal error: {type(exc).__name__}: {exc}"
