"""Strategy ``none``: no base control, no joint torques; the end-effector's springs alone."""

from __future__ import annotations

from ..interface import Command, ControllerBase, LawInC, Measurement
from ..scenario import Scenario
from .registry import register_strategy


@register_strategy("none")
class NoControl(ControllerBase):
    """No control at all: a free-floating chaser with a passive end-effector (the command is always zero)."""

    describe = {"base_law": "none", "jacobian": "none", "compensates": "nothing"}

    def reset(self, scenario: Scenario, first: Measurement) -> None:
        self._command = Command.zero(scenario.chaser.n_links)

    def __call__(self, t: float, measurement: Measurement) -> Command:
        return self._command

    def law_in_c(self) -> LawInC:
        """For the loop in C: a constant command, held from the start without a call per sample."""
        return LawInC.constant(self._command)
