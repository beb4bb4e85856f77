"""Which navigation error the 7-DOF capture on the realistic spacecraft does not survive (docs/spatial.md,
"Sensing in 3-D"): examples/spatial-7dof-realistic.toml with `allocated` for 40 s, with another seed and
with each part of its [sensing] alone, one run each, the five requirements' values printed.

    python benchmarks/spatial_sensing_parts.py [--duration 40] [--only NAME]
    python benchmarks/spatial_sensing_parts.py --cost [--duration 10]

A run takes 35 to 70 s here (the Python law and its program each sample). ``--cost``: the sensing's own
cost, the trajectory the same: the example without [sensing] and with every field timed at the control
rate without errors (the same run bit for bit), alternated twice, each run's loop wall time printed.
"""

from __future__ import annotations

import argparse
import copy
import time
import tomllib
from collections.abc import Callable
from pathlib import Path

from spacecapture import evaluate, simulate
from spacecapture.scenario.files import spatial_scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
TARGET, BASE = ("target_pose", "target_twist"), ("base_pose", "base_twist")
ARM = ("joint_angles", "joint_rates", "spring_offsets", "spring_rates")
#: The contact force above which the plate holds the target [N] (the first impact's threshold's tenth).
CONTACT = 0.5


def _keep(*fields: str) -> Callable[[dict], None]:
    """Keep these tables of [sensing] (and its delay), drop the others."""

    def change(sensing: dict) -> None:
        for key in [k for k in sensing if k not in (*fields, "delay")]:
            sensing.pop(key)

    return change


def _base_markov_alone(sensing: dict) -> None:
    _keep("base_pose")(sensing)
    sensing["base_pose"] = {
        k: v for k, v in sensing["base_pose"].items() if k in ("rate", "markov", "markov_time")
    }


def _base_but_markov(sensing: dict) -> None:
    _keep(*BASE)(sensing)
    sensing["base_pose"] = {
        k: v for k, v in sensing["base_pose"].items() if k not in ("markov", "markov_time")
    }


#: Each case: what it does to the example's [sensing] table.
CASES: dict[str, Callable[[dict], None]] = {
    "all": lambda sensing: None,
    "seed 1": lambda sensing: sensing.update(seed=1),
    "the target's navigation alone": _keep(*TARGET),
    "all but the target's navigation": _keep(*BASE, *ARM),
    "the base's navigation alone": _keep(*BASE),
    "the encoders and springs alone": _keep(*ARM),
    "the base position's Gauss-Markov alone": _base_markov_alone,
    "the base's navigation but that Gauss-Markov": _base_but_markov,
}


def cost(data: dict, duration: float) -> None:
    """The loop's wall time without [sensing] and with a plan that changes nothing, alternated twice; both
    the Python law and loop (the sensing's cost in the Python reference; compiled, a sensed run's law and
    sensing run in C: benchmarks/bench_spatial_sensed.py)."""
    plain = {k: v for k, v in data.items() if k != "sensing"}
    timed = {field: {"rate": "1 kHz"} for field in data["sensing"] if field != "delay"}
    cases = {
        "without [sensing]": spatial_scenario_from_dict(plain),
        "every field at 1 kHz, no error": spatial_scenario_from_dict({**plain, "sensing": timed}),
    }
    for _ in range(2):
        for name, scenario in cases.items():
            result = simulate(
                scenario, "allocated", duration=duration, progress=False, implementation="python"
            )
            print(f"{name}: {result.metadata['wall_time_s']:.2f} s", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--only", choices=sorted(CASES), default=None)
    parser.add_argument("--cost", action="store_true")
    args = parser.parse_args()
    data = tomllib.loads((ROOT / "examples" / "spatial-7dof-realistic.toml").read_text())
    if args.cost:
        cost(data, args.duration or 10.0)
        return
    for name, change in CASES.items():
        if args.only and name != args.only:
            continue
        case = copy.deepcopy(data)
        change(case["sensing"])
        scenario = spatial_scenario_from_dict(case, name)
        wall = time.perf_counter()
        result = simulate(scenario, "allocated", duration=args.duration or 40.0, progress=False)
        evaluation = evaluate(result, scenario)
        values = ", ".join(
            f"{k} {c.value:.3g}{'' if c.passed else '!'}" for k, c in evaluation.requirements.items()
        )
        verdict = "all five met" if evaluation.all_passed else "not all five"
        force = evaluation.metrics["peak_base_force_axis"]
        touching = result["t"].ravel()[result["contact_force"].ravel() > CONTACT]
        held = f"{touching[0]:.2f} to {touching[-1]:.2f} s" if touching.size else "never"
        print(f"{name}: {result.status.value}, {verdict}; {values}; peak base force along an axis "
              f"{force:.3g} N; contact above {CONTACT} N from {held}; {time.perf_counter() - wall:.0f} s",
              flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
