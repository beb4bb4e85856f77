"""What the spatial law is given (issue 30, item 2): ``[sensing]`` of a spatial scenario applied to the
spatial scene's state. The timing and the error models are the planar run's
(:func:`spacecapture.sensing.error_plan`: rate, latency, white, Gauss-Markov, bias, random walk, the delay,
all drawn from ``sensing.seed``), sized for the spatial fields; this module reads each field from the state
it was taken at and applies its error.

The fields (:data:`~spacecapture.scenario.spatial.SPATIAL_NOISE_DIMENSIONS`), each with its error:

- ``base_pose`` (6): the base's position (world) plus the error's first three; its attitude ``q exp(e)``, the
  error's last three a small rotation vector in the base's own axes (:func:`~.control.spatial.quat_turned`);
- ``base_twist`` (6): MuJoCo's free joint's rates (linear in world axes, angular in the base's), plus the
  error;
- ``joint_angles``, ``joint_rates`` (N), ``spring_offsets``, ``spring_rates`` (3: ``[dxs, ths, ths_y]``):
  plus the error;
- ``target_pose`` (6): relative to the base (:func:`~.control.spatial.relative_pose`): the positions'
  difference (world) plus the error's first three, the target's attitude in the base's axes turned by its
  last three in the target's own axes;
- ``target_twist`` (6): relative to the base, world axes (:func:`~.control.spatial.relative_twist`), plus the
  error.

Each field's value is taken at its own physics step (the plan's ``source``, else the state ``delay`` old),
the target's relative values from the base and the target at that one step, as a relative navigation
sensor measures them. The law is given a :class:`~.control.spatial.SpatialMeasurement` of the chaser's
measured coordinates, the target's placed by the measured base and the measured relative pose and twist,
and those relative values as delivered. The loop in C delivers the same fields (``plant/stepper.c``'s
``spatial_measure``, equal to the bit: tests/test_spatial_compiled.py), the law there taking the delivered
relative twist (the target's coordinates it does not read are not placed).
"""

from __future__ import annotations

import numpy as np

from .control.spatial import SpatialMeasurement, quat_rotation, quat_turned, relative_pose, relative_twist
from .interface import Channel
from .plant.spatial_scene import SpatialLayout
from .scenario.spatial import SpatialScenario
from .sensing import SensingPlan, Sensor, error_plan

__all__ = ["SpatialSensor", "measured_channels", "spatial_columns", "spatial_sensing_plan"]

#: The parts of the error vector's halves (poses, then rates) and their sizes (0: one per joint).
_SIZES = {"base": 6, "joints": 0, "springs": 3, "target": 6}


def spatial_columns(n_links: int) -> dict[str, tuple[int, ...]]:
    """The columns of each part in one half of the spatial error vector: base 6, joints N, springs 3,
    target 6 (the rates' half the same, one half on)."""
    out, start = {}, 0
    for part, size in _SIZES.items():
        count = size or n_links
        out[part], start = tuple(range(start, start + count)), start + count
    return out


def spatial_sensing_plan(scenario: SpatialScenario, samples: int, width: int) -> SensingPlan | None:
    """The plan of a spatial run of ``samples`` control samples, its past states ``width`` values (``[qpos,
    qvel]`` of the scene); None when the law is given the truth (no ``[sensing]``, or one that changes
    nothing)."""
    if not scenario.sensing.active:
        return None
    columns = spatial_columns(scenario.chaser.n_links)
    return error_plan(scenario.sensing, scenario.simulation, columns, samples, width, base_in_target=False)


def measured_channels(n_links: int) -> dict[str, Channel]:
    """The log's channels of what the law was given, in the order of :attr:`SpatialSensor.measured`: each
    field as delivered (the poses' attitude a quaternion ``[w, x, y, z]``; the target's relative to the
    base's)."""
    joints = tuple(f"th{i}" for i in range(1, n_links + 1))
    quat = ("qw", "qx", "qy", "qz")
    return {
        "measured_base_pose": Channel(("x0", "y0", "z0", *(f"{q}0" for q in quat)), ("m",) * 3 + ("",) * 4),
        "measured_base_twist": Channel(
            ("vx0", "vy0", "vz0", "wx0", "wy0", "wz0"), ("m/s",) * 3 + ("rad/s",) * 3
        ),  # fmt: skip
        "measured_joint_angles": Channel(joints, ("rad",) * n_links),
        "measured_joint_rates": Channel(tuple(f"{j}_rate" for j in joints), ("rad/s",) * n_links),
        "measured_spring_offsets": Channel(("dxs", "ths", "ths_y"), ("m", "rad", "rad")),
        "measured_spring_rates": Channel(("dxs_rate", "ths_rate", "ths_y_rate"), ("m/s", "rad/s", "rad/s")),
        "measured_target_pose": Channel(
            ("dx", "dy", "dz", *(f"{q}_rel" for q in quat)), ("m",) * 3 + ("",) * 4
        ),  # fmt: skip
        "measured_target_twist": Channel(
            ("dvx", "dvy", "dvz", "dwx", "dwy", "dwz"), ("m/s",) * 3 + ("rad/s",) * 3
        ),  # fmt: skip
    }


class SpatialSensor:
    """The plan applied to the spatial state (the module's docstring): the ring of past states (the planar
    :class:`~spacecapture.sensing.Sensor`'s, ``size`` values each) and what the law is given at a control
    sample (:meth:`deliver`). :attr:`measured` holds the fields last delivered, in
    :func:`measured_channels`' order."""

    def __init__(self, plan: SensingPlan, k_ctrl: int, layout: SpatialLayout, size: int) -> None:
        self.plan, self.k_ctrl, self._states = plan, k_ctrl, Sensor(plan, k_ctrl, size)
        self.layout, n = layout, layout.n_links
        self.columns = spatial_columns(n)
        self.half = 15 + n
        self.nq = layout.nq_chaser + 7
        self.measured = np.zeros(32 + 2 * n)
        v = self.nq  # where qvel starts in [qpos, qvel]
        #: Where each chaser field's value is in ``[qpos, qvel]``, in the order of the fields.
        self._places = (slice(0, 7), slice(v, v + 6), layout.joints_q, _shifted(layout.joints_v, v),
                        layout.springs_q, _shifted(layout.springs_v, v))  # fmt: skip
        #: Each field in the order delivered: its part, whether a rate, its first error column and count,
        #: where its true value is in ``[qpos, qvel]`` (the chaser's; None: the target's relative one).
        self._fields = tuple(
            (part, rates, self.columns[part][0] + (self.half if rates else 0), len(self.columns[part]),
             self._places[i] if part != "target" else None)
            for i, (part, rates) in enumerate(_ORDER)
        )  # fmt: skip
        self._target = (layout.target_q, _shifted(layout.target_v, v))

    @property
    def ring(self) -> np.ndarray:
        """(plan.ring, size) the past states ``[qpos, qvel]``, ``step`` at ``ring[step % plan.ring]`` (the
        loop in C keeps its own in this buffer: one ring a run)."""
        return self._states.ring

    def store(self, step: int, state: np.ndarray) -> None:
        """The state ``[qpos, qvel]`` of ``step`` into the ring (at every step where the plan ``stores``)."""
        self._states.store(step, state)

    def _taken(self, step: int, column: int, state: np.ndarray) -> np.ndarray:
        """The state the field whose first error column is ``column`` was taken at, for the sample of
        ``step``: its own source step, else ``delay`` old, else ``state`` itself."""
        plan = self.plan
        if plan.source is not None:
            return self._states.ring[plan.source[step // self.k_ctrl, column] % plan.ring]
        if plan.delay:
            return self._states.ring[max(step - plan.delay, 0) % plan.ring]
        return state

    def fields(self, step: int, state: np.ndarray) -> np.ndarray:
        """(32 + 2N,) each field as delivered at the sample of ``step`` (:func:`measured_channels`): the
        value taken at its step, its error applied."""
        noise, out, at = self.plan.noise[step // self.k_ctrl], self.measured, 0
        for part, rates, first, size, place in self._fields:
            taken, error = self._taken(step, first, state), noise[first : first + size]
            value = taken[place] if place is not None else self._relative(taken, rates)
            out[at : at + len(value)] = _with_error(part, rates, value, error)
            at += len(value)
        return out

    def _relative(self, state: np.ndarray, rates: bool) -> np.ndarray:
        """The target's pose (7) or twist (6) relative to the base's in ``state`` (``[qpos, qvel]``)."""
        nq, (target_q, target_v) = self.nq, self._target
        if rates:
            return relative_twist(state[:7], state[nq : nq + 6], state[target_q], state[target_v])
        return relative_pose(state[:7], state[target_q])

    def deliver(self, step: int, state: np.ndarray, t: float = 0.0) -> SpatialMeasurement:
        """What the law is given at the sample of ``step`` whose state (``[qpos, qvel]``, stored first
        where the plan keeps past states) is ``state``, at time ``t``."""
        fields, lay, nq = self.fields(step, state), self.layout, self.nq
        given = np.empty(1 + len(state))
        given[0] = t
        qpos, qvel = given[1 : 1 + nq], given[1 + nq :]
        at = 0
        for place in self._places:  # the chaser's coordinates, in the order of the fields
            size = place.stop - place.start
            given[1 + place.start : 1 + place.stop] = fields[at : at + size]
            at += size
        relative = fields[at:].copy()
        _place_target(qpos, qvel, lay, relative)
        return SpatialMeasurement(given, lay, relative)

    def first(self, state: np.ndarray, t: float = 0.0) -> SpatialMeasurement:
        """What the law is given at reset: ``state`` as sample 0 delivers it (every value taken at step 0),
        from a sensor of its own (this one's ring untouched)."""
        sensor = SpatialSensor(self.plan, 1, self.layout, len(state))
        sensor.store(0, state)
        return sensor.deliver(0, state, t)


def _shifted(part: slice, by: int) -> slice:
    return slice(part.start + by, part.stop + by)


#: The fields in the order delivered: (part, rates or not).
_ORDER = tuple((part, rates) for part in _SIZES for rates in (False, True))


def _with_error(part: str, rates: bool, value: np.ndarray, error: np.ndarray) -> np.ndarray:
    """``value`` with its ``error``: added, but for a pose's attitude, turned by it (a rotation vector in
    the body's own axes: :func:`~.control.spatial.quat_turned`)."""
    if rates or part not in ("base", "target"):
        return value + error
    return np.concatenate([value[:3] + error[:3], quat_turned(value[3:7], error[3:])])


def _place_target(qpos: np.ndarray, qvel: np.ndarray, lay: SpatialLayout, relative: np.ndarray) -> None:
    """The target's free joint in ``qpos``, ``qvel`` (the measured base's already there) from the measured
    relative pose and twist (13,): its position the base's plus the relative one, its attitude ``q_b q_rel``,
    its velocity the base's plus the relative one, its angular velocity the base's (world) plus the relative
    one, in its own axes."""
    import mujoco

    tq, tv = qpos[lay.target_q], qvel[lay.target_v]
    tq[:3] = qpos[:3] + relative[:3]
    mujoco.mju_mulQuat(tq[3:7], qpos[3:7], relative[3:7])
    tv[:3] = qvel[:3] + relative[7:10]
    world = quat_rotation(qpos[3:7]) @ qvel[3:6] + relative[10:13]
    tv[3:6] = quat_rotation(tq[3:7]).T @ world
