"""The co-simulation loop: physics at the physics step, the controller at its period, commands held."""

from __future__ import annotations

import math
import sys
import time
from datetime import UTC, datetime

import numpy as np

from .control import Controller, make_controller
from .errors import ScenarioError
from .plant.mjcf import SENSORS
from .plant.plant import Measurement, MujocoPlant, compressive_force
from .result import Result, Status
from .scenario import Scenario

__all__ = ["simulate"]

#: Divergence is checked every this many log samples (and at the end): the run stops within that many
#: samples of the first bad one, and keeps everything logged up to there.
_CHECK_EVERY = 10


def _units(n_links: int) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    from .model.names import coordinate_names

    coords = coordinate_names(n_links)
    q_units = ["m", "m", "rad", *["rad"] * n_links, "m", "rad"]
    qd_units = [u + "/s" for u in q_units]
    joints = coords[3 : 3 + n_links]
    labels = {
        "q": coords,
        "qd": coords,
        "tau": joints,
        "base_wrench": ["fx", "fy", "mz"],
        "target_pose": ["xt", "yt", "tht"],
        "target_twist": ["vxt", "vyt", "wt"],
        "ee_pose": ["xe", "ye", "phie"],
        "ee_ref": ["xe", "ye", "phie"],
        "energy": ["kinetic", "potential"],
        "contact_force_vector": ["fx", "fy"],
    }
    units = {
        "t": ["s"],
        "q": q_units,
        "qd": qd_units,
        "tau": ["N*m"] * n_links,
        "base_wrench": ["N", "N", "N*m"],
        "contact_force": ["N"],
        "contact_force_vector": ["N", "N"],
        "penetration": ["m"],
        "target_pose": ["m", "m", "rad"],
        "target_twist": ["m/s", "m/s", "rad/s"],
        "ee_pose": ["m", "m", "rad"],
        "ee_ref": ["m", "m", "rad"],
        "energy": ["J", "J"],
    }
    return labels, units


class _Progress:
    """A progress bar on stderr, shown only on a terminal and only once a run has taken over a second."""

    def __init__(self, enabled: bool, total: float, label: str) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self.total, self.label = total, label
        self._start = time.perf_counter()
        self._bar = None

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


def simulate(
    scenario: Scenario,
    strategy: str | Controller = "none",
    *,
    duration: float | None = None,
    progress: bool = True,
) -> Result:
    """Run the capture: the plant steps at ``simulation.physics_step``, the controller is sampled every
    ``simulation.control_period`` (zero-order hold), channels are logged every ``simulation.log_period``.

    Parameters
    ----------
    scenario : Scenario
    strategy : str or Controller
        A registered strategy name (``spacecapture.control.strategy_names()``) or a controller object
        with ``reset(scenario)`` and ``__call__(t, measurement) -> Command``.
    duration : float, optional
        Simulated time [s]; default ``simulation.duration``.
    progress : bool
        Show a progress bar on a terminal for runs that take over a second.

    Returns
    -------
    Result
        ``status`` is ``completed``, or ``diverged`` (non-finite state, a penetration beyond
        ``simulation.max_penetration``, mechanical energy beyond ``simulation.max_energy_growth`` times its
        initial value) with everything logged up to that point kept.
    """
    from . import __version__

    sim = scenario.simulation
    duration = sim.duration if duration is None else float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise ScenarioError(f"duration = {duration!r}: must be a positive number of seconds")
    k_ctrl = sim.steps_per(sim.control_period, "control_period")
    k_log = sim.steps_per(sim.log_period, "log_period")
    n_steps = int(round(duration / sim.physics_step))

    controller = make_controller(strategy)
    name = strategy if isinstance(strategy, str) else type(strategy).__name__
    plant = MujocoPlant(scenario)
    controller.reset(scenario)
    import mujoco

    model, data = plant.model, plant.data
    N, n = plant.n_links, plant.n
    nq = model.nq

    n_log = n_steps // k_log + 1
    width = plant.state_size  # [time, qpos, qvel]
    # One row per log sample: state | held command [wrench, torques] | the scene's sensors | reference.
    # The sensors are read after the step that starts at the sample: the engine computes them in that
    # step's first evaluation, at the sample's state (for every integrator).
    c_cmd, c_sens = width, width + 3 + N
    c_ref = c_sens + model.nsensordata
    log = np.full((n_log, c_ref + 3), np.nan)
    sensor = {key: slice(c_sens + sl.start, c_sens + sl.stop) for key, sl in SENSORS.items()}
    i_kin, i_pot, i_dist = (
        sensor["kinetic_energy"].start,
        sensor["potential_energy"].start,
        sensor["distance"].start,
    )

    kinetic0, potential0 = plant.energy()
    energy_limit = sim.max_energy_growth * (kinetic0 + potential0) + 1.0
    status, message = Status.COMPLETED, f"completed {duration:g} s"
    bar = _Progress(progress, duration, f"simulating ({name})")
    applied, sensordata = data.qfrc_applied[: 3 + N], data.sensordata
    bad_qacc = data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)]
    has_ref = hasattr(controller, "ee_ref")
    get_state, spec, mj_step = mujoco.mj_getState, plant.state_spec, mujoco.mj_step
    row = 0
    wall0 = time.perf_counter()
    try:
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
                    plant.apply(controller(snap[0], Measurement(snap, N)))
                mj_step(model, data)
            else:
                mujoco.mj_forward(model, data)  # the sensors of the final state
            if not logging:
                continue
            record[c_cmd:c_sens] = applied
            record[c_sens:c_ref] = sensordata
            if has_ref:
                record[c_ref : c_ref + 3] = controller.ee_ref
            row += 1
            if row % _CHECK_EVERY and step < n_steps:
                continue
            energy = record[i_kin] + record[i_pot]
            if bad_qacc.number or not math.isfinite(energy):
                status, message = Status.DIVERGED, f"non-finite state at t = {record[0]:.4f} s"
                break
            if -record[i_dist] > sim.max_penetration:
                status = Status.DIVERGED
                message = (
                    f"penetration {-record[i_dist] * 1e3:.1f} mm at t = {record[0]:.4f} s exceeds "
                    f"simulation.max_penetration = {sim.max_penetration * 1e3:g} mm"
                )
                break
            if energy > energy_limit:
                status = Status.DIVERGED
                message = (
                    f"mechanical energy {energy:.3g} J at t = {record[0]:.4f} s exceeds "
                    f"{sim.max_energy_growth:g} x its initial {kinetic0 + potential0:.3g} J + 1 J"
                )
                break
            if row % (20 * _CHECK_EVERY) == 0:
                bar.update(record[0])
    finally:
        bar.close()
    wall = time.perf_counter() - wall0

    labels, units = _units(N)
    s = log[:row]
    qpos, qvel = s[:, 1 : 1 + nq], s[:, 1 + nq : width]
    face, axis = s[:, sensor["face_pos"]], s[:, sensor["face_axis"]]
    force = s[:, sensor["contact_force"]][:, :2]
    channels = {
        "t": s[:, 0].copy(),
        "q": qpos[:, :n].copy(),
        "qd": qvel[:, :n].copy(),
        "tau": s[:, c_cmd + 3 : c_sens].copy(),
        "base_wrench": s[:, c_cmd : c_cmd + 3].copy(),
        "contact_force": compressive_force(force, axis[:, :2]),
        "contact_force_vector": force.copy(),
        "penetration": np.maximum(-s[:, i_dist], 0.0),
        "target_pose": qpos[:, n:].copy(),
        "target_twist": qvel[:, n:].copy(),
        "ee_pose": np.column_stack([face[:, 0], face[:, 1], np.arctan2(axis[:, 1], axis[:, 0])]),
        "ee_ref": s[:, c_ref : c_ref + 3].copy(),
        "energy": np.column_stack([s[:, i_kin], s[:, i_pot]]),
    }
    metadata = {
        "strategy": name,
        "package_version": __version__,
        "mujoco_version": _mujoco_version(),
        "scenario": scenario.model_dump(mode="json"),
        "scenario_digest": scenario.digest(),
        "duration": duration,
        "wall_time_s": wall,
        "started_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "physics_step": sim.physics_step,
        "control_period": sim.control_period,
        "log_period": sim.log_period,
    }
    return Result(channels, labels, units, status, message, metadata)


def _mujoco_version() -> str:
    import mujoco

    return mujoco.__version__
