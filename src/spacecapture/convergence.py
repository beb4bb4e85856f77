"""Convergence in the physics step: the same capture on a ladder of steps for each integrator, so that a
verdict is published only where a finer step gives the same one. A spatial scenario's runs are the spatial
loop's (:func:`~spacecapture.spatial_simulate.simulate_spatial`), judged in 3-D."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from .errors import ScenarioError
from .requirements import REQUIREMENTS, Evaluation
from .result import Result
from .scenario import Scenario
from .scenario.files import any_scenario_from_dict
from .scenario.spatial import SpatialScenario
from .simulate import simulate
from .spatial_requirements import evaluate_run

__all__ = ["ConvergenceRun", "ConvergenceStudy", "DEFAULT_STEPS", "converge"]

#: The ladder of physics steps [s]: divisors of the 1 ms control period.
DEFAULT_STEPS = (1e-3, 5e-4, 2.5e-4, 1.25e-4)
DEFAULT_INTEGRATORS = ("Euler", "implicitfast", "RK4")
#: A setting agrees with the finest when its verdicts match and its stable-since is this close [s].
STABLE_SINCE_TOLERANCE = 0.5


@dataclass(frozen=True)
class ConvergenceRun:
    """One capture of the ladder: its setting, requirement values and verdicts, and what it cost."""

    integrator: str
    step: float
    status: str
    values: dict[str, float]
    passed: dict[str, bool]
    all_passed: bool
    stable_since: float | None
    peak_contact_force: float
    impulse_balance_error: float
    wall_time: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class ConvergenceStudy:
    """The runs of a ladder and the setting chosen from them."""

    strategy: str
    runs: list[ConvergenceRun] = field(default_factory=list)

    @property
    def reference(self) -> ConvergenceRun:
        """The finest run: the smallest step, RK4 where it was run at that step (the highest order)."""
        finest = min(r.step for r in self.runs)
        candidates = [r for r in self.runs if r.step == finest]
        return next((r for r in candidates if r.integrator == "RK4"), candidates[0])

    def agrees(self, run: ConvergenceRun) -> bool:
        """Same verdict on every requirement as the reference, and stable-since within the tolerance."""
        ref = self.reference
        if run.passed != ref.passed or run.status != ref.status:
            return False
        if (run.stable_since is None) != (ref.stable_since is None):
            return False
        return run.stable_since is None or abs(run.stable_since - (ref.stable_since or 0.0)) <= (
            STABLE_SINCE_TOLERANCE
        )

    def choice(self) -> ConvergenceRun | None:
        """The cheapest run (by wall time) that agrees with the reference, the reference excluded unless
        nothing else agrees; None if the ladder has a single run."""
        others = [r for r in self.runs if r is not self.reference and self.agrees(r)]
        return min(others, key=lambda r: r.wall_time) if others else None

    def to_dict(self) -> dict[str, Any]:
        choice = self.choice()
        return {
            "strategy": self.strategy,
            "reference": {"integrator": self.reference.integrator, "step": self.reference.step},
            "stable_since_tolerance": STABLE_SINCE_TOLERANCE,
            "choice": None if choice is None else {"integrator": choice.integrator, "step": choice.step},
            "runs": [r.to_dict() | {"agrees": self.agrees(r)} for r in self.runs],
        }


def _setting(
    scenario: Scenario | SpatialScenario, integrator: str, step: float
) -> Scenario | SpatialScenario:
    data = scenario.model_dump()
    data["simulation"] = {**data["simulation"], "integrator": integrator, "physics_step": step}
    return any_scenario_from_dict(data, source=f"converge ({integrator}, {step:g} s)")


def impulse_balance_error(
    result: Result, evaluation: Evaluation, scenario: Scenario | SpatialScenario
) -> float:
    """The run's momentum balance's largest miss: the planar metric (:mod:`spacecapture.metrics`: over the
    momentum the target brought); in 3-D the total balance's of :func:`~spacecapture.spatial_momentum.
    spatial_momentum`, the larger of its linear and angular misses, each over the largest impulse of its
    kind."""
    if not isinstance(scenario, SpatialScenario):
        return evaluation.metrics["impulse_balance_error"]
    from .spatial_momentum import spatial_momentum

    return max(spatial_momentum(result, scenario).errors())


def converge(
    scenario: Scenario | SpatialScenario,
    strategy: str = "combined",
    *,
    steps: tuple[float, ...] = DEFAULT_STEPS,
    integrators: tuple[str, ...] = DEFAULT_INTEGRATORS,
    duration: float | None = None,
    progress: bool = False,
) -> ConvergenceStudy:
    """Run the capture for every integrator at every step (one after another, so that the wall times
    compare). Raises :class:`ScenarioError` for a step that the control and log periods are not whole
    multiples of, or an unknown integrator, before anything runs."""
    settings = [_setting(scenario, i, s) for i in integrators for s in sorted(steps, reverse=True)]
    if not settings:
        raise ScenarioError("converge: give at least one step and one integrator")
    study = ConvergenceStudy(strategy)
    simulate(settings[0], strategy, duration=settings[0].simulation.control_period, progress=False)  # warm
    for setting in settings:
        start = time.perf_counter()
        result = simulate(setting, strategy, duration=duration, progress=progress)
        wall = time.perf_counter() - start
        evaluation = evaluate_run(result, setting)
        checks = evaluation.requirements
        study.runs.append(ConvergenceRun(
            integrator=setting.simulation.integrator,
            step=setting.simulation.physics_step,
            status=result.status.value,
            values={r.key: checks[r.key].value for r in REQUIREMENTS},
            passed={r.key: checks[r.key].passed for r in REQUIREMENTS},
            all_passed=evaluation.all_passed,
            stable_since=evaluation.stable_since,
            peak_contact_force=evaluation.metrics["peak_contact_force"],
            impulse_balance_error=impulse_balance_error(result, evaluation, setting),
            wall_time=wall,
        ))  # fmt: skip
    return study
