"""Exceptions of the package. Each subclasses the built-in that a caller would expect."""

from __future__ import annotations

__all__ = ["CommandError", "ControllerError", "ScenarioError"]


class ScenarioError(ValueError):
    """A scenario (file, key or value) is malformed.

    The message names the field, the value and what is allowed.
    """


class CommandError(TypeError, ValueError):
    """A controller returned something other than a :class:`~spacecapture.Command` of the right shapes.

    The message names the strategy, what it returned and what is expected.
    """


class ControllerError(RuntimeError):
    """A controller raised during a run (:meth:`spacecapture.Result.raise_for_status`). The message is the
    run's; ``traceback`` is the controller's traceback as text, and ``__cause__`` the exception itself when
    the run was in this process."""

    def __init__(self, message: str, traceback: str = "") -> None:
        super().__init__(message + (f"\n{traceback}" if traceback else ""))
        self.traceback = traceback
