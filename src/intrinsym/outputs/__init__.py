"""Stage 7 of the pipeline: outputs (result.json, result.npz, labels on the whole shape, coloured meshes)."""

from .labels import ShapeLabels, sample_labels, shape_labels
from .result_json import FORMAT, read_result, result_arrays, result_to_json, write_result, write_scale_meshes
from .transfer import dense_map, dense_maps, transfer

__all__ = ["FORMAT", "ShapeLabels", "dense_map", "dense_maps", "read_result", "result_arrays", "result_to_json",
           "sample_labels", "shape_labels", "transfer", "write_result", "write_scale_meshes"]
