"""Error types of the topic contract: every decoder and the bag I/O raise only these."""

from __future__ import annotations


class ContractError(ValueError):
    """Base of all gear_msgs_py errors: input that does not meet the topic contract."""


class CodecError(ContractError):
    """A message could not be encoded or decoded (wrong type, size, layout or values)."""


class ConfigError(ContractError):
    """A rig configuration is invalid (unknown schema version, missing or contradictory fields)."""


class BagError(ContractError):
    """A bag could not be written, read or recovered."""
