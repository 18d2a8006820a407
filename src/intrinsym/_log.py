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


@contextmanager
def progress(total: int, desc: str, unit: str = "it") -> Iterator["object"]:
    """A tqdm bar on stderr, or a no-op object when progress is off."""
    if not _PROGRESS["enabled"]:
        yield _NoBar()
        return
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True)
    try:
        yield bar
    finally:
        bar.close()


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass
