"""Stage 7 of the pipeline: outputs (result.json, result.npz, labels on the whole shape, coloured meshes)."""

from .labels import ShapeLabels, sample_labels, shape_labels
from .result_json import FORMAT, result_arrays, result_to_json, write_result, write_scale_meshes

__all__ = ["FORMAT", "ShapeLabels", "result_arrays", "result_to_json", "sample_labels", "shape_labels",
           "write_result", "write_scale_meshes"]
