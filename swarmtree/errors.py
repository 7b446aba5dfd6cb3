"""The exceptions swarmtree raises on bad input: one class per kind of failure.

Every one derives from ``SwarmtreeError``, so ``except SwarmtreeError`` catches
whatever the library refuses; each also derives from ``ValueError``, as bad
input is.  Messages say what was wrong and what is valid.

    SwarmtreeError
    ├── ConfigError       an argument or configuration is invalid
    ├── TreeError         arrays that do not form a valid abstraction tree
    └── CodecError        bytes that do not decode to a valid document
        ├── CheckpointError   ... a learner or run checkpoint
        └── WireError         ... a message of the service, received or about to be sent

Modules derive their own from these (``OptimumError``, ``MeanFieldError``,
``SocietyDataError``, ``TableError``, ``CertificateError``, ``BrokerUnreachable``);
``tests/test_errors.py`` checks that every error class in the code base does.
"""

from __future__ import annotations


class SwarmtreeError(ValueError):
    """Base of every error swarmtree raises on bad input."""


class ConfigError(SwarmtreeError):
    """An argument or configuration is invalid; the message names the valid values."""


class TreeError(SwarmtreeError):
    """Arrays that do not form a valid abstraction tree."""


class CodecError(SwarmtreeError):
    """Bytes that are not a valid swarmtree document: damaged, foreign, of another
    version, too large, or holding a value the format does not allow."""


class CheckpointError(CodecError):
    """A checkpoint that is damaged, foreign, of another version, or invalid."""


class WireError(CodecError):
    """A payload received over the network (or about to be sent) that is not a valid
    swarmtree message: damaged, foreign, of another version, too large, from another
    sender than expected, or holding a field or a learner the format does not allow."""
