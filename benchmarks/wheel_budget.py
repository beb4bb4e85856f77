"""Where the wheels' torque goes: ``allocated`` on the realistic spacecraft, one sensor's noise at a time.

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

FIELDS = ("joint_angles", "joint_rates", "spring_offsets", "spring_rates", "base_pose", "base_twist",
          "target_pose", "target_twist")  # fmt: skip


def _scenario(data: dict, noise: dict, **target):
    d = copy.deepcopy(data)
    d.setdefault("sensing", {})["noise"] = noise
    d.setdefault("initial", {})["target"] = {"spin": 0.0, **target}
    d["contact"] = {"friction": 0.3}
    return scenario_from_dict(d)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=Path("examples/realistic-scenario.toml"))
    parser.add_argument("--duration", type=float, default=8.0)
    args = parser.parse_args()
    data = tomllib.loads(args.scenario.read_text())
    given = data.get("sensing", {}).get("noise", {})
    quiet = dict.fromkeys(FIELDS, 0)
    print("noise            wheel at its bound (t > 5 s)   wheel command std [N*m]")
    for label in ("none", *[f for f in FIELDS if f in given], "all"):
        noise = {**quiet, label: given[label]} if label in given else (given if label == "all" else quiet)
        scenario = _scenario(data, noise)
        result = simulate(scenario, "allocated", duration=args.duration, progress=False)
        torque = result["base_wrench"][result.t > 5.0, 2]
        bound = scenario.chaser.actuators.base_torque or np.inf
        print(f"{label:16s} {np.mean(np.abs(torque) >= 0.99 * bound):6.0%}"
              f"                          {torque.std():.3f}")  # fmt: skip
    print("\n10 deg approach, mu = 0.3, 30 s, every noise field as given:")
    for wheels in ("as given", "unlimited"):
        d = copy.deepcopy(data)
        if wheels == "unlimited":
            d["chaser"]["actuators"]["base_torque"] = "unlimited"
        scenario = _scenario(d, given, approach_angle="10 deg")
        result = simulate(scenario, "allocated", duration=30.0, progress=False)
        e = evaluate(result, scenario)
        peak = np.abs(result["base_wrench"][:, 2]).max()
        speed = e.requirements["b_velocity"].value * 1000
        print(f"  wheels {wheels:9s}: all five {e.all_passed}, target speed relative to the base in the "
              f"final window {speed:.1f} mm/s, peak wheel torque {peak:.2f} N*m")  # fmt: skip


if __name__ == "__main__":
    main()
