"""intrinsym: multi-scale partial intrinsic symmetry detection.

An implementation of Xu, Zhang, Tagliasacchi, Liu, Li, Cohen-Or and Chen,
*Multi-Scale Partial Intrinsic Symmetry Detection*, ACM Trans. Graph. 31(6)
(SIGGRAPH Asia 2012). The package follows the paper's pipeline, one
sub-package per stage:

shapes -> sampling -> distances -> voting -> scales -> symmetries -> outputs

The whole detector is :func:`intrinsym.detect.detect` (imported on demand, so
``import intrinsym`` stays light); its quality is still being worked on (see
the README's status).
"""

from __future__ import annotations

from ._version import __version__
from .distances import DistanceMatrix, intrinsic_distances, make_solver
from .errors import InputError, IntrinsymError
from .sampling import Samples, sample_shape
from .shapes import Mesh, MeshTopology, Region2D, load_mesh, load_region2d, load_shape

__all__ = [
    "DistanceMatrix",
    "InputError",
    "IntrinsymError",
    "Mesh",
    "MeshTopology",
    "Region2D",
    "Samples",
    "__version__",
    "intrinsic_distances",
    "load_mesh",
    "load_region2d",
    "load_shape",
    "make_solver",
    "sample_shape",
]
