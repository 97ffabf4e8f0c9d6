"""The error base of gear_twin_sim: every error the simulator raises on purpose derives from it.

A caller (a CLI, the twin node) catches ``GearTwinSimError`` to turn any of them into one line.
Bad input (a gear or rig file, a scenario, a fault, an encoder model, an operating point) is
also a ``ValueError``: ``GearTwinSimInputError``. A solve that cannot proceed on valid input (a
contact loop that does not converge) is a ``RuntimeError``: ``dynamics.errors.SolverError``.
"""

from __future__ import annotations


class GearTwinSimError(Exception):
    """Base of every gear_twin_sim error."""


class GearTwinSimInputError(GearTwinSimError, ValueError):
    """Input the simulator cannot use; the message names the input and the value."""


class ScenarioError(GearTwinSimInputError):
    """A scenario file or value is invalid; the message names the file, key and line.

    Defined here, not in scenario.py, so that the checks scenario.py calls (validation.py) can
    raise it without importing the scenario module.
    """
