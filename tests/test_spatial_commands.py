"""``validate`` and ``converge`` on spatial scenarios (issue 30, item 3; docs/spatial.md)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from spacecapture.cli import app
from spacecapture.errors import ScenarioError
from spacecapture.scenario.files import load_any_scenario, spatial_scenario_from_dict
from spacecapture.spatial_validation import spatial_coordinate_names, validate_spatial_model

ROOT = Path(__file__).resolve().parents[1]
PAPER_3D = ROOT / "examples" / "spatial-paper.toml"
SEVEN = ROOT / "examples" / "spatial-7dof.toml"


def _with_step(scenario, step: float):
    return scenario.model_copy(
        update={"simulation": scenario.simulation.model_copy(update={"physics_step": step})}
    )


def test_the_spatial_model_gives_the_engines_accelerations_and_rk4_converges_at_fourth_order():
    """The 7-DOF arm (joints about oblique axes, all six base coordinates moving): the law's model's
    accelerations at the engine's states within 1e-10 of the engine's, every coordinate; the model integrated
    on its own against RK4 at 1 and 0.5 ms over 1 s: the error shrinks 16 times (measured 16.07), RK4's
    fourth order, so what it measures is the engine's integration."""
    scenario = load_any_scenario(SEVEN)
    coarse = validate_spatial_model(_with_step(scenario, 1e-3), duration=1.0)
    fine = validate_spatial_model(_with_step(scenario, 5e-4), duration=1.0)
    assert coarse.coordinate_names == spatial_coordinate_names(7) and coarse.joint_torques == (
        -0.3, 2.3, 1.2, -0.3, 2.3, 1.2, -0.3)  # fmt: skip
    for run in (coarse, fine):
        assert max(run.statewise_max_rel_error.values()) < 1e-10
        assert min(abs(run.qdd_engine).max(axis=0)) > 1e-3  # every coordinate moves: nothing checked at 0
    ratio = max(coarse.trajectory_max_abs_error.values()) / max(fine.trajectory_max_abs_error.values())
    assert 12 < ratio < 20, ratio


def test_a_users_arm_attached_to_the_scene_is_the_chaser_only_models_arm():
    """examples/spatial-arm.toml (chaser.arm, attached with MjSpec.attach in both models): the law's model
    gives the engine's accelerations, its four joints with the default torques -0.3, 2.3, 1.2, -0.3 N*m."""
    run = validate_spatial_model(load_any_scenario(ROOT / "examples" / "spatial-arm.toml"), duration=0.5)
    assert run.joint_torques == (-0.3, 2.3, 1.2, -0.3)
    assert max(run.statewise_max_rel_error.values()) < 1e-10
    assert max(run.trajectory_max_abs_error.values()) < 1e-9


def test_a_spatial_scenarios_validation_section_and_its_default_torques():
    scenario = spatial_scenario_from_dict({"chaser": {"dimension": "spatial"}, "validation": {
        "joint_torques": ["1 N*m", 0, -1], "duration": 2}})  # fmt: skip
    assert scenario.validation.joint_torques == (1.0, 0.0, -1.0) and scenario.validation.duration == 2
    assert load_any_scenario(PAPER_3D).validation.joint_torques == (-0.3, 2.3, 1.2)


def test_validate_on_a_spatial_scenario_writes_its_summary_and_figures(tmp_path):
    out = tmp_path / "v"
    result = CliRunner().invoke(app, ["validate", "--scenario", str(PAPER_3D), "--duration", "0.2", "--out",
                                      str(out), "--json"])  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert set(summary["statewise_max_rel_error"]) == set(spatial_coordinate_names(3))
    assert max(summary["statewise_max_rel_error"].values()) < 1e-10
    assert max(summary["trajectory_max_abs_error"].values()) < 1e-9
    assert json.loads((out / "validation.json").read_text())["duration"] == pytest.approx(0.2)
    assert all(Path(p).is_file() for p in summary["figures"].values()) and len(summary["figures"]) == 4


def test_validate_refuses_wrong_torques_on_a_spatial_scenario_in_one_line(tmp_path):
    result = CliRunner().invoke(app, ["validate", "--scenario", str(PAPER_3D), "--torques", "1,2", "--out",
                                      str(tmp_path / "v")])  # fmt: skip
    assert result.exit_code == 2, result.output
    (line,) = result.output.strip().splitlines()
    assert line == "error: joint_torques = [1.0, 2.0]: 2 values for 3 links; give one per link"


def test_a_contact_during_the_spatial_validation_is_refused(monkeypatch):
    """The target put at the contact face (not out of reach): the engine's contact, which the model knows
    nothing of, refused in one line rather than compared."""
    import spacecapture.spatial_validation as module

    monkeypatch.setattr(module, "OUT_OF_REACH", (0.0, 0.0))
    with pytest.raises(ScenarioError, match=r"the plate touches the target at t = 0.0000 s, where the model"):
        validate_spatial_model(load_any_scenario(PAPER_3D), duration=0.01)


def test_converge_on_a_spatial_scenario_runs_the_spatial_loop(tmp_path):
    """Two settings of 1 s of examples/spatial-paper.toml: each run's values and verdicts are those of
    ``simulate`` and the spatial evaluation of the same setting built by hand; the balance is the spatial
    momentum's; the reference is the finer RK4 run."""
    from spacecapture import simulate
    from spacecapture.spatial_momentum import spatial_momentum
    from spacecapture.spatial_requirements import evaluate_spatial_result

    out = tmp_path / "c"
    args = ["--duration", "1", "--steps", "0.001,0.0005", "--integrators", "RK4", "--out", str(out), "--json"]
    result = CliRunner().invoke(app, ["converge", "--scenario", str(PAPER_3D), *args])
    assert result.exit_code == 0, result.output
    study = json.loads(result.output)
    assert study["reference"] == {"integrator": "RK4", "step": 0.0005} and len(study["runs"]) == 2
    assert (out / "convergence.png").is_file()
    coarse = next(run for run in study["runs"] if run["step"] == 0.001)
    by_hand = simulate(load_any_scenario(PAPER_3D), "combined", duration=1.0, progress=False)
    evaluation = evaluate_spatial_result(by_hand)
    assert by_hand.metadata["dimension"] == "spatial"
    assert coarse["values"] == {key: item.value for key, item in evaluation.requirements.items()}
    assert coarse["passed"] == {key: item.passed for key, item in evaluation.requirements.items()}
    assert coarse["peak_contact_force"] == evaluation.metrics["peak_contact_force"] > 1.0  # the impact in 1 s
    assert coarse["impulse_balance_error"] == max(spatial_momentum(by_hand).errors()) < 1e-4


def test_converge_refuses_a_strategy_not_built_in_3d_before_its_folder(tmp_path):
    result = CliRunner().invoke(app, ["converge", "--scenario", str(PAPER_3D), "--strategy", "combined_jm",
                                      "--out", str(tmp_path / "c")])  # fmt: skip
    assert result.exit_code == 2, result.output
    (line,) = result.output.strip().splitlines()
    assert line.startswith("error: the spatial law is built for none, combined") and "'combined_jm'" in line
    assert not (tmp_path / "c").exists()
