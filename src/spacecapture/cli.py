"""Command-line interface: parses, calls the library, prints. No physics here."""

from __future__ import annotations

import errno
import functools
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from .errors import CommandError, ControllerError, ScenarioError

app = typer.Typer(
    name="spacecapture",
    help="Compliant capture of a tumbling target by a planar free-floating space manipulator.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
scenario_app = typer.Typer(help="Show or write scenario files.", no_args_is_help=True)
app.add_typer(scenario_app, name="scenario")

ScenarioOption = Annotated[
    Path | None, typer.Option("--scenario", "-s", help="Scenario TOML file (default: the paper's scenario).")
]
DurationOption = Annotated[float | None, typer.Option(help="Simulated time, s (default: the scenario's).")]
WorkersOption = Annotated[
    int | None, typer.Option(min=1, help="Local worker processes (default: one per core).")
]
SchedulerOption = Annotated[str | None, typer.Option(help="An existing Dask scheduler, tcp://host:port.")]
DashboardOption = Annotated[
    str | None,
    typer.Option(
        help="Serve the local cluster's Dask dashboard at HOST:PORT and print its link (needs "
        "spacecapture[dashboard]; none by default)."
    ),  # fmt: skip
]
AllowLargeOption = Annotated[
    bool, typer.Option("--allow-large", help="Allow a log or a campaign beyond the size limits.")
]


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


#: Exit codes (the README lists them).
EXIT_FAILED_RUN, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130


def _user_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Bad input ends the command with one line on stderr and status 2, Ctrl-C with one line and 130,
    never a traceback."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except ScenarioError as exc:
            _fail(str(exc).replace("\n", "\n       "))
        except (CommandError, ControllerError) as exc:  # the controller's fault: exit 1, its first line
            typer.echo(f"error: {str(exc).splitlines()[0]}", err=True)
            raise typer.Exit(EXIT_FAILED_RUN) from None
        except KeyboardInterrupt:
            typer.echo("interrupted", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except OSError as exc:  # the system refused mid-way: what was already written is kept
            _fail(_system_fault(exc, kwargs.get("out")))
        except (ImportError, MemoryError) as exc:  # a library that cannot load, memory that cannot be had
            _fail(_memory_fault(exc))
        except ValueError as exc:  # MuJoCo's engine errors are ValueErrors: its allocation failing is memory
            if "could not allocate memory" not in str(exc).lower():
                raise
            _fail(_memory_fault(exc))

    return wrapper


def _system_fault(exc: OSError, out: Any = None) -> str:
    """One line for what the operating system refused during a command (a full disk, a file-size limit,
    a folder made read-only): the file the error names (else the command's ``--out``), the system's words
    and what to do."""
    where = f"{exc.filename}: " if exc.filename else f"--out = {str(out)!r}: " if out else ""
    code = exc.errno
    if code is None:  # pyarrow's errors carry the number only in their text
        found = re.search(r"\[errno (\d+)\]", str(exc), re.IGNORECASE)
        code = int(found.group(1)) if found else None
    hint = _SYSTEM_HINTS.get(code) if code is not None else None
    return f"{where}{exc.strerror or exc}" + (f" ({hint})" if hint else "")


def _memory_fault(exc: Exception) -> str:
    """One line for a library that could not be loaded or memory that could not be had: a package missing,
    or a memory or address-space limit (``ulimit -v``), under which shared libraries fail to map."""
    said = (str(exc).strip().splitlines() or ["nothing left to allocate"])[0][:200]
    if isinstance(exc, ModuleNotFoundError):
        return f"a package is missing ({said}): reinstall spacecapture"
    return (f"out of memory ({type(exc).__name__}: {said}): a memory or address-space limit (ulimit -v) "
            "stops it here; raise it, or shorten the run (the files written before it are kept)")  # fmt: skip


#: What to do about the system's refusals a command can meet mid-way.
_SYSTEM_HINTS = {
    errno.ENOSPC: "the disk is full: free space, or write elsewhere",
    errno.EDQUOT: "over your disk quota: free space, or write elsewhere",
    errno.EFBIG: "over the file-size limit of this shell (ulimit -f)",
    errno.EACCES: "check its permissions, or write elsewhere",
    errno.EPERM: "check its permissions, or write elsewhere",
    errno.EROFS: "a read-only file system: write elsewhere",
}


def _version(value: bool) -> None:
    if value:
        from ._version import __version__

        typer.echo(f"spacecapture {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """spacecapture: reproduce Kang et al. (Sensors 2020) with MuJoCo as the plant."""


def _quiet_dask() -> None:
    """Dask's log off for a command that reports its own faults in one line (a cluster that went away is
    "K of N rows kept", not the client's reconnection traceback); its workers' log is off already. Tornado's
    too, whose event loop dask runs: an interrupt at the wrong moment once printed its callback's traceback
    (a NameError inside distributed.utils.sync's own cancel, a bug of the library) before the one line."""
    import logging

    import distributed  # noqa: F401  (first: importing it sets its loggers' levels)

    # the client and tornado's application log have levels of their own (dask's logging config sets
    # tornado.application to error: the traceback came through it again after tornado alone was silenced)
    for name in ("distributed", "distributed.client", "tornado", "tornado.application"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _find_compiler() -> None:
    """Look for the C compiler before a cluster starts: a missing one is said once, here, and not again by
    each worker (:func:`spacecapture.native.find_compiler`)."""
    from .native import find_compiler

    find_compiler()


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
    """Section 4.2: the Lagrangian model against MuJoCo under constant joint torques (a spatial scenario:
    the spatial law's model against the spatial scene, docs/spatial.md)."""
    from .outputs import prepare_folder, record_outputs, write_validation
    from .report import VALIDATION_COLUMNS, validation_rows
    from .scenario import Scenario
    from .scenario.files import load_any_scenario
    from .spatial_validation import validate_spatial_model
    from .validation import validate_model

    scn = load_any_scenario(scenario)
    started = prepare_folder(out)
    tau = _parse_floats(torques, "torques", "N*m") if torques is not None else None
    if isinstance(scn, Scenario):
        result = validate_model(scn, tau, duration)
    else:
        result = validate_spatial_model(scn, tau, duration)
    summary = write_validation(out, scn, result)
    record_outputs(out, started)
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return

    from rich.console import Console
    from rich.table import Table

    table = Table(title="Model vs engine (Section 4.2): maximum acceleration error")
    for i, column in enumerate(VALIDATION_COLUMNS):
        table.add_column(column, justify="left" if i == 0 else "right")
    for row in validation_rows(summary):
        table.add_row(*row)
    console = Console()
    console.print(table)
    console.print(
        f"torques {list(result.joint_torques)} N*m, {summary['duration']:g} s, {result.integrator} at "
        f"{result.physics_step:g} s, model back end: {result.backend}"
    )
    console.print(f"figures and validation.json in {out}/")


def _requirements_table(evaluations: dict, title: str, paper: bool):
    """The requirements of each run for the terminal, within 80 columns for two strategies and the paper:
    the unit with the name, the numbers without it; the paper's column only for the paper's scenario."""
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    from .report import requirement_rows

    table = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, collapse_padding=True)
    table.add_column("requirement (Section 4.1)", no_wrap=True)
    table.add_column("limit", justify="right", no_wrap=True)
    for name in evaluations:
        table.add_column(f"{name}", justify="right", no_wrap=True)
    if paper:
        table.add_column("paper", justify="right", no_wrap=True)
    for row in requirement_rows(evaluations):
        cells = [
            f"{value} {'[green]pass[/green]' if ok else '[red]FAIL[/red]'}" for value, ok in row["numbers"]
        ]
        bound = {"<=": "≤", ">=": "≥"}[row["bound"]]
        theirs = [_paper_number(row["paper"])] if paper else []
        table.add_row(escape(row["label"]), f"{bound} {row['threshold_number']}", *cells, *theirs)
    verdicts = ["[green]yes[/green]" if e.all_passed else "[red]no[/red]" for e in evaluations.values()]
    table.add_row("all five met", "", *verdicts, *(["yes"] if paper else []))
    table.add_section()
    for key, label, unit in _METRIC_ROWS:
        values = [f"{e.metrics[key]:.3g}" if key in e.metrics else "-" for e in evaluations.values()]
        table.add_row(escape(f"{label} [{unit}]"), "", *values, *(["-"] if paper else []))
    return table


def _table_parts(evaluations: dict, title: str) -> list[tuple[str, dict]]:
    """The requirements tables of a comparison: one for up to two strategies (it fits 80 columns with the
    paper's column), else one per two strategies, each titled with its part."""
    names = list(evaluations)
    if len(names) <= 2:
        return [(title, evaluations)]
    groups = [names[i : i + 2] for i in range(0, len(names), 2)]
    return [(f"{title} ({k} of {len(groups)}: {', '.join(group)})", {n: evaluations[n] for n in group})
            for k, group in enumerate(groups, 1)]  # fmt: skip


def _paper_number(text: str) -> str:
    """The paper's value in the terminal's narrow column: its number and bound, without the unit the row's
    name gives ("< 0.1 cm/s" -> "< 0.1"), or its words in short ("plate attached ..." -> "attached")."""
    words = {"plate attached to the target face": "attached", "close to zero": "≈ 0"}
    if text in words:
        return words[text]
    return " ".join(text.split(" (")[0].split()[:2])


#: The metrics shown under the requirements in the terminal: what each strategy asked of its actuators.
_METRIC_ROWS = (
    ("peak_base_force", "peak base force", "N"),
    ("peak_base_torque", "peak base torque", "N*m"),
    ("peak_joint_torque", "peak joint torque", "N*m"),
    ("base_impulse", "base impulse", "N*s"),
    ("peak_contact_force", "peak contact force", "N"),
)


def _load_writers(figures: bool) -> None:
    """Import what saving a run needs (Parquet; matplotlib for the figures) before the run, so that a
    memory limit under which they cannot load is met before anything is computed."""
    import pyarrow.parquet  # noqa: F401

    if figures:
        import matplotlib.pyplot  # noqa: F401


def _controller_prints(as_json: bool) -> Any:
    """With ``--json``, what a controller prints during its run goes to stderr: stdout stays the JSON."""
    import contextlib
    import sys

    return contextlib.redirect_stdout(sys.stderr) if as_json else contextlib.nullcontext()


def _failure_line(name: str, result: Any) -> str:
    """A run that did not complete, in one line: its status and message (naming the strategy)."""
    said = result.message if repr(name) in result.message else f"strategy {name!r}: {result.message}"
    return f"run {result.status.value}: {said}"


def _say_failure(name: str, result: Any, evaluation: Any, check: bool) -> None:
    """One line on stderr for a run that did not complete (and, with ``--check``, for the requirements it
    did not meet), under --quiet and --json too: the exit status 1 never comes without its reason."""
    if not result.success:
        typer.echo(f"error: {_failure_line(name, result)}", err=True)
    elif check and not evaluation.all_passed:
        failed = [key for key, item in evaluation.requirements.items() if not item.passed]
        typer.echo(f"check: strategy {name!r} does not meet {', '.join(failed)}", err=True)


StrategyOption = Annotated[
    str, typer.Option(help="Control strategy: a registered name (see 'strategies') or package.module:Class.")
]


@app.command()
@_user_errors
def run(
    scenario: ScenarioOption = None,
    strategy: StrategyOption = "combined",
    duration: DurationOption = None,
    out: Annotated[Path, typer.Option(help="Folder for the result and the figures.")] = Path("out/run"),
    as_json: Annotated[
        bool,
        typer.Option(
            "--json", help="Print the evaluation as JSON only (the controller's prints go to stderr)."
        ),
    ] = False,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No progress bar, no table (a fault is still one line).")
    ] = False,
    figures: Annotated[
        bool, typer.Option(help="Write Fig. 12-20, the energy budget and report.html.")
    ] = True,
    animation: Annotated[bool, typer.Option(help="Write capture.mp4 (with the figures).")] = True,
    check: Annotated[bool, typer.Option("--check", help="Exit 1 when a requirement fails.")] = False,
    allow_large: AllowLargeOption = False,
) -> None:
    """Simulate the capture, evaluate the five requirements; save the result (Parquet + JSON), Fig. 12-20,
    the energy budget, an animation and report.html. Exit 1 when the run did not complete (and, with
    --check, when a requirement fails)."""
    from .control import resolve_strategy
    from .outputs import prepare_folder, record_outputs, write_run
    from .report import is_papers_scenario
    from .requirements import evaluate
    from .scenario import Scenario
    from .scenario.files import load_any_scenario
    from .simulate import check_run, simulate

    scn = load_any_scenario(scenario)
    if not isinstance(scn, Scenario):  # spatial (issue 30): its law in Python, its figures, no video
        shown = "json" if as_json else "quiet" if quiet else "table"
        return _run_spatial(scn, strategy, duration, out, shown=shown, figures=figures, check=check,
                            allow_large=allow_large)  # fmt: skip
    resolve_strategy(strategy)
    check_run(scn, duration=duration, allow_large=allow_large)  # a refused rerun keeps the earlier run's
    _load_writers(figures)  # before the run: a library that cannot load here must not cost it
    started = prepare_folder(out)  # before the run: a bad --out must not cost the simulation
    with _controller_prints(as_json):
        result = simulate(scn, strategy, duration=duration, progress=not (quiet or as_json),
                          allow_large=allow_large)  # fmt: skip
    evaluation = evaluate(result, scn)
    write_run(out, scn, strategy, result, evaluation, figures=figures, animation=animation)
    record_outputs(out, started)
    _say_failure(strategy, result, evaluation, check)
    if as_json:
        from .feasibility import feasibility

        extra = {"message": result.message, "feasibility": feasibility(scn, result.metadata["duration"])}
        if "allocation" in result.metadata:  # allocated: the samples at which Eq. 26 gave way, the fallback's
            extra["allocation"] = result.metadata["allocation"]
        typer.echo(json.dumps(evaluation.to_dict() | extra, indent=2))
    elif not quiet:
        from rich.console import Console

        console = Console()
        status, message = result.status.value, result.message
        title = f"{strategy}: {message if message.startswith(status) else f'{status}, {message}'}"
        console.print(_requirements_table({strategy: evaluation}, title, is_papers_scenario(scn)))
        since = evaluation.stable_since
        console.print(f"stable since {since:.2f} s" if since is not None else "never stable at the end")
        console.print(f"result, evaluation{', figures and report.html' if figures else ''} in {out}/")
    if not result.success or (check and not evaluation.all_passed):
        raise typer.Exit(EXIT_FAILED_RUN)


def _run_spatial(scn: Any, strategy: str, duration: float | None, out: Path, *, shown: str, figures: bool,
                 check: bool, allow_large: bool) -> None:  # fmt: skip
    """``run`` on a spatial scenario (docs/spatial.md): the strategies built in 3-D, the result (Parquet +
    JSON), ``evaluation.json`` and, with ``figures``, the requirements' and the actuators' figures and
    report.html; no video (``animate`` renders one). ``shown``: "json", "quiet" or "table"."""
    from .outputs import prepare_folder, record_outputs, write_run
    from .simulate import simulate
    from .spatial_requirements import evaluate_spatial_result
    from .spatial_simulate import check_spatial_run

    # what the run would refuse (a strategy not built in 3-D, implementation c, the log's size): one line
    # before the output folder is cleared of an earlier run's files
    check_spatial_run(scn, strategy, duration=duration, allow_large=allow_large)
    _load_writers(figures)
    started = prepare_folder(out)
    with _controller_prints(shown == "json"):
        result = simulate(scn, strategy, duration=duration, allow_large=allow_large)
    evaluation = evaluate_spatial_result(result, scn)
    write_run(out, scn, strategy, result, evaluation, figures=figures, animation=False)
    record_outputs(out, started)
    _say_failure(strategy, result, evaluation, check)
    if shown == "json":
        from .feasibility import feasibility

        extra = {"message": result.message, "feasibility": feasibility(scn, result.metadata["duration"])}
        if "allocation" in result.metadata:  # allocated: the samples at which Eq. 26 gave way, the fallback's
            extra["allocation"] = result.metadata["allocation"]
        typer.echo(json.dumps(evaluation.to_dict() | extra, indent=2))
    elif shown == "table":
        from rich.console import Console

        console = Console()
        status, message = result.status.value, result.message
        title = f"{strategy} (spatial): {message if message.startswith(status) else f'{status}, {message}'}"
        console.print(_requirements_table({strategy: evaluation}, title, False))
        since = evaluation.stable_since
        console.print(f"stable since {since:.2f} s" if since is not None else "never stable at the end")
        written = ", figures and report.html" if figures else ""
        console.print(f"result, evaluation{written} in {out}/ (no video: 'spacecapture animate' renders one)")
    if not result.success or (check and not evaluation.all_passed):
        raise typer.Exit(EXIT_FAILED_RUN)


def _compare_spatial(scn: Any, names: list[str], duration: float | None, out: Path, *, as_json: bool,
                     allow_large: bool) -> None:  # fmt: skip
    """``compare`` on a spatial scenario: each strategy built in 3-D (all checked before any run), its result
    in ``out/<strategy>/``, ``comparison.json``, the figures overlaid and report.html with the requirements
    side by side; no video."""
    from .outputs import folder_name, prepare_folder, record_outputs, write_comparison
    from .simulate import simulate
    from .spatial_requirements import evaluate_spatial_result
    from .spatial_simulate import check_spatial_run

    for name in names:  # what a run would refuse: one line before the folder is cleared, before any run
        check_spatial_run(scn, name, duration=duration, allow_large=allow_large)
    _load_writers(True)
    started = prepare_folder(out, subfolders=tuple(folder_name(n) for n in names))
    runs = []
    for name in names:
        result = simulate(scn, name, duration=duration, allow_large=allow_large)
        runs.append((name, result, evaluate_spatial_result(result, scn)))
    write_comparison(out, scn, runs, animation=False)
    evaluations = {name: evaluation for name, _r, evaluation in runs}
    record_outputs(out, started)
    failed = [(name, r) for name, r, _e in runs if not r.success]
    if failed:
        more = f" (and {len(failed) - 1} more runs did not complete)" if len(failed) > 1 else ""
        typer.echo(f"error: {_failure_line(*failed[0])}{more}", err=True)
    if as_json:
        typer.echo(json.dumps({name: e.to_dict() for name, e in evaluations.items()}, indent=2))
    else:
        from rich.console import Console

        console = Console()
        for title, part in _table_parts(evaluations, " vs ".join(names) + " (spatial)"):
            console.print(_requirements_table(part, title, False))
        console.print(f"results, figures and report.html in {out}/ (no video)")
    if failed:
        raise typer.Exit(EXIT_FAILED_RUN)


@app.command()
@_user_errors
def compare(
    scenario: ScenarioOption = None,
    strategies: Annotated[
        str, typer.Option(help="Comma-separated strategies (registered names or package.module:Class).")
    ] = "combined,independent",
    duration: DurationOption = None,
    out: Annotated[Path, typer.Option(help="Folder for the results and the figures.")] = Path("out/compare"),
    as_json: Annotated[
        bool,
        typer.Option(
            "--json", help="Print the evaluations as JSON only (the controllers' prints go to stderr)."
        ),
    ] = False,
    animation: Annotated[bool, typer.Option(help="Write capture.mp4 of the first strategy.")] = True,
    allow_large: AllowLargeOption = False,
) -> None:
    """Run several strategies on one scenario (default: the two of Section 4.3) and compare them side by
    side; overlaid figures, energy budgets and report.html. Exit 1 when a run did not complete (the others
    are written)."""
    from .control import resolve_strategy
    from .outputs import write_comparison
    from .report import is_papers_scenario
    from .requirements import evaluate
    from .scenario import Scenario
    from .scenario.files import load_any_scenario
    from .simulate import check_run, simulate

    names = [name.strip() for name in strategies.split(",") if name.strip()]
    if not names or len(set(names)) != len(names):
        raise ScenarioError(f"--strategies = {strategies!r}: give distinct, comma-separated strategy names")
    for name in names:
        resolve_strategy(name)  # every name checked before any run
    scn = load_any_scenario(scenario)
    if not isinstance(scn, Scenario):  # spatial (issue 30): the laws in Python, no video
        return _compare_spatial(scn, names, duration, out, as_json=as_json, allow_large=allow_large)
    from .outputs import folder_name, prepare_folder, record_outputs

    check_run(scn, duration=duration, allow_large=allow_large)  # a refused rerun keeps the earlier files
    started = prepare_folder(out, subfolders=tuple(folder_name(n) for n in names))
    runs, faults = [], []
    for name in names:  # a controller that cannot start costs its own run, not the others'
        try:
            with _controller_prints(as_json):
                result = simulate(scn, name, duration=duration, progress=not as_json, allow_large=allow_large)
        except (CommandError, ControllerError) as exc:
            faults.append(str(exc).splitlines()[0])
            continue
        runs.append((name, result, evaluate(result, scn)))
    if runs:
        write_comparison(out, scn, runs, animation=animation)
    record_outputs(out, started)
    failed = [(name, r) for name, r, _e in runs if not r.success]
    if faults or failed:  # one line: the first fault, and how many runs had one
        first = faults[0] if faults else _failure_line(*failed[0])
        more = len(faults) + len(failed) - 1
        typer.echo(
            f"error: {first}" + (f" (and {more} more runs did not complete)" if more else ""), err=True
        )
    evaluations = {name: evaluation for name, _r, evaluation in runs}
    if as_json:
        typer.echo(json.dumps({name: e.to_dict() for name, e in evaluations.items()}, indent=2))
    elif runs:
        from rich.console import Console

        console = Console()
        for title, part in _table_parts(evaluations, " vs ".join(names)):
            console.print(_requirements_table(part, title, is_papers_scenario(scn)))
        console.print(f"results, figures and report.html in {out}/")
    if faults or failed:
        raise typer.Exit(EXIT_FAILED_RUN)


@app.command()
@_user_errors
def converge(
    scenario: ScenarioOption = None,
    strategy: StrategyOption = "combined",
    steps: Annotated[
        str, typer.Option(help="Comma-separated physics steps, s (divisors of the control period).")
    ] = "0.001,0.0005,0.00025,0.000125",
    integrators: Annotated[
        str, typer.Option(help="Comma-separated MuJoCo integrators.")
    ] = "Euler,implicitfast,RK4",
    duration: DurationOption = None,
    out: Annotated[Path, typer.Option(help="Folder for convergence.json and the figure.")] = Path(
        "out/converge"
    ),
    as_json: Annotated[bool, typer.Option("--json", help="Print the study as JSON only.")] = False,
) -> None:
    """The capture on a ladder of physics steps for each integrator: requirement values, stable-since, peak
    contact force, impulse-balance error and wall time; the cheapest setting that agrees with the finest."""
    from .convergence import converge as run_study
    from .outputs import prepare_folder, record_outputs
    from .scenario import Scenario
    from .scenario.files import load_any_scenario
    from .writing import write_file

    scn = load_any_scenario(scenario)  # before the folder: a scenario refused leaves nothing behind
    if not isinstance(scn, Scenario):  # spatial: a strategy not built in 3-D too
        from .spatial_simulate import check_spatial_run

        check_spatial_run(scn, strategy, duration=duration)
    # matplotlib (0.9 s) after the scenario's checks, which refuse a file in one line without it; before
    # the folder and the study, as run's _load_writers: a library that cannot load here costs neither
    from .plotting.convergence import convergence_figure

    started = prepare_folder(out)
    step_list = _parse_floats(steps, "steps", "s")
    names = tuple(name.strip() for name in integrators.split(",") if name.strip())
    study = run_study(scn, strategy, steps=step_list, integrators=names,
                      duration=duration, progress=not as_json)  # fmt: skip
    data = study.to_dict()
    write_file(out / "convergence.json", json.dumps(data, indent=2))
    data["figure"] = str(convergence_figure(study, out / "convergence.png"))
    record_outputs(out, started)
    if as_json:
        typer.echo(json.dumps(data, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"convergence ({strategy}); reference: {data['reference']}")
    for column in ("integrator", "step [s]", "all five", "stable since [s]", "peak force [N]",
                   "impulse err [-]", "wall [s]", "agrees"):  # fmt: skip
        table.add_column(column, justify="right")
    for run in data["runs"]:
        since = "never" if run["stable_since"] is None else f"{run['stable_since']:.2f}"
        verdict = "yes" if run["all_passed"] else "no"
        table.add_row(run["integrator"], f"{run['step']:g}", verdict, since,
                      f"{run['peak_contact_force']:.3g}", f"{run['impulse_balance_error']:.2g}",
                      f"{run['wall_time']:.2f}", "yes" if run["agrees"] else "no")  # fmt: skip
    console = Console()
    console.print(table)
    choice = data["choice"]
    said = (f"{choice['integrator']} at {choice['step']:g} s" if isinstance(choice, dict)
            and {"integrator", "step"} <= set(choice) else str(choice))  # fmt: skip
    console.print(f"cheapest agreeing setting: {said}; convergence.json and the figure in {out}/")


@app.command()
def strategies(
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list of objects.")] = False,
) -> None:
    """List the registered strategies, each with what it does."""
    from .control import describe, strategy_names

    entries = [describe(name) for name in strategy_names()]
    if as_json:
        typer.echo(json.dumps(entries, indent=2))
        return
    for entry in entries:
        typer.echo(f"{entry['name']}: {entry['description']}")
        for key in ("base_law", "jacobian", "compensates"):
            if key in entry:
                typer.echo(f"    {key}: {entry[key]}")


def _campaign_help() -> str:
    from .campaign.format import CAMPAIGN_FORMAT

    text = "A robustness campaign on dask.distributed: one row per run, written as it finishes.\n\n"
    # click rewraps paragraphs; a paragraph that starts with \b is printed as written
    return text + "\n\n".join("\b\n" + block for block in CAMPAIGN_FORMAT.strip().split("\n\n"))


@app.command(help=_campaign_help())
@_user_errors
def campaign(
    file: Annotated[Path, typer.Argument(help="Campaign TOML file.")],
    out: Annotated[Path, typer.Option(help="Folder for rows, summary and maps.")] = Path("out/campaign"),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    dashboard: DashboardOption = None,
    resume: Annotated[bool, typer.Option(help="Continue an interrupted campaign in --out.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON only.")] = False,
    allow_large: AllowLargeOption = False,
) -> None:
    from .campaign import load_campaign, run_campaign, summarize
    from .campaign.execute import rows_kept

    spec = load_campaign(file, allow_large=allow_large)
    _quiet_dask()
    _find_compiler()
    try:
        table = run_campaign(spec, out, workers=workers, scheduler=scheduler, dashboard=dashboard,
                             resume=resume, progress=not as_json)  # fmt: skip
    except KeyboardInterrupt:
        kept, total = rows_kept(out)
        typer.echo(f"interrupted: {kept} of {total} rows kept; continue with --resume", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except OSError as exc:  # a row that could not be written: those before it are kept
        kept, total = rows_kept(out)
        rows = f"; {kept} of {total} rows kept; continue with --resume" if kept else ""
        _fail(_system_fault(exc, out) + rows)
    for line in table.attrs.get("set_aside", []):
        typer.echo(f"set aside and run again: {line}", err=True)
    kept, total = rows_kept(out)
    if kept < total:  # the cluster went away: no summary that looks complete
        typer.echo(f"incomplete: {kept} of {total} rows kept (the cluster stopped answering); continue with "
                   "--resume", err=True)  # fmt: skip
        raise typer.Exit(EXIT_FAILED_RUN)
    summary = summarize(table, spec, out)
    if as_json:
        typer.echo(json.dumps(summary, indent=2, default=str))
    else:
        _print_campaign(summary, file, out)
    _exit_if_not_completed(table, out)


def _exit_if_not_completed(table: Any, out: Path) -> None:
    """Exit 1, in one line, when a run of the campaign did not complete (as ``run`` does for its run):
    how many, by status, and where their rows are."""
    statuses = table["status"].value_counts() if "status" in table else {}
    failed = {str(k): int(v) for k, v in statuses.items() if k != "completed"}
    if failed:
        said = ", ".join(f"{count} {status}" for status, count in sorted(failed.items()))
        typer.echo(f"error: {sum(failed.values())} of {len(table)} runs did not complete ({said}); their "
                   f"rows say why: {out}/campaign.parquet, {out}/report.html", err=True)  # fmt: skip
        raise typer.Exit(EXIT_FAILED_RUN)


def _print_campaign(summary: dict, file: Path, out: Path) -> None:
    """The summary at 80 columns: success per strategy, the paired comparison, the worst runs."""
    from rich.console import Console
    from rich.table import Table

    console = Console(width=max(80, min(Console().width, 120)))
    rates = Table(title=f"campaign {file}: {summary['runs']} runs")
    for column in ("strategy", "runs", "all five [95 % CI]", "fails most"):
        rates.add_column(column, justify="left" if column in ("strategy", "fails most") else "right")
    for strategy, success in summary["success"].items():
        overall = success["overall"]
        low, high = overall["ci95"]
        worst = min(success["requirements"].items(), key=lambda item: item[1]["rate"])
        rates.add_row(strategy, str(overall["runs"]), f"{overall['rate']:.0%} [{low:.0%}, {high:.0%}]",
                      f"{worst[0]} ({worst[1]['rate']:.0%} pass)")  # fmt: skip
    console.print(rates)
    if summary.get("replicates"):
        console.print(f"{summary['replicates']} runs repeat another run of their strategy exactly (the same "
                      "scenario, no noise drawn): each is counted once")  # fmt: skip
    if summary.get("paired"):
        pairs = Table(title="paired: scenarios where both, only one or neither met all five")
        for column in ("a", "b", "both", "only a", "only b", "neither", "p (McNemar)"):
            pairs.add_column(column, justify="left" if column in ("a", "b") else "right")
        for p in summary["paired"]:
            pairs.add_row(p["a"], p["b"], str(p["both"]), str(p["only_a"]), str(p["only_b"]),
                          str(p["neither"]), f"{p['p_value']:.2g}")  # fmt: skip
        console.print(pairs)
    for strategy, entry in summary["strategies"].items():
        console.print(f"worst {strategy} runs:")
        for case in entry["worst"]:
            failed = ", ".join(case["failed"]) or "none failed"
            console.print(f"  run {case['index']} ({case['status']}; {failed}):")
            console.print(f"    {case['command']}", soft_wrap=True)  # never broken: it is to be copied
    console.print(f"rows, summary.json and report.html in {out}/")


@app.command()
@_user_errors
def animate(
    result_dir: Annotated[Path, typer.Argument(help="A folder written by 'spacecapture run'.")],
    out: Annotated[
        Path | None, typer.Option(help="capture.mp4 or capture.gif (default: RESULT_DIR/capture.mp4).")
    ] = None,
    fps: Annotated[int, typer.Option(min=1, max=60, help="Frames per second.")] = 30,
    speed: Annotated[
        float,
        typer.Option(min=0.01, help="Simulated seconds per second of video outside the impact and contact."),
    ] = 4.0,
) -> None:
    """Render a saved run with MuJoCo's renderer (headless; drawn in 2-D where no OpenGL context can be
    made): the bodies, the contact and base forces as arrows, the clock, the playback speed (half real
    time through the impact, real time through the contact, --speed after) and the verdict at the end."""
    from .plotting.render import make_video

    if not (result_dir / "channels.parquet").exists():
        raise ScenarioError(
            f"RESULT_DIR = {str(result_dir)!r}: no saved result there (channels.parquet missing)"
        )
    target = out or result_dir / "capture.mp4"
    if target.suffix.lower() not in (".gif", ".mp4"):
        raise ScenarioError(f"--out = {str(target)!r}: the video is written as .mp4 or .gif")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        with open(target, "ab"):
            pass
    except OSError as exc:
        raise ScenarioError(f"--out = {str(target)!r}: cannot be written ({exc.strerror or exc})") from None
    written, note = make_video(result_dir, target, fps=fps, speed=speed)
    if note:
        typer.echo(f"note: {note}", err=True)
    typer.echo(f"wrote {written}")


@app.command()
@_user_errors
def tune(
    file: Annotated[
        Path, typer.Argument(help="Tune TOML file ([tune], [[parameter]], [[vary]], [[validate]]).")
    ],
    out: Annotated[Path, typer.Option(help="Folder for the study, best.toml and the report.")] = Path(
        "out/tune"
    ),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    dashboard: DashboardOption = None,
    storage: Annotated[
        str | None, typer.Option(help="The study's database URL (default: sqlite:///OUT/study.db).")
    ] = None,
    resume: Annotated[bool, typer.Option(help="Continue the study in --out (or --storage).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON only.")] = False,
) -> None:
    """Tune scenario keys (gains) of a strategy with Optuna: the number of training scenarios meeting all
    five requirements, ties broken by the margins; the best checked on held-out scenarios."""
    from .tune import StudyFailed, load_tune, run_tune

    spec = load_tune(file)
    _quiet_dask()
    _find_compiler()
    try:
        summary = run_tune(spec, out, workers=workers, scheduler=scheduler, storage=storage, resume=resume,
                           dashboard=dashboard)  # fmt: skip
    except KeyboardInterrupt:
        typer.echo("interrupted: every finished trial is kept in the study; continue with --resume", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except StudyFailed as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(EXIT_FAILED_RUN) from None
    if as_json:
        typer.echo(json.dumps(summary, indent=2, default=str))
    else:
        _print_tune(summary, out)
    if summary["failed"]:  # the rest is a result, but not of the whole study
        typer.echo(f"error: {len(summary['failed'])} of {len(summary['trials'])} trials failed, not scored "
                   f"(the first: {summary['failed'][0]}); study.json lists them", err=True)  # fmt: skip
        raise typer.Exit(EXIT_FAILED_RUN)


def _print_tune(summary: dict, out: Path) -> None:
    best = summary["best"]
    typer.echo(f"best: trial {best['number']}, score {best['score']:.4f}: " + ", ".join(
        f"{k} = {v:.6g}" for k, v in best["params"].items()))  # fmt: skip
    if "validation" in summary:
        v = summary["validation"]
        typer.echo(f"held out: best meets all five in {v['tuned']} of {v['scenarios']}, the start in "
                   f"{v['start']} (only best {v['only_tuned']}, only start {v['only_start']}, p = "
                   f"{v['p_value']:.3g})")  # fmt: skip
    typer.echo(f"best.toml, study.json and report.html in {out}/")


@app.command()
@_user_errors
def view(
    path: Annotated[Path, typer.Argument(help="A folder written by 'spacecapture run', or a scenario file.")],
) -> None:
    """Replay a saved run in MuJoCo's interactive viewer (space: play/pause, left/right: scrub, up/down:
    speed, Home: restart), or open a scenario's scene at its initial state; planar or spatial."""
    import os
    import sys

    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise ScenarioError("the viewer needs a display (DISPLAY is unset here); 'spacecapture animate "
                            "RESULT_DIR' renders a video without one")  # fmt: skip
    if path.is_dir() and not (path / "channels.parquet").exists():
        raise ScenarioError(f"PATH = {str(path)!r}: no saved result there (channels.parquet missing)")
    from .plotting.replay import Replay, opening, view_result, view_scenario
    from .result import Result
    from .scenario.files import load_any_scenario

    # the scene and its rows are built before the display opens: what cannot be shown is refused in one line
    if path.is_dir():
        replay = Replay(Result.load(path))
        _display_opens()
        view_result(replay)
        return
    model, data = opening(load_any_scenario(path))
    _display_opens()
    view_scenario(model, data)


def _display_opens() -> None:
    """Open the display as MuJoCo's viewer would (GLFW), before it does: one it cannot open is a
    :class:`ScenarioError` in one line, not MuJoCo's error, its GLFW warnings and a MUJOCO_LOG.TXT left in
    the working folder."""
    try:
        import glfw
    except ImportError as exc:  # the viewer's own dependency
        raise ScenarioError(f"the viewer needs the glfw package ({exc})") from None
    reporting, glfw.ERROR_REPORTING = glfw.ERROR_REPORTING, "ignore"
    try:
        opened = glfw.init()
        code, said = glfw.get_error()
    finally:
        glfw.ERROR_REPORTING = reporting
    if not opened:
        text = said.decode(errors="replace") if isinstance(said, bytes) else str(said or f"GLFW error {code}")
        raise ScenarioError(f"the viewer cannot open the display ({text}); 'spacecapture animate RESULT_DIR' "
                            "renders a video without one")  # fmt: skip
    glfw.terminate()  # the viewer initializes GLFW again itself


@app.command()
@_user_errors
def mjcf(scenario: ScenarioOption = None) -> None:
    """Print the MuJoCo scene (MJCF) of a scenario, to open in MuJoCo's own viewer: it opens at the initial
    state (the plant's scene with each joint's reference at its initial value), lit: MuJoCo's to_xml of the
    scene's spec."""
    from .plant import MujocoPlant, viewer_mjcf
    from .scenario import Scenario
    from .scenario.files import load_any_scenario

    scn = load_any_scenario(scenario)
    if not isinstance(scn, Scenario):  # a spatial scenario: its scene alone (docs/spatial.md)
        from .plant.spatial_scene import build_spatial_scene, spatial_viewer_mjcf

        typer.echo(spatial_viewer_mjcf(build_spatial_scene(scn)))
        return
    plant = MujocoPlant(scn)  # the scene's checks (the target outside the plate)
    typer.echo(viewer_mjcf(scn, plant.scene))


@scenario_app.command("show")
@_user_errors
def scenario_show(
    file: Annotated[
        Path | None, typer.Argument(help="Scenario file (default: the paper's scenario).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of TOML.")] = False,
) -> None:
    """Print the resolved scenario (every key, SI units); with --json also what is possible at all
    (``feasibility``: the necessary conditions of a capture, whatever the controller)."""
    from .feasibility import feasibility
    from .scenario import Scenario, scenario_to_toml
    from .scenario.files import load_any_scenario

    scn = load_any_scenario(file)
    if as_json:  # planar or spatial: the bound of either
        typer.echo(json.dumps(scn.model_dump(mode="json") | {"feasibility": feasibility(scn)}, indent=2))
    elif not isinstance(scn, Scenario):  # spatial: its keys
        typer.echo(_toml_of(scn))
    else:
        typer.echo(scenario_to_toml(scn, header=False))


def _toml_of(model: Any) -> str:
    """A spatial scenario's keys as TOML (its resolved values, SI); an unset key (an unlimited actuator)
    left out, as TOML has no null."""
    import tomlkit

    return tomlkit.dumps(model.model_dump(mode="json", exclude_none=True))


@scenario_app.command("init")
@_user_errors
def scenario_init(
    file: Annotated[Path, typer.Argument(help="Where to write the scenario.")],
    links: Annotated[int, typer.Option(help="Number of links of the arm (1 to 8).")] = 3,
    force: Annotated[bool, typer.Option(help="Overwrite an existing file.")] = False,
) -> None:
    """Write a first scenario to edit: the paper's capture in the units a person reads, a comment per
    section, for an arm of --links links; it runs as it is (`spacecapture run --scenario FILE`)."""
    from .scenario.template import scenario_template

    try:
        text = scenario_template(links)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if file.exists() and not force:
        raise ScenarioError(f"{file} exists; pass --force to overwrite it")
    file.parent.mkdir(parents=True, exist_ok=True)
    file.write_text(text)
    typer.echo(f"wrote {file} ({links} links); run it with: spacecapture run --scenario {file}")


def _terminated(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # SIGTERM is handled as Ctrl-C: the command says what it kept, exit 130


def main() -> None:
    import signal

    signal.signal(signal.SIGTERM, _terminated)
    if hasattr(signal, "SIGHUP"):  # the terminal closed: as SIGTERM (what was kept is said, exit 130)
        signal.signal(signal.SIGHUP, _terminated)
    _matplotlib_config()
    from .plotting.render import unknown_gl_backend

    unknown_gl_backend()  # before MuJoCo's import: a MUJOCO_GL it does not know is said with the video
    app(prog_name="spacecapture")


def _matplotlib_config() -> None:
    """A private temporary folder for matplotlib's cache when its own (under ``HOME``) cannot be made:
    what matplotlib would do, without its two lines of warning (the cache's own warning says it once)."""
    import os

    if "MPLCONFIGDIR" in os.environ:
        return
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    folder = os.path.join(base, "matplotlib")
    try:
        os.makedirs(folder, exist_ok=True)
        usable = os.access(folder, os.W_OK | os.X_OK)
    except OSError:
        usable = False
    if not usable:  # one folder of the user's for every process (not one left per process)
        from .native import private_temporary

        os.environ["MPLCONFIGDIR"] = str(private_temporary("spacecapture-matplotlib"))


if __name__ == "__main__":
    main()
