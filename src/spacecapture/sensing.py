"""What the controller is given: the physics state ``sensing.delay`` old, with white Gaussian noise
(``[sensing]`` of the scenario). Both loops apply it the same way, bit for bit.

The noise of every control sample is drawn before the run, from ``sensing.seed``, into a table in the
coordinates of the state ``[qpos, qvel]``: each ``Measurement`` field's noise lands on the coordinates it
reads. ``target_pose`` and ``target_twist`` are relative to the base, so the target's coordinates carry
the base's noise plus their own: the relative quantity then has exactly its own noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .layout import ChainLayout
from .scenario import Scenario

__all__ = ["SensingPlan", "sensing_plan"]


@dataclass(frozen=True)
class SensingPlan:
    """``delay`` physics steps of age and the additive ``noise`` (samples, 2 nq) of each control sample
    on ``[qpos, qvel]``."""

    delay: int
    noise: np.ndarray

    def measured(self, history: np.ndarray, step: int, sample: int) -> np.ndarray:
        """The state the controller is given at ``step``: ``history[max(step - delay, 0) % (delay + 1)]``
        (the ring of the last delay + 1 states) plus the sample's noise."""
        return history[max(step - self.delay, 0) % (self.delay + 1)] + self.noise[sample]


def _columns(layout: ChainLayout) -> dict[str, tuple[int, ...]]:
    """The ``qpos`` coordinates each pose field reads (rates: the same in ``qvel``)."""
    base, joints, springs, target = layout.base, layout.joints, layout.springs, layout.target
    return {
        "base": tuple(range(base.start, base.stop)),
        "joints": tuple(range(joints.start, joints.stop)),
        "springs": tuple(range(springs.start, springs.stop)),
        "target": tuple(range(target.start, target.stop)),
    }


#: The field of each part of the state, for poses and for rates.
_FIELDS = {
    "base": ("base_pose", "base_twist"),
    "joints": ("joint_angles", "joint_rates"),
    "springs": ("spring_offsets", "spring_rates"),
    "target": ("target_pose", "target_twist"),
}


def sensing_plan(scenario: Scenario, layout: ChainLayout, samples: int) -> SensingPlan | None:
    """The delay and the noise table of a run of ``samples`` control samples; None when the controller is
    given the truth (no delay, no noise): the loops then read the state itself."""
    sim, sensing = scenario.simulation, scenario.sensing
    if not sensing.active:
        return None
    delay = sim.steps_per(sensing.delay, "delay") if sensing.delay > 0 else 0
    nq = layout.n + 3
    noise = np.zeros((samples, 2 * nq))
    rng = np.random.default_rng(sensing.seed)
    columns = _columns(layout)
    for offset, which in ((0, 0), (nq, 1)):
        drawn = {}
        for part, fields in _FIELDS.items():
            name = fields[which]
            sigma = np.broadcast_to(np.asarray(getattr(sensing.noise, name)), (len(columns[part]),))
            drawn[part] = rng.standard_normal((samples, len(columns[part]))) * sigma
        for part, cols in columns.items():
            noise[:, [offset + c for c in cols]] = drawn[part]
        target = [offset + c for c in columns["target"]]
        noise[:, target] += drawn["base"]
    return SensingPlan(delay, noise)
