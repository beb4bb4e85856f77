"""Command-line interface: parses, calls the library, prints. No physics here."""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from .errors import ScenarioError

app = typer.Typer(
    name="spacecapture",
    help="Compliant capture of a tumbling target by a planar free-floating space manipulator.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
scenario_app = typer.Typer(help="Show or write scenario files.", no_args_is_help=True)
app.add_typer(scenario_app, name="scenario")

ScenarioOption = Annotated[
    Path | None, typer.Option("--scenario", "-s", help="Scenario TOML file (default: the paper's scenario).")
]


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def _user_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Bad input ends the command with one line on stderr and status 2, never a traceback."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except ScenarioError as exc:
            _fail(str(exc).replace("\n", "\n       "))

    return wrapper


def _version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"spacecapture {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """spacecapture: reproduce Kang et al. (Sensors 2020) with MuJoCo as the plant."""


def _parse_floats(text: str, name: str, unit: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise ScenarioError(
            f"--{name} = {text!r}: expected comma-separated numbers in {unit}, e.g. -0.3,2.3,1.2"
        ) from None
    return values


@app.command()
@_user_errors
def validate(
    scenario: ScenarioOption = None,
    torques: Annotated[
        str | None, typer.Option(help="Constant joint torques, N*m, comma-separated (default -0.3,2.3,1.2).")
    ] = None,
    duration: Annotated[float | None, typer.Option(help="Simulated time, s (default 5).")] = None,
    out: Annotated[Path, typer.Option(help="Folder for figures and the summary.")] = Path("out/validate"),
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON only.")] = False,
) -> None:
    """Section 4.2: the Lagrangian model against MuJoCo under constant joint torques."""
    from .plotting.validation import validation_figures
    from .scenario import load_scenario
    from .validation import PAPER_MAX_ERRORS, validate_model

    scn = load_scenario(scenario)
    tau = _parse_floats(torques, "torques", "N*m") if torques is not None else None
    result = validate_model(scn, tau, duration)
    summary = result.summary()
    out.mkdir(parents=True, exist_ok=True)
    (out / "validation.json").write_text(json.dumps(summary, indent=2))
    figures = validation_figures(result, out)
    summary["figures"] = {k: str(v) for k, v in figures.items()}
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return

    from rich.console import Console
    from rich.table import Table

    table = Table(title="Model vs engine (Section 4.2): maximum acceleration error")
    table.add_column("coordinate")
    table.add_column("ours, whole run [%]", justify="right")
    table.add_column("ours, 3–5 s [%]", justify="right")
    table.add_column("paper, 3–5 s [%]", justify="right")
    table.add_column("trajectory max |Δq|", justify="right")
    window = summary["statewise_rel_error_3_5s"] or {}
    for name in result.coordinate_names:
        paper = PAPER_MAX_ERRORS.get(name)
        table.add_row(
            name,
            f"{100 * summary['statewise_max_rel_error'][name]:.2e}",
            f"{100 * window[name]:.2e}" if name in window else "–",
            f"{paper:.2f}" if paper is not None else "–",
            f"{summary['trajectory_max_abs_error'][name]:.2e}",
        )
    console = Console()
    console.print(table)
    console.print(
        f"torques {list(result.joint_torques)} N*m, {summary['duration']:g} s, {result.integrator} at "
        f"{result.physics_step:g} s, model back end: {result.backend}"
    )
    console.print(f"figures and validation.json in {out}/")


def _run_summary(result) -> dict:
    """Headline numbers of a run, for the terminal and --json."""
    import numpy as np

    force = result["contact_force"]
    twist = result["target_twist"]
    q = result["q"]
    touched = force > 0
    return {
        "duration": float(result.t[-1]),
        "wall_time_s": result.metadata["wall_time_s"],
        "max_contact_force": float(force.max()),
        "first_contact_time": float(result.t[touched][0]) if touched.any() else None,
        "min_axial_offset": float(q[:, -2].min()),
        "final_target_speed": float(np.hypot(twist[-1, 0], twist[-1, 1])),
        "final_target_spin": float(twist[-1, 2]),
        "final_base_displacement": float(np.hypot(q[-1, 0] - q[0, 0], q[-1, 1] - q[0, 1])),
        "final_base_rotation": float(q[-1, 2] - q[0, 2]),
    }


@app.command()
@_user_errors
def run(
    scenario: ScenarioOption = None,
    strategy: Annotated[str, typer.Option(help="Control strategy (registered name).")] = "none",
    duration: Annotated[
        float | None, typer.Option(help="Simulated time, s (default: the scenario's).")
    ] = None,
    out: Annotated[Path, typer.Option(help="Folder for the result.")] = Path("out/run"),
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON summary only.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar, no table.")] = False,
) -> None:
    """Simulate the capture and save the result (Parquet + JSON metadata)."""
    from .scenario import load_scenario
    from .simulate import simulate

    scn = load_scenario(scenario)
    result = simulate(scn, strategy, duration=duration, progress=not (quiet or as_json))
    folder = result.save(out)
    summary = {"strategy": strategy, "status": result.status.value, "message": result.message,
               "out": str(folder), **_run_summary(result)}  # fmt: skip
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    elif not quiet:
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"spacecapture run — strategy {strategy!r}: {result.status.value}")
        table.add_column("quantity")
        table.add_column("value", justify="right")
        for key, value in summary.items():
            if key not in ("strategy", "status"):
                table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
        Console().print(table)
    if not result.success:
        raise typer.Exit(1)


@app.command()
@_user_errors
def mjcf(scenario: ScenarioOption = None) -> None:
    """Print the MuJoCo scene (MJCF) of a scenario, to open in MuJoCo's own viewer."""
    from .plant import MujocoPlant
    from .scenario import load_scenario

    typer.echo(MujocoPlant(load_scenario(scenario)).xml)


@scenario_app.command("show")
@_user_errors
def scenario_show(
    file: Annotated[
        Path | None, typer.Argument(help="Scenario file (default: the paper's scenario).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of TOML.")] = False,
) -> None:
    """Print the resolved scenario (every key, SI units)."""
    from .scenario import load_scenario, scenario_to_toml

    scn = load_scenario(file)
    if as_json:
        typer.echo(json.dumps(scn.model_dump(mode="json"), indent=2))
    else:
        typer.echo(scenario_to_toml(scn, header=False))


@scenario_app.command("init")
@_user_errors
def scenario_init(
    file: Annotated[Path, typer.Argument(help="Where to write the scenario.")],
    force: Annotated[bool, typer.Option(help="Overwrite an existing file.")] = False,
) -> None:
    """Write the full default scenario as a commented TOML file to edit."""
    from .scenario import scenario_to_toml

    if file.exists() and not force:
        raise ScenarioError(f"{file} exists; pass --force to overwrite it")
    file.parent.mkdir(parents=True, exist_ok=True)
    file.write_text(scenario_to_toml())
    typer.echo(f"wrote {file}")


def main() -> None:
    app(prog_name="spacecapture")


if __name__ == "__main__":
    sys.exit(main())
