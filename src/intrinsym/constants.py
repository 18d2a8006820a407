"""Named tolerances and defaults used across the pipeline, in one place."""

from __future__ import annotations

#: Relative tolerance (of the shape's bounding-box diagonal) under which a
#: length counts as zero: degenerate faces, zero-area shapes.
ZERO_LENGTH_RTOL = 1e-12

#: Candidate points drawn per requested sample before farthest-point
#: selection (sampling/). More gives better blue noise at linear cost.
CANDIDATES_PER_SAMPLE = 16

#: Lower bound on the number of candidates, so small n still sees the whole shape.
MIN_CANDIDATES = 4096

#: Orientation predicates in the 2D inner-distance code treat |cross| below
#: this (relative to the squared polygon extent) as collinear.
COLLINEAR_RTOL = 1e-12
