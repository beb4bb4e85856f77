"""The spatial capture law and its closed loop (issue 30, item 2): the rotations, the model's generalized
Jacobian and sensed wrench, the law embedded in 3-D against the planar law on the same states, the closed
loop against the planar run, momentum in free motion under the law, and a target tumbling about an oblique
axis."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from spacecapture import simulate
from spacecapture.control.spatial import (
    SPATIAL_STRATEGIES,
    SpatialMeasurement,
    SpatialModel,
    SpatialSpringSensor,
    _quat_error,
    _rotation_of,
    quat_rotation,
    rotation_vector,
)
from spacecapture.control.strategies import CombinedStrategy, FixedBaseStrategy, IndependentStrategy
from spacecapture.errors import ScenarioError
from spacecapture.interface import Command
from spacecapture.native import find_compiler
from spacecapture.plant.spatial_scene import SpatialLayout, build_spatial_scene, quat_zyx
from spacecapture.result import Result
from spacecapture.scenario import Scenario
from spacecapture.scenario.files import load_any_scenario, spatial_scenario_from_dict
from spacecapture.scenario.spatial import SpatialScenario
from spacecapture.spatial_momentum import spatial_energy, spatial_momentum
from spacecapture.spatial_simulate import spatial_state

ROOT = Path(__file__).resolve().parents[1]
PAPER_3D = ROOT / "examples" / "spatial-paper.toml"


def _paper_3d() -> SpatialScenario:
    scn = load_any_scenario(PAPER_3D)
    assert isinstance(scn, SpatialScenario)
    return scn


# --- the parts ------------------------------------------------------------------------------------------


def test_rotation_vectors_and_the_quaternion_error(rng):
    for _ in range(20):
        vector = rng.normal(0, 1, 3)
        vector *= rng.uniform(0.0, 3.0) / np.linalg.norm(vector)
        assert rotation_vector(_rotation_of(vector)) == pytest.approx(vector, abs=1e-12)
    # the turn from one attitude to another, in the first's axes: q1 = q0 * exp(e)
    q0, e = quat_zyx([0.4, -0.2, 0.9]), np.array([0.01, -0.03, 0.02])
    turn = np.zeros(4)
    mujoco.mju_axisAngle2Quat(turn, e / np.linalg.norm(e), np.linalg.norm(e))
    q1 = np.zeros(4)
    mujoco.mju_mulQuat(q1, q0, turn)
    assert _quat_error(q0, q1) == pytest.approx(e, abs=1e-15)
    assert quat_rotation(q0).T @ quat_rotation(q1) == pytest.approx(_rotation_of(e), abs=1e-15)


def _oblique_chain() -> SpatialScenario:
    return spatial_scenario_from_dict({
        "chaser": {"dimension": "spatial", "links": [
            {"mass": 12, "length": 0.6, "inertia": [0.05, 0.4, 0.4], "axis": axis}
            for axis in ([0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 0], [1, 0, 0])]},
        "initial": {"arm_angles": [0.3, -0.6, 0.2, 0.9, -0.4, -0.3, 0.5], "target": {"gap": 0.3}},
    })  # fmt: skip


def _random_chaser_state(rng, layout: SpatialLayout) -> tuple[np.ndarray, np.ndarray]:
    qpos = np.zeros(layout.nq_chaser)
    qpos[:3] = rng.normal(0, 1, 3)
    quat = rng.normal(0, 1, 4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    qpos[layout.joints_q] = rng.uniform(-np.pi, np.pi, layout.n_links)
    qpos[layout.springs_q] = rng.uniform(-0.1, 0.1, 3)
    return qpos, rng.normal(0, 1, layout.nv_chaser)


def test_the_generalized_jacobian_gives_the_face_twist_at_zero_momentum(rng):
    """A seven-joint chain: base rates from J_g's own condition (H_bb v_b + H_bm thd = 0) leave the whole
    chaser's momentum zero by MuJoCo's independent count (subtree linear and angular momentum), and the
    face's twist is then J_g thd (the springs held)."""
    scn = _oblique_chain()
    model, layout = SpatialModel(scn), SpatialLayout(7)
    worst = [0.0, 0.0]
    for _ in range(10):
        qpos, qvel = _random_chaser_state(rng, layout)
        H, _C, J, Jg = model.terms(qpos, qvel)
        j, b = layout.joints_v, slice(0, 6)
        qvel[layout.springs_v] = 0.0
        qvel[b] = -np.linalg.solve(H[b, b], H[b, j] @ qvel[j])
        data = model.data
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(model.model, data)
        mujoco.mj_subtreeVel(model.model, data)
        mass = model.model.body_subtreemass[0]
        scale = mass * np.linalg.norm(qvel[j])
        momentum = np.r_[mass * data.subtree_linvel[0], data.subtree_angmom[0]]
        worst[0] = max(worst[0], float(np.abs(momentum).max() / scale))
        worst[1] = max(worst[1], float(np.abs(J @ qvel - Jg @ qvel[j]).max() / np.abs(Jg @ qvel[j]).max()))
    assert worst[0] <= 1e-12 and worst[1] <= 1e-12, worst


def test_the_sensed_wrench_balances_each_spring_through_the_face_jacobian(rng):
    """Eq. 1-2 in 3-D read quasi-statically: the sensed wrench, mapped to the springs' coordinates through
    the face's Jacobian, is each spring's own force (the hinges' moments alone, then the axial force
    alone)."""
    scn = _oblique_chain()
    model, layout = SpatialModel(scn), SpatialLayout(7)
    ee = scn.chaser.end_effector
    k = np.array([ee.axial_spring.stiffness, ee.torsional_spring.stiffness, ee.tilt_spring.stiffness])
    c = np.array([ee.axial_spring.damping, ee.torsional_spring.damping, ee.tilt_spring.damping])
    sensor = SpatialSpringSensor(k, c)
    for offsets, rates in (([0.0, 0.08, -0.05], [0.0, 0.3, 0.1]), ([-0.03, 0.0, 0.0], [0.02, 0.0, 0.0])):
        qpos, qvel = _random_chaser_state(rng, layout)
        qpos[layout.springs_q], qvel[layout.springs_v] = offsets, rates
        _H, _C, J, _Jg = model.terms(qpos, qvel)
        wrench = sensor.wrench(np.array(offsets), np.array(rates), model.spring_axes())
        springs = k * np.array(offsets) + c * np.array(rates)
        assert (J.T @ wrench)[layout.springs_v] == pytest.approx(springs, abs=1e-12)


def test_the_law_takes_the_scenarios_joint_limits_and_eq_26_by_default():
    from spacecapture.control.spatial import SpatialSettings
    from spacecapture.scenario.schema import DEG

    default = SpatialSettings.from_scenario(_paper_3d())
    assert default.joint_limits == ((-90 * DEG, 270 * DEG), (-180 * DEG, 180 * DEG), (-180 * DEG, 180 * DEG))
    assert (default.rate_limit, default.accel_limit) == (60 * DEG, 80 * DEG)
    data = _paper_3d().model_dump()
    data["control"] = {"joint_angle_limits": [["-170 deg", "170 deg"]] * 3, "joint_rate_limit": "75 deg/s"}
    scn = spatial_scenario_from_dict(data)
    law = SPATIAL_STRATEGIES["combined"]()
    initial = build_spatial_scene(scn).initial
    law.reset(scn, SpatialMeasurement(np.r_[0.0, initial.qpos, initial.qvel], SpatialLayout(3)))
    assert law.joints.hi == pytest.approx([170 * DEG] * 3) and law.joints.rate_limit == pytest.approx(
        75 * DEG
    )
    assert law.joints.accel_limit == pytest.approx(80 * DEG)


# --- the law embedded in 3-D against the planar law ------------------------------------------------------


def _embedded(snap: np.ndarray, n: int) -> np.ndarray:
    """The planar scene's state ``[t, qpos, qvel]`` as the spatial scene's of examples/spatial-paper.toml."""
    nq = n + 8
    qp, qv = snap[1 : 1 + nq], snap[1 + nq : 1 + 2 * nq]
    zero = np.zeros(1)

    def turn(angle: float) -> np.ndarray:
        return quat_zyx([angle, 0.0, 0.0])

    qpos = np.r_[qp[:2], zero, turn(qp[2]), qp[3 : 5 + n], zero, qp[5 + n : 7 + n], zero, turn(qp[7 + n])]
    qvel = np.r_[
        qv[:2], zero, zero, zero, qv[2 : 5 + n], zero, qv[5 + n : 7 + n], zero, zero, zero, qv[7 + n]
    ]
    return np.r_[snap[0], qpos, qvel]


class _BothLaws:
    """A planar controller that also gives the spatial law of the same strategy the embedded state at each
    sample, and keeps both commands (the plant follows the planar law)."""

    compiled = False

    def __init__(self, planar, spatial, scenario: SpatialScenario) -> None:
        self.planar, self.spatial, self.scenario = planar, spatial, scenario
        self.layout = SpatialLayout(scenario.chaser.n_links)
        self.commands: list[tuple[np.ndarray, np.ndarray]] = []

    def reset(self, scenario, first) -> None:
        self.planar.compiled = False
        self.planar.reset(scenario, first)
        self.spatial.reset(self.scenario, SpatialMeasurement(_embedded(first._state, 3), self.layout))

    def __call__(self, t, m) -> Command:
        command = self.planar(t, m)
        spatial = self.spatial(t, SpatialMeasurement(_embedded(m._state, 3), self.layout))
        both = (
            np.r_[command.base_wrench, command.joint_torques],
            np.r_[spatial.base_wrench, spatial.joint_torques],
        )
        self.commands.append(both)
        return command


@pytest.mark.parametrize(("name", "planar"), [("combined", CombinedStrategy),
                                              ("fixed_base", FixedBaseStrategy),
                                              ("independent", IndependentStrategy)])  # fmt: skip
def test_the_spatial_law_on_the_embedded_states_commands_what_the_planar_law_does(name, planar):
    """Through the impact (1 s: the contact begins at 0.28 s), the spatial law given each sample of the
    planar run embedded in 3-D commands the planar law's base wrench and joint torques, each within 1e-9 of
    its peak (measured: 1e-11 combined, 1.6e-10 independent, 1.2e-11 fixed_base), and nothing out of the
    plane (exactly 0)."""
    both = _BothLaws(planar(), SPATIAL_STRATEGIES[name](), _paper_3d())
    result = simulate(Scenario(), both, duration=1.0, progress=False, implementation="python")
    assert result.metadata["duration"] == 1.0
    planar_cmd = np.array([p for p, _ in result.controller.commands])
    spatial_cmd = np.array([s for _, s in result.controller.commands])
    assert len(planar_cmd) >= 500 and np.abs(result["contact_force"]).max() > 10  # through the impact
    in_plane = spatial_cmd[:, [0, 1, 5, 6, 7, 8]]
    assert np.abs(spatial_cmd[:, 2:5]).max() == 0.0
    relative = np.abs(in_plane - planar_cmd).max(axis=0) / np.abs(planar_cmd).max(axis=0)
    assert relative.max() <= 1e-9, relative


# --- the closed loop ------------------------------------------------------------------------------------


def test_a_spatial_run_names_its_channels_and_runs_the_compiled_law():
    scn = _paper_3d()
    result = simulate(scn, "none", duration=0.01)
    assert result.success and len(result.t) == 11
    assert result.labels["base_quaternion"] == ["qw0", "qx0", "qy0", "qz0"]
    assert result.labels["target_quaternion"] == ["qwt", "qxt", "qyt", "qzt"]
    assert result["base_wrench"].shape == (11, 6) and result["tau"].shape == (11, 3)
    qpos, qvel = spatial_state(result)
    scene = build_spatial_scene(scn)
    assert qpos[0] == pytest.approx(scene.initial.qpos, abs=0) and qvel[0] == pytest.approx(
        scene.initial.qvel
    )
    compiled = simulate(scn, "combined", duration=0.01, implementation="c")
    assert compiled.metadata["implementation"] == ("c" if find_compiler() else "python")
    with pytest.raises(ScenarioError) as caught:
        simulate(scn, "combined_jm", duration=0.01)
    (line,) = str(caught.value).splitlines()
    assert "'combined_jm'" in line and "allocated" in line and "planar scenarios only" in line


def test_a_spatial_controller_that_fails_is_the_controllers_fault():
    """One that raises in reset: a ControllerError naming it, as in the plane; at a sample: status error,
    the rows before it kept."""
    from spacecapture.errors import ControllerError

    class FailsAtReset:
        def reset(self, scenario, first):
            raise RuntimeError("no model")

        def __call__(self, t, m):
            return Command(np.zeros(6), np.zeros(3))

    class FailsLater(FailsAtReset):
        def reset(self, scenario, first):
            pass

        def __call__(self, t, m):
            if t > 0.0045:
                raise ValueError("lost")
            return Command(np.zeros(6), np.zeros(3))

    with pytest.raises(ControllerError, match="'FailsAtReset' raised in reset: RuntimeError: no model"):
        simulate(_paper_3d(), FailsAtReset(), duration=0.01)
    result = simulate(_paper_3d(), FailsLater(), duration=0.01)
    assert result.status.value == "error" and "'FailsLater' raised at t = 0.0050 s: ValueError: lost" in (
        result.message
    )
    assert len(result.t) == 5 and "ValueError" in result.metadata["traceback"]


def test_evaluate_judges_a_spatial_run_in_3d():
    """``evaluate`` of a spatial run is :func:`evaluate_spatial_result`'s (the scenario from the run's
    metadata, or given)."""
    from spacecapture import evaluate
    from spacecapture.spatial_requirements import evaluate_spatial_result

    scn = _paper_3d()
    result = simulate(scn, "combined", duration=0.05)
    found, given, wanted = evaluate(result), evaluate(result, scn), evaluate_spatial_result(result, scn)
    assert found == given == wanted and found.strategy == "combined"
    assert found.requirements["a_distance"].value == pytest.approx(scn.initial.target.gap, abs=1e-12)
    assert set(found.metrics) >= {"peak_base_force", "peak_base_torque", "base_impulse"}
    from spacecapture.requirements import evaluate as planar

    with pytest.raises(ValueError, match="judged in 3-D"):  # the planar evaluation does not reach up to it
        planar(result)


def test_the_seven_joint_example_is_its_sources_arm():
    """examples/spatial-7dof.toml: Drake's iiwa14 model's masses, lengths and limits (cited in the file),
    the plate facing +x at the start; a first 0.2 s of its capture completes."""
    from spacecapture.scenario.schema import DEG

    scn = load_any_scenario(ROOT / "examples" / "spatial-7dof.toml")
    assert isinstance(scn, SpatialScenario) and scn.chaser.n_links == 7
    assert [link.mass for link in scn.chaser.links] == [5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2]
    assert sum(link.length for link in scn.chaser.links) == pytest.approx(1.1485)
    assert [hi for _, hi in scn.joint_limits] == pytest.approx(
        [d * DEG for d in (170, 120, 170, 120, 170, 120, 175)]
    )
    assert scn.control.joint_rate_limit == pytest.approx(1.309, abs=1e-3)
    result = simulate(scn, "combined", duration=0.2)
    assert result.success and result["face_axis"][0] == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)


# --- the command line -----------------------------------------------------------------------------------


def test_run_on_a_spatial_scenario_prints_its_five_requirements(tmp_path):
    from typer.testing import CliRunner

    from spacecapture.cli import app

    out = tmp_path / "run"
    args = ["run", "--scenario", str(PAPER_3D), "--duration", "0.3", "--out", str(out)]
    result = CliRunner().invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    evaluation = json.loads(result.output)
    assert set(evaluation["requirements"]) == {"a_distance", "b_velocity", "b_angular_velocity",
                                               "c_base_position", "c_base_attitude", "d_contact_force",
                                               "e_stable_time"}  # fmt: skip
    assert evaluation["message"] == "completed 0.3 s" and (out / "evaluation.json").exists()
    saved = Result.load(out)
    assert saved.labels["base_quaternion"] == ["qw0", "qx0", "qy0", "qz0"] and len(saved.t) == 301
    shown = CliRunner().invoke(app, args)
    assert (
        shown.exit_code == 0
        and "(c) base rotation" in shown.output
        and "figures and report.html in" in shown.output
    )
    assert (out / "report.html").is_file() and (out / "a_distance.png").is_file()


def test_run_refuses_a_spatial_log_beyond_the_size_limit_in_one_line(tmp_path):
    from typer.testing import CliRunner

    from spacecapture.cli import app

    args = ["run", "--scenario", str(PAPER_3D), "--duration", "100000", "--out", str(tmp_path / "o")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    (line,) = result.output.strip().splitlines()
    assert "duration = 100000 s: the log of" in line and "--allow-large" in line


@pytest.mark.parametrize("command", ["run", "compare"])
@pytest.mark.parametrize("refusal", ["--duration=100000", "SPACECAPTURE_IMPLEMENTATION=fortran"])
def test_a_refused_spatial_run_keeps_the_earlier_run_in_its_folder(command, refusal, tmp_path):
    """What the spatial run refuses before its first step (the log's size, an unknown implementation) is
    refused before ``--out`` is cleared: the earlier run's files stay (they were deleted, then the one line
    said; a reviewer's rerun into the same folder found it)."""
    from typer.testing import CliRunner

    from spacecapture.cli import app

    out = tmp_path / "o"
    strategies = ["--strategy", "none"] if command == "run" else ["--strategies", "none"]
    args = [command, "--scenario", str(PAPER_3D), *strategies, "--out", str(out)]
    assert CliRunner().invoke(app, [*args, "--duration", "0.05"]).exit_code == 0
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    extra, env = (
        ([refusal], {})
        if refusal.startswith("--")
        else (["--duration", "0.05"], {"SPACECAPTURE_IMPLEMENTATION": "fortran"})
    )
    refused = CliRunner().invoke(app, [*args, *extra], env=env)
    assert refused.exit_code == 2, refused.output
    assert len(refused.output.strip().splitlines()) == 1, refused.output
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before and len(before) >= 3


@pytest.mark.parametrize("strategy", ["combined_eq14", "combined_jm", "tests.helpers:Nothing"])
def test_run_refuses_a_strategy_not_built_in_3d_in_one_line(strategy, tmp_path):
    from typer.testing import CliRunner

    from spacecapture.cli import app

    args = ["run", "--scenario", str(PAPER_3D), "--strategy", strategy, "--out", str(tmp_path / "o")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    (line,) = result.output.strip().splitlines()
    assert line.startswith("error: ") and f"{strategy!r} takes planar scenarios only" in line
    assert not (tmp_path / "o").exists()


def test_compare_on_a_spatial_scenario_runs_each_strategy_built_in_3d(tmp_path):
    from typer.testing import CliRunner

    from spacecapture.cli import app

    out = tmp_path / "compare"
    args = [
        "compare",
        "--scenario",
        str(PAPER_3D),
        "--strategies",
        "combined,fixed_base",
        "--duration",
        "0.2",
    ]
    result = CliRunner().invoke(app, [*args, "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    assert set(json.loads(result.output)) == {"combined", "fixed_base"}
    assert Result.load(out / "fixed_base").metadata["strategy"] == "fixed_base"
    assert (out / "comparison.json").exists()
    refused = CliRunner().invoke(app, [*args[:4], "combined,combined_jm", "--out", str(tmp_path / "o")])
    assert refused.exit_code == 2, refused.output
    (line,) = refused.output.strip().splitlines()
    assert "'combined_jm' takes planar scenarios only" in line and not (tmp_path / "o").exists()


def test_a_saved_spatial_run_is_rendered_in_3d(tmp_path):
    """MuJoCo's renderer (in a process of its own, as for a planar run) on a saved spatial run: frames of
    the spatial scene and the verdict; skipped where no GL context can be made."""
    from PIL import Image

    from spacecapture.plotting.render import render_saved

    simulate(_paper_3d(), "combined", duration=0.4).save(tmp_path / "run")
    path, reason = render_saved(tmp_path / "run", tmp_path / "capture.gif", fps=5, width=320, height=180)
    if reason:
        pytest.skip(f"no OpenGL context here: {reason}")
    with Image.open(path) as gif:
        assert gif.size == (320, 180) and gif.n_frames >= 3  # the run's frames, then the verdict (merged)
        drawn = np.asarray(gif.convert("RGB"))
    assert drawn.std() > 10  # the scene is drawn, not a blank frame


# --- momentum -------------------------------------------------------------------------------------------


class _ThrustersOff:
    """A spatial law with the base's thrusters and wheels off: its joint torques alone. ``independent``'s:
    its torques are the arm's own model's; combined's coupled torques assume the base's PD acceleration,
    which with no base wrench the arm's reaction opposes, and the run diverges within 10 ms."""

    def __init__(self) -> None:
        self.law = SPATIAL_STRATEGIES["independent"]()
        self.channels: dict = {}

    def reset(self, scenario, first) -> None:
        self.law.reset(scenario, first)

    def __call__(self, t, m) -> Command:
        return Command(np.zeros(6), self.law(t, m).joint_torques)


def _free_motion() -> SpatialScenario:
    data = _paper_3d().model_dump()
    data["initial"]["base_twist"] = [0.01, -0.02, 0.005, 0.002, -0.001, 0.03]
    data["initial"]["target"]["gap"] = 1.5  # no contact in 2 s
    return spatial_scenario_from_dict(data)


@pytest.mark.parametrize("strategy", ["none", "thrusters off"])
def test_momentum_is_conserved_in_free_motion_under_the_law(strategy):
    """2 s of free motion (the base moving and turning, the target 1.5 m away): with `none`, and with the
    independent law's joint torques and the base's thrusters off, the chaser's linear momentum and angular
    momentum about the world origin stay within 1e-9 relative of their start (measured: none 1.0e-14, the
    law's torques 5.1e-12) while the law swings the arm."""
    scn = _free_motion()
    controller = "none" if strategy == "none" else _ThrustersOff()
    result = simulate(scn, controller, duration=2.0)
    assert result.success and result["contact_force"].max() < 1e-12  # no contact: rounding alone
    momentum = spatial_momentum(result, scn).chaser
    drift = np.abs(momentum - momentum[0]).max(axis=0)
    relative = (
        drift[:3].max() / np.abs(momentum[0, :3]).max(),
        drift[3:].max() / np.abs(momentum[0, 3:]).max(),
    )
    assert max(relative) <= 1e-9, relative
    if strategy != "none":
        assert np.abs(result["tau"]).max() > 1.0 and np.abs(result["joint_rates"]).max() > 0.01


def test_the_energy_accounting_closes_in_free_motion_and_the_contact_only_dissipates():
    """The actuators' work and the dampers' dissipation against MuJoCo's mechanical energy: in free motion
    under combined (2 s, thrusters on, the arm swinging) the remainder, the contact's work, stays within
    1e-5 of the initial energy (measured 1.4e-6: the trapezoidal power's error); through the paper's impact
    (3 s) the contact dissipates (measured 0.054 J of the 1.66 J; the joint actuators absorb 1.47 J) and
    never gives more than that error (measured 3.4e-7 J)."""
    free = spatial_energy(simulate(_free_motion(), "combined", duration=2.0), _free_motion())
    assert np.abs(free.joint_work).max() > 0.01 and np.abs(free.base_work).max() > 0.1  # it worked
    assert np.abs(free.contact).max() <= 1e-5 * free.mechanical[0], np.abs(free.contact).max()
    capture = spatial_energy(simulate(_paper_3d(), "combined", duration=3.0), _paper_3d())
    assert capture.contact[-1] < -0.01 and capture.joint_work[-1] < -1.0
    assert capture.contact.max() <= 1e-5 * capture.mechanical[0], capture.contact.max()


def _oblique_target(physics_step: float = 1e-3) -> SpatialScenario:
    """The paper's chaser and a target tumbling at 2.7 deg/s about an oblique axis, turned off the plate's
    plane, approaching 3 deg out of it and 2 cm above the tool axis."""
    data = _paper_3d().model_dump()
    data["initial"]["target"].update(spin=[0.0175, 0.035, -0.026], attitude=[0.05, -0.03, 0.04],
                                     approach_elevation=0.05, vertical_offset=0.02)  # fmt: skip
    data["simulation"]["physics_step"] = physics_step
    return spatial_scenario_from_dict(data)


def test_a_target_tumbling_about_an_oblique_axis_is_captured_with_its_impulse_balance():
    """`combined` on a target tumbling about an oblique axis (3 s, through the impact): the run completes;
    up to the first contact (0.22 s) the base's external impulse equals the change of the whole scene's
    momentum to 1e-9 relative (measured 8.1e-12 linear, 4.8e-11 angular); through the contact it closes to
    1e-3 (measured 4.3e-5 linear, 2.2e-4 angular at the scenario's 1 ms step) and closer at half the step
    (2.5e-5, 1.3e-4): MuJoCo's RK4 through the soft contact does not conserve momentum exactly (the `none`
    strategy drifts by 1.1e-6 of the target's momentum through the same impact), the accounting does not
    drift."""
    scn = _oblique_target()
    result = simulate(scn, "combined", duration=3.0)
    assert result.success, result.message
    touched = np.flatnonzero(result["contact_force"] > 1e-6)  # above rounding
    assert touched.size and np.abs(result["target_angular_velocity"][0]).min() > 0.01  # oblique
    balance = spatial_momentum(result, scn)
    before, through = balance.errors(stop=touched[0]), balance.errors()
    assert max(before) <= 1e-9 and max(through) <= 1e-3, (before, through)
    half = _oblique_target(physics_step=5e-4)
    finer = spatial_momentum(simulate(half, "combined", duration=3.0), half).errors()
    assert finer[0] < through[0] and finer[1] < through[1], (through, finer)


# --- the planar capture embedded in 3-D, in closed loop ---------------------------------------------------


@pytest.fixture(scope="module")
def embedded_capture():
    """examples/spatial-paper.toml's combined capture and the planar paper scenario's, 20 s each (the
    stable state from 8 s: requirement (e) is met with 12 s), evaluated in 3-D and in the plane."""
    from spacecapture import evaluate
    from spacecapture.spatial_requirements import evaluate_spatial_result

    scn = _paper_3d()
    spatial = evaluate_spatial_result(simulate(scn, "combined", duration=20.0), scn)
    planar = evaluate(simulate(Scenario(), "combined", duration=20.0, progress=False), Scenario())
    return spatial, planar


@pytest.mark.slow  # a 20 s spatial capture in Python (15-30 s); the law's equality is the fast test above
def test_the_planar_capture_embedded_in_3d_gives_the_planar_verdicts(embedded_capture):
    """The same verdict on every requirement, both complete and stable. Their values are not the planar
    run's to 1e-6 (the next test): the law is (above, 1e-11 on the same states), the plant is not: MuJoCo's
    soft contact differs between the planar and the spatial scene (docs/spatial.md: 4.4e-6 in 10 s of
    passive capture), and the closed loop carries it on (measured at 20 s: base displacement 1.2e-4
    relative, base rotation 2.1e-6, stable time 1.3e-2 (8.144 s against 7.984 s), the worst values in
    the final window 4.2e-3 to 0.36 relative of values a hundredth to a millionth of their bounds)."""
    spatial, planar = embedded_capture
    assert spatial.status == planar.status == "completed"
    assert {k: c.passed for k, c in spatial.requirements.items()} == {
        k: c.passed for k, c in planar.requirements.items()
    }
    assert planar.all_passed and spatial.stable_since is not None


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True, reason="issue 30's goal, not met: the planar and spatial scenes' contact differ"
)
def test_the_planar_capture_embedded_in_3d_gives_the_planar_values_to_1e_6(embedded_capture):
    spatial, planar = embedded_capture
    for key, check in planar.requirements.items():
        assert spatial.requirements[key].value == pytest.approx(check.value, rel=1e-6), key


def test_the_momentum_balance_of_a_run_without_base_impulse_is_relative_to_the_momentum():
    """`none` gives the base no impulse: ``errors()`` is then relative to the scene's momentum of each kind
    (it was 0 / 0 or x / 0, nan or inf, for a momentum conserved to rounding; found running `none` on a
    scenario of the reviewer's own); a run whose base is driven keeps the impulse as its scale."""
    scn = _free_motion()
    balance = spatial_momentum(simulate(scn, "none", duration=0.2), scn)
    assert np.abs(balance.base_impulse).max() == 0.0
    errors = balance.errors()
    assert np.isfinite(errors).all() and max(errors) <= 1e-12, errors
    assert balance.errors(stop=1) == (0.0, 0.0)
