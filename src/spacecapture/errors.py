"""Exceptions of the package. Each subclasses the built-in that a caller would expect."""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario (file, key or value) is malformed.

    The message names the field, the value and what is allowed.
    """


class SimulationDiverged(RuntimeError):
    """A simulation produced a non-finite or unphysical state."""
