"""Stage 4 of the pipeline: symmetric point pairs by two-pair voting (paper, Sec. 4)."""

from .criterion import criterion_deviation, pairs_satisfying
from .vote import Voting, vote

__all__ = ["Voting", "criterion_deviation", "pairs_satisfying", "vote"]
