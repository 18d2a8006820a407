"""Self-tuning spectral clustering (Zelnik-Manor & Perona, NIPS 2004).

One stage shared by two steps of Xu et al. 2012: the clustering of the
symmetry scales (paper Sec. 5) and the extraction of the symmetries from the
voting results (Sec. 6). Both need the number of clusters chosen
automatically, which ZP's eigenvector-rotation cost provides; see
:mod:`intrinsym.clustering.spectral` for the algorithm and its sources.

The core works on dense arrays only: an ``(n, n)`` affinity (or distances,
turned into affinities by :func:`local_scaling_affinity` or
:func:`gaussian_affinity`) in, a :class:`SpectralClustering` out.
"""

from __future__ import annotations

from .spectral import (
    SpectralClustering,
    alignment_quality,
    gaussian_affinity,
    givens_rotation,
    local_scales,
    local_scaling_affinity,
    normalized_affinity,
    rotate_eigenvectors,
    rotation_cost,
    rotation_cost_gradient,
    self_tuning_spectral_clustering,
)

__all__ = [
    "SpectralClustering",
    "alignment_quality",
    "gaussian_affinity",
    "givens_rotation",
    "local_scales",
    "local_scaling_affinity",
    "normalized_affinity",
    "rotate_eigenvectors",
    "rotation_cost",
    "rotation_cost_gradient",
    "self_tuning_spectral_clustering",
]
