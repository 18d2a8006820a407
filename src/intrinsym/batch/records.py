"""What a batch runs with and what it records: its settings, a shape's summary row, and when a shape's
folder is complete (so that a rerun skips it)."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .._version import __version__
from ..errors import InputError

#: a shape's settings file in its folder; with result.json it marks the shape complete
SETTINGS_FILE = "batch.json"


@dataclass(frozen=True)
class BatchSettings:
    """What every shape of a batch is detected with (the options of ``intrinsym detect``).

    Options that apply to meshes only (``distance_method``, ``prepare``) leave 2D shapes of a mixed
    collection alone. ``parameters`` are :func:`intrinsym.detect`'s keyword parameters.
    """

    n_samples: int | None = None
    seed: int = 0
    parameters: dict = field(default_factory=dict)
    distance_method: str = "auto"
    cache: bool = True
    prepare: dict | None = None
    largest_blob: bool = False
    figures: bool = False
    report: bool = False
    up: str = "z"

    def check(self) -> None:
        """Validate once, before any task runs: the same errors ``intrinsym detect`` gives."""
        from ..parameters import KIND_DEFAULTS, resolve_parameters

        if self.n_samples is not None and (not isinstance(self.n_samples, int) or self.n_samples < 1):
            raise InputError(f"n_samples must be a positive integer or None, got {self.n_samples!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"the seed must be a non-negative integer, got {self.seed!r}")
        for kind in KIND_DEFAULTS:
            resolve_parameters(kind, **self.parameters)

    def as_json(self) -> dict:
        return json.loads(json.dumps(asdict(self), default=str))


@dataclass(frozen=True)
class Item:
    """One input of a batch: its file and the name of its folder under the output folder."""

    name: str
    path: Path


@dataclass(frozen=True)
class ShapeRecord:
    """One row of a batch's summary."""

    name: str
    input: str
    status: str  # "ok", "error", "skipped" (complete from an earlier run), "interrupted" (not run)
    kind: str = ""
    samples: int = 0
    scales: int = 0
    symmetries: int = 0
    timings: dict = field(default_factory=dict)  # the detection's stage times, s
    seconds: float = 0.0  # the task's wall time (loading, detection, writing), s
    worker: str = ""
    error: str = ""
    notes: tuple = ()  # the shape's log messages (repairs, fusing, ...)


def settings_key(item: Item, settings: BatchSettings) -> str:
    """What makes a shape's folder current: the input file (path, size, time), the settings, the version."""
    try:
        st = item.path.stat()
        ident = [os.path.abspath(item.path), st.st_size, st.st_mtime_ns]
    except OSError:
        ident = [os.path.abspath(item.path), None, None]
    text = json.dumps([ident, settings.as_json(), __version__], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def complete(folder: Path, key: str) -> bool:
    """``folder`` holds a whole result made with these settings from this file."""
    try:
        done = json.loads((folder / SETTINGS_FILE).read_text())
    except (OSError, ValueError):
        return False
    return done.get("key") == key and (folder / "result.json").is_file() and (folder / "result.npz").is_file()


def recorded(item: Item, folder: Path, status: str) -> ShapeRecord:
    """The summary row of a complete folder, from its result.json (``skipped``: an earlier run made it)."""
    doc = json.loads((folder / "result.json").read_text())
    done = json.loads((folder / SETTINGS_FILE).read_text())
    return ShapeRecord(name=item.name, input=str(item.path), status=status, kind=doc["shape"].get("kind", ""),
                       samples=len(doc["samples"]["positions"]), scales=len(doc["scales"]),
                       symmetries=sum(not s["void"] for sc in doc["scales"] for s in sc["symmetries"]),
                       timings=doc.get("timings_s", {}), seconds=float(done.get("seconds", 0.0)),
                       worker=done.get("worker", ""), notes=tuple(done.get("notes", ())))
