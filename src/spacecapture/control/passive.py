"""Strategy ``none``: no base control, no joint torques; the end-effector's springs alone."""

from __future__ import annotations

from ..plant.plant import Command, Measurement
from ..scenario import Scenario
from .registry import register_strategy


@register_strategy("none")
class NoControl:
    """A free-floating chaser with a passive end-effector: the command is always zero."""

    def reset(self, scenario: Scenario) -> None:
        self._command = Command.zero(scenario.chaser.n_links)

    def __call__(self, t: float, measurement: Measurement) -> Command:
        return self._command
