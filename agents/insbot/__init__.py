"""InsBot, the insect-like robot of the mixed society (thesis ch. 2): a behaviour-based controller.

``perception`` (the perceptual schema, sec. 2.4.1), ``motor`` (potential-field
behaviours and their fusion, sec. 2.4.2), ``table`` (the arbiter's probability
table, as data), ``arbiter`` (the probabilistic state machine, Fig. 2.10) and
``controller`` (all of them for a batch of robots, one ``act`` per 50 ms cycle).
"""

from __future__ import annotations

from agents.insbot.controller import InsBotConfig, InsBotController
from agents.insbot.table import ProbabilityTable, TableError, derive_table, load_table

__all__ = [
    "InsBotConfig",
    "InsBotController",
    "ProbabilityTable",
    "TableError",
    "derive_table",
    "load_table",
]
