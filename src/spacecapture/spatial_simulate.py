"""The spatial closed loop (issue 30): the spatial scene stepped at the physics step, the spatial law
(:mod:`spacecapture.control.spatial`) sampled every control period with its command held, every channel
logged every log period; the readable Python loop, as :func:`spacecapture.simulate`'s Python loop does in
the plane (the same order: the state logged before the sample, the command and the sensors after the
step). :func:`spacecapture.simulate` calls it for a spatial scenario. The built-in laws run compiled where
a compiler is found (one C call per sample, :class:`~spacecapture.control.compiled.SpatialCompiledLaw`),
the Python law otherwise; with a compiled law the whole loop runs in C (:func:`_c_loop`, the actuator
limits clipped there too, a sensed run's fields delivered there as
:class:`~spacecapture.spatial_sensing.SpatialSensor` delivers them here, equal to the bit).

The channels (:data:`STATE_CHANNELS`, then the command, the contact and the controller's own) name the
spatial state: MuJoCo's free joints give a position and a unit quaternion ``[w, x, y, z]``, the linear
velocity in world axes and the angular velocity in the body's own axes.
"""

from __future__ import annotations

import copy
import functools
import os
import time
import traceback
from datetime import UTC, datetime
from typing import Any

import numpy as np

from .control.spatial import SpatialMeasurement, make_spatial_controller, quat_rotation
from .errors import CommandError, ScenarioError
from .interface import Channel, Command, LawInC
from .plant.plant import SpatialActuatorLimits, compressive_force, engine_warnings
from .plant.scene import SENSORS
from .plant.spatial_scene import SpatialScene, build_spatial_scene
from .plant.stepper import CLoop, Code, End, c_loop_available
from .result import Result, Status
from .runlog import MAX_LOG_BYTES, allocate_log
from .scenario.schema import data_digest
from .scenario.spatial import SpatialScenario
from .spatial_sensing import SpatialSensor, measured_channels, spatial_sensing_plan
from .watch import DivergenceMonitor, reset_controller, run_duration

__all__ = ["STATE_CHANNELS", "check_spatial_run", "simulate_spatial", "spatial_state"]

_CHECK_EVERY = 10
#: Physics steps per call into the loop in C (as the planar loop's).
_C_CHUNK = 2000


def _state_table(n: int) -> tuple[tuple[str, str, int, tuple[str, ...], tuple[str, ...]], ...]:
    """(channel, "qpos" or "qvel", its first index there, labels, units), in the scene's order."""
    joints = tuple(f"th{i}" for i in range(1, n + 1))
    c, v = 7 + n + 3, 6 + n + 3  # the chaser's nq, nv: the target's free joint follows
    return (
        ("base_position", "qpos", 0, ("x0", "y0", "z0"), ("m",) * 3),
        ("base_quaternion", "qpos", 3, ("qw0", "qx0", "qy0", "qz0"), ("",) * 4),
        ("joint_angles", "qpos", 7, joints, ("rad",) * n),
        ("spring_offsets", "qpos", 7 + n, ("dxs", "ths", "ths_y"), ("m", "rad", "rad")),
        ("target_position", "qpos", c, ("xt", "yt", "zt"), ("m",) * 3),
        ("target_quaternion", "qpos", c + 3, ("qwt", "qxt", "qyt", "qzt"), ("",) * 4),
        ("base_velocity", "qvel", 0, ("vx0", "vy0", "vz0"), ("m/s",) * 3),
        ("base_angular_velocity", "qvel", 3, ("wx0", "wy0", "wz0"), ("rad/s",) * 3),
        ("joint_rates", "qvel", 6, tuple(f"{j}_rate" for j in joints), ("rad/s",) * n),
        ("spring_rates", "qvel", 6 + n, ("dxs_rate", "ths_rate", "ths_y_rate"), ("m/s", "rad/s", "rad/s")),
        ("target_velocity", "qvel", v, ("vxt", "vyt", "vzt"), ("m/s",) * 3),
        ("target_angular_velocity", "qvel", v + 3, ("wxt", "wyt", "wzt"), ("rad/s",) * 3),
    )


#: The state's channels of a 3-link spatial chaser (any N: :func:`_state_table`): the base's and the
#: target's angular velocities are in their own axes, their velocities in world axes.
STATE_CHANNELS = tuple(row[0] for row in _state_table(3))


def spatial_state(result: Result) -> tuple[np.ndarray, np.ndarray]:
    """The scene's ``qpos`` (T, nq) and ``qvel`` (T, nv) rows of a spatial result, from its channels."""
    n = len(result.labels["joint_angles"])
    table = _state_table(n)
    parts = {
        "qpos": [row for row in table if row[1] == "qpos"],
        "qvel": [row for row in table if row[1] == "qvel"],
    }
    out = []
    for vector in ("qpos", "qvel"):
        rows = sorted(parts[vector], key=lambda row: row[2])
        out.append(np.column_stack([result[name].reshape(len(result.t), -1) for name, *_ in rows]))
    return out[0], out[1]


def _chosen(implementation: str | None) -> str:
    """The implementation asked for (the argument, else ``$SPACECAPTURE_IMPLEMENTATION``, else "auto"):
    "python" the Python law; "auto" and "c" the compiled law where the strategy has one ("c" refused where
    no compiler is found), the Python law otherwise."""
    from .native import find_compiler

    chosen = implementation or os.environ.get("SPACECAPTURE_IMPLEMENTATION") or "auto"
    if chosen not in ("auto", "c", "python"):
        raise ScenarioError(f"implementation = {chosen!r}: allowed are auto, c, python")
    if chosen == "c" and find_compiler() is None:
        raise ScenarioError("implementation = 'c': no C compiler was found here (the spatial law's compiled "
                            "form needs one); give 'python' or 'auto'")  # fmt: skip
    return chosen


def _controller(strategy: Any) -> tuple[Any, str]:
    if isinstance(strategy, str):
        return make_spatial_controller(strategy), strategy
    return copy.deepcopy(strategy), type(strategy).__name__


class _Log:
    """One run's log: rows of ``[t, qpos, qvel] | applied command (6 + N) | wanted command (6 + N) | sensors |
    what the law was given (with a sensing plan: :func:`~.spatial_sensing.measured_channels`) | declared
    channels``."""

    def __init__(self, scene: SpatialScene, rows: int, channels: dict[str, Channel], duration: float,
                 allow_large: bool, sensed: bool) -> None:  # fmt: skip
        model, n = scene.model, scene.layout.n_links
        self.state = slice(0, 1 + model.nq + model.nv)
        self.command = slice(self.state.stop, self.state.stop + 6 + n)
        self.wanted = slice(self.command.stop, self.command.stop + 6 + n)
        self.sensors = slice(self.wanted.stop, self.wanted.stop + model.nsensordata)
        #: What the law was given (``sensed``: with a sensing plan), its fields' channels in a row.
        self.given = measured_channels(n) if sensed else {}
        self.measured = slice(
            self.sensors.stop, self.sensors.stop + sum(len(c.labels) for c in self.given.values())
        )
        self.extra, start = {}, self.measured.stop
        for name, channel in channels.items():
            self.extra[name] = slice(start, start + len(channel.labels))
            start += len(channel.labels)
        self.channels = channels
        assert start == self.width(scene, channels, sensed)
        self.rows = allocate_log(rows, start, duration, allow_large)  # the planar loop's size check

    @staticmethod
    def width(scene: SpatialScene, channels: dict[str, Channel], sensed: bool) -> int:
        """The columns of a row: the state, the command applied and wanted, the sensors, what the law was
        given (``sensed``) and the declared channels."""
        model, n = scene.model, scene.layout.n_links
        declared = sum(len(channel.labels) for channel in channels.values())
        given = sum(len(channel.labels) for channel in measured_channels(n).values()) if sensed else 0
        return 1 + model.nq + model.nv + 2 * (6 + n) + model.nsensordata + given + declared

    def sensor(self, name: str) -> int:
        return self.sensors.start + SENSORS[name].start


class _Run:
    """The state of one spatial run: scene, data, controller, log, timing."""

    def __init__(self, scenario: SpatialScenario, scene: SpatialScene, controller: Any, name: str,
                 duration: float) -> None:  # fmt: skip
        import mujoco

        sim = scenario.simulation
        self.scenario, self.scene, self.controller, self.name = scenario, scene, controller, name
        self.model, self.data, self.layout = scene.model, scene.new_data(), scene.layout
        self.k_ctrl = sim.steps_per(sim.control_period, "control_period")
        self.k_log = sim.steps_per(sim.log_period, "log_period")
        self.n_steps, self.duration = sim.steps_in(duration), duration
        self.spec = int(
            mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL
        )
        self.size = mujoco.mj_stateSize(self.model, self.spec)
        self.actuated = slice(0, 6 + self.layout.n_links)
        #: The actuator limits (``chaser.actuators``) and the last command as the controller wanted it.
        self.limits = SpatialActuatorLimits.from_scenario(scenario)
        self.wanted = np.zeros(6 + self.layout.n_links)
        #: What the law is given (``[sensing]``); None: the state itself.
        plan = spatial_sensing_plan(scenario, self.n_steps // self.k_ctrl + 1, self.size - 1)
        self.sensor = None if plan is None else SpatialSensor(plan, self.k_ctrl, self.layout, self.size - 1)
        self.fault: BaseException | None = None
        self.warnings: list[str] = []

    def snapshot(self, out: np.ndarray | None = None) -> np.ndarray:
        import mujoco

        out = np.empty(self.size) if out is None else out
        mujoco.mj_getState(self.model, self.data, out, self.spec)
        return out

    def apply(self, command: Any) -> None:
        """The command into ``qfrc_applied``: the base's 6 (MuJoCo's free joint: the force in world axes, the
        torque in the base's own) and the N joints', within the actuator limits (``chaser.actuators``, per
        axis of the base at this sample; held in world axes until the next); :attr:`wanted` keeps it as
        given. One line naming the strategy if it is malformed."""
        n = self.layout.n_links
        if type(command) is not Command:
            raise CommandError(f"strategy {self.name!r} returned {type(command).__name__}; expected a "
                               f"spacecapture.Command (base_wrench (6,), joint_torques ({n},))")  # fmt: skip
        for part, value, size in (("base_wrench", command.base_wrench, 6), ("joint_torques",
                                  command.joint_torques, n)):  # fmt: skip
            if np.shape(value) != (size,):
                raise CommandError(f"strategy {self.name!r}: Command.{part} has shape {np.shape(value)}; "
                                   f"expected ({size},) in a spatial run")  # fmt: skip
        wanted = self.wanted
        wanted[:6], wanted[6:] = command.base_wrench, command.joint_torques
        applied = self.data.qfrc_applied
        if self.limits.unlimited:
            applied[: self.actuated.stop] = wanted
        else:
            applied[:6], applied[6 : self.actuated.stop] = self.limits.saturate(
                wanted[:6], wanted[6:], quat_rotation(self.data.qpos[3:7])
            )


def simulate_spatial(scenario: SpatialScenario, strategy: Any = "none", *, duration: float | None = None,
                     implementation: str | None = None, scene: SpatialScene | None = None,
                     allow_large: bool = False) -> Result:  # fmt: skip
    """Run the spatial capture (the module's docstring).

    Parameters
    ----------
    scenario : SpatialScenario
    strategy : str or controller
        A strategy built in 3-D (:data:`~spacecapture.control.spatial.SPATIAL_STRATEGIES`), or an object with
        ``reset(scenario, first)`` and ``__call__(t, measurement) -> Command`` (a copy of it is driven).
    duration : float, optional
        Simulated time [s]; default ``simulation.duration``.
    implementation : {"auto", "c", "python"}, optional
        "python": the Python law; else the compiled law where the strategy has one (:func:`_chosen`).
    allow_large : bool
        Allow a log larger than ``MAX_LOG_BYTES`` (:func:`~spacecapture.runlog.allocate_log`).

    Returns
    -------
    Result
        The channels of :data:`STATE_CHANNELS`, ``base_wrench`` (6,) and ``tau`` (N,) as applied and
        ``base_wrench_wanted``, ``tau_wanted`` as the controller wanted them (the actuator limits), the
        contact's (``contact_force``, ``contact_force_vector``, ``penetration``, ``face_position``,
        ``face_axis``), ``energy``, with ``[sensing]`` what the law was given (``measured_base_pose``, ...:
        :func:`~spacecapture.spatial_sensing.measured_channels`) and the controller's declared channels;
        status ``completed``,
        ``diverged`` or ``error`` (the controller raised), everything logged up to there kept.
    """
    run, channels = _begin(scenario, strategy, duration, implementation, scene)
    controller, name, duration = run.controller, run.name, run.duration
    log = _Log(
        run.scene, run.n_steps // run.k_log + 1, channels, duration, allow_large, run.sensor is not None
    )
    law = _law_in_c(run)
    wall0 = time.perf_counter()
    with np.errstate(all="ignore"), engine_warnings(run.warnings):
        rows, status, message = _loop(run, log) if law is None else _c_loop(run, log, law)
    wall = time.perf_counter() - wall0
    getattr(controller, "finish", lambda: None)()  # its parts as the last sample in C left them
    metadata = _metadata(scenario, name, duration, wall)
    metadata["loop"] = "python" if law is None else "c"
    metadata.update(getattr(controller, "result_metadata", dict)())
    if run.fault is not None:
        metadata["traceback"] = "".join(traceback.format_exception(run.fault))
        metadata["exception"] = run.fault
    named, labels, units = _channels(run, log, log.rows[:rows])
    return Result(named, labels, units, status, message, metadata, controller=controller)


def _begin(
    scenario: SpatialScenario,
    strategy: Any,
    duration: float | None,
    implementation: str | None,
    scene: SpatialScene | None,
) -> tuple[_Run, dict[str, Channel]]:
    """A run set up to its first step: the duration, the implementation and the strategy checked, the
    controller reset (one that raises: a ControllerError naming it, as in the plane); its channels."""
    duration = run_duration(duration, scenario.simulation.duration)
    chosen = _chosen(implementation)
    controller, name = _controller(strategy)
    if chosen == "python" and getattr(controller, "compiled", False) is None:
        controller.compiled = False
    run = _Run(scenario, scene or build_spatial_scene(scenario), controller, name, duration)
    snap = run.snapshot()
    first = (
        SpatialMeasurement(snap, run.layout) if run.sensor is None else run.sensor.first(snap[1:], snap[0])
    )
    reset_controller(controller, scenario, first, name)
    declared = dict(getattr(controller, "channels", {}) or {})
    if run.sensor is not None and (
        clash := sorted(set(measured_channels(run.layout.n_links)) & set(declared))
    ):
        raise CommandError(f"strategy {name!r} declares the channel {clash[0]!r}, which the run logs itself "
                           "(what the law was given)")  # fmt: skip
    return run, declared


def check_spatial_run(scenario: SpatialScenario, strategy: Any = "none", *, duration: float | None = None,
                      implementation: str | None = None, scene: SpatialScene | None = None,
                      allow_large: bool = False) -> SpatialScene:  # fmt: skip
    """What :func:`simulate_spatial` refuses before its first step, refused without running or allocating
    (the duration, the implementation, the strategy, the controller's reset, the log's size), so that a
    command can check before it clears its output folder; the scene built, to pass on to it."""
    run, channels = _begin(scenario, strategy, duration, implementation, scene)
    rows, width = run.n_steps // run.k_log + 1, _Log.width(run.scene, channels, run.sensor is not None)
    if rows * width * 8 > MAX_LOG_BYTES and not allow_large:
        allocate_log(rows, width, run.duration, allow_large)  # raises its one line before allocating
    return run.scene


def _loop(run: _Run, log: _Log) -> tuple[int, Status, str]:
    """Step, sample, hold, log: the rows kept, the status and its message."""
    import mujoco

    model, data, rows, width = run.model, run.data, log.rows, log.state.stop
    sensor, measured = run.sensor, log.measured
    delayed = sensor is not None and sensor.plan.stores
    initial = None
    row = 0
    for step in range(run.n_steps + 1):
        logging, sampling = step % run.k_log == 0, step % run.k_ctrl == 0
        snap = run.snapshot(rows[row, :width]) if logging else run.snapshot() if sampling or delayed else None
        if step < run.n_steps:
            if delayed and snap is not None:
                sensor.store(step, snap[1:])  # type: ignore[union-attr]
            if sampling and snap is not None and (said := _sample(run, snap, step)) is not None:
                return row, Status.ERROR, said
            try:
                mujoco.mj_step(model, data)
            except mujoco.FatalError as error:
                return (
                    row,
                    Status.ERROR,
                    f"MuJoCo error at t = {data.time:.6g} s: {str(error).splitlines()[0]}",
                )
            if any(data.warning[w].number for w in _reset_warnings()):
                said = f"MuJoCo reset the state in the step to t = {data.time:.4f} s (strategy {run.name!r})"
                return row, Status.DIVERGED, f"{said}; nothing after it is logged"
        else:
            mujoco.mj_forward(model, data)
        if not logging:
            continue
        record = rows[row]
        record[log.command] = data.qfrc_applied[run.actuated]
        record[log.wanted] = run.wanted
        record[log.sensors] = data.sensordata
        if sensor is not None:
            record[measured] = sensor.measured
        for key, cols in log.extra.items():
            record[cols] = np.asarray(getattr(run.controller, key), dtype=float)
        row += 1
        energy = record[log.sensor("kinetic_energy")] + record[log.sensor("potential_energy")]
        initial = energy if initial is None else initial
        if row % _CHECK_EVERY == 0 or step == run.n_steps:
            said = _diverged(
                run, rows[max(row - _CHECK_EVERY, 0) : row], energy, initial, record[log.sensor("distance")]
            )
            if said is not None:
                return row, Status.DIVERGED, said
    return row, Status.COMPLETED, f"completed {run.duration:g} s"


def _law_in_c(run: _Run) -> LawInC | None:
    """The controller's law in C where the whole run can go to the loop in C (``plant/stepper.c``): a
    compiled law (:class:`~spacecapture.control.compiled.SpatialCompiledLaw`; with a sensing plan the loop
    in C delivers the spatial fields itself, as :class:`~spacecapture.spatial_sensing.SpatialSensor`);
    None: the Python loop :func:`_loop`."""
    law = getattr(run.controller, "law_in_c", lambda: None)()
    if law is None or not c_loop_available():
        return None
    return law


def _initial_energy(run: _Run) -> float:
    """The mechanical energy of the first logged row (the engine's sensors at the initial state), from a
    copy of the data, which the run's own is left as it is."""
    import mujoco

    data = copy.copy(run.data)
    mujoco.mj_forward(run.model, data)
    sensors = data.sensordata
    return float(sensors[SENSORS["kinetic_energy"].start] + sensors[SENSORS["potential_energy"].start])


def _c_loop(run: _Run, log: _Log, law: LawInC) -> tuple[int, Status, str]:
    """:func:`_loop` in C (``plant/stepper.c``, the law called there at each sample): the same steps, rows,
    checks and messages, in chunks of ``_C_CHUNK`` steps (Ctrl-C is served between them)."""
    monitor = DivergenceMonitor(run.scenario.simulation.max_penetration,
                                run.scenario.simulation.max_energy_growth, _initial_energy(run))  # fmt: skip
    loop = CLoop.spatial(run, log, _CHECK_EVERY, law, monitor.energy_limit)
    code = Code.RUNNING
    while code == Code.RUNNING:
        code = Code(loop.advance(loop.step + _C_CHUNK))
    return _c_ending(run, log, loop.end(code), monitor.initial_energy)


def _c_ending(run: _Run, log: _Log, end: End, initial: float) -> tuple[int, Status, str]:
    """The rows, status and message :func:`_loop` gives where the loop in C ended with ``end``."""
    t, row = run.data.time, end.row
    if end.code == Code.COMPLETED:
        return row, Status.COMPLETED, f"completed {run.duration:g} s"
    if end.code == Code.BAD_COMMAND:
        return row, Status.ERROR, f"strategy {run.name!r} commanded a non-finite value at t = {t:.4f} s"
    if end.code == Code.ENGINE_WARNING:
        said = f"MuJoCo reset the state in the step to t = {t:.4f} s (strategy {run.name!r})"
        return row, Status.DIVERGED, f"{said}; nothing after it is logged"
    if end.code == Code.ENGINE_ERROR:
        first = (end.detail.strip().splitlines() or ["(no message)"])[0]
        return row, Status.ERROR, f"MuJoCo error at t = {t:.6g} s: {first}"
    record = log.rows[row - 1]  # BAD_ROW, MONITOR: the checks of the newest rows, as _loop makes them
    energy = record[log.sensor("kinetic_energy")] + record[log.sensor("potential_energy")]
    recent = log.rows[max(row - _CHECK_EVERY, 0) : row]
    found = _diverged(run, recent, energy, initial, record[log.sensor("distance")])
    return row, Status.DIVERGED, found or f"the loop in C ended with {end.code.name}"


def _sample(run: _Run, snap: np.ndarray, step: int) -> str | None:
    """The controller called with what it is given at the sample of ``step`` (the state ``snap``, or the
    sensing plan's delivery) and its command applied; what it raised, in one line, or None."""
    if run.sensor is None:
        given = SpatialMeasurement(snap, run.layout)
    else:
        given = run.sensor.deliver(step, snap[1:], float(snap[0]))
    try:
        command = run.controller(float(snap[0]), given)
    except CommandError:
        raise
    except Exception as exc:  # the controller's own failure: a status, the data kept
        run.fault = exc
        return f"strategy {run.name!r} raised at t = {snap[0]:.4f} s: {type(exc).__name__}: {exc}"
    run.apply(command)
    if not (np.isfinite(run.data.qfrc_applied).all() and np.isfinite(run.wanted).all()):
        return f"strategy {run.name!r} commanded a non-finite value at t = {snap[0]:.4f} s"
    return None


@functools.cache
def _reset_warnings() -> tuple[int, ...]:
    import mujoco

    return tuple(
        int(getattr(mujoco.mjtWarning, w)) for w in ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")
    )


def _diverged(run: _Run, recent: np.ndarray, energy: float, initial: float, distance: float) -> str | None:
    """The planar loop's checks (:class:`~spacecapture.simulate.DivergenceMonitor`) on the newest rows."""

    sim = run.scenario.simulation
    if not np.isfinite(recent).all():
        return f"non-finite state or sensor by t = {recent[-1, 0]:.4f} s (strategy {run.name!r})"
    return DivergenceMonitor(sim.max_penetration, sim.max_energy_growth, initial).check(
        recent[-1, 0], energy, distance
    )


def _channels(run: _Run, log: _Log, rows: np.ndarray) -> tuple[dict, dict, dict]:
    """The named channels of the logged ``rows`` (views), with the derived contact channels: the force the
    engine applied to the target over each log interval, its linear momentum's change over the interval
    (nothing else acts on it: exact for every integrator; the last row repeats the last interval's), and
    its compressive part along the face's outward normal."""
    n, nq = run.layout.n_links, run.model.nq
    named: dict[str, np.ndarray] = {"t": rows[:, 0]}
    labels: dict[str, list[str]] = {}
    units: dict[str, list[str]] = {"t": ["s"]}
    for name, vector, start, lab, unit in _state_table(n):
        first = 1 + start + (nq if vector == "qvel" else 0)
        named[name], labels[name], units[name] = rows[:, first : first + len(lab)], list(lab), list(unit)
    command = rows[:, log.command]
    named["base_wrench"], labels["base_wrench"] = command[:, :6], ["fx", "fy", "fz", "mx", "my", "mz"]
    units["base_wrench"] = ["N"] * 3 + ["N*m"] * 3
    named["tau"], labels["tau"], units["tau"] = command[:, 6:], labels["joint_angles"], ["N*m"] * n
    wanted = rows[:, log.wanted]
    named["base_wrench_wanted"], labels["base_wrench_wanted"] = wanted[:, :6], labels["base_wrench"]
    named["tau_wanted"], labels["tau_wanted"] = wanted[:, 6:], labels["joint_angles"]
    units["base_wrench_wanted"], units["tau_wanted"] = units["base_wrench"], units["tau"]
    velocity = named["target_velocity"]
    force = np.zeros((len(rows), 3))
    if len(rows) > 1:
        force[:-1] = run.scenario.target.mass * np.diff(velocity, axis=0) / np.diff(rows[:, 0])[:, None]
        force[-1] = force[-2]
    axis = rows[:, log.sensor("face_axis") : log.sensor("face_axis") + 3]
    face = rows[:, log.sensor("face_pos") : log.sensor("face_pos") + 3]
    energy = rows[:, [log.sensor("kinetic_energy"), log.sensor("potential_energy")]]
    derived = {
        "contact_force": (compressive_force(force, axis) if len(rows) else np.zeros(0), None, ["N"]),
        "contact_force_vector": (force, ["fx", "fy", "fz"], ["N"] * 3),
        "penetration": (np.maximum(-rows[:, log.sensor("distance")], 0.0), None, ["m"]),
        "face_position": (face, ["xe", "ye", "ze"], ["m"] * 3),
        "face_axis": (axis, ["ax", "ay", "az"], [""] * 3),
        "energy": (energy, ["kinetic", "potential"], ["J", "J"]),
    }
    for name, (values, columns, measured_in) in derived.items():
        named[name], units[name] = np.asarray(values), measured_in
        if columns is not None:
            labels[name] = columns
    start = log.measured.start
    for name, channel in log.given.items():  # what the law was given, held from its last sample
        cols, start = slice(start, start + len(channel.labels)), start + len(channel.labels)
        named[name], labels[name], units[name] = rows[:, cols], list(channel.labels), list(channel.units)
    for name, cols in log.extra.items():
        channel = log.channels[name]
        named[name], labels[name], units[name] = rows[:, cols], list(channel.labels), list(channel.units)
    return named, labels, units


def _metadata(scenario: SpatialScenario, strategy: str, duration: float, wall: float) -> dict[str, Any]:
    import mujoco

    from ._version import __version__

    sim = scenario.simulation
    data = scenario.model_dump(mode="json")
    return {
        "strategy": strategy, "dimension": "spatial", "package_version": __version__,
        "mujoco_version": mujoco.__version__, "scenario": data, "scenario_digest": data_digest(data),
        "duration": duration, "wall_time_s": wall,
        "started_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "physics_step": sim.physics_step, "control_period": sim.control_period, "log_period": sim.log_period,
        "layout": {"n_links": scenario.chaser.n_links},
    }  # fmt: skip
