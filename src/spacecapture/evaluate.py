"""The five compliance requirements of Section 4.1, evaluated on a result."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .result import Result, Status
from .scenario import Scenario

__all__ = ["Evaluation", "RequirementCheck", "evaluate", "PAPER_RESULTS", "capture_metrics"]

#: What the paper reports for the combined strategy (Section 4.3), in SI units; None where it gives none.
PAPER_RESULTS: dict[str, tuple[float | None, str]] = {
    "a_distance": (0.0, "plate attached to the target face"),
    "b_velocity": (0.001, "< 0.1 cm/s"),
    "b_angular_velocity": (np.radians(0.025), "< 0.025 deg/s"),
    "c_base_position": (0.02, "< 0.02 m"),
    "c_base_attitude": (np.radians(0.75), "< 0.75 deg"),
    "d_contact_force": (0.0, "close to zero"),
    "e_stable_time": (20.0, "> 20 s (settles after 13 s)"),
}

_UNITS = {
    "a_distance": "m",
    "b_velocity": "m/s",
    "b_angular_velocity": "rad/s",
    "c_base_position": "m",
    "c_base_attitude": "rad",
    "d_contact_force": "N",
    "e_stable_time": "s",
}


@dataclass(frozen=True)
class RequirementCheck:
    """One requirement: the measured value, the threshold, pass/fail and the margin (threshold - value for
    an upper bound, value - threshold for the stable time: positive when passed)."""

    name: str
    value: float
    threshold: float
    passed: bool
    unit: str

    @property
    def margin(self) -> float:
        return self.value - self.threshold if self.name == "e_stable_time" else self.threshold - self.value

    def to_dict(self) -> dict:
        paper, paper_text = PAPER_RESULTS[self.name]
        return {
            "value": self.value,
            "threshold": self.threshold,
            "passed": self.passed,
            "margin": self.margin,
            "unit": self.unit,
            "paper": paper,
            "paper_text": paper_text,
        }


@dataclass(frozen=True)
class Evaluation:
    """The requirements of one run, with the stable interval they were measured on."""

    strategy: str
    status: str
    requirements: dict[str, RequirementCheck]
    stable_since: float | None
    window: tuple[float, float]

    @property
    def all_passed(self) -> bool:
        return self.status == Status.COMPLETED.value and all(r.passed for r in self.requirements.values())

    def to_dict(self) -> dict:
        return {
            "strategy": self.strategy,
            "status": self.status,
            "requirements": {name: r.to_dict() for name, r in self.requirements.items()},
            "all_passed": self.all_passed,
            "stable_since": self.stable_since,
            "window": list(self.window),
        }


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def capture_metrics(result: Result, scenario: Scenario) -> dict[str, np.ndarray]:
    """Time series behind the requirements and Fig. 12-16.

    ``distance``: signed distance from the centre of the contact face to the target box (<= 0 inside);
    ``relative_attitude``: plate angle minus target angle, folded to the nearest face (+-45 deg);
    ``target_speed`` / ``target_spin``: the target's velocity and angular velocity relative to the base;
    ``base_displacement`` / ``base_rotation``: the base's departure from its initial pose.
    """
    face = result["ee_pose"]
    target = result["target_pose"]
    a, b = scenario.target.size
    d = face[:, :2] - target[:, :2]
    c, s = np.cos(target[:, 2]), np.sin(target[:, 2])
    local = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
    excess = np.abs(local) - np.array([a / 2, b / 2])
    outside = np.linalg.norm(np.maximum(excess, 0.0), axis=1)
    distance = outside + np.minimum(excess.max(axis=1), 0.0)
    attitude = _wrap(face[:, 2] - target[:, 2])
    attitude = (attitude + np.pi / 4) % (np.pi / 2) - np.pi / 4
    q, qd = result["q"], result["qd"]
    relative = result["target_twist"] - qd[:, :3]
    return {
        "distance": distance,
        "relative_attitude": attitude,
        "target_speed": np.hypot(relative[:, 0], relative[:, 1]),
        "target_spin": relative[:, 2],
        "base_displacement": np.hypot(q[:, 0] - q[0, 0], q[:, 1] - q[0, 1]),
        "base_rotation": _wrap(q[:, 2] - q[0, 2]),
    }


def evaluate(result: Result, scenario: Scenario | None = None) -> Evaluation:
    """Evaluate the five requirements of Section 4.1.

    The stable state (requirements b, d, e; DESIGN.md) is the final interval in which distance, target
    velocity and angular velocity relative to the base, and contact force all stay within their
    thresholds; (e) asks it to last ``requirements.stable_time``. (a), (b) and (d) report the worst value
    over the last ``stable_time`` seconds of the run, the interval the stable state must cover; (c) the
    worst base displacement over the whole run.
    """
    if scenario is None:
        scenario = Scenario.model_validate(result.metadata["scenario"])
    req = scenario.requirements
    t = result.t
    m = capture_metrics(result, scenario)
    force = result["contact_force"]
    distance = np.maximum(m["distance"], 0.0)
    spin = np.abs(m["target_spin"])
    ok = (
        (distance <= req.distance)
        & (m["target_speed"] <= req.velocity)
        & (spin <= req.angular_velocity)
        & (force <= req.contact_force)
    )
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        stable_since = float(t[0])
    elif bad[-1] == len(t) - 1:
        stable_since = None
    else:
        stable_since = float(t[bad[-1] + 1])
    stable_time = 0.0 if stable_since is None else float(t[-1] - stable_since)
    start = t[-1] - req.stable_time
    window = t >= start

    def worst(series: np.ndarray) -> float:
        return float(np.max(series[window]))

    values = {
        "a_distance": (worst(distance), req.distance),
        "b_velocity": (worst(m["target_speed"]), req.velocity),
        "b_angular_velocity": (worst(spin), req.angular_velocity),
        "c_base_position": (float(m["base_displacement"].max()), req.base_position),
        "c_base_attitude": (float(np.abs(m["base_rotation"]).max()), req.base_attitude),
        "d_contact_force": (worst(force), req.contact_force),
    }
    checks = {
        name: RequirementCheck(name, value, threshold, bool(value <= threshold), _UNITS[name])
        for name, (value, threshold) in values.items()
    }
    checks["e_stable_time"] = RequirementCheck(
        "e_stable_time", stable_time, req.stable_time, bool(stable_time >= req.stable_time), "s"
    )
    return Evaluation(
        strategy=str(result.metadata.get("strategy", "")),
        status=result.status.value,
        requirements=checks,
        stable_since=stable_since,
        window=(float(max(start, t[0])), float(t[-1])),
    )
