"""Spatial scenarios (issue 30, item 1): the schema and its refusals."""

from __future__ import annotations

from pathlib import Path

import pytest

from spacecapture.errors import ScenarioError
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
