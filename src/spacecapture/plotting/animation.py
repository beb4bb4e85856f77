"""Animation of a run, to scale in the plane: the chaser's bodies, the target, the contact force, a clock."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..plant.plant import MujocoPlant
from ..result import Result
from ..scenario import Scenario
from ..writing import write_via
from ._common import plt

__all__ = ["animate"]


def _outline(pos: np.ndarray, xmat: np.ndarray, kind: int, size: np.ndarray) -> np.ndarray:
    """The geom's outline in the plane, (4, 2): a box by its half sizes, a capsule as a rectangle."""
    import mujoco

    rot = xmat.reshape(3, 3)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        radius, half = size[0], size[1]
        axis = rot[:2, 2]  # the capsule's length runs along its local z
        normal = np.array([-axis[1], axis[0]])
        half_long, half_wide = (half + radius) * axis, radius * normal
    else:
        half_long, half_wide = size[0] * rot[:2, 0], size[1] * rot[:2, 1]
    c = pos[:2]
    return np.array([c + half_long + half_wide, c - half_long + half_wide, c - half_long - half_wide,
                     c + half_long - half_wide])  # fmt: skip


def _verdict_text(evaluation: Any) -> str:
    """Which requirements of Section 4.1 a run met, one line each."""
    from ..requirements import REQUIREMENTS

    head = "captured: all five met" if evaluation.all_passed else "not captured: not every requirement met"
    lines = [
        f"{r.label:<34} {'met' if evaluation.requirements[r.key].passed else 'NOT met'}" for r in REQUIREMENTS
    ]
    return "\n".join([head, "", *lines])


def animate(
    result: Result,
    path: str | Path,
    *,
    scenario: Scenario | None = None,
    fps: int = 12,
    speed: float = 4.0,
    dpi: int = 80,
) -> Path:
    """Write an animation of ``result``: MP4 (through the ffmpeg of the ``imageio-ffmpeg`` wheel) or GIF,
    by the file's suffix.

    Parameters
    ----------
    fps : int
        Frames per second of the file.
    speed : float
        Simulated seconds per second of the file, outside the impact (half real time) and the contact (real
        time) of :func:`~spacecapture.plotting.timeline.story`; the playback speed is on screen, and the
        verdict (which requirements were met) is held for the last 3 s.
    """
    import mujoco
    from matplotlib import animation
    from matplotlib.patches import FancyArrow, Polygon

    from ..requirements import evaluate
    from .timeline import speed_label, story

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"out = {str(path)!r}: the animation is written as .gif or .mp4")
    if scenario is None:
        scenario = Scenario.model_validate(result.metadata["scenario"])
    plant = MujocoPlant(scenario)
    model, data = plant.model, plant.data
    n = plant.n
    t = result.t
    q, target = result["q"], result["target_pose"]
    force = result["contact_force"]
    timeline = story(t, force, fps, speed)
    verdict = _verdict_text(evaluate(result, scenario, metrics=False))
    frames = [*zip(timeline.rows, timeline.speeds, strict=True), *[(timeline.rows[-1], 0.0)] * (3 * fps)]
    face = result["ee_pose"]

    geoms = [g for g in range(model.ngeom)]
    colors = [model.geom_rgba[g] for g in geoms]
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(10, 4), width_ratios=[2, 1])
    patches = {}
    for axis in (ax, zoom):
        for g, color in zip(geoms, colors, strict=True):
            patch = Polygon(np.zeros((4, 2)), closed=True, facecolor=color[:3], edgecolor="k", lw=0.5)
            axis.add_patch(patch)
            patches[axis, g] = patch
        axis.set_aspect("equal")
        axis.grid(alpha=0.25)
    ax.set_xlim(-1.0, face[0, 0] + scenario.target.size[0] + 1.0)
    ax.set_ylim(-1.6, 1.6)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    zoom.set_title("at the contact (to scale)", fontsize=9)
    clock = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize=10, family="monospace")
    board = ax.text(0.5, 0.5, "", transform=ax.transAxes, ha="center", va="center", fontsize=9,
                    family="monospace", bbox={"facecolor": "white", "alpha": 0.9})  # fmt: skip
    board.set_visible(False)
    arrows: list = []

    def draw(frame: tuple[int, float]):
        k, rate = frame
        data.qpos[:n], data.qpos[n:] = q[k], target[k]
        mujoco.mj_kinematics(model, data)
        for axis in (ax, zoom):
            for g in geoms:
                outline = _outline(
                    data.geom_xpos[g], data.geom_xmat[g], model.geom_type[g], model.geom_size[g]
                )
                patches[axis, g].set_xy(outline)
        for arrow in arrows:
            arrow.remove()
        arrows.clear()
        x, y, phi = face[k]
        if force[k] > 0:
            length = min(0.5, 0.02 * force[k])  # 2 cm per newton, at most 50 cm
            dx, dy = -length * np.cos(phi), -length * np.sin(phi)
            for axis, width in ((ax, 0.03), (zoom, 0.01)):
                arrow = FancyArrow(x, y, dx, dy, width=width, color="crimson", length_includes_head=True)
                arrows.append(axis.add_patch(arrow))
        zoom.set_xlim(x - 0.45, x + 0.45)
        zoom.set_ylim(y - 0.4, y + 0.4)
        clock.set_text(
            f"t = {t[k]:5.2f} s   {speed_label(rate) if rate else ''}\ncontact force {force[k]:6.2f} N"
        )
        board.set_text(verdict)
        board.set_visible(rate == 0.0)  # the verdict, held over the last frame
        return [*patches.values(), clock, board, *arrows]

    fig.suptitle(f"spacecapture: strategy {result.metadata.get('strategy', '?')!r}: {result.message}")
    movie = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg
        except ImportError:
            plt.close(fig)
            raise RuntimeError(
                "writing MP4 needs the imageio-ffmpeg package: pip install imageio-ffmpeg"
            ) from None
        plt.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        writer: Any = animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = animation.PillowWriter(fps=fps)
    try:  # a fresh name, then renamed: never through a link, never a video cut short
        write_via(path, lambda tmp: movie.save(tmp, writer=writer, dpi=dpi))
    finally:
        plt.close(fig)
    return path
