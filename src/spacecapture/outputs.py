"""What a command leaves in its folder: figures, energy budget, animation, report page."""

from __future__ import annotations

import json
from pathlib import Path

from .energy import energy_budget
from .evaluate import Evaluation
from .result import Result
from .scenario import Scenario

__all__ = ["write_capture_outputs"]


def write_capture_outputs(
    folder: Path,
    scenario: Scenario,
    runs: list[tuple[str, Result, Evaluation]],
    *,
    animation: bool = True,
    animation_name: str = "capture.gif",
) -> dict[str, Path]:
    """Fig. 12-20 (runs overlaid), an energy budget per run (figure + JSON), an animation of the first run
    and ``report.html``. Each file is written as soon as it is ready."""
    from .plotting.animation import animate
    from .plotting.capture import capture_figures
    from .plotting.energy import energy_figure
    from .report import capture_report

    folder.mkdir(parents=True, exist_ok=True)
    figures = capture_figures(runs, scenario, folder)
    budgets = {}
    for name, result, _evaluation in runs:
        budget = energy_budget(result, scenario)
        figure = energy_figure(budget, folder / f"energy_{name}.png", f"Energy budget ({name})")
        (folder / f"energy_{name}.json").write_text(json.dumps({
            "closure": budget.closure,
            "terms": {k: {"initial": float(v[0]), "final": float(v[-1]), "max": float(v.max())}
                      for k, v in budget.terms.items()},
        }, indent=2))  # fmt: skip
        budgets[name] = (budget, figure)
    paths = {**figures, **{f"energy_{name}": fig for name, (_b, fig) in budgets.items()}}
    movie = None
    if animation:
        movie = animate(runs[0][1], folder / animation_name, scenario=scenario, fps=10, speed=5.0)
        paths["animation"] = movie
    extra = {
        "strategies": ", ".join(name for name, _r, _e in runs),
        "mujoco": runs[0][1].metadata.get("mujoco_version", "?"),
        "duration": f"{runs[0][1].t[-1]:g} s",
    }
    evaluations = {name: evaluation for name, _r, evaluation in runs}
    paths["report"] = capture_report(folder / "report.html", scenario, evaluations, figures, budgets,
                                     animation=movie, extra=extra)  # fmt: skip
    return paths
