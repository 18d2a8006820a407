"""A loop's iterations in blocks on threads: numba's ``prange`` without its compile time.

A kernel compiled with ``nogil=True`` takes ``lo, hi`` as its last two arguments and runs
iterations ``lo <= t < hi`` of its outer loop, writing into arrays it is given; :func:`in_blocks`
splits ``range(count)`` into one contiguous block a thread (numba's default static schedule) and
runs them at once, the calling thread taking the first. Each iteration runs the code it ran under
``prange``, so results are bit for bit the same.

Why: a ``parallel=True`` kernel took 2-2.5x the compile time of a serial one, and a first run
compiles ~35 kernels (issue 19; docs/decisions.md, "Compiling"); threads that release the GIL give
the same use of the cores.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor, wait
from contextlib import contextmanager

_POOL: ThreadPoolExecutor | None = None
_POOL_LOCK = threading.Lock()
_LIMIT: list = []  # the limits of the open using_threads blocks, innermost last


def default_threads() -> int:
    """Threads a kernel uses: the innermost :func:`using_threads`, else ``NUMBA_NUM_THREADS`` when set
    (numba's own knob), else the cores."""
    if _LIMIT:
        return _LIMIT[-1]
    value = os.environ.get("NUMBA_NUM_THREADS", "")
    return max(1, int(value)) if value.isdigit() else max(1, os.cpu_count() or 1)


@contextmanager
def using_threads(threads: int | None):
    """Kernels inside use at most ``threads`` threads (None: no change)."""
    if threads is None:
        yield
        return
    _LIMIT.append(max(1, int(threads)))
    try:
        yield
    finally:
        _LIMIT.pop()


def _pool(workers: int) -> ThreadPoolExecutor:
    global _POOL
    with _POOL_LOCK:
        if _POOL is None or _POOL._max_workers < workers:
            _POOL = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="intrinsym")
        return _POOL


def in_blocks(kernel, count: int, *args, threads: int | None = None) -> None:
    """``kernel(*args, lo, hi)`` over ``range(count)`` split into ``threads`` blocks (default:
    :func:`default_threads`), run at once; an error in a block is raised here."""
    n = max(1, min(threads or default_threads(), count))
    if n == 1:
        kernel(*args, 0, count)
        return
    bounds = [count * k // n for k in range(n + 1)]
    pool = _pool(n - 1)
    others = [pool.submit(kernel, *args, bounds[k], bounds[k + 1]) for k in range(1, n)]
    try:
        kernel(*args, bounds[0], bounds[1])
    finally:
        wait(others)
    for future in others:
        future.result()
