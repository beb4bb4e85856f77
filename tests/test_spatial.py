"""Spatial scenarios (issue 30, item 1 and the model checks of its goals): the schema and its refusals, the
spatial scene as one MjSpec and its MJCF, the spatial model against Pinocchio's free-flyer model built here
from the scenario's description, momentum in free motion, and the planar capture embedded in 3-D."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from spacecapture import simulate
from spacecapture.cli import app
from spacecapture.errors import ScenarioError
from spacecapture.plant import build_scene
from spacecapture.plant.scene import SENSORS
from spacecapture.plant.spatial_scene import (
    SpatialLayout,
    build_spatial_scene,
    quat_zyx,
    spatial_chaser_model,
)
from spacecapture.requirements import evaluate
from spacecapture.scenario import Scenario, load_scenario, scenario_from_dict
from spacecapture.scenario.files import load_any_scenario, spatial_scenario_from_dict
from spacecapture.scenario.spatial import SpatialScenario
from spacecapture.spatial_requirements import evaluate_spatial, spatial_capture_metrics

ROOT = Path(__file__).resolve().parents[1]
PAPER_3D = ROOT / "examples" / "spatial-paper.toml"
SPATIAL = {"dimension": "spatial"}


# --- the schema -----------------------------------------------------------------------------------------


def _digest_before_the_model_key(scenario: Scenario) -> str:
    """Scenario.digest of the data less the keys added since fce463a at their defaults, which are that
    commit's behaviour: control.model (issue 29's controllers' model, "auto") and control.contact_floor
    (issue 26's design rule L, unset)."""
    from spacecapture.scenario.schema import data_digest

    data = scenario.model_dump(mode="json")
    assert data["control"].pop("model") == "auto"
    assert data["control"].pop("contact_floor") is None
    return data_digest(data)


def test_planar_scenarios_load_as_before():
    """The planar schema is untouched: the digests of main at fce463a (but for control.model), and
    "planar" is the default."""
    assert _digest_before_the_model_key(Scenario()) == "70640cbb1e9430e9"
    realistic, white = (load_scenario(ROOT / "examples" / f"{name}.toml")
                        for name in ("realistic-scenario", "realistic-white-scenario"))  # fmt: skip
    assert _digest_before_the_model_key(realistic) == "9dbf20c23e13cf6c"
    assert _digest_before_the_model_key(white) == "57440708c73983f9"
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
    ({"chaser": SPATIAL, "control": {"xi": 0.8}}, "unknown key 'control.xi'", "joint_angle_limits"),
    ({"chaser": SPATIAL, "control": {"joint_angle_limits": [[0, 1]]}}, "control.joint_angle_limits",
     "one [min, max] pair with min < max per link (3 links)"),
    ({"chaser": SPATIAL, "validation": {"joint_torques": [1, 2]}}, "validation.joint_torques",
     "2 torques given for 3 links; give one per link"),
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
    assert 'chaser.dimension = "spatial"' in line and "not built for spatial scenarios yet" in line


# --- the command line -----------------------------------------------------------------------------------


def test_tune_refuses_a_key_the_spatial_scenario_does_not_take_exit_2_in_one_line(tmp_path):
    """A planar gain tuned on a spatial base scenario (the spatial law takes only Eq. 26's joint limits of
    ``[control]``): one line naming the key and the keys allowed, exit 2, nothing written (``tune`` on a
    spatial scenario: tests/test_spatial_commands.py)."""
    file = tmp_path / "tune.toml"
    file.write_text(f'[tune]\nstrategy = "combined"\ntrials = 2\nscenario = "{PAPER_3D}"\n'
                    '[[parameter]]\nkey = "control.joint_kp"\nlow = 10\nhigh = 50\n')  # fmt: skip
    result = CliRunner().invoke(app, ["tune", str(file), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    (line,) = result.output.strip().splitlines()
    assert line.startswith("error: ") and "unknown key 'control.joint_kp'" in line
    assert "joint_acceleration_limit, joint_angle_limits, joint_rate_limit" in line
    assert not (tmp_path / "o").exists()


_VARY_DIMENSION = '[[vary]]\nkey = "chaser.dimension"\nvalues = ["planar", "spatial"]\n'


@pytest.mark.parametrize("command", ["campaign", "tune"])
def test_a_varied_chaser_dimension_is_refused_in_one_line(command, tmp_path):
    """``chaser.dimension`` as a campaign's or a study's varied key (a planar scenario's data has no such
    key once loaded; every run has its base's dimension): one line, exit 2, nothing written; it was a
    KeyError's traceback (found by a reviewer varying it)."""
    file = tmp_path / f"{command}.toml"
    head = (
        '[campaign]\nstrategies = ["combined"]\nduration = 0.2\n'
        if command == "campaign"
        else '[tune]\nstrategy = "combined"\ntrials = 2\n'
        '[[parameter]]\nkey = "contact.friction"\nlow = 0.1\nhigh = 0.5\n'
    )
    file.write_text(head + _VARY_DIMENSION)
    result = CliRunner().invoke(app, [command, str(file), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    (line,) = result.output.strip().splitlines()
    assert line.startswith("error: ") and "chaser.dimension" in line and "its base scenario's" in line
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


def test_scenario_show_prints_a_spatial_scenario_that_loads_back_the_same(tmp_path):
    result = CliRunner().invoke(app, ["scenario", "show", str(PAPER_3D)])
    assert result.exit_code == 0, result.output
    (tmp_path / "shown.toml").write_text(result.output)
    assert load_any_scenario(tmp_path / "shown.toml") == load_any_scenario(PAPER_3D)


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


# --- the model against Pinocchio ------------------------------------------------------------------------


def _pinocchio_model(scn: SpatialScenario):
    """Pinocchio's free-flyer model of the spatial chaser, from the scenario's description alone (masses,
    lengths, principal moments, axes), not from MuJoCo's model; its frame ``contact_face`` at the plate's
    face."""
    import pinocchio as pin

    model = pin.Model()
    model.gravity = pin.Motion.Zero()

    def body(mass, moments, com_x):
        return pin.Inertia(mass, np.array([com_x, 0.0, 0.0]), np.diag(moments))

    def at(x):
        return pin.SE3(np.eye(3), np.array([x, 0.0, 0.0]))

    chaser, ee = scn.chaser, scn.chaser.end_effector
    joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(joint, body(chaser.base.mass, chaser.base.inertia, 0.0), pin.SE3.Identity())
    offset = chaser.base.mount
    for i, link in enumerate(chaser.links, start=1):
        axis = pin.JointModelRevoluteUnaligned(np.array(link.axis))
        joint = model.addJoint(joint, axis, at(offset), f"joint{i}")
        model.appendBodyToJoint(joint, body(link.mass, link.inertia, link.length / 2), pin.SE3.Identity())
        offset = link.length
    model.appendBodyToJoint(
        joint, body(ee.housing.mass, ee.housing.inertia, ee.housing.length / 2), at(offset)
    )
    joint = model.addJoint(joint, pin.JointModelPX(), at(offset), "axial")
    model.appendBodyToJoint(
        joint, body(ee.slider.mass, ee.slider.inertia, ee.slider.length / 2), pin.SE3.Identity()
    )
    joint = model.addJoint(joint, pin.JointModelRZ(), at(ee.slider.length), "torsional")
    joint = model.addJoint(joint, pin.JointModelRY(), pin.SE3.Identity(), "tilt")
    model.appendBodyToJoint(
        joint, body(ee.plate.mass, ee.plate.inertia, ee.plate.length / 2), pin.SE3.Identity()
    )
    model.addFrame(pin.Frame("contact_face", joint, at(ee.plate.length), pin.FrameType.OP_FRAME))
    return model


def _random_state(rng, layout: SpatialLayout):
    qpos = np.zeros(layout.nq_chaser)
    qpos[:3] = rng.normal(0, 1, 3)
    quat = rng.normal(0, 1, 4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    qpos[layout.joints_q] = rng.uniform(-np.pi, np.pi, layout.n_links)
    qpos[layout.springs_q] = rng.uniform(-0.1, 0.1, 3)
    return qpos, rng.normal(0, 1, layout.nv_chaser)


def _relative(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


def test_the_spatial_model_agrees_with_pinocchio_on_a_seven_joint_chain(rng):
    """MuJoCo's free joint has the linear velocity in world axes and the angular in the body's; Pinocchio's
    free-flyer both in the body's: v_mj = T v_pin with T = diag(R, 1, ...). Compared: the kinetic energy
    and momentum of random velocities, H_pin = T^T H_mj T, the bias c_pin = T^T (c_mj + H_mj Tdot v_pin),
    and the end-effector's Jacobian (world-aligned spatial velocity of the face) J_pin = J_mj T."""
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the independent engine")
    scn = _oblique()
    layout = SpatialLayout(scn.chaser.n_links)
    model, pmodel = spatial_chaser_model(scn), _pinocchio_model(scn)
    data, pdata = mujoco.MjData(model), pmodel.createData()
    assert (model.nq, model.nv) == (pmodel.nq, pmodel.nv) == (layout.nq_chaser, layout.nv_chaser) == (17, 16)
    site, frame = model.site("contact_face").id, pmodel.getFrameId("contact_face")
    worst = {}
    for _ in range(20):
        qpos, qvel = _random_state(rng, layout)
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(model, data)
        rot = data.xmat[1].reshape(3, 3)
        to_mj = np.eye(model.nv)
        to_mj[:3, :3] = rot
        v = np.linalg.solve(to_mj, qvel)
        q = qpos.copy()
        q[3:7] = qpos[[4, 5, 6, 3]]  # Pinocchio's quaternion is [x, y, z, w]
        mass = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, mass)
        pin_mass = pin.crba(pmodel, pdata, q)
        pin_mass = np.triu(pin_mass) + np.triu(pin_mass, 1).T
        tdot_v = np.zeros(model.nv)
        tdot_v[:3] = rot @ np.cross(v[3:6], v[:3])
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        pin_jac = pin.computeFrameJacobian(pmodel, pdata, q, frame, pin.LOCAL_WORLD_ALIGNED)
        mujoco.mj_subtreeVel(model, data)
        momentum = np.concatenate(
            [model.body_subtreemass[1] * data.subtree_linvel[1], data.subtree_angmom[1]]
        )
        found = {
            "kinetic energy": (0.5 * qvel @ mass @ qvel, 0.5 * v @ pin_mass @ v),
            "mass matrix": (to_mj.T @ mass @ to_mj, pin_mass),
            "bias": (to_mj.T @ (data.qfrc_bias + mass @ tdot_v),
                     pin.rnea(pmodel, pdata, q, v, np.zeros(model.nv))),
            "face jacobian": (np.vstack([jacp, jacr]) @ to_mj, pin_jac),
            "momentum about the centre of mass": (momentum,
                                                  pin.computeCentroidalMomentum(pmodel, pdata, q, v).vector),
        }  # fmt: skip
        for key, (ours, theirs) in found.items():
            worst[key] = max(worst.get(key, 0.0), _relative(ours, theirs))
    assert all(error <= 1e-9 for error in worst.values()), worst


# --- momentum and the embedding -------------------------------------------------------------------------


def _momentum(model, data) -> tuple[np.ndarray, np.ndarray]:
    """Linear momentum and angular momentum about the world origin of everything."""
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    linear = model.body_subtreemass[0] * data.subtree_linvel[0]
    return linear.copy(), data.subtree_angmom[0] + np.cross(data.subtree_com[0], linear)


def test_momentum_is_conserved_in_free_motion_with_joint_torques(rng):
    """The seven-joint chain tumbling freely for 3 s (RK4 at the scenario's 1 ms) with constant joint torques
    (internal: they change no momentum) and the springs working: linear and angular momentum within 1e-9
    relative of their start (measured 3e-13 and 6e-13 at this step)."""
    scn = _oblique()
    model, layout = spatial_chaser_model(scn), SpatialLayout(scn.chaser.n_links)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = _random_state(rng, layout)
    data.qvel[:] *= 0.2
    data.qfrc_applied[layout.joints_v] = rng.normal(0, 2, layout.n_links)
    linear0, angular0 = _momentum(model, data)
    drift = [0.0, 0.0]
    for _ in range(3000):
        mujoco.mj_step(model, data)
        linear, angular = _momentum(model, data)
        drift = [max(drift[0], _relative(linear, linear0)), max(drift[1], _relative(angular, angular0))]
    assert np.linalg.norm(data.qvel[layout.joints_v]) > 0.1  # it moved
    assert drift[0] <= 1e-9 and drift[1] <= 1e-9, drift


def _in_plane(data, layout: SpatialLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The spatial state's planar coordinates ([x0, y0, th0, th1..thN, dxs, ths, xt, yt, tht] and their rates,
    as the planar scene's qpos and qvel) and its out-of-plane ones."""
    q, v = data.qpos, data.qvel
    target_q, target_v = q[layout.target_q], v[layout.target_v]

    def yaw(quat):
        return 2 * np.arctan2(quat[3], quat[0])  # a turn about z alone

    qpos = np.r_[
        q[:2], yaw(q[3:7]), q[layout.joints_q], q[layout.springs_q][:2], target_q[:2], yaw(target_q[3:])
    ]
    qvel = np.r_[v[:2], v[5], v[layout.joints_v], v[layout.springs_v][:2], target_v[:2], target_v[5]]
    out = np.r_[q[2], q[4:6], q[layout.springs_q][2], target_q[2], target_q[4:6], v[2:5],
                v[layout.springs_v][2], target_v[2:5]]  # fmt: skip
    return qpos, qvel, out


@pytest.mark.parametrize("torques", [(0.0, 0.0, 0.0), (-0.3, 2.3, 1.2)])
def test_the_planar_scene_embedded_in_three_dimensions_moves_as_the_planar_one(torques):
    """examples/spatial-paper.toml against the paper's planar scenario, 2 s of free motion (the target 1 m
    away: no contact) with the base moving and turning, passive and under Section 4.2's constant joint
    torques: the in-plane coordinates equal the planar scene's to 1e-9 relative, the out-of-plane ones 0."""
    spatial = load_any_scenario(PAPER_3D).model_dump()
    initial = spatial["initial"]
    initial["base_twist"], initial["target"]["gap"] = [0.01, -0.02, 0.0, 0.0, 0.0, 0.03], 1.0
    scene = build_spatial_scene(spatial_scenario_from_dict(spatial))
    planar = build_scene(
        scenario_from_dict({"initial": {"base_twist": [0.01, -0.02, 0.03], "target": {"gap": 1.0}}})
    )
    layout = scene.layout
    data, pdata = scene.new_data(), planar.new_data()
    data.qfrc_applied[layout.joints_v], pdata.qfrc_applied[3:6] = torques, torques
    worst = [0.0, 0.0, 0.0]
    for _ in range(2000):
        mujoco.mj_step(scene.model, data)
        mujoco.mj_step(planar.model, pdata)
        qpos, qvel, out = _in_plane(data, layout)
        errors = (_relative(qpos, pdata.qpos), _relative(qvel, pdata.qvel), float(np.abs(out).max()))
        worst = [max(w, e) for w, e in zip(worst, errors, strict=True)]
    assert data.ncon == 0 and data.sensordata[SENSORS["distance"]][0] > 0  # free motion throughout
    assert np.abs(pdata.qvel[3:6]).max() > (0.05 if any(torques) else 0.0)
    assert worst[0] <= 1e-9 and worst[1] <= 1e-9 and worst[2] <= 1e-12, worst


# --- the requirements in 3-D ----------------------------------------------------------------------------


def test_the_requirements_in_3d_on_a_hand_made_log():
    """Two rows of the default spatial scene: at the start, the face ``gap`` from the target; then the base
    moved by 6 cm and turned by 0.3 rad about an oblique axis, spinning at 0.01 rad/s about its own z, the
    target moving at 3 cm/s and spinning at 0.04 rad/s about the world's x."""
    scn = spatial_scenario_from_dict({"chaser": SPATIAL, "initial": {"target": {"gap": 0.2}}})
    scene = build_spatial_scene(scn)
    layout = scene.layout
    qpos, qvel = np.tile(scene.initial.qpos, (2, 1)), np.tile(scene.initial.qvel, (2, 1))
    qvel[1] = 0.0
    axis = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)
    qpos[1, :3] += [0.036, 0.0, 0.048]
    qpos[1, 3:7] = [np.cos(0.15), *(np.sin(0.15) * axis)]
    qvel[1, 3:6] = [0.0, 0.0, 0.01]  # the base's own axes: turned by 0.3 rad about axis
    target_v = np.zeros(6)
    target_v[:3], target_v[3:] = [0.0, 0.03, 0.0], [0.04, 0.0, 0.0]  # the target starts unturned
    qvel[1, layout.target_v] = target_v
    turn = np.zeros(9)
    mujoco.mju_quat2Mat(turn, qpos[1, 3:7])
    spin = np.linalg.norm(np.array([0.04, 0.0, 0.0]) - turn.reshape(3, 3) @ [0.0, 0.0, 0.01])
    series = spatial_capture_metrics(scene, qpos, qvel)
    assert series["distance"][0] == pytest.approx(0.2, abs=1e-12)
    assert series["base_displacement"] == pytest.approx([0.0, 0.06], abs=1e-15)
    assert series["base_rotation"] == pytest.approx([0.0, 0.3], abs=1e-15)
    assert series["target_speed"] == pytest.approx([0.17, 0.03], abs=1e-15)
    assert series["target_spin"] == pytest.approx([1.4 * np.pi / 180, spin], abs=1e-15)
    evaluation = evaluate_spatial(scene, np.array([0.0, 1.0]), qpos, qvel, np.array([0.0, 0.5]))
    checks = evaluation.requirements
    assert checks["c_base_position"].value == pytest.approx(0.06) and not checks["c_base_position"].passed
    assert checks["c_base_attitude"].value == pytest.approx(0.3) and not checks["c_base_attitude"].passed
    assert checks["d_contact_force"].value == 0.5 and evaluation.stable_since is None


def test_the_requirements_in_3d_of_the_embedded_motion_are_the_planar_evaluations():
    """The planar run (strategy none, 1 s, the target 1 m away, the base moving) evaluated by the planar
    evaluate, against the same motion of examples/spatial-paper.toml's scene evaluated in 3-D: every value
    within 1e-9 relative (the issue's goal for the capture: 1e-6)."""
    planar = scenario_from_dict({"initial": {"base_twist": [0.01, -0.02, 0.03], "target": {"gap": 1.0}},
                                 "simulation": {"duration": 1.0}})  # fmt: skip
    result = simulate(planar, "none", progress=False, implementation="python")  # no loop to compile
    wanted = evaluate(result, planar)
    spatial = load_any_scenario(PAPER_3D).model_dump()
    spatial["initial"]["base_twist"], spatial["initial"]["target"]["gap"] = [0.01, -0.02, 0, 0, 0, 0.03], 1.0
    scene = build_spatial_scene(spatial_scenario_from_dict(spatial))
    data, rows = scene.new_data(), len(result.t)
    qpos, qvel, t = np.empty((rows, scene.model.nq)), np.empty((rows, scene.model.nv)), np.empty(rows)
    for i in range(rows):
        if i:
            mujoco.mj_step(scene.model, data)
        qpos[i], qvel[i], t[i] = data.qpos, data.qvel, data.time
    found = evaluate_spatial(scene, t, qpos, qvel, np.zeros(rows))
    assert t == pytest.approx(result.t, abs=1e-12)
    for key, check in wanted.requirements.items():
        assert found.requirements[key].value == pytest.approx(check.value, rel=1e-9, abs=1e-300), key
        assert found.requirements[key].passed == check.passed
    assert wanted.requirements["c_base_attitude"].value > 0.02  # the base turned: not a trivial comparison
