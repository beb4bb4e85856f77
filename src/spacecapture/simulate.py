"""The co-simulation loop: physics at the physics step, the controller at its period, commands held.

The loop owns the timing (dm_control's habit): the controller is sampled every ``control_period``, its
command held until the next sample; channels are logged every ``log_period``. One run's state is a
:class:`Run`; the loop is written twice, the readable Python one here (:func:`_python_loop`, the
reference) and the one in C (``plant/stepper.c``, driven by :func:`_c_loop`), equal bit for bit. The log
layout and the derived channels are :mod:`spacecapture.runlog`, what the controller is given
:mod:`spacecapture.sensing`, when a run stops :class:`DivergenceMonitor`.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import time
import traceback
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any, Literal

import numpy as np

from .control import make_controller
from .control.registry import strategy_label
from .errors import CommandError, ControllerError, ScenarioError
from .interface import Channel, Controller, Measurement, check_command
from .plant.plant import MujocoPlant, engine_warnings
from .plant.scene import Scene
from .plant.stepper import CLoop, Code, c_loop_available
from .result import Result, Status
from .runlog import MAX_LOG_BYTES, LogLayout, allocate_log, applied_contact_wrench
from .scenario import Scenario
from .sensing import SensingPlan, sensing_plan

__all__ = [
    "IMPLEMENTATIONS", "MAX_LOG_BYTES", "DivergenceMonitor", "LogLayout", "Run", "applied_contact_wrench",
    "run_metadata", "simulate",
]  # fmt: skip

#: Divergence is checked every this many log samples (and at the end): the run stops within that many
#: samples of the first bad one, and keeps everything logged up to there.
_CHECK_EVERY = 10

#: The warnings after which MuJoCo resets the state (the run then ends as diverged), in words.
_RESET_WARNINGS = {
    "mjWARN_BADQPOS": "non-finite or huge position",
    "mjWARN_BADQVEL": "non-finite or huge velocity",
    "mjWARN_BADQACC": "non-finite acceleration",
}


@functools.cache
def _resets() -> dict[int, str]:
    """:data:`_RESET_WARNINGS` by their index in ``MjData.warning``."""
    import mujoco

    return {int(getattr(mujoco.mjtWarning, name)): text for name, text in _RESET_WARNINGS.items()}


#: How a run is computed: the loop and the built-in laws in C where a compiler is found ("auto"), in C
#: or an error ("c"), or the readable Python references ("python"). The results are the same.
IMPLEMENTATIONS = ("auto", "c", "python")
Implementation = Literal["auto", "c", "python"]


@dataclass
class DivergenceMonitor:
    """Ends a run whose state is no longer physical: a non-finite state or energy (or MuJoCo's bad-qacc
    warning), a penetration beyond ``max_penetration``, or a mechanical energy beyond ``energy_limit``."""

    max_penetration: float
    energy_growth: float
    initial_energy: float

    @property
    def energy_limit(self) -> float:
        return self.energy_growth * self.initial_energy + 1.0

    def check(self, t: float, energy: float, distance: float) -> str | None:
        """Why the run must stop at this sample, or None."""
        if not math.isfinite(energy):
            return f"non-finite state at t = {t:.4f} s"
        if -distance > self.max_penetration:
            return (
                f"penetration {-distance * 1e3:.1f} mm at t = {t:.4f} s exceeds "
                f"simulation.max_penetration = {self.max_penetration * 1e3:g} mm"
            )
        if energy > self.energy_limit:
            return (
                f"mechanical energy {energy:.3g} J at t = {t:.4f} s exceeds "
                f"{self.energy_growth:g} x its initial {self.initial_energy:.3g} J + 1 J"
            )
        return None


class _Progress:
    """A progress bar on stderr, shown only on a terminal and only once a run has taken over a second."""

    def __init__(self, enabled: bool, total: float, label: str) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self.total, self.label = total, label
        self._start = time.perf_counter()
        self._bar: Any = None

    def update(self, t: float) -> None:
        if not self.enabled:
            return
        if self._bar is None:
            if time.perf_counter() - self._start < 1.0:
                return
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            clock = TextColumn("{task.completed:.1f}/{task.total:.0f} s")
            columns = (TextColumn("{task.description}"), BarColumn(), clock, TimeRemainingColumn())
            self._bar = Progress(*columns, transient=True)
            self._bar.start()
            self._task = self._bar.add_task(self.label, total=self.total)
        self._bar.update(self._task, completed=t)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()


def run_metadata(scenario: Scenario, strategy: str, duration: float, wall: float) -> dict[str, Any]:
    """Provenance of a run: strategy, versions, the resolved scenario and its digest, timing."""
    import mujoco

    from ._version import __version__

    sim = scenario.simulation
    return {
        "strategy": strategy,
        "package_version": __version__,
        "mujoco_version": mujoco.__version__,
        "scenario": scenario.model_dump(mode="json"),
        "scenario_digest": scenario.digest(),
        "duration": duration,
        "wall_time_s": wall,
        "started_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "physics_step": sim.physics_step,
        "control_period": sim.control_period,
        "log_period": sim.log_period,
    }


def _controller_fault(name: str, when: str, exc: BaseException) -> ControllerError:
    """A controller that raised while it was made or reset, as one line (its traceback kept)."""
    error = ControllerError(f"strategy {name!r} raised {when}: {type(exc).__name__}: {exc}",
                            "".join(traceback.format_exception(exc)))  # fmt: skip
    error.__cause__ = exc
    return error


def _made(strategy: str | Controller, name: str) -> Controller:
    """:func:`~spacecapture.control.make_controller`; a controller whose ``__init__`` raises is a
    :class:`ControllerError` (a bad strategy name or object stays a :class:`ScenarioError`)."""
    try:
        return make_controller(strategy)
    except (ScenarioError, CommandError):
        raise
    except (Exception, SystemExit) as exc:
        raise _controller_fault(name, "when it was made (__init__)", exc) from exc


def _reset(controller: Controller, scenario: Scenario, first: Measurement, name: str) -> None:
    """``controller.reset``; one that raises is a :class:`ControllerError`, naming it."""
    try:
        controller.reset(scenario, first)
    except (ScenarioError, CommandError):
        raise
    except (Exception, SystemExit) as exc:
        raise _controller_fault(name, "in reset", exc) from exc


def _declared_channels(controller: Controller, name: str, reserved: set[str]) -> dict[str, Channel]:
    """The channels the controller declares after ``reset`` (:class:`~spacecapture.Controller`): a mapping
    of new names (not the run's own ``reserved`` channels) to :class:`Channel`, each held in an attribute of
    its name with one value per label; :class:`~spacecapture.errors.CommandError` (the controller's fault)
    saying what is wrong otherwise."""
    declared = getattr(controller, "channels", None) or {}
    if not isinstance(declared, Mapping):
        raise CommandError(f"strategy {name!r}: channels is a {type(declared).__name__}; declare a dict of "
                           "name -> spacecapture.Channel")  # fmt: skip
    channels = dict(declared)
    for key, channel in channels.items():
        if not isinstance(key, str) or not key.isidentifier() or key in reserved:
            taken = ", ".join(sorted(reserved))
            raise CommandError(f"strategy {name!r}: channels[{key!r}]: give a name of its own (an "
                               f"identifier, not one of the run's channels: {taken})")  # fmt: skip
        if not isinstance(channel, Channel):
            raise CommandError(f"strategy {name!r}: channels[{key!r}] is not a spacecapture.Channel")
        held_value(controller, key, len(channel.labels), name)
    return channels


def held_value(controller: Controller, key: str, size: int, name: str) -> np.ndarray:
    """The value of the declared channel ``key`` the controller holds: ``size`` floats;
    :class:`~spacecapture.errors.CommandError` naming the channel otherwise."""
    try:
        value = np.asarray(getattr(controller, key), dtype=float)
    except (AttributeError, TypeError, ValueError) as exc:
        raise CommandError(f"strategy {name!r}: declared channel {key!r} has no value of {size} numbers "
                           f"({type(exc).__name__}: {exc})") from None  # fmt: skip
    if value.shape not in ((size,), () if size == 1 else (size,)):
        raise CommandError(f"strategy {name!r}: declared channel {key!r} holds shape {value.shape}; its "
                           f"Channel has {size} labels")  # fmt: skip
    return value


@dataclass
class Run:
    """One run's state, for either loop: the plant, the controller and its name, the log and its layout,
    what the controller is given (``sensing``, None: the state itself), the monitor, the progress bar and
    the timing in physics steps."""

    plant: MujocoPlant
    controller: Controller
    name: str
    layout: LogLayout
    log: np.ndarray
    sensing: SensingPlan | None
    monitor: DivergenceMonitor
    bar: _Progress
    n_steps: int
    k_ctrl: int
    k_log: int
    #: What the controller raised, if it did.
    fault: BaseException | None = None
    #: MuJoCo's warnings during the run, in its words.
    warnings: list[str] = field(default_factory=list)

    def sample(self, snap: np.ndarray) -> str | None:
        """Call the controller on the state ``snap`` ``[t, qpos, qvel]`` and hold its command
        (``plant.wanted`` is then checked by the loop); the message of a controller that raised (status
        ``error``), else None."""
        t = snap[0]
        try:
            command = self.controller(t, Measurement(snap, self.plant.layout))
        except CommandError:
            raise
        except (Exception, SystemExit) as exc:  # the controller's own failure: a status, the data kept
            self.fault = exc
            return f"strategy {self.name!r} raised at t = {t:.4f} s: {type(exc).__name__}: {exc}"
        self.plant.apply(check_command(command, self.plant.layout.n_links, self.name))
        return None

    def monitor_reason(self, record: np.ndarray) -> str | None:
        """Why the run must stop at the logged ``record`` (:meth:`DivergenceMonitor.check`), or None."""
        sensor = self.layout.sensor
        energy = record[sensor["kinetic_energy"].start] + record[sensor["potential_energy"].start]
        return self.monitor.check(record[0], energy, record[sensor["distance"].start])

    def engine_warning(self, row: int, t: float) -> tuple[int, Status, str]:
        """A warning after which MuJoCo resets the state, in the step from ``t``: a non-finite row logged
        since the last check is named first, else the warning and MuJoCo's own words."""
        bad = _first_nonfinite(self.log, row, _CHECK_EVERY)
        if bad is not None:
            return bad, Status.DIVERGED, _nonfinite_row(self.layout, self.log[bad], self.name)
        data = self.plant.data
        what = next((text for w, text in _resets().items() if data.warning[w].number), "a bad state")
        said = f" (MuJoCo: {self.warnings[-1]})" if self.warnings else ""
        return row, Status.DIVERGED, (
            f"{what} in the step from t = {t:.4f} s (strategy {self.name!r}){said}; MuJoCo reset the state, "
            "and nothing after it is logged")  # fmt: skip


def _implementation(implementation: str | None) -> str:
    """The implementation asked for: the argument, else ``$SPACECAPTURE_IMPLEMENTATION``, else "auto"."""
    chosen = implementation or os.environ.get("SPACECAPTURE_IMPLEMENTATION") or "auto"
    if chosen not in IMPLEMENTATIONS:
        where = "implementation" if implementation else "SPACECAPTURE_IMPLEMENTATION"
        raise ScenarioError(f"{where} = {chosen!r}: allowed are {', '.join(IMPLEMENTATIONS)}")
    if chosen == "c" and not c_loop_available():
        raise ScenarioError("implementation = 'c': no C compiler, MuJoCo header or library was found here")
    return chosen


def _in_c(chosen: str) -> bool:
    """Whether the loop runs in C: asked for ("c", checked by :func:`_implementation`), or "auto" where
    it can be built here (a compiler, MuJoCo's header and library); else the Python loop, whose results
    are the same."""
    return chosen == "c" or (chosen == "auto" and c_loop_available())


def _first_measurement(plant: MujocoPlant, sensing: SensingPlan | None) -> Measurement:
    """What the controller is given at reset: the initial state, with the first sample's noise."""
    snap = plant.snapshot()
    if sensing is not None:
        snap[1:] = sensing.first(snap[1:])
    return Measurement(snap, plant.layout)


def simulate(
    scenario: Scenario,
    strategy: str | Controller = "none",
    *,
    duration: float | None = None,
    progress: bool = True,
    allow_large: bool = False,
    implementation: Implementation | None = None,
    scene: Scene | None = None,
) -> Result:
    """Run the capture: the plant steps at ``simulation.physics_step``, the controller is sampled every
    ``simulation.control_period`` (zero-order hold), channels are logged every ``simulation.log_period``.

    Parameters
    ----------
    scenario : Scenario
    strategy : str or Controller
        A registered strategy name (``spacecapture strategies``), ``"package.module:ClassName"`` or a
        controller object (:class:`~spacecapture.Controller`).
    duration : float, optional
        Simulated time [s]; default ``simulation.duration``.
    progress : bool
        Show a progress bar on a terminal for runs that take over a second.
    allow_large : bool
        Allow a log larger than ``MAX_LOG_BYTES`` (it is then kept in a temporary file, not in memory).
    implementation : {"auto", "c", "python"}, optional
        The loop and the built-in control laws in C ("c"; "auto": where a compiler is found) or the
        readable Python references ("python"); default ``$SPACECAPTURE_IMPLEMENTATION``, else "auto".
        A controller object's own ``compiled`` attribute, where it has one set, is respected.
    scene : Scene, optional
        The scenario's scene already built (:func:`~spacecapture.plant.scene.build_scene`; a campaign run
        shares it with ``feasibility``); default: built here.

    Returns
    -------
    Result
        ``status`` is ``completed``, or ``diverged`` (see :class:`DivergenceMonitor`) with everything logged
        up to that point kept.

    Raises
    ------
    ScenarioError
        An unknown strategy or a bad duration.
    CommandError
        The controller returned something other than a :class:`~spacecapture.Command` of the right shapes.
    """
    sim = scenario.simulation
    duration = sim.duration if duration is None else float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise ScenarioError(f"duration = {duration!r}: must be a positive number of seconds")
    chosen = _implementation(implementation)
    k_ctrl = sim.steps_per(sim.control_period, "control_period")
    k_log = sim.steps_per(sim.log_period, "log_period")
    n_steps = sim.steps_in(duration)

    name = strategy_label(strategy)
    controller = _made(strategy, name)
    if chosen == "python" and getattr(controller, "compiled", False) is None:
        controller.compiled = False  # type: ignore[attr-defined]
    plant = MujocoPlant(scenario, scene)
    sensing = sensing_plan(scenario, plant.layout, n_steps // k_ctrl + 1)
    # the controller's scenario: the chaser it believes in, and the run's own duration (its plan checks it)
    believed = scenario.believed()
    if duration != believed.simulation.duration:
        believed = believed.model_copy(update={
            "simulation": believed.simulation.model_copy(update={"duration": duration})})  # fmt: skip
    _reset(controller, believed, _first_measurement(plant, sensing), name)
    reserved = LogLayout(plant, {}, measured=sensing is not None).names()
    layout = LogLayout(plant, _declared_channels(controller, name, reserved), measured=sensing is not None)
    log = allocate_log(n_steps // k_log + 1, layout.width, duration, allow_large)
    kinetic0, potential0 = plant.energy()
    monitor = DivergenceMonitor(sim.max_penetration, sim.max_energy_growth, kinetic0 + potential0)
    bar = _Progress(progress, duration, f"simulating ({name})")
    run = Run(plant, controller, name, layout, log, sensing, monitor, bar, n_steps, k_ctrl, k_log)
    wall0 = time.perf_counter()
    try:  # a diverging run may overflow inside a controller: the loop reports it, numpy need not
        with np.errstate(all="ignore"), engine_warnings(run.warnings):
            rows, status, message = (_c_loop if _in_c(chosen) else _python_loop)(run)
    finally:
        bar.close()
    wall = time.perf_counter() - wall0
    if status is Status.COMPLETED:
        message = f"completed {duration:g} s"
    channels, labels, units = layout.channels(log[:rows])
    metadata = run_metadata(scenario, name, duration, wall)
    design = getattr(controller, "design", None)  # a strategy's derived settings and capture plan
    if design is not None and hasattr(design, "as_dict"):
        metadata["design"] = design.as_dict()
    own = getattr(controller, "result_metadata", None)  # what a controller records of its run, if anything
    if callable(own):
        metadata.update(own())
    if run.fault is not None:  # kept in the result: the text saved, the exception for raise_for_status
        metadata["traceback"] = "".join(traceback.format_exception(run.fault))
        metadata["exception"] = run.fault
    return Result(channels, labels, units, status, message, metadata)


#: Physics steps per call into the loop in C when no Python runs between samples (the progress bar and
#: Ctrl-C are served between calls).
_C_CHUNK = 2000


def _c_loop(run: Run) -> tuple[int, Status, str]:
    """:func:`_python_loop` in C (``plant/stepper.c``): the same steps, rows and checks. A controller that
    offers its law in C (``law_in_c``) runs there too, without Python between the chunks of ``_C_CHUNK``
    steps; any other is called from Python at its samples, and the steps between run in C."""
    controller, plant = run.controller, run.plant
    offer = getattr(controller, "law_in_c", None)
    law = offer() if callable(offer) else None
    loop = CLoop(run, _CHECK_EVERY, law)
    stop = run.layout.measured.stop
    extra = [(slice(c.start - stop, c.stop - stop), key) for key, c in run.layout.extra.items()]

    def hold_channels() -> None:  # the declared channels of the last sample, logged with its command
        for cols, key in extra:
            loop.extra[cols] = held_value(controller, key, cols.stop - cols.start, run.name)

    hold_channels()
    if law is None:
        code = _python_samples(run, loop, hold_channels)
        if isinstance(code, tuple):
            return code
    else:
        if law.function is None and run.n_steps > 0:  # a constant command: held from the start
            raised = run.sample(_snapshot(run, loop))
            if raised is not None:
                return loop.row, Status.ERROR, raised
            hold_channels()
        code = Code.RUNNING
        while code == Code.RUNNING:
            code = loop.advance(loop.step + _C_CHUNK)
            run.bar.update(plant.data.time)
    finish = getattr(controller, "finish", None)
    if law is not None and callable(finish):  # the controller's own attributes as the law in C left them
        finish()
    if code != Code.COMPLETED:
        return _c_failure(run, code, loop)
    return loop.row, Status.COMPLETED, ""


def _snapshot(run: Run, loop: CLoop, into: np.ndarray | None = None) -> np.ndarray:
    """The state the controller is given at the loop's current step: the plant's, or (with delay or
    noise) what the loop in C measured."""
    snap = run.plant.snapshot(into)
    if run.sensing is not None:
        snap = snap.copy() if into is not None else snap
        snap[1:] = loop.sense()
    return snap


def _python_samples(run: Run, loop: CLoop, hold_channels: Any) -> int | tuple[int, Status, str]:
    """The loop in C with a controller in Python, called at each sample (the steps between run in C, which
    also checks the command): the final :class:`Code`, or the end of a run the controller ended."""
    width, state, log = run.layout.state.stop, loop.fields, run.log
    code = Code.RUNNING
    while code == Code.RUNNING:
        step = state.step
        if step < run.n_steps:
            raised = run.sample(
                _snapshot(run, loop, log[state.row, :width] if step % run.k_log == 0 else None)
            )
            if raised is not None:
                return state.row, Status.ERROR, raised
            hold_channels()
        code = loop.advance(step + run.k_ctrl)
        if step % (200 * run.k_ctrl) == 0:
            run.bar.update(run.plant.data.time)
    return code


def engine_error(t: float, message: str) -> str:
    """The one-line message of a MuJoCo error at ``t`` (its first line, as the C handler and the bindings
    give it)."""
    first = message.strip().splitlines()[0] if message.strip() else "(no message)"
    return f"MuJoCo error at t = {t:.6g} s: {first.removeprefix('Error: ').removeprefix('engine error: ')}"


def _c_failure(run: Run, code: int, loop: CLoop) -> tuple[int, Status, str]:
    """The rows kept, the status and the message of a run the loop in C stopped with ``code``."""
    if code == Code.BAD_COMMAND:
        return loop.bad, Status.DIVERGED, _nonfinite_command(run.name, run.plant.data.time, run.plant.wanted)
    if code == Code.ENGINE_WARNING:
        return run.engine_warning(loop.row, loop.step * run.plant.dt)
    if code == Code.BAD_ROW:
        return loop.bad, Status.DIVERGED, _nonfinite_row(run.layout, run.log[loop.bad], run.name)
    if code == Code.ENGINE_ERROR:
        return loop.row, Status.ERROR, engine_error(loop.step * run.plant.dt, loop.error())
    reason = run.monitor_reason(run.log[loop.row - 1])
    assert code == Code.MONITOR and reason is not None, f"loop code {code}"
    return loop.row, Status.DIVERGED, reason


class _PythonSensing:
    """What the controller is given, for the Python loop: the ring of past states and the tables of each
    sample (:class:`~spacecapture.sensing.SensingPlan`), as stepper.c keeps them."""

    def __init__(self, plan: SensingPlan, width: int) -> None:
        self.plan = plan
        self.ring = np.zeros((plan.ring, width - 1))
        self.measured = np.zeros(width - 1)

    def store(self, step: int, snap: np.ndarray) -> None:
        self.ring[step % self.plan.ring] = snap[1:]

    def measure(self, step: int, k_ctrl: int, snap: np.ndarray) -> np.ndarray:
        """The snapshot the controller is given at ``step`` (time: the sample's)."""
        plan = self.plan
        if plan.stores:
            self.measured[:] = plan.measured(self.ring, step, step // k_ctrl)
        else:
            self.measured[:] = snap[1:] + plan.noise[step // k_ctrl]
        return np.concatenate([snap[:1], self.measured])


def _python_loop(run: Run) -> tuple[int, Status, str]:
    """Step, sample, hold, log. Returns the number of rows logged, the status and its message.

    A run stops at the sample where something stops being physical, with nothing after it logged: a
    non-finite command (checked at every sample), a non-finite state or sensor (the rows are checked every
    ``_CHECK_EVERY`` rows, and the log ends before the first bad one), MuJoCo's
    bad-acceleration warning (after every step, before MuJoCo's reset of the state could be logged); the
    energy and penetration bounds are checked every ``_CHECK_EVERY`` rows. A controller that raises ends
    the run with status ``error``. The reference of the loop in C (:func:`_c_loop`) and its fallback.
    """
    import mujoco

    plant, layout, log = run.plant, run.layout, run.log
    model, data = plant.model, plant.data
    width, resets = layout.state.stop, _resets()
    sensing = None if run.sensing is None else _PythonSensing(run.sensing, width)
    delayed = sensing is not None and sensing.plan.stores
    extra = [(layout.extra[key], key) for key in layout.extra]
    row = 0
    held = _held(run, extra)
    for step in range(run.n_steps + 1):
        logging, sampling = step % run.k_log == 0, step % run.k_ctrl == 0
        if logging or sampling or delayed:
            snap = plant.snapshot(log[row, :width] if logging else None)
        if step < run.n_steps:
            if delayed:
                sensing.store(step, snap)  # type: ignore[union-attr]
            if sampling:
                end = _python_sample(run, row, snap, sensing, step)
                if end is not None:
                    return end
                held = _held(run, extra)
            try:
                mujoco.mj_step(model, data)
            except mujoco.FatalError as error:  # MuJoCo's own error (mju_error), as the bindings raise it
                return row, Status.ERROR, engine_error(step * plant.dt, str(error))
            if any(data.warning[w].number for w in resets):
                return run.engine_warning(row, step * plant.dt)
        else:
            mujoco.mj_forward(model, data)  # the sensors of the final state
        if not logging:
            continue
        _finish_row(run, log[row], sensing, held)
        row += 1
        if row % _CHECK_EVERY and step < run.n_steps:
            continue
        end = _check_rows(run, row)
        if end is not None:
            return end
        if row % (20 * _CHECK_EVERY) == 0:
            run.bar.update(log[row - 1, 0])
    return row, Status.COMPLETED, ""


def _held(run: Run, extra: list[tuple[slice, str]]) -> list[tuple[slice, np.ndarray]]:
    """The declared channels' columns and the values the controller holds after a sample."""
    return [(cols, held_value(run.controller, key, cols.stop - cols.start, run.name)) for cols, key in extra]


def _python_sample(run: Run, row: int, snap: np.ndarray, sensing: _PythonSensing | None,
                   step: int) -> tuple[int, Status, str] | None:  # fmt: skip
    """Sample the controller on what it is given at ``step``; the end of the run if it raised or
    commanded a non-finite value."""
    given = snap if sensing is None else sensing.measure(step, run.k_ctrl, snap)
    raised = run.sample(given)
    if raised is not None:
        return row, Status.ERROR, raised
    wanted = run.plant.wanted
    if not math.isfinite(wanted.sum()):
        return row, Status.DIVERGED, _nonfinite_command(run.name, snap[0], wanted)
    return None


def _finish_row(run: Run, record: np.ndarray, sensing: _PythonSensing | None, held: list) -> None:
    """The rest of a logged row, after the step: command applied and wanted, sensors, what the controller
    was given, the held sample's channels."""
    layout, data = run.layout, run.plant.data
    record[layout.command] = data.qfrc_applied[run.plant.layout.actuated]
    record[layout.wanted] = run.plant.wanted
    record[layout.sensors] = data.sensordata
    if sensing is not None:
        record[layout.measured] = sensing.measured
    for cols, value in held:
        record[cols] = value


def _check_rows(run: Run, row: int) -> tuple[int, Status, str] | None:
    """The checks of every ``_CHECK_EVERY``-th row: the first non-finite row since the last check ends the
    log there; then the monitor's bounds on the newest row."""
    first = _first_nonfinite(run.log, row, _CHECK_EVERY)
    if first is not None:
        return first, Status.DIVERGED, _nonfinite_row(run.layout, run.log[first], run.name)
    reason = run.monitor_reason(run.log[row - 1])
    return None if reason is None else (row, Status.DIVERGED, reason)


def _first_nonfinite(log: np.ndarray, row: int, span: int) -> int | None:
    """The first of the last ``span`` rows before ``row`` that holds a non-finite value, or None."""
    recent = log[max(row - span, 0) : row]
    bad = np.flatnonzero(~np.isfinite(recent).all(axis=1))
    return max(row - span, 0) + int(bad[0]) if bad.size else None


def _nonfinite_command(name: str, t: float, wanted: np.ndarray) -> str:
    part = "base_wrench" if not np.isfinite(wanted[:3]).all() else "joint_torques"
    return f"strategy {name!r} commanded a non-finite {part} at t = {t:.4f} s; nothing after it is logged"


def _nonfinite_row(layout: LogLayout, record: np.ndarray, name: str) -> str:
    """Which part of a logged row is not finite."""
    parts = [("command", layout.wanted), ("state", layout.state), ("sensors", layout.sensors),
             ("measured", layout.measured), *layout.extra.items()]  # fmt: skip
    bad = [label for label, cols in parts if not np.isfinite(record[cols]).all()] or ["row"]
    return (f"non-finite {', '.join(bad)} at t = {record[0]:.4f} s (strategy {name!r}); nothing after it "
            "is logged")  # fmt: skip
