"""Stage 5 of the pipeline: scales by clustering symmetric pairs (paper, Sec. 5).

Each symmetric pair gets its intrinsic distance profile (IDP, :mod:`.idp`);
the symmetry scale matrix (SSM) holds the EMD-hat between profiles
(:mod:`.emd`, exactly as pyemd computes it); self-tuning spectral clustering
(:mod:`intrinsym.clustering`) splits the pairs into scale clusters.
"""

from .emd import emd_hat_1d, emd_hat_matrix
from .idp import intrinsic_distance_profiles, mean_width_signature, width_signature

__all__ = ["emd_hat_1d", "emd_hat_matrix", "intrinsic_distance_profiles", "mean_width_signature",
           "width_signature"]
