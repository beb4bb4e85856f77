"""What a command leaves in its folder: figures, energy budget, animation, report page."""

from __future__ import annotations

import json
from pathlib import Path

from .energy import EnergyBudget, energy_budget
from .requirements import Evaluation
from .result import Result
from .scenario import Scenario
from .scenario.spatial import SpatialScenario
from .validation import ModelValidation
from .writing import refuse_links, write_file

__all__ = [
    "check_out",
    "prepare_folder",
    "write_capture_outputs",
    "write_comparison",
    "write_run",
    "write_validation",
]

#: The list of the files a command wrote into its folder, by exact name: a reused folder is cleared of
#: these (and of ``OUTPUT_NAMES``) first, so that nothing of an older run is left beside a new one, and
#: nothing else of a user's is touched.
MANIFEST = ".spacecapture-outputs"
#: Files of these exact names are the commands' own (a folder written before the manifest existed).
OUTPUT_NAMES = ("channels.parquet", "metadata.json", "evaluation.json", "comparison.json",
                "validation.json", "convergence.json", "convergence.png", "capture.gif", "capture.mp4",
                "report.html", "fig12_distance.png", "fig13_relative_attitude.png",
                "fig14_target_velocity.png", "fig15_target_angular_velocity.png", "fig16_base_pose.png",
                "fig17_contact_force.png", "fig18_joint_angles.png", "fig19_joint_rates.png",
                "fig20_joint_accelerations.png")  # fmt: skip


#: What a run's metadata records of its controller that its report shows (``result_metadata``).
RECORDED = ("design", "profile", "allocation", "controller_model", "implementation")


def write_capture_outputs(
    folder: Path,
    scenario: Scenario | SpatialScenario,
    runs: list[tuple[str, Result, Evaluation]],
    *,
    animation: bool = True,
    animation_name: str = "capture.mp4",
    saved: Path | None = None,
) -> dict[str, Path]:
    """Fig. 12-20 (runs overlaid), an energy budget per run (figure + JSON), a video of the first run (from
    its result saved in ``saved``: rendered by MuJoCo, or drawn in 2-D where no GL context can be made, said
    on stderr) and ``report.html``. A spatial scenario's runs: the requirements in 3-D and the actuators
    (:mod:`~spacecapture.plotting.spatial_capture`) and ``report.html``, no energy budget nor video
    (docs/spatial.md). Each file is written as soon as it is ready."""
    from .plotting.interactive import interactive_figure
    from .report import capture_report

    folder.mkdir(parents=True, exist_ok=True)
    logged = [run for run in runs if len(run[1].t) > 0]  # a run that ended at its first sample has no figure
    spatial = isinstance(scenario, SpatialScenario)
    figures = _figures(logged, scenario, folder) if logged else {}
    budgets = {} if spatial else _budgets(folder, scenario, logged)  # type: ignore[arg-type]
    paths = {**figures, **{f"energy_{name}": fig for name, (_b, fig) in budgets.items()}}
    movie = None
    if animation and logged and not spatial:
        movie = paths["animation"] = _video(saved or folder, folder / animation_name, logged[0][1])
    extra = {
        "strategies": ", ".join(name for name, _r, _e in runs),
        "mujoco": runs[0][1].metadata.get("mujoco_version", "?"),
        "duration": f"{runs[0][1].t[-1]:g} s" if len(runs[0][1].t) else "0 s (nothing logged)",
        **({"dimension": "spatial"} if spatial else {}),
    }
    evaluations = {name: evaluation for name, _r, evaluation in runs}
    faults = {name: str(r.metadata["traceback"]) for name, r, _e in runs if "traceback" in r.metadata}
    recorded = {name: {k: r.metadata[k] for k in RECORDED if k in r.metadata} for name, r, _e in runs}
    accounts = None
    if isinstance(scenario, SpatialScenario):  # the planar budget and balances are in the evaluations
        accounts = _spatial_accounts(folder, scenario, logged)
        paths |= {f"energy_{name}": a["figure"] for name, a in accounts.items()}
    paths["report"] = capture_report(folder / "report.html", scenario, evaluations, figures, budgets,
                                     animation=movie, extra=extra, faults=faults, recorded=recorded,
                                     accounts=accounts,
                                     interactive=interactive_figure(runs, scenario))  # fmt: skip
    return paths


def _figures(runs: list[tuple[str, Result, Evaluation]], scenario: Scenario | SpatialScenario,
             folder: Path) -> dict[str, Path]:  # fmt: skip
    """The figures of a run or of runs overlaid: the paper's Fig. 12-20, or the spatial run's."""
    if isinstance(scenario, SpatialScenario):
        from .plotting.spatial_capture import spatial_capture_figures

        return spatial_capture_figures(runs, scenario, folder)
    from .plotting.capture import capture_figures

    return capture_figures(runs, scenario, folder)


def _budgets(folder: Path, scenario: Scenario,
             runs: list[tuple[str, Result, Evaluation]]) -> dict[str, tuple[EnergyBudget, Path]]:  # fmt: skip
    """Each planar run's energy budget: its figure and ``energy_<strategy>.json``."""
    from .plotting.energy import energy_figure

    budgets = {}
    for name, result, _evaluation in runs:
        budget = energy_budget(result, scenario)
        stem = f"energy_{folder_name(name)}"  # a file name valid on every system, as the folder's
        figure = energy_figure(budget, folder / f"{stem}.png", f"Energy budget ({name})")
        write_file(folder / f"{stem}.json", json.dumps({
            "closure": budget.closure,
            "contact_check": budget.contact_check,
            "terms": {k: {"initial": float(v[0]), "final": float(v[-1]), "max": float(v.max())}
                      for k, v in budget.terms.items()},
        }, indent=2))  # fmt: skip
        budgets[name] = (budget, figure)
    return budgets


def _spatial_accounts(folder: Path, scenario: SpatialScenario,
                      runs: list[tuple[str, Result, Evaluation]]) -> dict[str, dict]:  # fmt: skip
    """Each spatial run's momentum and energy accounts (``spatial_accounts``) and, as ``figure``, its energy
    accounting over time (``energy_<strategy>.png``)."""
    from .plotting.energy import spatial_energy_figure
    from .spatial_momentum import spatial_accounts, spatial_energy

    accounts = {}
    for name, result, _evaluation in runs:
        path = folder / f"energy_{folder_name(name)}.png"
        figure = spatial_energy_figure(spatial_energy(result, scenario), path, f"Energy accounting ({name})")
        accounts[name] = {**spatial_accounts(result, scenario), "figure": figure}
    return accounts


def _video(saved: Path, path: Path, result: Result) -> Path:
    """The run's own video: smaller and shorter than ``animate``'s default, so that it does not dominate;
    a note (drawn in 2-D, and why) on stderr."""
    from .plotting.render import make_video

    movie, note = make_video(saved, path, fps=20, speed=8.0, size=(1024, 576), result=result)
    if note:
        import sys

        print(f"note: {note}", file=sys.stderr)
    return movie


def prepare_folder(folder: Path, *, subfolders: tuple[str, ...] = ()) -> float:
    """Make ``folder`` ready for a command's outputs before anything is computed: a folder of its own (not
    the working folder, not a file) that can be written, cleared of what an earlier command wrote there
    (the files its manifest names, and ``OUTPUT_NAMES``, also in ``subfolders``, which are removed when
    left empty). Returns the time to give :func:`record_outputs` once the command has written its files.
    Raises :class:`ScenarioError` naming the folder and what is wrong."""
    import os
    import time

    from .errors import ScenarioError

    started = time.time()
    check_out(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError(f"--out = {str(folder)!r}: cannot create it ({exc.strerror or exc})") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ScenarioError(f"--out = {str(folder)!r}: not writable")
    refuse_links(folder, subfolders)
    _clear_outputs(folder, subfolders)
    return started


def check_out(folder: Path) -> None:
    """Refuse an output folder that is the working folder (``""``, ``.`` or the same folder by another
    name) or a file, touching nothing. Raises :class:`ScenarioError` naming it."""
    from .errors import ScenarioError

    try:
        here = folder.resolve() == Path.cwd().resolve()
    except (OSError, RuntimeError) as exc:  # a symbolic link loop, an unreadable parent
        raise ScenarioError(f"--out = {str(folder)!r}: cannot be resolved ({exc})") from None
    if str(folder) in ("", ".") or here:
        raise ScenarioError(f"--out = {str(folder)!r}: give a folder of its own, not the working folder "
                            "(its files would be mixed with the outputs)")  # fmt: skip
    if folder.exists() and not folder.is_dir():
        raise ScenarioError(f"--out = {str(folder)!r} is a file; give a folder")


def _clear_outputs(folder: Path, subfolders: tuple[str, ...]) -> None:
    """Remove what earlier commands wrote into ``folder``: the files its manifest lists (inside it
    only), the fixed output names, and the strategy folders they leave empty."""
    manifest = folder / MANIFEST
    listed = manifest.read_text().splitlines() if manifest.is_file() else []
    root = folder.resolve()
    for name in listed:
        path = (folder / name).resolve()
        if path.is_file() and root in path.parents:
            path.unlink()
    for place in (folder, *(folder / name for name in subfolders)):
        for name in OUTPUT_NAMES:
            if (place / name).is_file():
                (place / name).unlink()
    for name in {Path(n).parts[0] for n in listed if len(Path(n).parts) > 1}:
        sub = folder / name
        if sub.is_dir() and not any(sub.iterdir()):
            sub.rmdir()
    manifest.unlink(missing_ok=True)


def record_outputs(folder: Path, started: float) -> None:
    """Write the manifest of the files written into ``folder`` (and its subfolders) since ``started``:
    what the next command that reuses the folder clears, and nothing else."""
    written = sorted(
        str(path.relative_to(folder)) for path in folder.rglob("*")
        if path.is_file() and path.name != MANIFEST and path.stat().st_mtime >= started - 1.0
    )  # fmt: skip
    write_file(folder / MANIFEST, "\n".join(written) + "\n")


def write_run(folder: Path, scenario: Scenario | SpatialScenario, name: str, result: Result,
              evaluation: Evaluation, *, figures: bool = True,
              animation: bool = True) -> dict[str, Path]:  # fmt: skip
    """Everything ``spacecapture run`` leaves: the result (Parquet + JSON), ``evaluation.json`` and, with
    ``figures``, Fig. 12-20, the energy budget, the animation and ``report.html`` (a spatial run: its
    figures and ``report.html``, :func:`write_capture_outputs`). The result is written first, so nothing
    computed is lost if a later step fails."""
    result.save(folder)
    write_file(folder / "evaluation.json", json.dumps(evaluation.to_dict(), indent=2))
    paths = {"result": folder, "evaluation": folder / "evaluation.json"}
    if figures:
        paths |= write_capture_outputs(folder, scenario, [(name, result, evaluation)], animation=animation)
    return paths


def write_comparison(folder: Path, scenario: Scenario | SpatialScenario,
                     runs: list[tuple[str, Result, Evaluation]], *,
                     animation: bool = True) -> dict[str, Path]:  # fmt: skip
    """``spacecapture compare``: each result in ``folder/<strategy>/``, ``comparison.json`` with every
    evaluation, the overlaid figures, energy budgets and ``report.html``."""
    for name, result, _evaluation in runs:
        result.save(folder / folder_name(name))
    data = {name: evaluation.to_dict() for name, _r, evaluation in runs}
    write_file(folder / "comparison.json", json.dumps(data, indent=2))
    first = folder / folder_name(runs[0][0])
    return {"comparison": folder / "comparison.json"} | write_capture_outputs(
        folder, scenario, runs, animation=animation, saved=first
    )


def folder_name(strategy: str) -> str:
    """A file or folder name for a strategy, valid on every system (a ``module:Class`` spec has a colon,
    which Windows does not allow): the same in files and folders."""
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in strategy.replace(":", "--"))


def write_validation(folder: Path, scenario: Scenario | SpatialScenario, validation: ModelValidation) -> dict:
    """``spacecapture validate``: ``validation.json``, the figures and ``report.html``; returns the
    summary with the paths of what was written."""
    from .plotting.validation import validation_figures
    from .report import validation_report

    summary = validation.summary()
    folder.mkdir(parents=True, exist_ok=True)
    write_file(folder / "validation.json", json.dumps(summary, indent=2))
    figures = validation_figures(validation, folder)
    summary["figures"] = {k: str(v) for k, v in figures.items()}
    summary["report"] = str(validation_report(folder / "report.html", scenario, summary, figures))
    return summary
