"""A user's own arm (``chaser.arm``, issue 30 item 1): an MJCF file written here that describes the same chain
as a links-based spatial scenario gives the same model and the same run; the arm's refusals, one line each."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from spacecapture import simulate
from spacecapture.cli import app
from spacecapture.control.spatial import SpatialModel
from spacecapture.errors import ScenarioError
from spacecapture.plant.spatial_scene import build_spatial_scene, spatial_viewer_mjcf
from spacecapture.scenario.files import load_any_scenario, spatial_scenario_from_dict
from spacecapture.scenario.spatial import SpatialScenario

DEG = np.pi / 180
#: Three links about z, y and z (Table 1's masses and full inertias), turned out of the base's plane.
LINKS = [
    {"mass": 17.10, "length": 1.0, "inertia": [4.33e-2, 1.52, 1.52], "axis": [0, 0, 1]},
    {"mass": 17.10, "length": 1.0, "inertia": [4.33e-2, 1.52, 1.52], "axis": [0, 1, 0]},
    {"mass": 17.35, "length": 1.075, "inertia": [4.47e-2, 1.59, 1.59], "axis": [0, 0, 1]},
]
COMMON = {"initial": {"arm_angles": [0.5, -0.3, -0.5]},
          "control": {"joint_angle_limits": [[-1.5, 4.7], [-3.1, 3.1], [-3.1, 3.1]]}}  # fmt: skip


def _arm_xml(links: list[dict]) -> str:
    """MJCF of ``links``' chain: each body at its parent's end along x, its hinge at its origin about
    ``axis``, its centre of mass at ``length / 2``; the body ``tool`` at the last link's end."""
    body, closing = "", ""
    offset = 0.0
    for i, link in enumerate(links, start=1):
        axis, inertia = " ".join(map(str, link["axis"])), " ".join(map(str, link["inertia"]))
        length, mass = link["length"], link["mass"]
        body += (f'<body name="l{i}" pos="{offset!r} 0 0"><joint name="j{i}" axis="{axis}"/>'
                 f'<inertial pos="{length / 2!r} 0 0" mass="{mass!r}" diaginertia="{inertia}"/>'
                 f'<geom type="capsule" fromto="0 0 0 {length!r} 0 0" size="0.04"/>')  # fmt: skip
        closing += "</body>"
        offset = link["length"]
    tool = f'<body name="tool" pos="{offset!r} 0 0"/>'
    return f'<mujoco><compiler angle="degree"/><worldbody>{body}{tool}{closing}</worldbody></mujoco>'


def _pair(tmp_path: Path) -> tuple[SpatialScenario, SpatialScenario]:
    (tmp_path / "arm.xml").write_text(_arm_xml(LINKS))
    links = spatial_scenario_from_dict({"chaser": {"dimension": "spatial", "links": LINKS}, **COMMON})
    arm = spatial_scenario_from_dict(
        {"chaser": {"dimension": "spatial", "arm": str(tmp_path / "arm.xml"), "arm_tool": "tool"}, **COMMON}
    )
    return links, arm


def test_an_arm_file_of_the_links_chain_gives_the_same_model(tmp_path, rng):
    """H, C, the face's Jacobian and J_g of the law's model (MuJoCo's chaser-only model) at random states."""
    links, arm = _pair(tmp_path)
    assert arm.chaser.n_links == 3 and arm.chaser.links == ()
    a, b = SpatialModel(links), SpatialModel(arm)
    worst = 0.0
    for _ in range(10):
        qpos = np.zeros(a.layout.nq_chaser)
        qpos[:3], quat = rng.normal(0, 1, 3), rng.normal(0, 1, 4)
        qpos[3:7] = quat / np.linalg.norm(quat)
        qpos[7:10] = rng.uniform(-np.pi, np.pi, 3)
        qpos[10:] = rng.uniform(-0.1, 0.1, 3)
        qvel = rng.normal(0, 1, a.layout.nv_chaser)
        for x, y in zip(a.terms(qpos, qvel), b.terms(qpos, qvel), strict=True):
            worst = max(worst, float(np.abs(x - y).max() / max(np.abs(x).max(), 1.0)))
    assert worst <= 1e-12, worst


@pytest.mark.parametrize("strategy", ["none", "combined"])
def test_an_arm_file_of_the_links_chain_gives_the_same_run(tmp_path, strategy):
    """0.4 s through the first contact (at 0.29 s): every channel alike to 1e-9 of its scale."""
    links, arm = _pair(tmp_path)
    first, second = (simulate(s, strategy, duration=0.4, progress=False) for s in (links, arm))
    assert first.success and second.success and first["contact_force"].max() > 1.0
    assert first.channels.keys() == second.channels.keys()
    for name, values in first.channels.items():
        scale = max(float(np.abs(values).max()), 1.0)
        assert np.abs(values - second[name]).max() <= 1e-9 * scale, name


def test_the_arm_is_attached_with_a_prefix_and_mjcf_opens_at_the_initial_state(tmp_path):
    links, arm = _pair(tmp_path)
    scene = build_spatial_scene(arm)
    names = [scene.model.joint(i).name for i in range(scene.model.njnt)]
    assert names == ["base_free", "arm/j1", "arm/j2", "arm/j3", "axial", "torsional", "tilt", "target_free"]
    assert scene.initial.qpos == pytest.approx(build_spatial_scene(links).initial.qpos, abs=1e-12)
    viewer = mujoco.MjModel.from_xml_string(spatial_viewer_mjcf(scene))
    # each hinge's ref the initial angle: the file's compiler reads degrees, the printed scene radians
    assert np.abs(viewer.qpos0 - scene.initial.qpos).max() <= 1e-15
    opened, initial = mujoco.MjData(viewer), scene.new_data()
    mujoco.mj_forward(viewer, opened)
    mujoco.mj_forward(scene.model, initial)
    assert np.abs(opened.xpos - initial.xpos).max() <= 1e-12
    assert np.abs(opened.xquat - initial.xquat).max() <= 1e-12


def test_a_scenario_file_names_its_arm_relative_to_itself_and_takes_the_files_ranges(tmp_path):
    folder = tmp_path / "arms"
    folder.mkdir()
    xml = _arm_xml(LINKS[:2]).replace('name="j1"', 'name="j1" range="-100 120"')
    (folder / "two.xml").write_text(xml)
    (tmp_path / "s.toml").write_text(
        '[chaser]\ndimension = "spatial"\narm = "arms/two.xml"\narm_tool = "tool"\n'
    )
    scn = load_any_scenario(tmp_path / "s.toml")
    assert isinstance(scn, SpatialScenario) and scn.chaser.arm == str((folder / "two.xml").resolve())
    # the file's range for joint 1 (degrees in MJCF), Eq. 26's default for joint 2
    limits = np.array(scn.joint_limits)
    assert np.abs(limits - [[-100 * DEG, 120 * DEG], [-np.pi, np.pi]]).max() <= 1e-12
    assert scn.arm_angles == pytest.approx((30 * DEG, -30 * DEG), abs=1e-15)  # as for two links
    result = CliRunner().invoke(app, ["mjcf", "--scenario", str(tmp_path / "s.toml")])
    assert result.exit_code == 0 and 'name="arm/j1"' in result.output and 'name="plate"' in result.output


def _refusal(tmp_path: Path, chaser: dict, xml: str | None = None) -> str:
    if xml is not None:
        (tmp_path / "arm.xml").write_text(xml)
    data = {
        "chaser": {"dimension": "spatial", "arm": str(tmp_path / "arm.xml"), "arm_tool": "tool", **chaser}
    }
    with pytest.raises(ScenarioError) as info:
        spatial_scenario_from_dict(data, source="s.toml")
    return str(info.value)


_HINGE = '<body name="l1"><joint name="j1"/><inertial pos="0.5 0 0" mass="1" diaginertia="1 1 1"/>'
_REFUSALS = [
    ({}, None, "no such file"),
    ({}, "<mujoco><worldbody><body></mujoco>", "MuJoCo cannot load it"),
    ({"arm_tool": "flange"}, f"<mujoco><worldbody>{_HINGE}<body name='tool'/></body></worldbody></mujoco>",
     "chaser.arm_tool = 'flange': no body of that name"),
    ({}, "<mujoco><worldbody><body name='tool'><inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/></body>"
     "</worldbody></mujoco>", "no hinge joint between its root and the tool body 'tool'"),
    ({}, "<mujoco><worldbody><body name='l1'><joint name='s1' type='slide'/><inertial pos='0 0 0' mass='1' "
     "diaginertia='1 1 1'/><body name='tool'/></body></worldbody></mujoco>",
     "joint 's1' of"),
    ({}, f"<mujoco><worldbody>{_HINGE}<body name='tool'/><body name='finger'><joint name='f1'/>"
     "<inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/></body></body></worldbody></mujoco>",
     "joint 'f1' of"),
    ({}, "<mujoco><worldbody><body name='l1'><joint name='a'/><joint name='b' axis='0 1 0'/><inertial "
     "pos='0 0 0' mass='1' diaginertia='1 1 1'/><body name='tool'/></body></worldbody></mujoco>",
     "body 'l1' of"),
    ({}, "<mujoco><worldbody><body name='l1'><joint/><inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/>"
     "<body name='tool'/></body></worldbody></mujoco>", "a hinge of"),
    ({"links": [{"mass": 1, "length": 1, "inertia": [1, 1, 1]}]},
     f"<mujoco><worldbody>{_HINGE}<body name='tool'/></body></worldbody></mujoco>",
     "chaser.arm and [[chaser.links]] both given"),
]  # fmt: skip


@pytest.mark.parametrize(("chaser", "xml", "said"), _REFUSALS)
def test_an_arm_that_cannot_be_used_is_refused_in_one_line(tmp_path, chaser, xml, said):
    message = _refusal(tmp_path, chaser, xml)
    assert said in message and "\n" not in message and message.startswith("s.toml: "), message


def test_the_kinds_of_refused_joints_are_named():
    slide = "<mujoco><worldbody><body name='l1'><joint name='s1' type='slide'/></body></worldbody></mujoco>"
    assert "is a slide joint; the chain takes hinge joints only" in _joint_message(slide)


def _joint_message(xml: str) -> str:
    from spacecapture.scenario.arm import _chain_joints

    spec = mujoco.MjSpec.from_string(xml)
    with pytest.raises(ValueError) as info:
        _chain_joints(spec, "arm.xml", "l1")
    return str(info.value)


def test_arm_tool_without_arm_and_an_arm_in_a_planar_scenario_are_refused():
    with pytest.raises(ScenarioError, match=r"chaser.arm_tool = 'tool' without chaser.arm"):
        spatial_scenario_from_dict({"chaser": {"dimension": "spatial", "arm_tool": "tool"}}, source="s.toml")
    from spacecapture.scenario.files import scenario_from_dict

    with pytest.raises(ScenarioError, match=r"chaser.arm = 'a.xml': a spatial value"):
        scenario_from_dict({"chaser": {"arm": "a.xml"}}, source="s.toml")


_URDF = """<robot name="two"><link name="root"/>
<link name="l1"><inertial><origin xyz="0.5 0 0"/><mass value="2"/>
<inertia ixx="0.1" iyy="0.2" izz="0.2" ixy="0" ixz="0" iyz="0"/></inertial></link>
<link name="l2"><inertial><origin xyz="0.5 0 0"/><mass value="2"/>
<inertia ixx="0.1" iyy="0.2" izz="0.2" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j1" type="revolute"><parent link="root"/><child link="l1"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="2" effort="10" velocity="1"/></joint>
<joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/>
<axis xyz="0 1 0"/></joint></robot>"""


def test_a_urdf_arm_loads_through_mujocos_loader_and_runs(tmp_path):
    """Its revolute joint's limits (radians) become Eq. 26's default, its continuous joint takes Eq. 26's."""
    (tmp_path / "two.urdf").write_text(_URDF)
    chaser = {"dimension": "spatial", "arm": str(tmp_path / "two.urdf"), "arm_tool": "l2"}
    scn = spatial_scenario_from_dict({"chaser": chaser, "initial": {"arm_angles": [0.5, 0.2]}})
    assert scn.chaser.arm_description is not None and scn.chaser.arm_description.joints == ("j1", "j2")
    assert scn.joint_limits == ((-1.0, 2.0), (-np.pi, np.pi))
    result = simulate(scn, "combined", duration=0.05, progress=False)
    assert result.success and result["tau"].shape[1] == 2


def test_the_arm_example_loads_its_file_and_its_ranges():
    scn = load_any_scenario(Path(__file__).resolve().parents[1] / "examples" / "spatial-arm.toml")
    assert isinstance(scn, SpatialScenario) and scn.chaser.n_links == 4
    assert scn.chaser.arm_description is not None
    assert scn.chaser.arm_description.joints == ("shoulder_yaw", "elbow_pitch", "elbow_yaw", "wrist_yaw")
    assert np.degrees(scn.joint_limits[1]) == pytest.approx([-120, 120], abs=1e-12)
    assert "arm/elbow_pitch" in spatial_viewer_mjcf(build_spatial_scene(scn))


def test_an_arm_in_a_moved_frame_runs_and_mjcf_refuses_it_in_one_line(tmp_path):
    xml = ('<mujoco><worldbody><frame pos="0 0 0.1" euler="0 0 10"><body name="l1"><joint name="j1"/>'
           '<inertial pos="0.5 0 0" mass="1" diaginertia="0.1 0.1 0.1"/><body name="tool" pos="1 0 0"/>'
           "</body></frame></worldbody></mujoco>")  # fmt: skip
    (tmp_path / "arm.xml").write_text(xml)
    (tmp_path / "s.toml").write_text('[chaser]\ndimension = "spatial"\narm = "arm.xml"\narm_tool = "tool"\n')
    scn = load_any_scenario(tmp_path / "s.toml")
    assert isinstance(scn, SpatialScenario) and simulate(scn, "none", duration=0.01, progress=False).success
    result = CliRunner().invoke(app, ["mjcf", "--scenario", str(tmp_path / "s.toml")])
    assert result.exit_code == 2 and "lies in a <frame> of the arm's file" in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_a_campaigns_base_scenario_takes_its_arm_from_its_own_folder(tmp_path):
    from spacecapture.campaign.spec import apply_values, load_campaign, run_specs
    from spacecapture.scenario.files import any_scenario_from_dict

    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "arm.xml").write_text(_arm_xml(LINKS))
    (tmp_path / "sub" / "s.toml").write_text(
        '[chaser]\ndimension = "spatial"\narm = "arm.xml"\narm_tool = "tool"\n'
    )
    vary = 'key = "initial.target.lateral_offset"\ndistribution = "uniform"\nlow = -0.02\nhigh = 0.02\n'
    head = '[campaign]\nscenario = "sub/s.toml"\nstrategies = ["combined"]\nsamples = 2\nseed = 1\n'
    (tmp_path / "c.toml").write_text(f"{head}[[vary]]\n{vary}")
    campaign = load_campaign(tmp_path / "c.toml")
    assert campaign.base["chaser"]["arm"] == str(tmp_path / "sub" / "arm.xml")
    spec = run_specs(campaign)[0]
    scn = any_scenario_from_dict(apply_values(campaign.base, spec.values, spec.overrides, spec.variant))
    assert isinstance(scn, SpatialScenario) and scn.chaser.n_links == 3
