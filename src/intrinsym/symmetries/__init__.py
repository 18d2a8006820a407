"""Stage 6 of the pipeline: partial symmetries within each scale (paper, Sec. 6)."""

from .scm import SymmetryCorrespondence, set_deviations, symmetry_correspondence, translation_bounds

__all__ = ["SymmetryCorrespondence", "set_deviations", "symmetry_correspondence", "translation_bounds"]
