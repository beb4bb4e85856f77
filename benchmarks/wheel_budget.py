"""Where the wheels' torque goes: ``allocated`` on the realistic spacecraft, one sensor's noise at a time,
with the scenario's controller and with the paper's (no estimator, the paper's base gains, no profile).

    python benchmarks/wheel_budget.py [--scenario examples/realistic-scenario.toml] [--duration 8]

A capture with 1 N*m wheels must spend them removing the angular momentum the target brings (about the
base's centre of mass: 13 N*m*s at a 10 deg approach, ``spacecapture.feasibility``). This prints, for a
head-on capture (mu = 0.3) with no noise, with each noise field of the scenario alone and with all of
them, the fraction of control samples after 5 s (the target stopped) at which the wheel command sits at
its bound, and its standard deviation: what the noise costs of the wheels' budget. Then the 10 deg
approach with the wheels as they are and unlimited: whether the wheels are what stops the capture.
"""

from __future__ import annotations

import argparse
import copy
import tomllib
from pathlib import Path

import numpy as np

from spacecapture import evaluate, simulate
from spacecapture.scenario import scenario_from_dict

#: The scenario's controller keys that the paper's controller leaves at their defaults (raw measurements,
#: the paper's base gains, no capture profile): dropping them gives the paper's on the same spacecraft.
ESTIMATOR_KEYS = ("joint_filter", "held_base_kinematics", "momentum_budget", "base_kp", "base_kd")

FIELDS = ("joint_angles", "joint_rates", "spring_offsets", "spring_rates", "base_pose", "base_twist",
          "target_pose", "target_twist")  # fmt: skip


def _scenario(data: dict, noise: dict, **target):
    d = copy.deepcopy(data)
    d.setdefault("sensing", {})["noise"] = noise
    d.setdefault("initial", {})["target"] = {"spin": 0.0, **target}
    d["contact"] = {"friction": 0.3}
    return scenario_from_dict(d)


def _wheel(data: dict, noise: dict, duration: float) -> tuple[float, float]:
    """The fraction of samples after 5 s with the wheel at its bound, and the wheel command's std."""
    scenario = _scenario(data, noise)
    result = simulate(scenario, "allocated", duration=duration, progress=False)
    torque = result["base_wrench"][result.t > 5.0, 2]
    bound = scenario.chaser.actuators.base_torque or np.inf
    return float(np.mean(np.abs(torque) >= 0.99 * bound)), float(torque.std())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=Path("examples/realistic-scenario.toml"))
    parser.add_argument("--duration", type=float, default=8.0)
    args = parser.parse_args()
    data = tomllib.loads(args.scenario.read_text())
    papers = copy.deepcopy(data)
    for key in ESTIMATOR_KEYS:
        papers.setdefault("control", {}).pop(key, None)
    given = data.get("sensing", {}).get("noise", {})
    quiet = dict.fromkeys(FIELDS, 0)
    print("wheel at its bound after 5 s (its command's std, N*m): the scenario's controller | the paper's")
    for label in ("none", *[f for f in FIELDS if f in given], "all"):
        noise = {**quiet, label: given[label]} if label in given else (given if label == "all" else quiet)
        (ours, ours_std), (paper, paper_std) = _wheel(data, noise, args.duration), _wheel(
            papers, noise, args.duration)  # fmt: skip
        print(f"{label:16s} {ours:5.0%} ({ours_std:.3f}) | {paper:5.0%} ({paper_std:.3f})")
    print("\n10 deg approach, mu = 0.3, 30 s, every noise field as given:")
    for wheels, controller in (("as given", data), ("as given", papers), ("unlimited", papers)):
        d = copy.deepcopy(controller)
        if wheels == "unlimited":
            d["chaser"]["actuators"]["base_torque"] = "unlimited"
        scenario = _scenario(d, given, approach_angle="10 deg")
        result = simulate(scenario, "allocated", duration=30.0, progress=False)
        e = evaluate(result, scenario)
        peak = np.abs(result["base_wrench"][:, 2]).max()
        speed = e.requirements["b_velocity"].value * 1000
        which = "the paper's" if controller is papers else "the scenario's"
        print(
            f"  {which} controller, wheels {wheels:9s}: all five {e.all_passed}, target speed relative "
            f"to the base in the final window {speed:.1f} mm/s, peak wheel torque {peak:.2f} N*m"
        )


if __name__ == "__main__":
    main()
