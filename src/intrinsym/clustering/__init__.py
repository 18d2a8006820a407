"""Self-tuning spectral clustering (Zelnik-Manor & Perona, NIPS 2004).

One stage shared by two steps of Xu et al. 2012: the clustering of the
symmetry scales (paper Sec. 5) and the extraction of the symmetries from the
voting results (Sec. 6). Both need the number of clusters chosen
automatically, which ZP's eigenvector-rotation cost provides; see
:mod:`intrinsym.clustering.spectral` for the algorithm and its sources (its steps: ``affinity``,
``eigen``, ``rotation``; ``spectral`` the driver).

The core works on dense arrays only: an ``(n, n)`` affinity (or distances,
turned into affinities by :func:`local_scaling_affinity` or
:func:`gaussian_affinity`) in, a :class:`SpectralClustering` out.
"""

from __future__ import annotations

from . import spectral as _spectral
from .spectral import *  # noqa: F401,F403  (the public names are spectral's __all__)

__all__ = list(_spectral.__all__)
