"""``spacecapture tune``: a tune file's validation, the objective's ranking, determinism by seed on one
worker, resume (keeps every trial, refuses a changed file), and a best fragment a scenario loads."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from spacecapture import ScenarioError, load_scenario
from spacecapture.cli import app
from spacecapture.tune import load_tune, run_tune, score

TUNE = """
[tune]
strategy = "combined"
trials = {trials}
seed = {seed}
duration = 0.3

[[parameter]]
key = "control.joint_kp"
low = 25
high = 400
log = true

[[parameter]]
key = "control.ik_gain"
low = "5 1/s"
high = 40

[[vary]]
key = "initial.target.spin"
values = ["0 deg/s", "2 deg/s"]

[[validate]]
key = "initial.target.lateral_offset"
values = ["1 cm", "3 cm"]
"""


def _write(tmp_path, trials=3, seed=1, name="t.toml", text=None):
    path = tmp_path / name
    path.write_text(text or TUNE.format(trials=trials, seed=seed))
    return path


def _row(passed: bool, margin: float, status: str = "completed") -> dict:
    row = {"all_passed": passed, "status": status}
    for key in ("a_distance", "b_velocity", "b_angular_velocity", "c_base_position", "c_base_attitude",
                "d_contact_force", "e_stable_time"):  # fmt: skip
        row[f"{key}:value"], row[f"{key}:margin"] = 1.0 - margin, margin  # threshold 1 for the max ones
    row["e_stable_time:value"] = 1.0 + margin
    return row


def test_the_objective_ranks_passes_first_then_margins_and_a_diverged_run_last():
    best = score([_row(True, 0.5), _row(True, 0.1)])
    second = score([_row(True, 0.9), _row(False, -0.1)])
    third = score([_row(False, -0.05), _row(False, -0.1)])
    worst = score([_row(False, 0.0, "diverged"), _row(False, 0.0, "diverged")])
    assert best > second > third > worst
    assert int(best) == 2 and int(second) == 1 and worst == 0.0
    assert score([_row(True, 0.9), _row(True, 0.9)]) - best < 1  # margins never outweigh one more pass


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("control.joint_kp", "control.nope"), "nope"),
        (("low = 25", "low = 500"), "must be below high"),
        (('strategy = "combined"', 'strategy = "nope"'), "unknown"),
        (("trials = 3", "trials = 0"), "trials"),
    ],
)
def test_a_bad_tune_file_is_one_line_and_exit_2(tmp_path, change, message):
    path = _write(tmp_path, text=TUNE.format(trials=3, seed=1).replace(*change))
    with pytest.raises(ScenarioError, match=message):
        load_tune(path)
    out = CliRunner().invoke(app, ["tune", str(path), "--out", str(tmp_path / "o")])
    assert out.exit_code == 2 and message in out.output and "Traceback" not in out.output


@pytest.mark.slow
def test_a_seeded_study_is_the_same_twice_resumes_to_its_trials_and_refuses_a_changed_file(tmp_path):
    first = run_tune(load_tune(_write(tmp_path, trials=2)), tmp_path / "a", workers=1)
    again = run_tune(load_tune(_write(tmp_path, trials=2)), tmp_path / "b", workers=1)
    params = [t["params"] for t in first["trials"]]
    assert params == [t["params"] for t in again["trials"]] and len(params) == 2
    resumed = run_tune(load_tune(_write(tmp_path, trials=3)), tmp_path / "a", workers=1, resume=True)
    assert [t["params"] for t in resumed["trials"]][:2] == params and len(resumed["trials"]) == 3
    with pytest.raises(ScenarioError, match="differs"):
        run_tune(load_tune(_write(tmp_path, trials=4, seed=2)), tmp_path / "a", workers=1, resume=True)
    with pytest.raises(ScenarioError, match="holds a study already"):
        run_tune(load_tune(_write(tmp_path, trials=3)), tmp_path / "a", workers=1)
    # the best parameters as a scenario fragment that loads, and the study written out
    best = load_scenario(tmp_path / "a" / "best.toml")
    assert best.control.joint_kp == pytest.approx(resumed["best"]["params"]["control.joint_kp"])
    study = json.loads((tmp_path / "a" / "study.json").read_text())
    assert len(study["trials"]) == 3 and study["validation"]["scenarios"] == 2
    page = (tmp_path / "a" / "report.html").read_text()
    assert page.count("Held-out") == 1
    # what was tuned, on which scenarios
    tuned = page.split("<h2>What was tuned</h2>")[1].split("<h2>")[0]
    assert "<b>combined</b>" in tuned and "3 trials" in tuned and "0.3 s" in tuned
    assert "control.joint_kp" in tuned and "control.ik_gain" in tuned and "5 1/s" in tuned
    assert "2 scenarios: <code>initial.target.spin</code> 0 deg/s, 2 deg/s" in tuned
    assert "<code>initial.target.lateral_offset</code> 1 cm, 3 cm" in tuned
