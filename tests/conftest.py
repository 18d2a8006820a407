"""Shared fixtures: the real-data folder (optional) and small generated shapes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

DATA = Path(os.environ.get("INTRINSYM_DATA", Path(__file__).resolve().parents[1] / ".." / "shared" / "data"))


def data_path(relative: str) -> Path:
    """A file of the shared data folder, or skip the test when it is absent."""
    path = DATA / relative
    if not path.exists():
        pytest.skip(f"shared data not available: {path}")
    return path


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    # tests never touch the user's distance cache
    monkeypatch.setenv("INTRINSYM_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    # no parallel compile before a test's first CLI run: its "first run" line would be a second line of
    # stderr (tests/test_warmup.py runs it on its own numba cache)
    monkeypatch.setenv("INTRINSYM_WARMUP", "0")


def grid_mesh(nx: int, ny: int, width: float = 1.0, height: float = 1.0):
    """A flat rectangle [0,w] x [0,h] in the plane z = 0, triangulated."""
    xs, ys = np.linspace(0, width, nx), np.linspace(0, height, ny)
    X, Y = np.meshgrid(xs, ys)
    V = np.c_[X.ravel(), Y.ravel(), np.zeros(nx * ny)]
    i, j = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    a = (i * nx + j).ravel()
    F = np.r_[np.c_[a, a + 1, a + nx + 1], np.c_[a, a + nx + 1, a + nx]]
    return V, F


def prism_mesh(k: int, nz: int, radius: float = 1.0, height: float = 2.0):
    """An open k-sided prism (a polygonal cylinder), intrinsically flat."""
    theta = 2 * np.pi * np.arange(k) / k
    zs = np.linspace(0, height, nz)
    V = np.array([[radius * np.cos(t), radius * np.sin(t), z] for z in zs for t in theta])
    F = []
    for r in range(nz - 1):
        for c in range(k):
            a, b = r * k + c, r * k + (c + 1) % k
            F += [[a, b, b + k], [a, b + k, a + k]]
    return V, np.array(F)


def icosphere(subdivisions: int):
    import trimesh

    s = trimesh.creation.icosphere(subdivisions)
    return np.asarray(s.vertices), np.asarray(s.faces)
