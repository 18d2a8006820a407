"""Randomness enters through one door: an ``rng`` argument."""

from __future__ import annotations

import numbers

import numpy as np

from .errors import InputError


def as_generator(rng: "np.random.Generator | int | None") -> np.random.Generator:
    """Turn ``rng`` (a Generator, an int seed or None) into a ``np.random.Generator``.

    A Generator is used as is, so a caller can thread one generator through
    several stages; an int seeds a new one; None draws fresh entropy.
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng()
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool):
        if int(rng) < 0:
            raise InputError(f"seed must be a non-negative integer, got {rng}")
        return np.random.default_rng(int(rng))
    raise InputError(
        f"rng must be a numpy Generator, a non-negative integer seed or None, got {type(rng).__name__}"
    )
