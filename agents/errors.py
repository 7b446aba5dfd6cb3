"""Exceptions raised by the learners."""

from __future__ import annotations


class ConfigError(ValueError):
    """A learner argument is invalid; the message names the valid values."""
