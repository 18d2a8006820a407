"""Frozen results of a detection run."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class Symmetry:
    """One detected partial symmetry: the samples of its domain (Sec. 3, "Output").

    ``coverage`` is the number of the scale's symmetric pairs with at least
    one end in the domain; a domain is ``void`` when that is below the void
    fraction (10%) of the scale cluster's points (Sec. 6).

    ``maps`` says which sample goes where (beyond the paper, Sec. 8 "From
    clusters to self-maps"; :mod:`intrinsym.symmetries.maps`): one
    :class:`~intrinsym.symmetries.maps.SelfMap` for a reflection, up to one
    per transposition for a symmetry of several parts; none for a void
    domain or when no consistent map was found.

    In a compact result (:mod:`intrinsym.symmetries.compact`, the default)
    ``raw`` lists the (scale, symmetry) indices of ``DetectionResult.raw_scales``
    this symmetry stands for, and ``parent`` the (scale, symmetry) of the
    smallest symmetry of a larger scale that contains its domain (None: none
    does). Raw symmetries have neither.
    """

    samples: np.ndarray
    void: bool
    coverage: int
    maps: tuple = ()
    raw: tuple = ()
    parent: tuple | None = None

    @property
    def map(self):
        """The symmetry's best map (the one covering most of its domain), or None."""
        return self.maps[0] if self.maps else None


@dataclass(frozen=True, eq=False)
class Scale:
    """One scale cluster (Sec. 5) and the symmetries found in it (Sec. 6).

    ``scale`` is the median geodesic width d(p, q) of the cluster's pairs.
    """

    scale: float
    pair_indices: np.ndarray
    pairs: np.ndarray
    points: np.ndarray
    labels: np.ndarray
    symmetries: tuple[Symmetry, ...]


@dataclass(frozen=True, eq=False)
class DetectionResult:
    """Everything a run produced; see ``intrinsym.outputs`` for result.json."""

    shape: dict
    samples: object
    diameter: float
    voting: object
    profiles: np.ndarray
    scale_labels: np.ndarray
    scales: tuple[Scale, ...]
    timings: dict
    parameters: dict
    diagnostics: dict = field(default_factory=dict)
    #: the scales as Sec. 5-6 produce them, before the compaction (``scales`` is them when ``compact`` is off)
    raw_scales: tuple = ()
