"""What both videos draw with, the planar (:mod:`.render`) and the spatial (:mod:`.spatial_render`):
MuJoCo's offscreen renderer, the text overlay and the verdict card, the writers (MP4 through
imageio-ffmpeg, GIF through Pillow) and the progress bar. Below both renderers, so that neither reaches
into the other."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["LONGEST_ARROW", "RenderingUnavailable"]

#: The largest force of a run is drawn this long [m].
LONGEST_ARROW = 1.0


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


def _title(result: Any) -> str:
    """A run's title on screen (the videos, the viewer's replay): its strategy, "(spatial)" for a spatial
    run, and its message or status."""
    spatial = " (spatial)" if result.metadata.get("dimension") == "spatial" else ""
    return f"{result.metadata.get('strategy', '')}{spatial}: {result.message or result.status.value}"


def _font(frame: np.ndarray, scale: float = 1.0) -> Any:
    """Pillow's own font at a size for ``frame``'s height, loaded once per size."""
    return _font_of_size(max(14, int(scale * frame.shape[0] / 36)))


@functools.cache
def _font_of_size(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # an older Pillow: one size
        return ImageFont.load_default()


def _overlay(frame: np.ndarray, lines: list[str], footer: str) -> np.ndarray:
    """The text ``lines`` over the top-left corner of ``frame`` on a darkened band, ``footer`` along its
    bottom edge (the bands darkened in numpy: an alpha composite per frame cost as much as a render)."""
    from PIL import Image, ImageDraw

    font, small = _font(frame), _font(frame, 0.7)
    height = frame.shape[0]
    top, bottom = int(12 + 1.4 * font.size * len(lines)), int(height - 10 - 1.4 * small.size)
    shaded = frame.copy()
    shaded[:top] //= 3
    shaded[bottom:] //= 3
    image = Image.fromarray(shaded)
    draw = ImageDraw.Draw(image)
    for i, line in enumerate(lines):
        draw.text((10, 6 + 1.4 * font.size * i), line, fill=(255, 255, 255), font=font)
    draw.text((10, height - 5 - 1.4 * small.size), footer, fill=(220, 220, 220), font=small)
    return np.asarray(image)


def _verdict(frame: np.ndarray, title: str, evaluation: Any) -> np.ndarray:
    """The run's last frame, dimmed, with which requirements of Section 4.1 were met."""
    from PIL import Image, ImageDraw

    from ..requirements import REQUIREMENTS

    image = Image.fromarray((frame * 0.3).astype(np.uint8))
    draw = ImageDraw.Draw(image)
    font, big = _font(frame), _font(frame, 1.4)
    met = evaluation.all_passed
    head = "captured: all five requirements met" if met else "not captured: not every requirement met"
    x, y = frame.shape[1] // 12, frame.shape[0] // 8
    draw.text((x, y), title, fill=(255, 255, 255), font=font)
    y += 2 * font.size
    draw.text((x, y), head, fill=(120, 230, 120) if met else (255, 120, 110), font=big)
    y += 2.2 * big.size
    for req in REQUIREMENTS:
        check = evaluation.requirements[req.key]
        mark, colour = ("met", (120, 230, 120)) if check.passed else ("NOT met", (255, 120, 110))
        value = f"{req.number(check.value, 3)}   (limit {req.bound} {req.number(check.threshold)})"
        for column, text, fill in ((0, req.label, (235, 235, 235)), (17, value, (235, 235, 235)),
                                   (30, mark, colour)):  # fmt: skip
            draw.text((x + column * font.size, y), text, fill=fill, font=font)
        y += 1.5 * font.size
    return np.asarray(image)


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
