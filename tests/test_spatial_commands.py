"""``validate``, ``converge``, and ``run``'s and ``compare``'s figures and report.html on spatial scenarios
(issue 30, item 3; docs/spatial.md)."""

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


# --- run's and compare's figures and report.html --------------------------------------------------------


def _embedded(page: str) -> list[str]:
    """The figures a report embeds, by name (each image's alt text), in order."""
    import re

    return re.findall(r'<img alt="([^"]+)"', page)


def test_run_on_a_spatial_scenario_writes_a_figure_per_requirement_and_actuator_and_its_report(tmp_path):
    """1 s of examples/spatial-paper.toml: a figure for each requirement's quantity ((e) is the stable state
    shaded in them) and for each actuator, each embedded in report.html with the verdict table (each value
    as the evaluation has it), what the metadata records of the controller, and the momentum and energy
    accounts."""
    from spacecapture.plotting.spatial_capture import ACTUATOR_FIGURES, REQUIREMENT_FIGURES
    from spacecapture.requirements import REQUIREMENT, REQUIREMENT_KEYS
    from spacecapture.result import Result
    from spacecapture.spatial_momentum import spatial_energy, spatial_momentum

    out = tmp_path / "run"
    args = ["run", "--scenario", str(PAPER_3D), "--duration", "1", "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "figures and report.html in" in result.output and "not built" not in result.output
    assert {row[2] for row in REQUIREMENT_FIGURES} == set(REQUIREMENT_KEYS) - {"e_stable_time"}
    names = [row[0] for row in REQUIREMENT_FIGURES] + list(ACTUATOR_FIGURES)
    assert all((out / f"{name}.png").stat().st_size > 10_000 for name in names)
    page = (out / "report.html").read_text()
    assert _embedded(page) == [*names, "energy_combined"]  # the accounting's figure last
    evaluation = json.loads((out / "evaluation.json").read_text())
    assert not evaluation["all_passed"] and not evaluation["requirements"]["e_stable_time"]["passed"]  # 1 s
    assert '<td>all passed</td><td></td><td><span class="fail">no</span> (completed)</td>' in page
    for key, item in evaluation["requirements"].items():
        assert f"<td>{REQUIREMENT[key].display(item['value'])} <span class=" in page
    assert "<h2>Design settings and plan</h2>" in page and "<td>controller_model</td><td>engine</td>" in page
    assert "largest base torque applied about any one of the base&#x27;s axes" in page
    saved = Result.load(out)
    linear, angular = spatial_momentum(saved).errors()
    assert f"<tr><td>combined</td><td>{linear:.3g}</td><td>{angular:.3g}</td></tr>" in page
    contact = spatial_energy(saved).contact[-1]
    assert contact < -0.01 and f"<td>{contact:.4f}</td>" in page  # the impact dissipates


def test_compare_on_a_spatial_scenario_overlays_each_strategy_and_tabulates_them(tmp_path, monkeypatch):
    """Two strategies for 0.5 s: each result in its folder, every figure with a curve of each strategy
    (the legends read as drawn), the report's table a column for each."""
    import spacecapture.plotting.spatial_capture as figures

    count = len(figures.REQUIREMENT_FIGURES) + len(figures.ACTUATOR_FIGURES)
    drawn = {}
    save = figures.save

    def legends(fig, path):
        drawn[path.stem] = {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts}
        return save(fig, path)

    monkeypatch.setattr(figures, "save", legends)
    out = tmp_path / "cmp"
    args = ["compare", "--scenario", str(PAPER_3D), "--strategies", "combined,fixed_base", "--out", str(out)]
    result = CliRunner().invoke(app, [*args, "--duration", "0.5"])
    assert result.exit_code == 0, result.output
    assert (out / "combined" / "metadata.json").is_file() and (out / "fixed_base" / "metadata.json").is_file()
    assert set(json.loads((out / "comparison.json").read_text())) == {"combined", "fixed_base"}
    assert len(drawn) == count
    for name, texts in drawn.items():
        for strategy in ("combined", "fixed_base"):
            assert any(text.startswith(strategy) for text in texts), (name, strategy, texts)
    page = (out / "report.html").read_text()
    assert "<th>threshold</th><th>combined</th><th>fixed_base</th></tr>" in page
    assert len(_embedded(page)) == count + 2  # and each strategy's energy accounting
    assert (out / "energy_combined.png").is_file() and (out / "energy_fixed_base.png").is_file()


def test_a_spatial_runs_report_shows_its_design_rules_settings_each_with_its_rule(tmp_path):
    """allocated on examples/spatial-7dof-realistic.toml (0.05 s): every setting its metadata records, with
    the rule that gave it, and the allocation's counts, in the report."""
    import html

    from spacecapture import simulate
    from spacecapture.outputs import write_run
    from spacecapture.spatial_requirements import evaluate_spatial_result

    scenario = load_any_scenario(ROOT / "examples" / "spatial-7dof-realistic.toml")
    result = simulate(scenario, "allocated", duration=0.05, progress=False)
    write_run(tmp_path, scenario, "allocated", result, evaluate_spatial_result(result, scenario))
    page = (tmp_path / "report.html").read_text()
    design = result.metadata["design"]
    assert set(design["settings"]) >= {"base_kp", "base_kd", "eps"}
    for key in design["settings"]:
        assert f"<td>setting {key}</td>" in page and f"<td>{html.escape(design['rules'][key])}</td>" in page
    assert "<td>allocation relaxed</td>" in page and "<td>allocation fallback</td>" in page


def test_a_spatial_runs_base_wrench_in_the_base_axes_by_hand():
    """The base turned 90 deg about z: a world force along +x is along the base's -y; the torque is logged
    in the base's axes already; what the figures and the metrics (peak per axis) read."""
    import numpy as np

    from spacecapture.spatial_requirements import base_axes_wrench

    half = np.sqrt(0.5)
    run = {
        "base_quaternion": np.array([[1.0, 0, 0, 0], [half, 0, 0, half]]),
        "base_wrench": np.array([[1.0, 2, 3, 4, 5, 6], [1.0, 0, 0, 0, 0, 7]]),
    }
    local = base_axes_wrench(run)  # type: ignore[arg-type]
    assert local[0] == pytest.approx([1, 2, 3, 4, 5, 6], abs=1e-15)
    assert local[1] == pytest.approx([0, -1, 0, 0, 0, 7], abs=1e-15)


# --- tune -----------------------------------------------------------------------------------------------


def test_tune_on_a_spatial_scenario_scores_each_trial_on_the_spatial_runs_of_its_parameters(tmp_path):
    """Two trials of the axial spring's stiffness on examples/spatial-paper.toml (0.6 s: the impact at about
    0.33 s): each trial's score is :func:`~spacecapture.tune.score` of the spatial runs of its value built
    by hand (simulate, the spatial evaluation), the two differ, and best.toml loads as that spatial
    scenario."""
    from spacecapture import simulate
    from spacecapture.spatial_requirements import evaluate_spatial_result
    from spacecapture.tune import load_tune, run_tune, score

    file = tmp_path / "tune.toml"
    file.write_text(f'[tune]\nstrategy = "combined"\ntrials = 2\nseed = 3\nduration = 0.6\nscenario = '
                    f'"{PAPER_3D}"\n[[parameter]]\nkey = "chaser.end_effector.axial_spring.stiffness"\n'
                    'low = "200 N/m"\nhigh = "2000 N/m"\nlog = true\n')  # fmt: skip
    summary = run_tune(load_tune(file), tmp_path / "o", workers=1)
    key = "chaser.end_effector.axial_spring.stiffness"
    base = load_any_scenario(PAPER_3D)
    scores = []
    for trial in summary["trials"]:
        ee = base.chaser.end_effector
        spring = ee.axial_spring.model_copy(update={"stiffness": trial["params"][key]})
        ee = ee.model_copy(update={"axial_spring": spring})
        chaser = base.chaser.model_copy(update={"end_effector": ee})
        scenario = base.model_copy(update={"chaser": chaser})
        evaluation = evaluate_spatial_result(simulate(scenario, "combined", duration=0.6, progress=False))
        row = {"all_passed": evaluation.all_passed, "status": evaluation.status}
        for name, item in evaluation.requirements.items():
            row[f"{name}:value"], row[f"{name}:margin"] = item.value, item.margin
        scores.append(score([row]))
        assert trial["score"] == pytest.approx(scores[-1], rel=1e-12), trial
    assert scores[0] != scores[1]
    best = load_any_scenario(tmp_path / "o" / "best.toml")
    assert best.chaser.end_effector.axial_spring.stiffness == summary["best"]["params"][key]
    assert (tmp_path / "o" / "report.html").is_file()
