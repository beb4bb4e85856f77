"""The dev cases design rule L was developed on (issue 26's follow-up; none a point of
examples/realistic-grid.toml or realistic-grid2.toml): examples/realistic-scenario.toml at approach 0, 8,
12 deg and 0.17 m/s, and five more, each run with ``allocated`` for 40 s.

    python benchmarks/capture_dev_cases.py [all|a0,a8,...] [control JSON] [seeds, e.g. 0,1,2]
"""

from __future__ import annotations

import copy
import json
import sys
import tomllib
from pathlib import Path

import numpy as np
from numpy import radians as deg

from spacecapture import evaluate, simulate
from spacecapture.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "a0": {"approach_angle": 0.0},
    "a8": {"approach_angle": deg(8)},
    "a12": {"approach_angle": deg(12)},
    "a5s10": {"approach_angle": deg(5), "speed": 0.10, "lateral_offset": 0.03, "spin": deg(2)},
    "a10s21": {"approach_angle": deg(10), "speed": 0.21, "lateral_offset": 0.05, "spin": deg(1)},
    "a13s12m": {"approach_angle": deg(13), "speed": 0.12, "lateral_offset": 0.02, "spin": deg(3),
                "mass": 1.6},
    "a3s22l": {"approach_angle": deg(3), "speed": 0.22, "lateral_offset": 0.06, "spin": deg(0.5),
               "mass": 0.7},
    "a9s08f": {"approach_angle": deg(9), "speed": 0.08, "lateral_offset": 0.01, "spin": deg(3.5),
               "friction": 0.25},
}  # fmt: skip


def scenario(name: str, control: dict | None = None, seed: int = 0):
    data = tomllib.loads((ROOT / "examples" / "realistic-scenario.toml").read_text())
    case = dict(CASES[name])
    scale, friction = case.pop("mass", None), case.pop("friction", None)
    data = copy.deepcopy(data)
    data.setdefault("initial", {})["target"] = case
    if scale:
        data["target"] = {"mass": 115.0 * scale, "inertia": 6.11 * scale}
    if friction:
        data["contact"] = {"friction": friction}
    if control:
        data["control"] = control
    data["sensing"]["seed"] = seed
    return scenario_from_dict(data)


def main() -> None:
    names = sys.argv[1].split(",") if len(sys.argv) > 1 and sys.argv[1] != "all" else list(CASES)
    control = json.loads(sys.argv[2]) if len(sys.argv) > 2 and sys.argv[2] else None
    seeds = [int(x) for x in sys.argv[3].split(",")] if len(sys.argv) > 3 else [0]
    met = total = 0
    for name in names:
        for seed in seeds:
            s = scenario(name, control, seed)
            ev = evaluate(simulate(s, "allocated", duration=40.0, progress=False), s)
            r = {k: c.value for k, c in ev.requirements.items()}
            failed = [k for k, c in ev.requirements.items() if not c.passed]
            met, total = met + ev.all_passed, total + 1
            print(f"{name:8s} seed={seed} met={ev.all_passed!s:5s} a={r['a_distance'] * 100:.2f} cm "
                  f"b={r['b_velocity'] * 1e3:.2f} mm/s {np.degrees(r['b_angular_velocity']):.3f} deg/s "
                  f"{ev.status} failed={failed}")  # fmt: skip
    print(f"met all five {met} of {total}")


if __name__ == "__main__":
    main()
