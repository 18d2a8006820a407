"""intrinsym: multi-scale partial intrinsic symmetry detection.

An implementation of Kai Xu, Hao Zhang, Wei Jiang, Ramsay Dyer, Zhiquan Cheng,
Ligang Liu and Baoquan Chen, *Multi-Scale Partial Intrinsic Symmetry
Detection*, ACM Trans. Graph. 31(6) (SIGGRAPH Asia 2012). The package follows the paper's pipeline, one
sub-package per stage:

shapes -> sampling -> distances -> voting -> scales -> symmetries -> outputs

The whole detector is :func:`intrinsym.detect` (``pipeline.py``, imported on
demand, so ``import intrinsym`` stays light); its quality is still being
worked on (see the README's status).
"""

from __future__ import annotations

import importlib

from ._version import __version__
from .errors import InputError, IntrinsymError

# The rest on first use (PEP 562): `intrinsym` on the command line then
# reaches its own signal handlers in a few milliseconds instead of after
# 0.6 s of numpy/scipy/numba imports, so an early Ctrl-C or SIGTERM is
# handled like any other (tests/test_cli.py).
_LAZY = {
    "DistanceMatrix": "distances", "intrinsic_distances": "distances", "make_solver": "distances",
    "Samples": "sampling", "sample_shape": "sampling",
    "Mesh": "shapes", "MeshTopology": "shapes", "Region2D": "shapes", "load_mesh": "shapes",
    "load_region2d": "shapes", "load_shape": "shapes",
    "transfer": "outputs", "read_result": "outputs", "write_result": "outputs",
    "segment": "segmentation.segment", "Segmentation": "segmentation.segment",
    "detect_many": "batch", "BatchError": "batch",
    "detect": "pipeline", "detect_on_distances": "pipeline", "DetectionResult": "results",
    "resolve_parameters": "parameters", "Parameters": "parameters", "PerSample": "parameters", "PAPER": "parameters",
}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))

__all__ = [
    "BatchError",
    "DetectionResult",
    "DistanceMatrix",
    "InputError",
    "IntrinsymError",
    "Mesh",
    "MeshTopology",
    "PAPER",
    "Parameters",
    "PerSample",
    "Region2D",
    "Samples",
    "Segmentation",
    "__version__",
    "detect",
    "detect_many",
    "detect_on_distances",
    "intrinsic_distances",
    "load_mesh",
    "load_region2d",
    "load_shape",
    "make_solver",
    "read_result",
    "resolve_parameters",
    "sample_shape",
    "segment",
    "transfer",
    "write_result",
]
