"""What a learner sees: an observation is a tuple of small integer features.

Its own module, below the learners and the loop that drives them, so that each
can name it without importing the other.
"""

from __future__ import annotations

Observation = tuple[int, ...]
"""One step's features, in the task's ``feature_names`` order."""
