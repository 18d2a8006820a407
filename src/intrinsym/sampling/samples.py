"""Uniform blue-noise samples of a shape, as a frozen result."""

from __future__ import annotations

import hashlib
import numbers
from dataclasses import dataclass

import numpy as np

from .._log import logger
from .._rng import as_generator
from ..constants import CANDIDATES_PER_SAMPLE, MIN_CANDIDATES
from ..errors import InputError
from .farthest import farthest_point_sampling


@dataclass(frozen=True, eq=False)
class Samples:
    """n sample points of a shape.

    Attributes
    ----------
    positions : (n, d) float64, in the input's coordinates (images: x = column,
        y = row, in pixels).
    spacing : mean sample spacing ``h = sqrt(area / n)``; later stages state
        tolerances in units of it.
    face : (n,) int64 or None. Meshes: the face each sample lies on.
    barycentric : (n, 3) float64 or None. Meshes: coordinates in that face,
        strictly inside it.
    vertex : (n,) int64 or None. Meshes: the nearest input vertex of the
        sample's face (Euclidean), for outputs keyed on vertices.
    """

    positions: np.ndarray
    spacing: float
    face: np.ndarray | None = None
    barycentric: np.ndarray | None = None
    vertex: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("positions", "face", "barycentric", "vertex"):
            arr = getattr(self, name)
            if arr is not None:
                arr.setflags(write=False)

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def n(self) -> int:
        return len(self.positions)

    def content_hash(self) -> str:
        """sha256 of what determines distances: positions and, on meshes, faces."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.positions, dtype=np.float64).tobytes())
        for arr in (self.face, self.barycentric):
            if arr is not None:
                h.update(np.ascontiguousarray(arr).tobytes())
        return h.hexdigest()


def _check_count(n, shape) -> int:
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise InputError(f"number of samples must be an integer, got {n!r}")
    n = int(n)
    if n < 2:
        raise InputError(f"need at least 2 samples, got {n}")
    cap = int(shape.sample_capacity())
    what = shape.sample_unit
    if cap < 2:
        raise InputError(f"the {shape.kind} holds {cap} sample at most (one per {what}): too small to "
                         "have a symmetry (2 samples at least)")
    if n > cap:
        raise InputError(
            f"asked for {n} samples but the {shape.kind} can hold at most {cap} "
            f"(one per {what}); ask for {cap} or fewer"
        )
    return n


def sample_shape(shape, n: int, *, rng=None, candidates_per_sample: int = CANDIDATES_PER_SAMPLE) -> Samples:
    """Exactly ``n`` blue-noise samples, uniform over the area of ``shape``.

    Parameters
    ----------
    shape : a :class:`~intrinsym.shapes.Mesh` or :class:`~intrinsym.shapes.Region2D`.
    n : number of samples, 2 <= n <= ``shape.sample_capacity()``.
    rng : ``np.random.Generator``, int seed or None.
    candidates_per_sample : density of the uniform candidate set from which
        farthest-point selection picks; the spacing of the result approaches
        that of a Poisson-disk set as it grows.

    Returns
    -------
    Samples
    """
    n = _check_count(n, shape)
    gen = as_generator(rng)
    m = max(MIN_CANDIDATES, int(candidates_per_sample) * n)
    points, face, bary = shape.sample_points(m, gen)
    chosen = farthest_point_sampling(points, n, first=int(gen.integers(len(points))))
    spacing = float(np.sqrt(shape.area / n))
    logger.debug("sampled %d of %d candidates, spacing %.4g", n, m, spacing)
    if face is None:
        return Samples(positions=np.array(points[chosen]), spacing=spacing)
    f = np.array(face[chosen], dtype=np.int64)
    b = np.array(bary[chosen], dtype=np.float64)
    return Samples(
        positions=np.array(points[chosen]),
        spacing=spacing,
        face=f,
        barycentric=b,
        vertex=np.asarray(shape.nearest_vertex(f, b), dtype=np.int64),
    )
