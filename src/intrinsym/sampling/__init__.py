"""Stage 2 of the pipeline: n uniform samples over the shape (paper, Sec. 4 and 7).

The paper samples "uniformly" (MeshLab's uniform sampling in 3D, 500 points
over 2D regions). Here: many i.i.d. uniform candidates over the area, then
farthest-point selection of exactly ``n`` of them, which gives blue-noise
spacing with exactly the requested count and is reproducible from ``rng``.
"""

from .farthest import farthest_point_sampling
from .samples import Samples, sample_shape

__all__ = ["Samples", "farthest_point_sampling", "sample_shape"]
