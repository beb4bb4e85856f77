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

__all__ = ["RenderingUnavailable", "render_video"]

#: The largest force of a run is drawn this long [m].
_LONGEST_ARROW = 1.0


class RenderingUnavailable(RuntimeError):
    """No OpenGL context can be made here (no EGL, no OSMesa)."""


def _renderer(model: Any, width: int, height: int) -> Any:
    """MuJoCo's offscreen renderer with the OpenGL backend ``MUJOCO_GL`` chose at MuJoCo's import."""
    import mujoco

    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # every GL failure means the same: no context here
        raise RenderingUnavailable(f"{type(exc).__name__}: {exc}") from None


def _camera(result: Result) -> Any:
    """A camera above the plane framing the chaser's base and the target over the whole run."""
    import mujoco

    q, target = result["q"], result["target_pose"]
    points = np.vstack([q[:, :2], target[:, :2], result["ee_pose"][:, :2]])
    low, high = points.min(axis=0) - 1.0, points.max(axis=0) + 1.0
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = [*((low + high) / 2), 0.0]
    camera.elevation, camera.azimuth = -90.0, 90.0
    camera.distance = float(max(high - low) / (2 * np.tan(np.radians(22.5)))) * 0.75
    return camera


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


def _overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """The text ``lines`` over the top-left corner of ``frame``."""
    from PIL import Image, ImageDraw, ImageFont

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    try:
        font: Any = ImageFont.load_default(size=max(14, frame.shape[0] // 36))
    except TypeError:  # an older Pillow: one size
        font = ImageFont.load_default()
    draw.rectangle((0, 0, frame.shape[1], 12 + 1.4 * font.size * len(lines)), fill=(0, 0, 0))
    for i, line in enumerate(lines):
        draw.text((10, 6 + 1.4 * font.size * i), line, fill=(255, 255, 255), font=font)
    return np.asarray(image)


def render_video(result: Result, path: str | Path, *, scenario: Scenario | None = None, fps: int = 30,
                 speed: float = 4.0, width: int = 1280, height: int = 720,
                 progress: bool = True) -> Path:  # fmt: skip
    """Render ``result`` with MuJoCo's renderer into ``path``: MP4 (through the ffmpeg of the
    ``imageio-ffmpeg`` wheel) or GIF, by its suffix; ``speed`` simulated seconds per second of video.

    Raises
    ------
    RenderingUnavailable
        No OpenGL context can be made here (``animate`` in the command line then falls back to 2-D).
    """
    import mujoco

    from ..plant.plant import MujocoPlant

    path = Path(path)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"out = {str(path)!r}: the video is written as .mp4 or .gif")
    if scenario is None:
        scenario = Scenario.model_validate(result.metadata["scenario"])
    plant = MujocoPlant(scenario)
    model, data = plant.model, plant.data
    renderer = _renderer(model, width, height)
    for flag in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX"):  # a plane seen from above: none needed,
        renderer.scene.flags[getattr(mujoco.mjtRndFlag, flag)] = False  # and each costs a pass in software GL
    camera = _camera(result)
    t, qpos = result.t, np.column_stack([result["q"], result["target_pose"]])
    frames = np.unique(np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, speed / fps)).clip(0, len(t) - 1))
    force, face = result["contact_force_vector"], result["ee_pose"][:, :2]
    base_force, base = result["base_wrench"][:, :2], result["q"][:, :2]
    title = f"{result.metadata.get('strategy', '')}: {result.status.value} ({result.message})"
    peaks = [max(float(np.hypot(v[:, 0], v[:, 1]).max()), 1e-9) for v in (force, base_force)]
    scales = [_LONGEST_ARROW / peak for peak in peaks]  # each run's largest force drawn 1 m long
    legend = (f"arrows: contact force on the target (red, 1 m = {peaks[0]:.3g} N), base force (blue, 1 m = "
              f"{peaks[1]:.3g} N)")  # fmt: skip
    images = []
    bar = _Bar(progress and sys.stderr.isatty(), len(frames))
    writer = _writer(path, width, height, fps)
    try:
        for k in frames:
            data.qpos[: qpos.shape[1]] = qpos[k]
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, camera)
            _arrow(renderer.scene, face[k], force[k], scales[0], (0.95, 0.2, 0.1, 1.0))
            _arrow(renderer.scene, base[k], base_force[k], scales[1], (0.2, 0.5, 1.0, 1.0))
            lines = [f"t = {t[k]:6.2f} s   contact force {np.hypot(*force[k]):6.2f} N   base force "
                     f"{np.hypot(*base_force[k]):6.2f} N", title, legend]  # fmt: skip
            image = _overlay(renderer.render(), lines)
            if writer is not None:
                writer.send(np.ascontiguousarray(image))
            else:
                images.append(image)
            bar.advance()
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        renderer.close()
    if writer is None:
        _write_gif(path, images, fps)
    return path


def _writer(path: Path, width: int, height: int, fps: int) -> Any:
    """A frame sink writing MP4 through imageio-ffmpeg, or None for a GIF (written at the end)."""
    if path.suffix.lower() != ".mp4":
        return None
    import imageio_ffmpeg

    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(str(path), (width, height), fps=fps, quality=8, macro_block_size=8,
                                         ffmpeg_log_level="error")  # fmt: skip
    writer.send(None)
    return writer


def _write_gif(path: Path, images: list[np.ndarray], fps: int) -> None:
    from PIL import Image

    frames = [Image.fromarray(image).convert("P", palette=Image.Palette.ADAPTIVE) for image in images]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)


class _Bar:
    """A progress bar on stderr (rendering takes seconds), only on a terminal."""

    def __init__(self, enabled: bool, total: int) -> None:
        self._bar: Any = None
        if enabled:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

            self._bar = Progress(TextColumn("rendering"), BarColumn(), MofNCompleteColumn(), transient=True)
            self._bar.start()
            self._task = self._bar.add_task("frames", total=total)

    def advance(self) -> None:
        if self._bar is not None:
            self._bar.advance(self._task)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()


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
    drawn = animate(result if result is not None else Result.load(result_dir), path, fps=min(fps, 12),
                    speed=speed)  # fmt: skip
    return drawn, f"MuJoCo's renderer is not available here ({reason}); the capture is drawn in 2-D instead"
