"""``spacecapture scenario init``: a first scenario that runs as it is for any number of links, in the units
a person reads; and a scenario's mistakes reported all at once."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from spacecapture import ScenarioError, load_scenario
from spacecapture.cli import app
from spacecapture.scenario.schema import default_arm_angles, default_joint_limits
from spacecapture.scenario.template import MAX_TEMPLATE_LINKS, scenario_template

runner = CliRunner()


def _leaves(data, prefix=""):
    """Every number of a scenario's dump, by its key."""
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _leaves(value, f"{prefix}.{key}")
    elif isinstance(data, list | tuple):
        for i, value in enumerate(data):
            yield from _leaves(value, f"{prefix}[{i}]")
    else:
        yield prefix, data


def _init(tmp_path, links: int):
    path = tmp_path / f"mine-{links}.toml"
    result = runner.invoke(app, ["scenario", "init", "--links", str(links), str(path)])
    assert result.exit_code == 0, result.output
    return path


def test_init_for_three_links_is_the_papers_scenario_in_readable_units(tmp_path):
    path = _init(tmp_path, 3)
    text = path.read_text()
    for written in ('"1.4 deg/s"', '"5000 N/m"', '"1000 N*m/rad"', '"0.17 m/s"', '"0.5 N*m/deg"', '"2 cm"'):
        assert written in text
    assert "0.0244" not in text and "13.73" not in text  # no rad/s nor acceleration gains
    lines = text.splitlines()
    headers = [i for i, line in enumerate(lines) if line.startswith("[")]
    for section in ("chaser", "target", "initial", "contact", "simulation", "control", "requirements"):
        first = next(i for i in headers if lines[i].strip("[]").split(".")[0] == section)
        assert lines[first - 1].startswith("# "), section  # a comment on each section, above its first table
    mine, paper = dict(_leaves(load_scenario(path).model_dump())), dict(_leaves(load_scenario().model_dump()))
    assert mine.keys() == paper.keys()
    for key, value in paper.items():  # equal to rounding of the unit conversion
        if isinstance(value, float):
            assert mine[key] == pytest.approx(value, rel=1e-12, abs=0), key
        else:
            assert mine[key] == value, key
    again = runner.invoke(app, ["scenario", "init", str(path)])
    assert again.exit_code == 2 and "exists" in again.output


# five and more links run in the whole suite (their controllers' model the engine's: control.model "auto"
# derives the symbolic one up to 4 links), eight through the whole capture below
@pytest.mark.parametrize("links", [1, 2, 3, 4, *(pytest.param(n, marks=pytest.mark.slow) for n in (5, 6, 7))])
def test_init_runs_as_it_is_for_any_number_of_links(tmp_path, links):
    path = _init(tmp_path, links)
    scenario = load_scenario(path)
    assert scenario.chaser.n_links == links
    assert scenario.initial.arm_angles == pytest.approx(default_arm_angles(links))
    assert scenario.control.joint_angle_limits == default_joint_limits(links)
    assert len(scenario.validation.joint_torques) == links
    reach = sum(link.length for link in scenario.chaser.links)
    mass = sum(link.mass for link in scenario.chaser.links)
    assert reach == pytest.approx(3.075, rel=1e-3) and mass == pytest.approx(51.55, rel=1e-3)
    out = tmp_path / "out"
    argv = ["run", "--scenario", str(path), "--duration", "0.6", "--no-figures", "--no-animation"]
    result = runner.invoke(app, [*argv, "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output  # completed: the target has touched the plate by 0.29 s
    evaluation = json.loads((out / "evaluation.json").read_text())
    assert evaluation["status"] == "completed"
    assert evaluation["metrics"]["peak_contact_force"] > 1.0  # the impact happened


@pytest.mark.slow
def test_init_with_eight_links_runs_the_whole_capture(tmp_path):
    """The longest chain init writes, through the 40 s capture (about 13 s here once derived): it completes
    and the combined strategy captures."""
    path = _init(tmp_path, 8)
    out = tmp_path / "out"
    result = runner.invoke(
        app, ["run", "--scenario", str(path), "--no-figures", "--no-animation", "--out", str(out), "--quiet"]
    )
    assert result.exit_code == 0, result.output
    evaluation = json.loads((out / "evaluation.json").read_text())
    assert evaluation["status"] == "completed"
    assert all(r["passed"] for r in evaluation["requirements"].values())


def test_init_refuses_a_number_of_links_it_cannot_write(tmp_path):
    for links in (0, MAX_TEMPLATE_LINKS + 1):
        result = runner.invoke(app, ["scenario", "init", "--links", str(links), str(tmp_path / "x.toml")])
        assert result.exit_code == 2
        assert f"--links = {links}" in result.output and not (tmp_path / "x.toml").exists()
    with pytest.raises(ValueError, match="1 to 8"):
        scenario_template(0)


def test_a_scenarios_mistakes_all_at_once(tmp_path):
    """A file with the per-link keys of a three-link arm and four links: every mistake in one message."""
    text = _init(tmp_path, 4).read_text() + (
        '\n[initial]\narm_angles = ["30 deg", "-60 deg", "30 deg"]\n'
        "[validation]\njoint_torques = [-0.3, 2.3, 1.2]\n"
    )
    text = text.replace("[control]\n", "[control]\njoint_angle_limits = [[-1, 1], [-1, 1], [-1, 1]]\n")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    lines = str(caught.value).splitlines()
    assert len(lines) == 3, lines
    for key in ("initial.arm_angles", "control.joint_angle_limits", "validation.joint_torques"):
        assert sum(key in line and line.startswith(str(path)) for line in lines) == 1, key
