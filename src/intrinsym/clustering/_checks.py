"""Validation shared by the spectral-clustering modules: square, symmetric, finite inputs and
scalar parameters, each a one-line :class:`~intrinsym.errors.InputError`."""

from __future__ import annotations

import math
import numbers

import numpy as np
from numba import njit

from ..errors import InputError


@njit(cache=True)
def _scan_square(a, sym_rtol):
    """One pass over a square float array, a second for symmetry.

    Returns flat indices (or -1) of the first non-finite entry, the first
    negative entry and the first pair with ``|a_ij - a_ji| > sym_rtol *
    max|a|`` (not checked when ``sym_rtol < 0`` or an entry is not finite).
    """
    n = a.shape[0]
    bad_finite = -1
    bad_neg = -1
    bad_sym = -1
    scale = 0.0
    for i in range(n):
        for j in range(n):
            v = a[i, j]
            if not np.isfinite(v):
                if bad_finite < 0:
                    bad_finite = i * n + j
            else:
                if v < 0.0 and bad_neg < 0:
                    bad_neg = i * n + j
                if abs(v) > scale:
                    scale = abs(v)
    if bad_finite >= 0 or sym_rtol < 0.0:
        return bad_finite, bad_neg, bad_sym
    tol = sym_rtol * scale
    if not _any_asymmetric(a, tol):
        return bad_finite, bad_neg, bad_sym
    for i in range(n):  # the first offending pair, in row order, for the message
        for j in range(i + 1, n):
            if abs(a[i, j] - a[j, i]) > tol:
                return bad_finite, bad_neg, i * n + j
    return bad_finite, bad_neg, bad_sym


_TILE = 64  # a[i, j] against a[j, i] tile by tile: reading a column of a large matrix misses the cache


@njit(cache=True)
def _any_asymmetric(a, tol):
    n = a.shape[0]
    for bi in range(0, n, _TILE):
        for bj in range(bi, n, _TILE):
            for i in range(bi, min(bi + _TILE, n)):
                for j in range(max(bj, i + 1), min(bj + _TILE, n)):
                    if abs(a[i, j] - a[j, i]) > tol:
                        return True
    return False


def _as_square(x, name: str, copy: bool = True) -> np.ndarray:
    if hasattr(x, "toarray") and not isinstance(x, np.ndarray):
        raise InputError(f"{name} must be a dense (n, n) array, got a sparse {type(x).__name__}")
    try:
        a = np.asarray(x)
    except Exception as exc:  # pragma: no cover - exotic array-likes
        raise InputError(f"{name} must be a dense (n, n) array, got {type(x).__name__}") from exc
    if a.dtype == np.bool_ or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise InputError(f"{name} must be a real numeric (n, n) array, got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise InputError(f"{name} must be a square (n, n) array, got shape {a.shape}")
    if a.shape[0] < 2:
        raise InputError(f"{name} must have at least 2 points, got n={a.shape[0]}")
    out = np.ascontiguousarray(a, dtype=np.float64)
    if copy and not isinstance(x, (list, tuple)) and np.may_share_memory(out, a):
        out = out.copy()  # never modify the caller's array (unless it said so)
    return out


def _check_square(a: np.ndarray, name: str, sym_rtol: float | None) -> None:
    n = a.shape[0]
    bad_finite, bad_neg, bad_sym = _scan_square(a, -1.0 if sym_rtol is None else sym_rtol)
    if bad_finite >= 0:
        i, j = divmod(int(bad_finite), n)
        raise InputError(f"{name} must be finite, got {a[i, j]} at ({i}, {j})")
    if bad_neg >= 0:
        i, j = divmod(int(bad_neg), n)
        raise InputError(f"{name} must be non-negative, got {a[i, j]:.6g} at ({i}, {j})")
    if bad_sym >= 0:
        i, j = divmod(int(bad_sym), n)
        raise InputError(
            f"{name} must be symmetric (|a_ij - a_ji| <= {sym_rtol:g} * max|a|), "
            f"got a[{i},{j}]={a[i, j]:.6g} but a[{j},{i}]={a[j, i]:.6g}"
        )


def _as_int(value, name: str, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise InputError(f"{name} must be {rng}, got {v}")
    return v


def _as_float(value, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
        what = "positive" if positive else "non-negative" if nonneg else "finite"
        raise InputError(f"{name} must be a finite {what} number, got {value!r}")
    return v
