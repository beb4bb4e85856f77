"""The spatial runs docs/spatial.md reports, in one command: the 40 s verdicts of the spatial examples and
the planar capture embedded in 3-D against the planar run, requirement by requirement.

    python benchmarks/spatial_verdicts.py [--duration 40] [--only paper|oblique|7dof|7dof-realistic|embedding]
                                          [--base-force "6 N"]

Each case prints its status, whether all five are met, the start of the stable state and every value; the
embedding prints the planar and spatial values and their relative difference. ``7dof-realistic`` is
examples/spatial-7dof.toml with the actuators of examples/realistic-scenario.toml (its [chaser.actuators]:
22 N and 1 N*m on each of the base's axes, 100 N*m each joint), allocated and combined (the plant clipping
combined's command), with the actuators' peaks, allocated's levels and the bound's ``min_time``
(``--base-force``: other thrusters, per base axis). A 40 s spatial run takes 2 to 4 s here with the
compiled law and loop (allocated's realistic one 3.5 to 4.3 s), 18 to 60 s with the Python law
(docs/spatial.md, "Speed"; ``SPACECAPTURE_IMPLEMENTATION=python`` runs it).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.test_spatial_feasibility import realistic_7dof  # noqa: E402  (test support, not shipped)
from tests.test_spatial_law import _oblique_target  # noqa: E402  (test support, not shipped)

from spacecapture import evaluate, simulate  # noqa: E402
from spacecapture.feasibility import feasibility  # noqa: E402
from spacecapture.scenario import Scenario  # noqa: E402
from spacecapture.scenario.files import load_any_scenario  # noqa: E402
from spacecapture.scenario.spatial import SpatialScenario  # noqa: E402

#: The metrics 7dof-realistic prints: what was applied (along any base axis, where the bounds are) and wanted.
_PEAKS = ("peak_base_force_axis", "peak_base_torque_axis", "peak_joint_torque", "peak_wanted_base_force",
          "peak_wanted_base_torque", "peak_wanted_joint_torque", "peak_contact_force")  # fmt: skip


def _show(label: str, evaluation) -> None:
    values = " ".join(
        f"{k}={c.value:.4g}{'' if c.passed else '(FAIL)'}" for k, c in evaluation.requirements.items()
    )
    print(f"{label}: {evaluation.status}, all five {evaluation.all_passed}, stable since "
          f"{evaluation.stable_since}\n    {values}", flush=True)  # fmt: skip


def _limited(scenario: SpatialScenario, name: str, duration: float) -> None:
    started = time.perf_counter()
    result = simulate(scenario, name, duration=duration)
    wall = time.perf_counter() - started
    evaluation = evaluate(result)
    _show(f"7dof-realistic {name}", evaluation)
    bound = feasibility(scenario, duration)  # no run may begin its stable state before min_time
    print(f"    min_time {bound['min_time']:.4g} s (linear {bound['linear_time']:.4g} s, angular "
          f"{bound['angular_time']:.4g} s), feasible {bound['feasible']}", flush=True)  # fmt: skip
    peaks = " ".join(f"{key}={evaluation.metrics[key]:.4g}" for key in _PEAKS)
    print(f"    {peaks}\n    allocation {result.metadata.get('allocation')} message {result.message!r} "
          f"wall {wall:.1f} s", flush=True)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--only", default="")
    parser.add_argument("--base-force", default=None, help='7dof-realistic\'s thrusters, e.g. "6 N"')
    args = parser.parse_args()
    paper = load_any_scenario(ROOT / "examples" / "spatial-paper.toml")
    cases = {
        "paper": [(paper, name) for name in ("combined", "fixed_base", "independent")],
        "oblique": [(_oblique_target(), "combined")],
        "7dof": [(load_any_scenario(ROOT / "examples" / "spatial-7dof.toml"), "combined")],
    }
    for key, runs in cases.items():
        if args.only and args.only != key:
            continue
        for scenario, name in runs:
            _show(f"{key} {name}", evaluate(simulate(scenario, name, duration=args.duration)))
    if not args.only or args.only == "7dof-realistic":
        for name in ("allocated", "combined"):
            _limited(realistic_7dof(args.base_force), name, args.duration)
    if not args.only or args.only == "embedding":
        spatial = evaluate(simulate(paper, "combined", duration=args.duration))
        planar = evaluate(simulate(Scenario(), "combined", duration=args.duration, progress=False))
        for key, check in planar.requirements.items():
            found = spatial.requirements[key].value
            relative = abs(found - check.value) / abs(check.value) if check.value else float("nan")
            print(f"embedding {key}: planar {check.value:.7g} spatial {found:.7g} relative {relative:.2g}")
        print(f"embedding stable since: planar {planar.stable_since} spatial {spatial.stable_since}")


if __name__ == "__main__":
    main()
