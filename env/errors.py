"""Exceptions raised by the environments."""

from __future__ import annotations


class ConfigError(ValueError):
    """An environment argument is invalid; the message names the valid values."""
