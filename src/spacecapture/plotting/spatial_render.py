"""The spatial capture as MuJoCo draws it (issue 30): the spatial scene rendered offscreen from a saved
spatial run's states, a camera above and beside the capture framing the base, the arm and the target in 3-D,
the contact force on the target and the base force drawn as arrows, the clock, the playback speed and the
verdict at the end; the planar video's (:mod:`.render`) pieces, its timeline and its file writers.
:func:`~.render.render_video` calls it for a spatial run (in the process of its own that
:func:`~.render.render_saved` starts); there is no 2-D drawing of a spatial run.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..result import Result
from ..writing import write_via
from .frames import LONGEST_ARROW as _LONGEST_ARROW
from .frames import _Bar, _overlay, _renderer, _title, _verdict, _write_gif, _writer

__all__ = ["capture_points", "framing_camera", "render_spatial_video"]


def capture_points(result: Result) -> np.ndarray:
    """The points a spatial run's camera frames (T * 3, 3) [m]: the base's centre, the target's and the
    contact face's over the whole run."""
    return np.vstack([result["base_position"], result["target_position"], result["face_position"]])


def framing_camera(points: np.ndarray, aspect: float) -> Any:
    """A free camera looking at the middle of ``points`` (N, 3) from above and beside the approach (the
    world's -y side, 30 degrees up, 35 degrees round from +x), far enough to frame them all in a view of
    ``aspect`` (width / height); ``animate``'s video and ``view``'s replay open with it."""
    import mujoco

    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    low, high = points.min(axis=0) - 0.6, points.max(axis=0) + 0.6
    camera.lookat[:] = (low + high) / 2
    camera.elevation, camera.azimuth = -30.0, -55.0
    half_fov = np.radians(22.5)  # MuJoCo's default vertical field of view is 45 degrees
    span = float(np.linalg.norm(high - low))
    camera.distance = span / (2 * np.tan(half_fov)) / min(aspect, 1.6) * 1.2
    return camera


def _arrow(scene: Any, start: np.ndarray, vector: np.ndarray, scale: float, rgba: tuple[float, ...]) -> None:
    """An arrow from ``start`` (3,) along ``vector`` (3,) times ``scale`` [m/N], if longer than a mm."""
    import mujoco

    if float(np.linalg.norm(vector)) * scale < 1e-3 or scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9),
                        np.array(rgba, dtype=np.float32))  # fmt: skip
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.03, start, start + vector * scale)
    scene.ngeom += 1


class _Frames:
    """One frame of a spatial run's video: the scene at a log row, the force arrows, the clock."""

    def __init__(self, result: Result, scene: Any, renderer: Any, camera: Any) -> None:
        import mujoco

        from ..spatial_simulate import spatial_state

        self._mj, self.model, self.renderer, self.camera = mujoco, scene.model, renderer, camera
        self.data = scene.new_data()
        mujoco.mj_forward(self.model, self.data)
        self.t, (self.qpos, _) = result.t, spatial_state(result)
        self.force, self.face = result["contact_force_vector"], result["face_position"]
        self.base_force, self.base = result["base_wrench"][:, :3], result["base_position"]
        self.title = _title(result)
        peaks = [max(float(np.linalg.norm(v, axis=1).max()), 1e-9) for v in (self.force, self.base_force)]
        self.scales = [_LONGEST_ARROW / peak for peak in peaks]
        self.legend = (f"arrows: contact force on the target (red, 1 m = {peaks[0]:.3g} N), base force "
                       f"(blue, 1 m = {peaks[1]:.3g} N)")  # fmt: skip

    def draw(self, k: int, rate: float) -> np.ndarray:
        from .timeline import speed_label

        self.data.qpos[:] = self.qpos[k]
        self._mj.mj_kinematics(self.model, self.data)
        self.renderer.update_scene(self.data, self.camera)
        _arrow(self.renderer.scene, self.face[k], self.force[k], self.scales[0], (0.95, 0.2, 0.1, 1.0))
        _arrow(self.renderer.scene, self.base[k], self.base_force[k], self.scales[1], (0.2, 0.5, 1.0, 1.0))
        lines = [f"t = {self.t[k]:6.2f} s    {speed_label(rate)}", self.title,
                 f"contact force {np.linalg.norm(self.force[k]):6.2f} N    base force "
                 f"{np.linalg.norm(self.base_force[k]):6.2f} N"]  # fmt: skip
        return _overlay(self.renderer.render(), lines, self.legend)


def render_spatial_video(result: Result, path: str | Path, *, fps: int = 30, speed: float = 4.0,
                         width: int = 1280, height: int = 720, progress: bool = True) -> Path:  # fmt: skip
    """Render a spatial run into ``path`` (MP4 or GIF by its suffix), as :func:`~.render.render_video` does a
    planar one: slower through the impact and the contact, ending on the verdict held 3 s.

    Raises
    ------
    RenderingUnavailable
        No OpenGL context can be made here.
    """
    import mujoco

    from ..plant.spatial_scene import build_spatial_scene
    from ..scenario.files import spatial_scenario_from_dict
    from ..spatial_requirements import evaluate_spatial_result
    from .timeline import story

    path = Path(path)
    scenario = spatial_scenario_from_dict(result.metadata["scenario"])
    scene = build_spatial_scene(scenario)

    def write(target: Path) -> None:  # a fresh name, renamed at the end: never through a link
        renderer = _renderer(scene.model, width, height)
        for flag in (mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SHADOW):
            renderer.scene.flags[flag] = False
        frames = _Frames(result, scene, renderer, framing_camera(capture_points(result), width / height))
        timeline = story(result.t, result["contact_force"], fps, speed)
        images: list[np.ndarray] = []
        bar, writer = (
            _Bar(progress and sys.stderr.isatty(), len(timeline.rows)),
            _writer(target, width, height, fps),
        )

        def emit(image: np.ndarray) -> None:
            if writer is not None:
                writer.send(np.ascontiguousarray(image))
            else:
                images.append(image)

        try:
            for k, rate in zip(timeline.rows, timeline.speeds, strict=True):
                image = frames.draw(int(k), float(rate))
                emit(image)
                bar.advance()
            end = _verdict(image, frames.title, evaluate_spatial_result(result, scenario, scene))
            for _ in range(3 * fps):
                emit(end)
        finally:
            bar.close()
            if writer is not None:
                writer.close()
            renderer.close()
        if writer is None:
            _write_gif(target, images, fps)

    return write_via(path, write)
