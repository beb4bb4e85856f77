"""A saved run replayed in MuJoCo's interactive viewer: the plant's own scene, set to the logged states.

:class:`Replay` is the driver: it maps a time of the run to its logged sample and sets the scene's state
to it (``tests/test_render.py`` checks, headless, that the states it sets reproduce the logged ones).
:func:`view` opens the viewer on it: space pauses and plays, the right and left arrows step a tenth of a
second forward and back (scrub), up and down double and halve the speed, Home goes back to the start.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ..result import Result
from ..scenario import Scenario

__all__ = ["Replay", "view_result", "view_scenario"]


class Replay:
    """The scene of ``result``'s scenario and the logged states, sample by sample."""

    def __init__(self, result: Result, scenario: Scenario | None = None) -> None:
        from ..plant.plant import MujocoPlant

        if len(result.t) == 0:
            raise ValueError("the run logged nothing: there is nothing to replay")
        self.scenario = scenario or Scenario.model_validate(result.metadata["scenario"])
        self.plant = MujocoPlant(self.scenario)
        self.model, self.data = self.plant.model, self.plant.data
        self.t = result.t
        self.qpos = np.column_stack([result["q"], result["target_pose"]])
        self.qvel = np.column_stack([result["qd"], result["target_twist"]])
        self.index = 0

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def sample_at(self, t: float) -> int:
        """The logged sample at time ``t`` (the last one not after it), clipped to the run."""
        return int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1))

    def show(self, t: float) -> int:
        """Set the scene to the logged state at ``t`` (positions, velocities, time) and compute its
        kinematics; returns the sample shown."""
        import mujoco

        k = self.index = self.sample_at(t)
        self.data.qpos[: self.qpos.shape[1]] = self.qpos[k]
        self.data.qvel[: self.qvel.shape[1]] = self.qvel[k]
        self.data.time = self.t[k]
        mujoco.mj_forward(self.model, self.data)
        return k


class _Controls:
    """Play, pause, speed and scrub, from the viewer's key callback."""

    def __init__(self) -> None:
        self.playing, self.speed, self.jump = True, 1.0, 0.0
        self.restart = False

    def key(self, keycode: int) -> None:
        if keycode == 32:  # space
            self.playing = not self.playing
        elif keycode == 262:  # right arrow
            self.jump += 0.1
        elif keycode == 263:  # left arrow
            self.jump -= 0.1
        elif keycode == 265:  # up arrow
            self.speed *= 2.0
        elif keycode == 264:  # down arrow
            self.speed /= 2.0
        elif keycode == 268:  # Home
            self.restart = True


def view_result(result_dir: str | Path) -> None:
    """Replay the run saved in ``result_dir`` in MuJoCo's viewer (needs a display)."""
    import mujoco.viewer

    replay = Replay(Result.load(result_dir))
    controls = _Controls()
    clock = 0.0
    with mujoco.viewer.launch_passive(replay.model, replay.data, key_callback=controls.key) as viewer:
        last = time.perf_counter()
        while viewer.is_running():
            now = time.perf_counter()
            if controls.playing:
                clock += (now - last) * controls.speed
            last = now
            if controls.restart:
                clock, controls.restart = 0.0, False
            clock = float(np.clip(clock + controls.jump, 0.0, replay.duration))
            controls.jump = 0.0
            with viewer.lock():
                replay.show(clock)
            viewer.sync()
            time.sleep(1 / 60)


def view_scenario(scenario: Scenario) -> Any:
    """Open a scenario's scene at its initial state in MuJoCo's viewer (needs a display)."""
    import mujoco.viewer

    from ..plant.plant import MujocoPlant

    plant = MujocoPlant(scenario)
    return mujoco.viewer.launch(plant.model, plant.data)
