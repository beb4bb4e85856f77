"""``spacecapture view`` on spatial runs and scenarios (issue 30), headless: the rows the replay sets, the
scene a scenario opens on, the camera that frames the capture, the viewer's text, and the command line's
one-line refusals where no display can be opened."""

from __future__ import annotations

import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from spacecapture import simulate
from spacecapture.cli import app
from spacecapture.plant.spatial_scene import build_spatial_scene
from spacecapture.plotting.replay import Controls, Replay, opening
from spacecapture.plotting.spatial_render import capture_points
from spacecapture.result import Result
from spacecapture.scenario.files import load_any_scenario

EXAMPLES = Path(__file__).parent.parent / "examples"
PAPER_3D = EXAMPLES / "spatial-paper.toml"
#: The spatial scene's qpos, channel by channel in its order (plant/spatial_scene.py's SpatialLayout).
QPOS = ("base_position", "base_quaternion", "joint_angles", "spring_offsets", "target_position",
        "target_quaternion")  # fmt: skip
QVEL = ("base_velocity", "base_angular_velocity", "joint_rates", "spring_rates", "target_velocity",
        "target_angular_velocity")  # fmt: skip


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    """examples/spatial-paper.toml's combined capture, 0.3 s (the impact at 0.28 s), saved."""
    folder = tmp_path_factory.mktemp("spatial") / "run"
    simulate(load_any_scenario(PAPER_3D), "combined", duration=0.3, progress=False).save(folder)
    return folder


def test_a_saved_spatial_runs_replay_sets_its_logged_states(saved):
    result = Result.load(saved)
    replay = Replay(result)
    assert replay.spatial and replay.model.nq == sum(result[name].shape[1] for name in QPOS)
    for t in (0.0, 0.1234, 0.28, 0.2999, 5.0):
        k = replay.show(t)
        assert result.t[k] <= max(t, result.t[0]) and (k == len(result.t) - 1 or result.t[k + 1] > t)
        assert np.array_equal(replay.data.qpos, np.concatenate([result[name][k] for name in QPOS]))
        assert np.array_equal(replay.data.qvel, np.concatenate([result[name][k] for name in QVEL]))
        assert replay.data.time == result.t[k]
        # the scene set to the logged state shows what was logged of it: the contact face where it was
        face = replay.data.site("contact_face").xpos
        assert np.allclose(face, result["face_position"][k], rtol=0, atol=1e-12)


def _in_view(model, data, camera, aspect: float, points: np.ndarray) -> np.ndarray:
    """Each point's largest offset from the view's centre, as a fraction of the half field of view that
    direction (< 1: inside the picture), through MuJoCo's own placement of ``camera``."""
    scene, option = mujoco.MjvScene(model, 1000), mujoco.MjvOption()
    mujoco.mjv_updateScene(model, data, option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene)
    eye = scene.camera[0]
    forward, up = np.asarray(eye.forward), np.asarray(eye.up)
    right = np.cross(forward, up)
    offsets = points - np.asarray(eye.pos)
    depth = offsets @ forward
    assert np.all(depth > 0), "a point behind the camera"
    half = np.tan(np.radians(model.vis.global_.fovy / 2))
    return np.maximum(np.abs(offsets @ up) / depth / half, np.abs(offsets @ right) / depth / (half * aspect))


@pytest.mark.parametrize("aspect", [16 / 9, 1.0])
def test_the_spatial_replay_opens_on_a_camera_that_frames_the_whole_capture(saved, aspect):
    result = Result.load(saved)
    replay = Replay(result)
    camera = replay.camera(aspect)
    assert camera.type == mujoco.mjtCamera.mjCAMERA_FREE
    replay.show(0.0)
    reach = _in_view(replay.model, replay.data, camera, aspect, capture_points(result))
    assert reach.max() < 1.0 and reach.max() > 0.2  # all of it in the picture, and not a speck in it


def test_the_keys_play_pause_scrub_speed_and_restart_the_clock():
    controls = Controls()
    assert controls.advance(0.0, 0.5, 10.0) == 0.5  # playing at real time
    controls.key(265)  # up: twice as fast
    assert controls.advance(0.5, 0.5, 10.0) == 1.5
    controls.key(264), controls.key(264)  # down, down: half real time
    assert controls.advance(1.5, 0.5, 10.0) == 1.75
    controls.key(32)  # space: paused
    assert controls.advance(1.75, 3.0, 10.0) == 1.75
    controls.key(262), controls.key(262), controls.key(263)  # right, right, left: a tenth forward
    assert controls.advance(1.75, 3.0, 10.0) == pytest.approx(1.85, abs=1e-15)
    assert controls.advance(1.85, 3.0, 10.0) == pytest.approx(1.85, abs=1e-15)  # a scrub counts once
    controls.key(268)  # Home
    assert controls.advance(1.85, 3.0, 10.0) == 0.0
    controls.key(32), controls.key(263)  # playing again; left at the start stays at the start
    assert controls.advance(0.0, 0.05, 10.0) == 0.0
    assert controls.advance(9.9, 1.0, 10.0) == 10.0  # the end holds


def test_the_viewers_text_is_the_clock_the_speed_and_the_runs_title(saved):
    result = Result.load(saved)
    replay, controls = Replay(result), Controls()
    k = replay.show(0.1234)
    names, values = replay.text(controls)
    assert names.splitlines() == ["t", "speed", "run"]
    clock, speed, title = values.splitlines()
    assert clock == f"{result.t[k]:.2f} s of {result.t[-1]:.2f} s" and speed == "real time (1x)"
    assert title == f"combined (spatial): {result.message or result.status.value}"
    controls.key(265), controls.key(32)
    assert replay.text(controls)[1].splitlines()[1].startswith("paused")
    controls.key(32)
    assert replay.text(controls)[1].splitlines()[1] == "2x faster than real time"


def _radian_arm(folder: Path) -> Path:
    """examples/spatial-arm.toml with its arm file in radians (``<compiler angle="radian"/>``)."""
    xml = (EXAMPLES / "spatial-arm.xml").read_text().replace('angle="degree"', 'angle="radian"')
    xml = re.sub(r'range="(\S+) (\S+)"', lambda m: f'range="{math.radians(float(m[1]))!r} '
                 f'{math.radians(float(m[2]))!r}"', xml)  # fmt: skip
    (folder / "arm.xml").write_text(xml)
    toml = (EXAMPLES / "spatial-arm.toml").read_text().replace('"spatial-arm.xml"', '"arm.xml"')
    (folder / "s.toml").write_text(toml)
    return folder / "s.toml"


@pytest.mark.parametrize("name", ["spatial-paper.toml", "spatial-arm.toml", "the arm in radians"])
def test_a_spatial_scenario_opens_at_its_initial_state(name, tmp_path):
    scenario = load_any_scenario(_radian_arm(tmp_path) if name.endswith("radians") else EXAMPLES / name)
    if name != "spatial-paper.toml":  # a user's arm: its file's unit is the one the ref is written in
        assert scenario.chaser.arm_description.degree == (name == "spatial-arm.toml")
    scene = build_spatial_scene(scenario)
    model, data = opening(scenario)
    initial = scene.initial
    # the viewer's reset returns to the initial positions; the data opens at the whole initial state
    np.testing.assert_allclose(model.qpos0, initial.qpos, rtol=0, atol=1e-15)
    assert np.array_equal(data.qpos, initial.qpos)
    assert np.array_equal(data.qvel, initial.qvel) and data.time == 0.0
    # and it shows the scene the run starts from: every body where the plant's scene puts it
    start = scene.new_data()
    mujoco.mj_forward(scene.model, start)
    assert model.nbody == scene.model.nbody
    assert np.abs(data.xpos - start.xpos).max() <= 1e-12
    assert np.abs(data.xquat - start.xquat).max() <= 1e-12


def _one_line(out) -> str:
    lines = [line for line in out.output.splitlines() if line.strip()]
    assert out.exit_code == 2 and len(lines) == 1 and lines[0].startswith("error: "), out.output
    return lines[0]


@pytest.mark.parametrize("which", ["run", "scenario"])
def test_view_of_a_spatial_run_or_scenario_without_a_display_is_one_line(saved, which, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    path = saved if which == "run" else PAPER_3D
    assert "needs a display" in _one_line(CliRunner().invoke(app, ["view", str(path)]))


@pytest.mark.parametrize("which", ["run", "scenario"])
def test_view_takes_a_spatial_run_or_scenario_up_to_the_display(saved, which, monkeypatch):
    """No longer refused as not built: the scene and its rows are built, and only the display (none at
    ``:97`` here) stops it, in one line."""
    monkeypatch.setenv("DISPLAY", ":97")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    path = saved if which == "run" else PAPER_3D
    line = _one_line(CliRunner().invoke(app, ["view", str(path)]))
    assert "cannot open the display" in line and "not built" not in line


def test_a_spatial_run_whose_arm_file_is_gone_is_refused_in_one_line(tmp_path, monkeypatch):
    scenario = load_any_scenario(_radian_arm(tmp_path))
    arm = tmp_path / "arm.xml"
    assert scenario.chaser.arm == str(arm)
    simulate(scenario, "none", duration=0.01, progress=False).save(tmp_path / "run")
    arm.unlink()
    monkeypatch.setenv("DISPLAY", ":97")
    line = _one_line(CliRunner().invoke(app, ["view", str(tmp_path / "run")]))
    assert "chaser.arm" in line and "arm.xml" in line


class _FakeViewer:
    """MuJoCo's passive viewer's handle as :func:`view_result` uses it, with no window: it runs a few
    frames, pressing a key at the second, and records the camera, the text and the state shown."""

    def __init__(self, model, data, key_callback, frames: int = 4) -> None:
        self.model, self.data, self.key = model, data, key_callback
        self.cam, self.viewport = mujoco.MjvCamera(), mujoco.MjrRect(0, 0, 1280, 720)
        self.frames, self.texts, self.times = frames, [], []

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass

    def lock(self):
        import contextlib

        return contextlib.nullcontext()

    def is_running(self) -> bool:
        self.frames -= 1
        if self.frames == 1:
            self.key(32)  # space: paused from the third frame on
        return self.frames >= 0

    def set_texts(self, texts) -> None:
        self.texts.append(texts)

    def sync(self) -> None:
        self.times.append(self.data.time)


@pytest.mark.parametrize("dimension", ["planar", "spatial"])
def test_the_viewer_loop_opens_on_the_camera_shows_the_text_and_takes_the_keys(
    dimension, saved, tmp_path, monkeypatch
):
    import mujoco.viewer

    from spacecapture import load_scenario
    from spacecapture.plotting.replay import view_result

    if dimension == "planar":
        simulate(load_scenario(), "combined", duration=0.3, progress=False).save(tmp_path / "run")
    replay = Replay(Result.load(saved if dimension == "spatial" else tmp_path / "run"))
    opened: list[_FakeViewer] = []

    def launch_passive(model, data, *, key_callback):
        opened.append(_FakeViewer(model, data, key_callback))
        return opened[0]

    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch_passive)
    view_result(replay)
    (viewer,) = opened
    framing = replay.camera(1280 / 720)
    if dimension == "spatial":  # animate's camera, for the window's shape
        assert np.array_equal(viewer.cam.lookat, framing.lookat) and viewer.cam.distance == framing.distance
        assert (viewer.cam.azimuth, viewer.cam.elevation) == (framing.azimuth, framing.elevation)
    else:  # MuJoCo's own
        assert framing is None and viewer.cam.distance == mujoco.MjvCamera().distance
    # four frames: the first at t = 0, the second a sixtieth of a second on, then paused (space) there
    assert len(viewer.texts) == len(viewer.times) == 4
    assert viewer.times[0] == 0.0 and viewer.times[1] > 0.0 and viewer.times[1:] == [viewer.times[1]] * 3
    (_, where, names, values), (*_, playing) = viewer.texts[-1], viewer.texts[1]
    assert where == mujoco.mjtGridPos.mjGRID_TOPLEFT and names == "t\nspeed\nrun"
    assert values.splitlines()[1].startswith("paused") and playing.splitlines()[1] == "real time (1x)"
    assert ("(spatial)" in values) == (dimension == "spatial")


def _edited(saved: Path, folder: Path, edit) -> Path:
    """A copy of the saved run at ``folder``, its metadata.json changed by ``edit`` (a hand-edited or
    half-written result)."""
    import json
    import shutil

    shutil.copytree(saved, folder)
    meta = json.loads((folder / "metadata.json").read_text())
    edit(meta)
    (folder / "metadata.json").write_text(json.dumps(meta))
    return folder


#: What a saved run's metadata may lack or hold wrong, and the words the refusal says of it.
EDITS = {
    "no scenario": (lambda meta: meta["metadata"].pop("scenario"), "records no scenario"),
    "a channel gone": (lambda meta: meta["channels"].pop("joint_angles"), "no channel 'joint_angles'"),
    "a bad scenario": (lambda meta: meta["metadata"]["scenario"]["chaser"].update(links="x"), "chaser.links"),
}


@pytest.mark.parametrize("dimension", ["planar", "spatial"])
@pytest.mark.parametrize("edit", EDITS)
def test_view_of_a_saved_run_it_cannot_replay_is_one_line(dimension, edit, saved, tmp_path, monkeypatch):
    """A saved run whose metadata lacks its scenario or a channel the replay reads, or whose scenario no
    longer validates, refused in one line before the display (before, a traceback: KeyError, pydantic's
    ValidationError)."""
    from spacecapture import load_scenario

    if dimension == "planar":
        simulate(load_scenario(), "none", duration=0.01, progress=False).save(tmp_path / "planar")
    source = saved if dimension == "spatial" else tmp_path / "planar"
    change, said = EDITS[edit]
    if dimension == "planar" and edit == "a channel gone":
        change, said = (lambda meta: meta["channels"].pop("target_pose")), "no channel 'target_pose'"
    folder = _edited(source, tmp_path / "run", change)
    monkeypatch.setenv("DISPLAY", ":97")
    line = _one_line(CliRunner().invoke(app, ["view", str(folder)]))
    assert said in line and "cannot open the display" not in line
