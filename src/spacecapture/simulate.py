"""The co-simulation loop: physics at the physics step, the controller at its period, commands held.

The loop owns the timing (dm_control's habit): the controller is sampled every ``control_period``, its
command held until the next sample; channels are logged every ``log_period``. Its parts:
:class:`LogLayout` (what one log row holds and how rows become named channels), :class:`DivergenceMonitor`
(when a run stops early) and :func:`run_metadata` (provenance).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np

from .control import make_controller
from .control.registry import strategy_label
from .errors import CommandError, ScenarioError
from .interface import Channel, Controller, Measurement, check_command
from .layout import TARGET_COORDINATES, TASK_COORDINATES, TASK_UNITS, WRENCH_LABELS, WRENCH_UNITS
from .plant.mjcf import SENSORS
from .plant.plant import MujocoPlant, compressive_force
from .plant.stepper import CLoop, Code, c_loop_available
from .result import Result, Status
from .scenario import Scenario

__all__ = [
    "MAX_LOG_BYTES", "DivergenceMonitor", "LogLayout", "applied_contact_wrench", "run_metadata", "simulate",
]  # fmt: skip

#: Divergence is checked every this many log samples (and at the end): the run stops within that many
#: samples of the first bad one, and keeps everything logged up to there.
_CHECK_EVERY = 10


class LogLayout:
    """The columns of one log row: ``[time, qpos, qvel]`` | held command (base wrench, joint torques) | the
    scene's sensors | the controller's declared channels, and how rows become named channels.

    The sensors are read after the step that starts at the sample: the engine computes them in that step's
    first evaluation, at the sample's state.
    """

    def __init__(self, plant: MujocoPlant, channels: dict[str, Channel]) -> None:
        self.layout = plant.layout
        target = plant.scenario.target
        self.target_inertia = np.array([target.mass, target.mass, target.inertia])
        self.nq = plant.model.nq
        self.state = slice(0, plant.state_size)
        self.command = slice(self.state.stop, self.state.stop + self.layout.n_actuated)
        self.wanted = slice(self.command.stop, self.command.stop + self.layout.n_actuated)
        self.sensors = slice(self.wanted.stop, self.wanted.stop + plant.model.nsensordata)
        self.sensor = {k: slice(self.sensors.start + s.start, self.sensors.start + s.stop)
                       for k, s in SENSORS.items()}  # fmt: skip
        self.extra: dict[str, slice] = {}
        start = self.sensors.stop
        for name, channel in channels.items():
            self.extra[name] = slice(start, start + len(channel.labels))
            start += len(channel.labels)
        self.extra_channels = channels
        self.width = start

    def channels(self, rows: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, list[str]], dict]:
        """Named channels, their column labels and units from the logged ``rows``: the logged ones are views
        of ``rows``, the derived ones (the applied contact wrench, the compressive force, the penetration,
        the pose of the face, the energies) views of one more block, filled ``_DERIVE_ROWS`` rows at a
        time, in a file like the log's when the log is in one."""
        lay, nq = self.layout, self.nq
        qpos, qvel = rows[:, 1 : 1 + nq], rows[:, 1 + nq : self.state.stop]
        sensed = rows[:, self.sensor["contact_force"]][:, :2]
        derived = _allocate_like(rows, (len(rows), 10))
        for start in range(0, len(rows), _DERIVE_ROWS):
            self._derive(rows, start, min(start + _DERIVE_ROWS, len(rows)), derived)
        wrench, force = derived[:, 0:3], derived[:, 0:2]
        command, wanted = rows[:, self.command], rows[:, self.wanted]
        channels = {
            "t": rows[:, 0],
            "q": qpos[:, : lay.n],
            "qd": qvel[:, : lay.n],
            "tau": command[:, lay.joints],
            "base_wrench": command[:, lay.base],
            "tau_wanted": wanted[:, lay.joints],
            "base_wrench_wanted": wanted[:, lay.base],
            "contact_force": derived[:, 3],
            "contact_force_vector": force,
            "contact_torque": wrench[:, 2],
            "contact_force_sensor": sensed,
            "penetration": derived[:, 4],
            "target_pose": qpos[:, lay.target],
            "target_twist": qvel[:, lay.target],
            "ee_pose": derived[:, 5:8],
            "energy": derived[:, 8:10],
        }  # fmt: skip
        labels = {
            "q": list(lay.coordinate_names),
            "qd": list(lay.coordinate_names),
            "tau": list(lay.joint_names),
            "base_wrench": list(WRENCH_LABELS),
            "tau_wanted": list(lay.joint_names),
            "base_wrench_wanted": list(WRENCH_LABELS),
            "target_pose": list(TARGET_COORDINATES),
            "target_twist": ["vxt", "vyt", "wt"],
            "ee_pose": list(TASK_COORDINATES),
            "energy": ["kinetic", "potential"],
            "contact_force_vector": ["fx", "fy"],
            "contact_force_sensor": ["fx", "fy"],
        }
        units = {
            "t": ["s"],
            "q": list(lay.coordinate_units),
            "qd": list(lay.rate_units),
            "tau": ["N*m"] * lay.n_links,
            "base_wrench": list(WRENCH_UNITS),
            "tau_wanted": ["N*m"] * lay.n_links,
            "base_wrench_wanted": list(WRENCH_UNITS),
            "contact_force": ["N"],
            "contact_force_vector": ["N", "N"],
            "contact_torque": ["N*m"],
            "contact_force_sensor": ["N", "N"],
            "penetration": ["m"],
            "target_pose": ["m", "m", "rad"],
            "target_twist": ["m/s", "m/s", "rad/s"],
            "ee_pose": list(TASK_UNITS),
            "energy": ["J", "J"],
        }
        for name, cols in self.extra.items():
            channel = self.extra_channels[name]
            channels[name] = rows[:, cols]
            labels[name], units[name] = list(channel.labels), list(channel.units)
        return channels, labels, units

    def _derive(self, rows: np.ndarray, start: int, stop: int, out: np.ndarray) -> None:
        """Rows ``start:stop`` of the derived block: [applied contact wrench (3), compressive force,
        penetration, face x, y, angle, kinetic, potential energy]. The wrench of a row needs the next one
        (and the last row the one before): the block reads one row beyond each end."""
        lo, hi = max(start - 1, 0), min(stop + 1, len(rows))
        target = slice(1 + self.nq + self.layout.target.start, 1 + self.nq + self.layout.target.stop)
        wrench = applied_contact_wrench(rows[lo:hi, 0], rows[lo:hi, target], self.target_inertia)
        part, block = rows[start:stop], out[start:stop]
        face, axis = part[:, self.sensor["face_pos"]], part[:, self.sensor["face_axis"]]
        block[:, 0:3] = wrench[start - lo : stop - lo]
        block[:, 3] = compressive_force(block[:, 0:2], axis[:, :2])
        block[:, 4] = np.maximum(-part[:, self.sensor["distance"].start], 0.0)
        block[:, 5:7] = face[:, :2]
        block[:, 7] = np.arctan2(axis[:, 1], axis[:, 0])
        block[:, 8] = part[:, self.sensor["kinetic_energy"].start]
        block[:, 9] = part[:, self.sensor["potential_energy"].start]


#: Rows of the derived channels computed at a time (their temporaries stay small for any duration).
_DERIVE_ROWS = 1 << 16


def _allocate_like(log: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """An array of ``shape`` in memory, or in an unlinked temporary file when ``log`` is in one."""
    base = log
    while isinstance(base, np.ndarray) and not isinstance(base, np.memmap) and base.base is not None:
        base = base.base
    return _file_backed(shape) if isinstance(base, np.memmap) else np.empty(shape)


def _file_backed(shape: tuple[int, int]) -> np.ndarray:
    """A float array in an unlinked temporary file: the memory map keeps the file until it is dropped."""
    import tempfile

    return np.memmap(tempfile.TemporaryFile(), dtype=float, mode="w+", shape=shape)


def applied_contact_wrench(t: np.ndarray, twist: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """The contact wrench the engine applied to the target over each log interval, (T, 3) [N, N, N*m].

    Nothing but the contact acts on the target, so the force and the moment about its centre of mass that
    the engine applied over the interval from sample k to k + 1 are its momentum change over the interval
    divided by the interval, ``[m, m, I] * (twist[k + 1] - twist[k]) / (t[k + 1] - t[k])``: exact for every
    integrator (RK4 blends four stages within a step, so the engine's contact sensor, read at the first,
    is not what the step applied). The last sample repeats the last interval's value.
    """
    wrench = np.zeros((len(t), 3))
    if len(t) > 1:
        wrench[:-1] = inertia * np.diff(twist, axis=0) / np.diff(t)[:, None]
        wrench[-1] = wrench[-2]
    return wrench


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


#: A log larger than this is refused unless asked for; past ``_MEMORY_LOG_BYTES`` it lives in a file.
MAX_LOG_BYTES = 1 << 30
_MEMORY_LOG_BYTES = 256 << 20


def _allocate_log(rows: int, width: int, duration: float, allow_large: bool) -> np.ndarray:
    size = rows * width * 8
    if size > MAX_LOG_BYTES and not allow_large:
        raise ScenarioError(
            f"duration = {duration:g} s: the log of {rows} rows would take {size / 2**30:.1f} GiB (at most "
            f"{MAX_LOG_BYTES / 2**30:g} GiB); raise simulation.log_period, shorten the run, or allow it "
            "(allow_large, --allow-large)"
        )
    if size > _MEMORY_LOG_BYTES:
        log = _file_backed((rows, width))
        log[:] = np.nan
        return log
    return np.full((rows, width), np.nan)


def _declared_channels(controller: Controller, name: str) -> dict[str, Channel]:
    channels = dict(getattr(controller, "channels", None) or {})
    for key, channel in channels.items():
        if not isinstance(channel, Channel):
            raise ScenarioError(f"strategy {name!r}: channels[{key!r}] is not a spacecapture.Channel")
    return channels


def simulate(
    scenario: Scenario,
    strategy: str | Controller = "none",
    *,
    duration: float | None = None,
    progress: bool = True,
    allow_large: bool = False,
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
    k_ctrl = sim.steps_per(sim.control_period, "control_period")
    k_log = sim.steps_per(sim.log_period, "log_period")
    n_steps = int(round(duration / sim.physics_step))

    name = strategy_label(strategy)
    controller = make_controller(strategy)
    plant = MujocoPlant(scenario)
    controller.reset(scenario, plant.measure())
    layout = LogLayout(plant, _declared_channels(controller, name))
    log = _allocate_log(n_steps // k_log + 1, layout.width, duration, allow_large)
    kinetic0, potential0 = plant.energy()
    monitor = DivergenceMonitor(sim.max_penetration, sim.max_energy_growth, kinetic0 + potential0)
    bar = _Progress(progress, duration, f"simulating ({name})")
    wall0 = time.perf_counter()
    try:  # a diverging run may overflow inside a controller: the loop reports it, numpy need not
        with np.errstate(all="ignore"):
            loop = _c_loop if c_loop_available() else _loop
            rows, status, message = loop(plant, controller, name, layout, log, monitor, bar, n_steps,
                                         k_ctrl, k_log)  # fmt: skip
    finally:
        bar.close()
    wall = time.perf_counter() - wall0
    if status is Status.COMPLETED:
        message = f"completed {duration:g} s"
    channels, labels, units = layout.channels(log[:rows])
    return Result(channels, labels, units, status, message, run_metadata(scenario, name, duration, wall))


def _sample(controller: Controller, name: str, plant: MujocoPlant, snap: np.ndarray,
            n_links: int) -> str | None:  # fmt: skip
    """Call the controller on the state ``snap`` and hold its command (``plant.wanted`` is then checked
    by the loop); the message of a controller that raised (status ``error``), else None."""
    t = snap[0]
    try:
        command = controller(t, Measurement(snap, plant.layout))
    except CommandError:
        raise
    except Exception as exc:  # the controller's own failure: a status, the data kept
        return f"strategy {name!r} raised at t = {t:.4f} s: {type(exc).__name__}: {exc}"
    plant.apply(check_command(command, n_links, name))
    return None


def _monitor_reason(monitor: DivergenceMonitor, layout: LogLayout, record: np.ndarray) -> str | None:
    """Why the run must stop at the logged ``record`` (:meth:`DivergenceMonitor.check`), or None."""
    sensor = layout.sensor
    energy = record[sensor["kinetic_energy"].start] + record[sensor["potential_energy"].start]
    return monitor.check(record[0], energy, record[sensor["distance"].start])


def _bad_acceleration(layout: LogLayout, log: np.ndarray, row: int, name: str,
                      t: float) -> tuple[int, Status, str]:  # fmt: skip
    """MuJoCo's bad-acceleration warning in the step from ``t``: a non-finite row logged since the last
    check is named first."""
    bad = _first_nonfinite(log, row, _CHECK_EVERY)
    if bad is not None:
        return bad, Status.DIVERGED, _nonfinite_row(layout, log[bad], name)
    return row, Status.DIVERGED, (
        f"non-finite acceleration in the step from t = {t:.4f} s (strategy {name!r}); nothing after it is "
        "logged")  # fmt: skip


#: Physics steps per call into the loop in C when no Python runs between samples (the progress bar and
#: Ctrl-C are served between calls).
_C_CHUNK = 2000


def _c_loop(plant: MujocoPlant, controller: Controller, name: str, layout: LogLayout, log: np.ndarray,
            monitor: DivergenceMonitor, bar: _Progress, n_steps: int, k_ctrl: int,
            k_log: int) -> tuple[int, Status, str]:  # fmt: skip
    """:func:`_loop` in C (``plant/stepper.c``): the same steps, rows and checks. A controller that offers
    its law in C (``law_in_c``) runs there too, without Python between the chunks of ``_C_CHUNK`` steps;
    any other is called from Python at its samples, and the steps between run in C."""
    offer = getattr(controller, "law_in_c", None)
    law = offer() if callable(offer) else None
    loop = CLoop(plant, layout, log, monitor, n_steps, k_ctrl, k_log, _CHECK_EVERY, law)
    extra = [(slice(c.start - layout.sensors.stop, c.stop - layout.sensors.stop), key)
             for key, c in layout.extra.items()]  # fmt: skip

    def hold_channels() -> None:  # the declared channels of the last sample, logged with its command
        for cols, key in extra:
            loop.extra[cols] = getattr(controller, key)

    hold_channels()
    if law is None:
        code = _python_samples(plant, controller, name, layout, log, loop, hold_channels, bar, n_steps,
                               k_ctrl, k_log)  # fmt: skip
        if isinstance(code, tuple):
            return code
    else:
        if law.function is None and n_steps > 0:  # a constant command: held from the start
            raised = _sample(controller, name, plant, plant.snapshot(), plant.layout.n_links)
            if raised is not None:
                return loop.row, Status.ERROR, raised
            hold_channels()
        code = Code.RUNNING
        while code == Code.RUNNING:
            code = loop.advance(loop.step + _C_CHUNK)
            bar.update(plant.data.time)
    finish = getattr(controller, "finish", None)
    if law is not None and callable(finish):  # the controller's own attributes as the law in C left them
        finish()
    if code != Code.COMPLETED:
        return _c_failure(code, loop, plant, layout, log, monitor, name)
    return loop.row, Status.COMPLETED, ""


def _python_samples(plant: MujocoPlant, controller: Controller, name: str, layout: LogLayout,
                    log: np.ndarray, loop: CLoop, hold_channels: Callable[[], None], bar: _Progress,
                    n_steps: int, k_ctrl: int, k_log: int) -> int | tuple[int, Status, str]:  # fmt: skip
    """The loop in C with a controller in Python, called at each sample (the steps between run in C, which
    also checks the command): the final :class:`Code`, or the end of a run the controller ended."""
    width, n_links, state = layout.state.stop, plant.layout.n_links, loop.fields
    code = Code.RUNNING
    while code == Code.RUNNING:
        step = state.step
        if step < n_steps:
            snap = plant.snapshot(log[state.row, :width] if step % k_log == 0 else None)
            raised = _sample(controller, name, plant, snap, n_links)
            if raised is not None:
                return state.row, Status.ERROR, raised
            hold_channels()
        code = loop.advance(step + k_ctrl)
        if step % (200 * k_ctrl) == 0:
            bar.update(plant.data.time)
    return code


def _c_failure(code: int, loop: CLoop, plant: MujocoPlant, layout: LogLayout, log: np.ndarray,
               monitor: DivergenceMonitor, name: str) -> tuple[int, Status, str]:  # fmt: skip
    """The rows kept, the status and the message of a run the loop in C stopped with ``code``."""
    if code == Code.BAD_COMMAND:
        return loop.bad, Status.DIVERGED, _nonfinite_command(name, plant.data.time, plant.wanted)
    if code == Code.BAD_ACCELERATION:
        return _bad_acceleration(layout, log, loop.row, name, loop.step * plant.dt)
    if code == Code.BAD_ROW:
        return loop.bad, Status.DIVERGED, _nonfinite_row(layout, log[loop.bad], name)
    reason = _monitor_reason(monitor, layout, log[loop.row - 1])
    assert code == Code.MONITOR and reason is not None, f"loop code {code}"
    return loop.row, Status.DIVERGED, reason


def _loop(plant: MujocoPlant, controller: Controller, name: str, layout: LogLayout, log: np.ndarray,
          monitor: DivergenceMonitor, bar: _Progress, n_steps: int, k_ctrl: int,
          k_log: int) -> tuple[int, Status, str]:  # fmt: skip
    """Step, sample, hold, log. Returns the number of rows logged, the status and its message.

    A run stops at the sample where something stops being physical, with nothing after it logged: a
    non-finite command (checked at every sample), a non-finite state or sensor (the rows are checked every
    ``_CHECK_EVERY`` rows, and the log ends before the first bad one), MuJoCo's
    bad-acceleration warning (after every step, before MuJoCo's reset of the state could be logged); the
    energy and penetration bounds are checked every ``_CHECK_EVERY`` rows. A controller that raises ends
    the run with status ``error``. The reference of the loop in C (:func:`_c_loop`) and its fallback.
    """
    import mujoco

    model, data = plant.model, plant.data
    lay = plant.layout
    applied, sensordata = data.qfrc_applied[lay.actuated], data.sensordata
    warning = data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)]
    get_state, spec, mj_step = mujoco.mj_getState, plant.state_spec, mujoco.mj_step
    n_links, width = lay.n_links, layout.state.stop
    c_cmd, c_want, c_sens, c_end = (
        layout.command.start,
        layout.wanted.start,
        layout.sensors.start,
        layout.sensors.stop,
    )
    wanted = plant.wanted
    extra = [(layout.extra[key], key) for key in layout.extra]
    row = 0
    held = [(cols, getattr(controller, key)) for cols, key in extra]
    for step in range(n_steps + 1):
        logging = step % k_log == 0
        if logging:
            record = log[row]
            snap = record[:width]
            get_state(model, data, snap, spec)
        if step < n_steps:
            if step % k_ctrl == 0:
                if not logging:
                    snap = plant.snapshot()
                raised = _sample(controller, name, plant, snap, n_links)
                if raised is not None:
                    return row, Status.ERROR, raised
                if not math.isfinite(wanted.sum()):
                    return row, Status.DIVERGED, _nonfinite_command(name, snap[0], wanted)
                held = [(cols, getattr(controller, key)) for cols, key in extra]
            mj_step(model, data)
            if warning.number:
                return _bad_acceleration(layout, log, row, name, step * plant.dt)
        else:
            mujoco.mj_forward(model, data)  # the sensors of the final state
        if not logging:
            continue
        record[c_cmd:c_want] = applied
        record[c_want:c_sens] = wanted
        record[c_sens:c_end] = sensordata
        for cols, value in held:
            record[cols] = value
        row += 1
        if row % _CHECK_EVERY and step < n_steps:
            continue
        first = _first_nonfinite(log, row, _CHECK_EVERY)
        if first is not None:  # the first row with a non-finite value ends the log
            return first, Status.DIVERGED, _nonfinite_row(layout, log[first], name)
        reason = _monitor_reason(monitor, layout, record)
        if reason is not None:
            return row, Status.DIVERGED, reason
        if row % (20 * _CHECK_EVERY) == 0:
            bar.update(record[0])
    return row, Status.COMPLETED, ""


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
             *layout.extra.items()]  # fmt: skip
    bad = [label for label, cols in parts if not np.isfinite(record[cols]).all()] or ["row"]
    return (f"non-finite {', '.join(bad)} at t = {record[0]:.4f} s (strategy {name!r}); nothing after it "
            "is logged")  # fmt: skip
