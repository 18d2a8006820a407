"""Segmentation: the paper's segmentation enhancement (Sec. 7, Fig. 12).

"We first over-segment the models using any shape segmentation method based
on the minima rule [Shamir 2008] and then merge the segments with the
corresponding symmetry clusters." Two steps, each on arrays:

- :mod:`.minima3d` (meshes: watershed of the concavity, part boundaries along
  concave creases) and :mod:`.minima2d` (regions: cuts through the contour's
  negative curvature minima) over-segment the shape;
- :mod:`.snap` moves each symmetry's boundary onto the segments' boundaries
  where they are near, and leaves it where no segment boundary is.
"""
