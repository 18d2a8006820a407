"""Stage 7 of the pipeline: outputs (result.json, result.npz)."""

from .result_json import FORMAT, result_arrays, result_to_json, write_result

__all__ = ["FORMAT", "result_arrays", "result_to_json", "write_result"]
