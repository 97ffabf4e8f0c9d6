"""Errors of the dynamic model, each a ValueError subclass with a sentence naming the input."""

from __future__ import annotations


class ModelError(ValueError):
    """The structural model (elements, rig file, options) is invalid."""


class SolverError(ValueError):
    """The time integration or its contact loop could not proceed (e.g. no convergence)."""
