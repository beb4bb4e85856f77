"""The capture as MuJoCo draws it: the plant's own scene rendered offscreen from the saved states, with the
contact force and the base force drawn as arrows and a clock and the run's status over each frame.

Headless rendering needs an OpenGL context without a display: EGL, else OSMesa. MuJoCo picks its backend
(``MUJOCO_GL``) when it is imported, and a backend that cannot start may end the process, so
:func:`render_saved` renders in a process of its own for each backend it tries; where none works, the
command line says so in one line and falls back to the 2-D drawing of
:func:`spacecapture.plotting.animation.animate`. A ``MUJOCO_GL`` MuJoCo does not know would end MuJoCo's
import itself: the command line takes it out of its environment first (:func:`unknown_gl_backend`), and
the video is drawn in 2-D, saying why.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..result import Result
from ..scenario import Scenario
from ..writing import write_via
from .frames import LONGEST_ARROW as _LONGEST_ARROW
from .frames import RenderingUnavailable, _Bar, _overlay, _renderer, _title, _verdict, _write_gif, _writer

__all__ = ["RenderingUnavailable", "render_video"]


def _extent(result: Result) -> np.ndarray:
    """(2, 2): the lowest and highest x, y that the base, the plate and the target reach over the run [m]."""
    points = np.vstack([result["q"][:, :2], result["target_pose"][:, :2], result["ee_pose"][:, :2]])
    return np.array([points.min(axis=0) - 0.8, points.max(axis=0) + 0.8])


def _camera(extent: np.ndarray, aspect: float) -> Any:
    """A camera in front of and above the plane of motion, looking down at 40 degrees with x to the right,
    framing the run's ``extent`` (the starfield above the grid's far edge)."""
    import mujoco

    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    low, high = extent
    camera.lookat[:] = [*((low + high) / 2), -0.1]
    camera.elevation, camera.azimuth = -40.0, 90.0  # from the -y side
    half_fov = np.radians(22.5)  # MuJoCo's default vertical field of view is 45 degrees
    width, depth = high - low
    camera.distance = float(max(width / aspect, depth * 0.7) / (2 * np.tan(half_fov)))
    return camera


def _render_model(scenario: Scenario, extent: np.ndarray) -> Any:
    """The plant's scene dressed for a video, for rendering only (the dynamics never see it): a starfield
    backdrop (a skybox), a reference grid of 1 m squares 1 m below the plane of motion under the run's
    ``extent`` ((2, 2): lowest and highest x, y), and a key light from the front and above that shades the
    bodies' faces, besides a dimmer head light (no shadows: a pass each in software GL)."""
    import mujoco

    from ..plant.scene import compile_spec, scene_spec

    spec = scene_spec(scenario)  # the plant's scene, its keyframe and contact aside (no dynamics here)
    spec.add_texture(name="space", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.12, 0.14, 0.26],
                     rgb2=[0.0, 0.0, 0.02], mark=mujoco.mjtMark.mjMARK_RANDOM, markrgb=[1.0, 1.0, 1.0],
                     random=0.004, width=800, height=4800)  # fmt: skip
    checker = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=checker,
                     rgb1=[0.20, 0.22, 0.27], rgb2=[0.16, 0.18, 0.22], mark=mujoco.mjtMark.mjMARK_EDGE,
                     markrgb=[0.42, 0.45, 0.52], width=256, height=256)  # fmt: skip
    grid = spec.add_material(name="grid", texrepeat=[1.0, 1.0], texuniform=True, reflectance=0.0)
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    centre, half = extent.mean(axis=0), np.ceil((extent[1] - extent[0]) / 2 + 1.0)
    spec.worldbody.add_geom(name="reference_grid", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[*half, 0.1],
                            pos=[*np.round(centre), -1.0], material="grid", contype=0,
                            conaffinity=0)  # fmt: skip
    spec.worldbody.add_light(name="key", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[-2, -4, 8],
                             dir=[0.25, 0.45, -0.85], diffuse=[0.4, 0.4, 0.38], specular=[0.2, 0.2, 0.2],
                             castshadow=False)  # fmt: skip
    for light in spec.lights:  # the scene's sun from above, softened: the key light shades the sides
        if light.name == "sun":
            light.diffuse = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.15, 0.15, 0.15]
    spec.visual.headlight.ambient = [0.08, 0.08, 0.1]
    spec.visual.quality.offsamples = 0  # software GL (no GPU) pays for every sample
    return compile_spec(spec)


def _arrow(scene: Any, start: np.ndarray, vector: np.ndarray, scale: float, rgba: tuple[float, ...]) -> None:
    """An arrow from ``start`` along ``vector`` (a force) times ``scale`` [m/N] added to the scene, if it is
    longer than a millimetre."""
    import mujoco

    if float(np.linalg.norm(vector)) * scale < 1e-3 or scene.ngeom >= scene.maxgeom:
        return
    tip = start + vector * scale
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9),
                        np.array(rgba, dtype=np.float32))  # fmt: skip
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.03, np.r_[start, 0.3], np.r_[tip, 0.3])
    scene.ngeom += 1


def render_video(result: Result, path: str | Path, *, scenario: Scenario | None = None, fps: int = 30,
                 speed: float = 4.0, width: int = 1280, height: int = 720,
                 progress: bool = True) -> Path:  # fmt: skip
    """Render ``result`` with MuJoCo's renderer into ``path``: MP4 (through the ffmpeg of the
    ``imageio-ffmpeg`` wheel) or GIF, by its suffix. The video runs ``speed`` simulated seconds per second,
    slower through the impact and the contact (:func:`~spacecapture.plotting.timeline.story`), with the
    playback speed on screen, and ends on the verdict, held 3 s: which requirements of Section 4.1 were met.

    Raises
    ------
    RenderingUnavailable
        No OpenGL context can be made here (``animate`` in the command line then falls back to 2-D).
    """
    import mujoco

    from ..requirements import evaluate
    from .timeline import story

    path = Path(path)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"out = {str(path)!r}: the video is written as .mp4 or .gif")
    if result.metadata.get("dimension") == "spatial":  # issue 30: the spatial scene, a camera in 3-D
        from .spatial_render import render_spatial_video

        return render_spatial_video(result, path, fps=fps, speed=speed, width=width, height=height,
                                    progress=progress)  # fmt: skip
    if scenario is None:
        scenario = Scenario.model_validate(result.metadata["scenario"])

    def write(target: Path) -> None:  # a fresh name, renamed at the end: never through a link
        extent = _extent(result)
        model = _render_model(scenario, extent)
        renderer = _renderer(model, width, height)
        for flag in (mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SHADOW):
            renderer.scene.flags[flag] = False  # each a pass of its own in software GL
        frames = _Frames(result, model, renderer, _camera(extent, width / height))
        timeline = story(result.t, result["contact_force"], fps, speed)
        images: list[np.ndarray] = []
        bar = _Bar(progress and sys.stderr.isatty(), len(timeline.rows))
        writer = _writer(target, width, height, fps)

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
            end = _verdict(image, frames.title, evaluate(result, scenario, metrics=False))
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


class _Frames:
    """One frame of a run's video: the scene at a log row, the force arrows, the clock, the playback speed."""

    def __init__(self, result: Result, model: Any, renderer: Any, camera: Any) -> None:
        import mujoco

        self._mj, self.model, self.renderer, self.camera = mujoco, model, renderer, camera
        self.data = mujoco.MjData(model)
        mujoco.mj_forward(model, self.data)  # the lights' placement too (world-fixed), which frames keep
        self.t, self.qpos = result.t, np.column_stack([result["q"], result["target_pose"]])
        self.force, self.face = result["contact_force_vector"], result["ee_pose"][:, :2]
        self.base_force, self.base = result["base_wrench"][:, :2], result["q"][:, :2]
        self.title = _title(result)
        peaks = [max(float(np.hypot(v[:, 0], v[:, 1]).max()), 1e-9) for v in (self.force, self.base_force)]
        self.scales = [_LONGEST_ARROW / peak for peak in peaks]  # each run's largest force drawn 1 m long
        self.legend = (f"arrows: contact force on the target (red, 1 m = {peaks[0]:.3g} N), base force "
                       f"(blue, 1 m = {peaks[1]:.3g} N); grid: 1 m squares, 1 m below the plane")  # fmt: skip

    def draw(self, k: int, rate: float) -> np.ndarray:
        from .timeline import speed_label

        self.data.qpos[: self.qpos.shape[1]] = self.qpos[k]
        self._mj.mj_kinematics(self.model, self.data)
        self.renderer.update_scene(self.data, self.camera)
        _arrow(self.renderer.scene, self.face[k], self.force[k], self.scales[0], (0.95, 0.2, 0.1, 1.0))
        _arrow(self.renderer.scene, self.base[k], self.base_force[k], self.scales[1], (0.2, 0.5, 1.0, 1.0))
        lines = [f"t = {self.t[k]:6.2f} s    {speed_label(rate)}", self.title,
                 f"contact force {np.hypot(*self.force[k]):6.2f} N    base force "
                 f"{np.hypot(*self.base_force[k]):6.2f} N"]  # fmt: skip
        return _overlay(self.renderer.render(), lines, self.legend)


#: The values of ``MUJOCO_GL`` MuJoCo's bindings accept at import, by system (``gl_context.py`` of the
#: bindings; any other ends their import in a RuntimeError): rendering off, the default, then each backend.
_GL_OFF = ("disable", "disabled", "off", "false", "0")
_GL_KNOWN = {"Linux": ("glx", "egl", "osmesa"), "Windows": ("wgl",), "Darwin": ("cgl",)}
_GL_ANY = ("enable", "enabled", "on", "true", "1", "glfw", "")

#: A ``MUJOCO_GL`` that :func:`unknown_gl_backend` took out of the environment (its value), else None.
_REFUSED_GL: list[str] = []


def _gl_refusal(value: str) -> str | None:
    """Why MuJoCo would refuse ``value`` of ``MUJOCO_GL`` at import (None: it is one it knows)."""
    import platform

    known = _GL_KNOWN.get(platform.system(), ())
    if value.lower().strip() in (*_GL_OFF, *_GL_ANY, *known):
        return None
    return (f"MUJOCO_GL = {value!r} is not a backend MuJoCo knows (allowed: {', '.join((*known, 'glfw'))}; "
            "unset: EGL, then OSMesa)")  # fmt: skip


def unknown_gl_backend() -> str | None:
    """Take a ``MUJOCO_GL`` that MuJoCo does not know out of this process's environment, before MuJoCo is
    imported (its import would end in a RuntimeError, for the physics too, which needs no GL); the video
    is then drawn in 2-D and says why (:func:`render_saved`). Returns the refusal, or None."""
    value = os.environ.get("MUJOCO_GL")
    if value is None or _gl_refusal(value) is None:
        return None
    del os.environ["MUJOCO_GL"]
    _REFUSED_GL.append(value)
    return _gl_refusal(value)


def render_saved(result_dir: str | Path, path: str | Path, *, fps: int = 30, speed: float = 4.0,
                 width: int = 1280, height: int = 720,
                 timeout: float = 1800.0) -> tuple[Path, str]:  # fmt: skip
    """Render the run saved in ``result_dir`` into ``path`` in a process of its own, whose OpenGL backend is
    chosen before MuJoCo is imported (EGL, then OSMesa; ``MUJOCO_GL`` if set): a machine without a GL
    context then costs a failed child, never this process. Returns the path and ``""``, or, where no
    backend works, ``(path, reason)`` with nothing written (the caller falls back to 2-D)."""
    import subprocess

    asked = os.environ.get("MUJOCO_GL") or (_REFUSED_GL[-1] if _REFUSED_GL else None)
    refusal = None if asked is None else _gl_refusal(asked)
    if refusal is not None:  # no child would start: nothing is tried, nothing written
        return Path(path), refusal
    backends = [asked] if asked else ["egl", "osmesa"]
    reasons = []
    for backend in backends:
        command = [sys.executable, "-m", "spacecapture.plotting.render", str(result_dir), str(path), str(fps),
                   str(speed), str(width), str(height)]  # fmt: skip
        proc = subprocess.run(command, env={**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend},
                              capture_output=True, text=True, timeout=timeout)  # fmt: skip
        if proc.returncode == 0 and Path(path).exists():
            return Path(path), ""
        last = (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
        reasons.append(f"{backend}: {last[:160]}")
    return Path(path), "; ".join(reasons)


def _main(argv: list[str]) -> None:
    result_dir, out, fps, speed, width, height = argv
    render_video(Result.load(result_dir), out, fps=int(fps), speed=float(speed), width=int(width),
                 height=int(height), progress=False)  # fmt: skip


if __name__ == "__main__":
    _main(sys.argv[1:])


def make_video(result_dir: str | Path, path: str | Path, *, fps: int = 30, speed: float = 4.0,
               size: tuple[int, int] = (1280, 720),
               result: Result | None = None) -> tuple[Path, str | None]:  # fmt: skip
    """The capture's video of the run saved in ``result_dir``: rendered by MuJoCo where a GL context can
    be made (:func:`render_saved`), else drawn in 2-D by :func:`~spacecapture.plotting.animation.animate`.
    Returns the path and, for the fallback, the one line that says why."""
    from .animation import animate

    path = Path(path)
    written, reason = render_saved(result_dir, path, fps=fps, speed=speed, width=size[0], height=size[1])
    if not reason:
        return written, None
    if (result if result is not None else Result.load(result_dir)).metadata.get("dimension") == "spatial":
        from ..errors import ScenarioError

        raise ScenarioError(f"MuJoCo's renderer is not available here ({reason}); a spatial run has no 2-D "
                            "drawing (issue 30): render it where EGL or OSMesa works")  # fmt: skip
    drawn = animate(result if result is not None else Result.load(result_dir), path, fps=min(fps, 12),
                    speed=speed)  # fmt: skip
    return drawn, f"MuJoCo's renderer is not available here ({reason}); the capture is drawn in 2-D instead"
