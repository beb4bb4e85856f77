"""Spatial scenarios (issue 30, items 1 and 2): the schema and its refusals, the spatial scene as one MjSpec
and its MJCF, the commands that refuse a spatial scenario."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from spacecapture.cli import app
from spacecapture.errors import ScenarioError
from spacecapture.plant.spatial_scene import (
    build_spatial_scene,
    quat_zyx,
)
from spacecapture.scenario import Scenario, load_scenario, scenario_from_dict
from spacecapture.scenario.files import load_any_scenario, spatial_scenario_from_dict
from spacecapture.scenario.spatial import SpatialScenario

ROOT = Path(__file__).resolve().parents[1]
PAPER_3D = ROOT / "examples" / "spatial-paper.toml"
SPATIAL = {"dimension": "spatial"}


# --- the schema -----------------------------------------------------------------------------------------


def test_planar_scenarios_load_as_before():
    """The planar schema is untouched: the digests of main at fce463a, and "planar" is the default."""
    assert Scenario().digest() == "70640cbb1e9430e9"
    assert load_scenario(ROOT / "examples" / "realistic-scenario.toml").digest() == "9dbf20c23e13cf6c"
    assert load_scenario(ROOT / "examples" / "realistic-white-scenario.toml").digest() == "57440708c73983f9"
    assert scenario_from_dict({"chaser": {"dimension": "planar"}}) == Scenario()


def test_the_spatial_example_is_the_papers_chaser_in_three_dimensions():
    scn = load_any_scenario(PAPER_3D)
    assert isinstance(scn, SpatialScenario)
    planar = Scenario()
    assert scn.chaser.base.inertia[2] == planar.chaser.base.inertia
    assert [link.inertia[2] for link in scn.chaser.links] == [link.inertia for link in planar.chaser.links]
    assert all(link.axis == (0.0, 0.0, 1.0) for link in scn.chaser.links)
    assert scn.target.inertia == (11.54, 11.12, 6.11) and scn.arm_angles == planar.initial.arm_angles


PLANAR_IN_SPATIAL = [
    ({"chaser": {**SPATIAL, "base": {"inertia": 6.29}}}, "chaser.base.inertia = 6.29", "[Ixx, Iyy, Izz]"),
    ({"chaser": {**SPATIAL, "links": [{"mass": 1, "length": 1, "inertia": 1.5}]}},
     "chaser.links[0].inertia = 1.5", "[Ixx, Iyy, Izz]"),
    ({"chaser": {**SPATIAL, "end_effector": {"plate": {"inertia": 0.07}}}},
     "chaser.end_effector.plate.inertia = 0.07", "[Ixx, Iyy, Izz]"),
    ({"chaser": SPATIAL, "target": {"inertia": 6.11}}, "target.inertia = 6.11", "[Ixx, Iyy, Izz]"),
    ({"chaser": SPATIAL, "target": {"size": [0.55, 0.58]}}, "target.size = [0.55, 0.58]", "[a, b, c]"),
    ({"chaser": SPATIAL, "initial": {"target": {"spin": 0.02}}}, "initial.target.spin = 0.02", "[wx, wy,"),
    ({"chaser": SPATIAL, "initial": {"target": {"attitude": 0.1}}}, "initial.target.attitude = 0.1", "three"),
    ({"chaser": SPATIAL, "initial": {"base_pose": [0, 0, 0]}}, "initial.base_pose = [0, 0, 0]", "six"),
    ({"chaser": SPATIAL, "initial": {"base_twist": [0, 0, 0]}}, "initial.base_twist = [0, 0, 0]", "six"),
    ({"chaser": SPATIAL, "control": {"xi": 0.8}}, "[control]", "spatial capture law is not built yet"),
    ({"chaser": SPATIAL, "sensing": {"delay": 0.0}}, "[sensing]", "spatial capture law is not built yet"),
    ({"chaser": {**SPATIAL, "links": [{"mass": 1, "length": 1, "inertia": [1, 1, 1], "axis": [0, 0, 0]}]}},
     "chaser.links[0].axis = [0, 0, 0]", "non-zero"),
    ({"chaser": {**SPATIAL, "base": {"inertia": [1, 1, 3]}}}, "chaser.base.inertia = [1, 1, 3]",
     "Ixx + Iyy >= Izz"),
]  # fmt: skip

SPATIAL_IN_PLANAR = [
    ({"chaser": {"base": {"inertia": [16.58, 15.57, 6.29]}}}, "chaser.base.inertia = [16.58, 15.57, 6.29]"),
    ({"chaser": {"links": [{"mass": 1, "length": 1, "inertia": 1, "axis": [1, 0, 0]}]}},
     "chaser.links[0].axis = [1, 0, 0]"),
    ({"chaser": {"links": [{"mass": 1, "length": 1, "inertia": [1, 1, 1]}]}},
     "chaser.links[0].inertia = [1, 1, 1]"),
    ({"chaser": {"end_effector": {"tilt_spring": {"stiffness": 1}}}}, "chaser.end_effector.tilt_spring = "),
    ({"chaser": {"end_effector": {"plate": {"height": 0.4}}}}, "chaser.end_effector.plate.height = 0.4"),
    ({"target": {"inertia": [11.54, 11.12, 6.11]}}, "target.inertia = [11.54, 11.12, 6.11]"),
    ({"target": {"size": [0.55, 0.58, 0.93]}}, "target.size = [0.55, 0.58, 0.93]"),
    ({"initial": {"target": {"spin": [0, 0, 0.02]}}}, "initial.target.spin = [0, 0, 0.02]"),
    ({"initial": {"target": {"attitude": [0, 0, 0]}}}, "initial.target.attitude = [0, 0, 0]"),
    ({"initial": {"target": {"approach_elevation": 0.1}}}, "initial.target.approach_elevation = 0.1"),
    ({"initial": {"target": {"vertical_offset": 0.1}}}, "initial.target.vertical_offset = 0.1"),
    ({"initial": {"base_pose": [0, 0, 0, 0, 0, 0]}}, "initial.base_pose = [0, 0, 0, 0, 0, 0]"),
    ({"initial": {"base_twist": [0, 0, 0, 0, 0, 0]}}, "initial.base_twist = [0, 0, 0, 0, 0, 0]"),
]  # fmt: skip


@pytest.mark.parametrize(("data", "field", "allowed"), PLANAR_IN_SPATIAL)
def test_a_planar_value_in_a_spatial_scenario_is_one_line(data, field, allowed):
    with pytest.raises(ScenarioError) as caught:
        spatial_scenario_from_dict(data)
    lines = str(caught.value).splitlines()
    assert len(lines) == 1, lines
    assert field in lines[0] and allowed in lines[0]


@pytest.mark.parametrize(("data", "field"), SPATIAL_IN_PLANAR)
def test_a_spatial_value_in_a_planar_scenario_is_one_line(data, field):
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict(data)
    lines = str(caught.value).splitlines()
    assert len(lines) == 1, lines
    assert (
        field in lines[0]
        and "the chaser is planar" in lines[0]
        and 'chaser.dimension = "spatial"' in lines[0]
    )


def test_a_dimension_other_than_planar_or_spatial_is_refused():
    with pytest.raises(ScenarioError, match=r"chaser.dimension = 'cubic': give \"planar\".* or \"spatial\""):
        scenario_from_dict({"chaser": {"dimension": "cubic"}})


def test_a_planar_loader_refuses_a_spatial_scenario_in_one_line():
    with pytest.raises(ScenarioError) as caught:
        load_scenario(PAPER_3D)
    (line,) = str(caught.value).splitlines()
    assert 'chaser.dimension = "spatial"' in line and "spatial capture law is not built yet" in line


# --- the command line -----------------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["run", "compare", "validate", "converge", "campaign"])
def test_commands_that_need_the_spatial_law_exit_2_in_one_line(command, tmp_path):
    """Nothing that would need the spatial capture law (or the planar model) runs on a spatial scenario: one
    line, exit 2, nothing written."""
    args = [command, "--scenario", str(PAPER_3D)]
    if command == "campaign":
        file = tmp_path / "campaign.toml"
        file.write_text(f'[campaign]\nstrategies = ["combined"]\nscenario = "{PAPER_3D}"\n')
        args = [command, str(file)]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    (line,) = result.output.strip().splitlines()
    assert line.startswith("error: ") and "spatial capture law is not built yet" in line
    assert not (tmp_path / "o").exists()


def test_mjcf_writes_the_spatial_scene_which_opens_at_the_initial_state():
    result = CliRunner().invoke(app, ["mjcf", "--scenario", str(PAPER_3D)])
    assert result.exit_code == 0, result.output
    model = mujoco.MjModel.from_xml_string(result.output)
    data = mujoco.MjData(model)  # at qpos0, the written spec's default pose
    mujoco.mj_forward(model, data)
    scene = build_spatial_scene(load_any_scenario(PAPER_3D))  # type: ignore[arg-type]
    truth = scene.new_data()
    mujoco.mj_forward(scene.model, truth)
    assert np.allclose(data.xpos, truth.xpos, atol=1e-12) and np.allclose(data.xmat, truth.xmat, atol=1e-12)
    assert model.nkey == 1 and model.nlight == 2 and model.npair == 1
    assert model.pair_solref[0] == pytest.approx(scene.model.pair_solref[0], rel=1e-12)


# --- the scene ------------------------------------------------------------------------------------------


def _oblique() -> SpatialScenario:
    return spatial_scenario_from_dict({
        "chaser": {**SPATIAL, "links": [
            {"mass": 12, "length": 0.6, "inertia": [0.05, 0.4, 0.4], "axis": axis}
            for axis in ([0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 0], [1, 0, 0])
        ]},
        "initial": {"arm_angles": [0.3, -0.6, 0.2, 0.9, -0.4, -0.3, 0.5],
                    "target": {"spin": ["1 deg/s", "2 deg/s", "-1.5 deg/s"], "attitude": [0.1, -0.05, 0.2],
                               "approach_angle": "10 deg", "approach_elevation": "-15 deg",
                               "lateral_offset": 0.05, "vertical_offset": -0.03, "gap": 0.2}},
    })  # fmt: skip


def test_the_target_starts_where_the_scenario_places_it():
    scn = _oblique()
    scene = build_spatial_scene(scn)
    model, data, layout = scene.model, scene.new_data(), scene.layout
    mujoco.mj_forward(model, data)
    site = model.site("contact_face").id
    face, frame = data.site_xpos[site], data.site_xmat[site].reshape(3, 3)
    init, target = scn.initial.target, scn.target
    centre = data.qpos[layout.target_q][:3]
    local = frame.T @ (centre - face)
    assert local == pytest.approx([init.gap + target.size[0] / 2, init.lateral_offset, init.vertical_offset])
    turn = np.zeros(9)
    mujoco.mju_quat2Mat(turn, data.qpos[layout.target_q][3:])
    attitude = np.zeros(9)
    mujoco.mju_quat2Mat(attitude, quat_zyx(init.attitude))
    assert frame.T @ turn.reshape(3, 3) == pytest.approx(attitude.reshape(3, 3), abs=1e-12)
    velocity = frame.T @ data.qvel[layout.target_v][:3]  # in the plate's axes
    el, az = init.approach_elevation, init.approach_angle
    wanted = -init.speed * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    assert velocity == pytest.approx(wanted, abs=1e-15)
    assert data.qvel[layout.target_v][3:] == pytest.approx(init.spin)  # the target's own axes
    assert data.qpos[layout.joints_q] == pytest.approx(scn.arm_angles)


def test_the_target_starting_inside_the_plate_is_refused():
    scn = spatial_scenario_from_dict({"chaser": SPATIAL, "initial": {"target": {"gap": 0.0,
                                      "attitude": ["20 deg", 0, 0]}}})  # fmt: skip
    with pytest.raises(ScenarioError, match="inside the plate"):
        build_spatial_scene(scn)
