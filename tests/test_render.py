"""The capture as MuJoCo renders it: frames of the plant's own scene from the saved states, and the
fallback to the 2-D drawing where no OpenGL context can be made."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from spacecapture import load_scenario, simulate
from spacecapture.plotting.render import make_video, render_saved


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("saved")
    simulate(load_scenario(), "combined", duration=1.0, progress=False).save(folder)
    return folder


def _frame(video, at: float, tmp_path) -> np.ndarray:
    import imageio_ffmpeg
    from PIL import Image

    png = tmp_path / "frame.png"
    ffmpeg = imageio_ffmpeg.get_ffmpeg_exe()
    subprocess.run([ffmpeg, "-y", "-loglevel", "error", "-ss", str(at), "-i", str(video), "-frames:v", "1",
                    str(png)], check=True)  # fmt: skip
    return np.asarray(Image.open(png).convert("RGB"))


def test_the_engine_renders_the_saved_run(saved, tmp_path):
    video, reason = render_saved(saved, tmp_path / "capture.mp4", speed=1.0, fps=10, width=640, height=360)
    if reason:
        pytest.skip(f"no OpenGL context here: {reason}")
    assert video.read_bytes()[4:8] == b"ftyp"
    frame = _frame(video, 0.5, tmp_path)
    assert frame.shape == (360, 640, 3)
    green = (frame[..., 1] > 150) & (frame[..., 0] < 200) & (frame[..., 2] < 200)  # the target's box
    assert green.sum() > 500


def test_without_a_gl_context_the_capture_is_drawn_in_2d_and_says_so(saved, tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")
    video, note = make_video(saved, tmp_path / "capture.gif", fps=5, speed=1.0)
    assert note is not None and "drawn in 2-D" in note and "no-such-backend" in note
    assert video.read_bytes()[:4] == b"GIF8"


def test_the_replay_driver_sets_the_logged_states(saved):
    from spacecapture.plotting.replay import Replay
    from spacecapture.result import Result

    result = Result.load(saved)
    replay = Replay(result)
    for t in (0.0, 0.2345, 0.5, 0.9999, 5.0):
        k = replay.show(t)
        assert result.t[k] <= max(t, result.t[0]) and (k == len(result.t) - 1 or result.t[k + 1] > t)
        logged = np.r_[result["q"][k], result["target_pose"][k]]
        assert np.array_equal(replay.data.qpos[: replay.qpos.shape[1]], logged)
        # the scene set to the state shows what was logged of it: the contact face where it was
        face = replay.data.site("contact_face").xpos[:2]
        assert np.allclose(face, result["ee_pose"][k, :2], atol=1e-12)


def test_view_without_a_display_is_one_line(saved, monkeypatch):
    from typer.testing import CliRunner

    from spacecapture.cli import app

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = CliRunner().invoke(app, ["view", str(saved)])
    assert out.exit_code == 2 and "needs a display" in out.output
