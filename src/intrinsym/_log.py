"""The package logger and the progress-bar switch.

Library code logs through :data:`logger` (a ``NullHandler`` is attached, so
nothing prints unless the application configures logging) and shows progress
through :func:`progress`, which the CLI silences with ``--quiet``.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager
from typing import Iterator

logger = logging.getLogger("intrinsym")
logger.addHandler(logging.NullHandler())

_PROGRESS = {"enabled": True}


def set_progress(enabled: bool) -> None:
    """Turn progress bars on or off for the whole process."""
    _PROGRESS["enabled"] = bool(enabled)


#: exceptions of signals not raised yet (see :func:`defer_interrupt`)
_PENDING: list = []


def defer_interrupt(exc: BaseException) -> None:
    """Have ``exc`` raised at the next progress step instead of where the main thread is now.

    A KeyboardInterrupt raised from a signal handler lands at an arbitrary
    bytecode, e.g. inside ``concurrent.futures``' own locking, and there it
    can leave a lock held that a worker thread then waits for at shutdown:
    a run hung after SIGTERM in 1 of about 70 tries. Progress steps come
    between units of work, where unwinding is safe.
    """
    _PENDING.append(exc)


def reset_interrupts() -> None:
    """Forget deferred signals (a new run starts)."""
    _PENDING.clear()


def check_interrupt() -> None:
    """Raise the first deferred signal's exception, if any (and forget the rest)."""
    if _PENDING:
        exc = _PENDING[0]
        _PENDING.clear()
        raise exc


@contextmanager
def progress(total: int, desc: str, unit: str = "it") -> Iterator["object"]:
    """A tqdm bar on stderr, or a no-op object when progress is off; each step is a safe point
    for a deferred interrupt (:func:`defer_interrupt`)."""
    check_interrupt()
    if not _PROGRESS["enabled"]:
        yield _Steps(None)
        check_interrupt()
        return
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True)
    try:
        yield _Steps(bar)
    finally:
        bar.close()
    check_interrupt()


class _Steps:
    def __init__(self, bar) -> None:
        self._bar = bar

    def update(self, n: int = 1) -> None:
        if self._bar is not None:
            self._bar.update(n)
        check_interrupt()
