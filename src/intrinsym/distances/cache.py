"""On-disk cache of distance matrices, keyed by content and parameters.

Detection reruns with other voting or clustering parameters then skip the
most expensive stage. The key hashes the shape's geometry, the sample
positions and every parameter that changes the matrix, plus
:data:`CACHE_VERSION` (bump it when a method's output changes).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .._log import logger

CACHE_VERSION = 2  # 2: fmm takes the larger direction at cut loci


def default_cache_dir() -> Path:
    """``$INTRINSYM_CACHE_DIR``, else ``$XDG_CACHE_HOME/intrinsym``, else ``~/.cache/intrinsym``."""
    env = os.environ.get("INTRINSYM_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "intrinsym"


def cache_key(shape_hash: str, samples_hash: str, params: dict) -> str:
    blob = json.dumps({"v": CACHE_VERSION, "shape": shape_hash, "samples": samples_hash,
                       "params": params}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def load(directory: Path, key: str) -> np.ndarray | None:
    path = Path(directory) / f"distances-{key}.npy"
    if not path.exists():
        return None
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:  # a damaged entry is a miss, not an error
        logger.warning("ignoring unreadable cache entry %s: %s", path, exc)
        return None


def store(directory: Path, key: str, matrix: np.ndarray) -> None:
    """Write atomically (temporary name, then rename); failures only warn."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-", suffix=".npy")
        with os.fdopen(fd, "wb") as fh:
            np.save(fh, matrix, allow_pickle=False)
        os.replace(tmp, directory / f"distances-{key}.npy")
    except OSError as exc:
        logger.warning("could not write distance cache in %s: %s", directory, exc)
