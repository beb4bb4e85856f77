"""A saved run replayed in MuJoCo's interactive viewer: the plant's own scene, set to the logged states;
planar or spatial (issue 30), one mechanism for both: what differs is the scene and its rows.

:class:`Replay` is the driver: it maps a time of the run to its logged sample and sets the scene's state
to it, gives the text the viewer shows (the clock, the speed, the run's title) and, for a spatial run, the
camera that frames the capture in 3-D (:mod:`.spatial_render`'s, which frames ``animate``'s video);
:class:`Controls` is the key handling: space pauses and plays, the right and left arrows step a tenth of a
second forward and back (scrub), up and down double and halve the speed, Home goes back to the start.
Both are tested headless (``tests/test_render.py``, ``tests/test_spatial_law.py``); :func:`view_result`
opens the viewer on them. :func:`opening` is the scene a scenario opens on at its initial state, and
:func:`view_scenario` opens MuJoCo's own viewer on it.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..result import Result
from ..scenario import Scenario
from ..scenario.spatial import SpatialScenario
from .frames import _title

__all__ = ["Controls", "Replay", "opening", "view_result", "view_scenario"]

#: The keys of the replay (GLFW's key codes, as MuJoCo's viewer hands them to the key callback).
KEY_SPACE, KEY_RIGHT, KEY_LEFT, KEY_DOWN, KEY_UP, KEY_HOME = 32, 262, 263, 264, 265, 268
#: How far the right and left arrows scrub [s].
SCRUB = 0.1


class Replay:
    """The scene of ``result``'s scenario and the logged states, sample by sample: a planar run's ``q`` and
    target pose on the planar scene, a spatial run's state channels on the spatial scene
    (:func:`~spacecapture.spatial_simulate.spatial_state`).

    Raises
    ------
    ScenarioError
        If the run logged nothing, its scenario's scene cannot be built (a user's arm file gone, a
        scenario that no longer validates), or its metadata lacks its scenario or a channel the replay reads.
    """

    def __init__(self, result: Result, scenario: Scenario | SpatialScenario | None = None) -> None:
        if len(result.t) == 0:
            raise ScenarioError("the run logged nothing: there is nothing to replay")
        if scenario is None and "scenario" not in result.metadata:
            raise ScenarioError(
                "the saved run's metadata records no scenario: there is no scene to replay it on"
            )
        self.spatial = result.metadata.get("dimension") == "spatial"
        try:
            rows = (_spatial_rows if self.spatial else _planar_rows)(result, scenario)
        except KeyError as exc:  # Result's own ("no channel 'x'; channels: ..."), or its labels' ('x')
            said = str(exc.args[0]) if exc.args else ""
            said = (said if said.startswith("no channel") else f"no channel {said!r}").split(";")[0]
            raise ScenarioError(f"the saved run cannot be replayed: {said}, which the replay reads") from None
        self.model, self.data, self.qpos, self.qvel = rows
        self.t, self.title, self.index = result.t, _title(result), 0
        self._result = result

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

    def text(self, controls: Controls) -> tuple[str, str]:
        """The viewer's text for the sample shown: its two columns (names, values): the logged time of the
        run's length, the playback speed (or paused) and the run's title (strategy, status)."""
        from .timeline import speed_label

        speed = speed_label(controls.speed) if controls.playing else "paused (space plays)"
        return "t\nspeed\nrun", f"{self.t[self.index]:.2f} s of {self.duration:.2f} s\n{speed}\n{self.title}"

    def camera(self, aspect: float) -> Any:
        """The camera the replay opens with: for a spatial run the one that frames the capture in 3-D
        (``animate``'s, :func:`~.spatial_render.framing_camera`) for a view ``aspect`` (width / height);
        None for a planar run (MuJoCo's viewer's own)."""
        if not self.spatial:
            return None
        from .spatial_render import capture_points, framing_camera

        return framing_camera(capture_points(self._result), aspect)


def _planar_rows(result: Result, scenario: Any) -> tuple[Any, Any, np.ndarray, np.ndarray]:
    from ..plant.plant import MujocoPlant
    from ..scenario.files import scenario_from_dict

    plant = MujocoPlant(scenario or scenario_from_dict(result.metadata["scenario"], "the run's scenario"))
    qpos = np.column_stack([result["q"], result["target_pose"]])
    return plant.model, plant.data, qpos, np.column_stack([result["qd"], result["target_twist"]])


def _spatial_rows(result: Result, scenario: Any) -> tuple[Any, Any, np.ndarray, np.ndarray]:
    from ..plant.spatial_scene import build_spatial_scene
    from ..scenario.files import spatial_scenario_from_dict
    from ..spatial_simulate import spatial_state

    scene = build_spatial_scene(
        scenario or spatial_scenario_from_dict(result.metadata["scenario"], "the run's scenario")
    )
    qpos, qvel = spatial_state(result)
    return scene.model, scene.new_data(), qpos, qvel


class Controls:
    """Play, pause, speed and scrub, from the viewer's key callback; :meth:`advance` moves the replay's
    clock by the wall time passed."""

    def __init__(self) -> None:
        self.playing, self.speed, self.jump = True, 1.0, 0.0
        self.restart = False

    def key(self, keycode: int) -> None:
        if keycode == KEY_SPACE:
            self.playing = not self.playing
        elif keycode == KEY_RIGHT:
            self.jump += SCRUB
        elif keycode == KEY_LEFT:
            self.jump -= SCRUB
        elif keycode == KEY_UP:
            self.speed *= 2.0
        elif keycode == KEY_DOWN:
            self.speed /= 2.0
        elif keycode == KEY_HOME:
            self.restart = True

    def advance(self, clock: float, elapsed: float, duration: float) -> float:
        """The replay's clock [s] after ``elapsed`` seconds of wall time: moved at the speed while playing,
        back to 0 on Home, by the scrubs asked since, kept within [0, ``duration``]."""
        if self.playing:
            clock += elapsed * self.speed
        if self.restart:
            clock, self.restart = 0.0, False
        clock, self.jump = float(np.clip(clock + self.jump, 0.0, duration)), 0.0
        return clock


def view_result(replay: Replay) -> None:
    """Replay ``replay`` in MuJoCo's viewer (needs a display), its keys :class:`Controls`'s, its text
    :meth:`Replay.text` in the top-left corner."""
    import mujoco
    import mujoco.viewer

    controls = Controls()
    clock = 0.0
    with mujoco.viewer.launch_passive(replay.model, replay.data, key_callback=controls.key) as viewer:
        _aim(viewer, replay)
        last = time.perf_counter()
        while viewer.is_running():
            now = time.perf_counter()
            clock, last = controls.advance(clock, now - last, replay.duration), now
            with viewer.lock():
                replay.show(clock)
            viewer.set_texts((None, mujoco.mjtGridPos.mjGRID_TOPLEFT, *replay.text(controls)))
            viewer.sync()
            time.sleep(1 / 60)


def _aim(viewer: Any, replay: Replay) -> None:
    """Point the viewer's camera as :meth:`Replay.camera` says (the viewer's own where it says None)."""
    size = viewer.viewport
    camera = replay.camera(size.width / size.height if size is not None and size.height > 0 else 16 / 9)
    if camera is None:
        return
    with viewer.lock():
        cam = viewer.cam
        cam.type, cam.lookat[:] = camera.type, camera.lookat
        cam.distance, cam.elevation, cam.azimuth = camera.distance, camera.elevation, camera.azimuth


def opening(scenario: Scenario | SpatialScenario) -> tuple[Any, Any]:
    """The model and data a scenario's scene opens with in the viewer, at its initial state: a planar
    scenario's plant; a spatial one's scene opening at the initial state
    (:func:`~spacecapture.plant.spatial_scene.spatial_viewer_model`: its ``qpos0`` the initial positions,
    so that the viewer's reset returns there), the data at its keyframe ``initial`` (the velocities too).

    Raises
    ------
    ScenarioError
        If the scene cannot be built (the target inside the plate, a user's arm in moved frames).
    """
    import mujoco

    if isinstance(scenario, SpatialScenario):
        from ..plant.spatial_scene import build_spatial_scene, spatial_viewer_model

        model = spatial_viewer_model(build_spatial_scene(scenario))
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_forward(model, data)
        return model, data
    from ..plant.plant import MujocoPlant

    plant = MujocoPlant(scenario)
    return plant.model, plant.data


def view_scenario(model: Any, data: Any) -> None:
    """Open MuJoCo's viewer on a scenario's scene (:func:`opening`; needs a display)."""
    import mujoco.viewer

    mujoco.viewer.launch(model, data)
