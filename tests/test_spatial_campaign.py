"""Campaigns of spatial scenarios (issue 30, item 3): a spatial base scenario's keys varied and drawn (a
vector key as a list, component by component), rows with the planar rows' requirement columns, each equal
to the same scenario run by ``simulate`` and judged by ``spacecapture.evaluate``; a strategy not built in
3-D refused on load."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from spacecapture import ScenarioError, evaluate, simulate
from spacecapture.campaign import load_campaign, run_specs
from spacecapture.cli import app
from spacecapture.feasibility import feasibility
from spacecapture.requirements import REQUIREMENT_KEYS
from spacecapture.scenario.files import spatial_scenario_from_dict

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER_3D = EXAMPLES / "spatial-paper.toml"
DEG = math.pi / 180

# two spin vectors (a grid of 3-vectors) x one draw of the friction and of the approach's elevation, two
# strategies: 4 runs of 2 s (contact from about 0.3 s)
CAMPAIGN = f"""
[campaign]
scenario = "{PAPER_3D}"
strategies = ["combined", "fixed_base"]
seed = 5
samples = 1
duration = 2

[[vary]]
key = "initial.target.spin"
values = [[0, 0, "1.4 deg/s"], ["1 deg/s", "1.5 deg/s", "-1 deg/s"]]

[[vary]]
key = "contact.friction"
distribution = "uniform"
low = 0.2
high = 0.6

[[vary]]
key = "initial.target.approach_elevation"
distribution = "uniform"
low = "-3 deg"
high = "3 deg"
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "campaign.toml"
    path.write_text(text)
    return path


def _by_hand(row: dict) -> dict:
    """The row's scenario built without the campaign's code: the example file's data, the row's SI values
    written into it by hand."""
    data = copy.deepcopy(tomllib.loads(PAPER_3D.read_text()))
    target = data.setdefault("initial", {}).setdefault("target", {})
    target["spin"] = [row[f"value:initial.target.spin[{i}]"] for i in range(3)]
    target["approach_elevation"] = row["value:initial.target.approach_elevation"]
    data.setdefault("contact", {})["friction"] = row["value:contact.friction"]
    return data


def test_a_spatial_campaign_runs_and_its_rows_are_simulate_and_evaluate(tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["campaign", str(_write(tmp_path, CAMPAIGN)), "--out", str(out),
                                      "--workers", "1", "--json"])  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    import pandas as pd

    table = pd.read_parquet(out / "campaign.parquet")
    assert len(table) == summary["runs"] == 4 and (table["status"] == "completed").all()
    # the planar rows' columns: the five requirements by the same names, the bound's feasible and min_time
    for name in REQUIREMENT_KEYS:
        assert {f"{name}:value", f"{name}:margin", f"{name}:passed"} <= set(table.columns)
    # 2 s leave no room for (e)'s 10 s: every scenario impossible by the bound, none captured, sorted so
    assert not table["feasible"].any() and "not_drawn" not in summary
    assert (
        summary["feasible"]["infeasible_scenarios"] == 2
        and summary["feasible"]["passed_although_infeasible"] == 0
    )
    for strategy in ("combined", "fixed_base"):
        o = summary["outcomes"][strategy]
        assert (o["scenarios"], o["captured"], o["impossible"], o["unexplained"]) == (2, 0, 2, 0)
    assert "impossible by the bound" in (out / "report.html").read_text()
    assert Path(summary["success_map"]).stat().st_size > 5_000 and Path(summary["margins"]).exists()
    # the spin vectors as given (units converted), one column per component
    spins = sorted({tuple(r) for r in table[[f"value:initial.target.spin[{i}]" for i in range(3)]].values})
    np.testing.assert_allclose(spins, [(0, 0, 1.4 * DEG), (DEG, 1.5 * DEG, -DEG)], rtol=1e-15, atol=0)
    for _, series in table.iterrows():
        row = series.to_dict()
        scenario = spatial_scenario_from_dict(_by_hand(row))
        run = simulate(scenario, row["strategy"], duration=2.0, progress=False)
        mine = evaluate(run, scenario)
        assert row["all_passed"] == mine.all_passed
        for name, check in mine.requirements.items():
            assert row[f"{name}:value"] == check.value, (row["index"], name)
            assert row[f"{name}:margin"] == check.margin and row[f"{name}:passed"] == check.passed
        assert row["metric:peak_contact_force"] > 0  # the plate met the target
        bound = feasibility(scenario, 2.0)
        assert row["min_time"] == bound["min_time"] and row["feasible"] == bound["feasible"]


def test_a_strategy_the_spatial_law_has_not_is_refused_on_load_in_one_line(tmp_path):
    text = CAMPAIGN.replace('["combined", "fixed_base"]', '["combined", "combined_jm"]')
    with pytest.raises(ScenarioError) as caught:
        load_campaign(_write(tmp_path, text))
    (line,) = str(caught.value).splitlines()
    assert "campaign.strategies" in line and "'combined_jm'" in line
    assert "none, combined, independent, fixed_base, allocated" in line  # what the spatial law has
    result = CliRunner().invoke(
        app, ["campaign", str(tmp_path / "campaign.toml"), "--out", str(tmp_path / "o")]
    )
    assert result.exit_code == 2 and not (tmp_path / "o").exists()


def test_a_vector_key_is_drawn_and_ranged_component_by_component(tmp_path):
    text = f"""
[campaign]
scenario = "{PAPER_3D}"
samples = 50
seed = 1

[[vary]]
key = "initial.target.spin"
distribution = "uniform"
low = ["-2 deg/s", "1 deg/s", 0]
high = ["2 deg/s", "3 deg/s", 0]

[[vary]]
key = "initial.target.lateral_offset"
start = -0.1
stop = 0.1
num = 2
"""
    specs = run_specs(load_campaign(_write(tmp_path, text)))
    assert len(specs) == 100
    spin = np.array([[s.values[f"initial.target.spin[{i}]"] for i in range(3)] for s in specs])
    assert (spin[:, 0] >= -2 * DEG).all() and (spin[:, 0] <= 2 * DEG).all() and np.ptp(spin[:, 0]) > 2 * DEG
    assert (spin[:, 1] >= 1 * DEG).all() and (spin[:, 1] <= 3 * DEG).all() and (spin[:, 2] == 0).all()
    ranged = text.replace('distribution = "uniform"\nlow', "num = 3\nstart").replace("high =", "stop =")
    ranged = ranged.replace("samples = 50", "samples = 0")
    specs = run_specs(load_campaign(_write(tmp_path, ranged)))
    middle = [specs[2].values[f"initial.target.spin[{i}]"] for i in range(3)]
    assert middle == pytest.approx([0.0, 2 * DEG, 0.0], abs=1e-15)


@pytest.mark.parametrize(
    ("vary", "fragment"),
    [
        ('key = "initial.target.spin"\nvalues = [[0, 1]]', "2 values; the chaser is spatial"),
        ('key = "initial.target.spin"\nvalues = [0.1]', "one value, the planar form"),
        (
            'key = "contact.friction"\nvalues = [[0.1, 0.2]]',
            "contact.friction = [0.1, 0.2]: expected a number",
        ),
        ('key = "initial.target.spin"\nstart = [0, 0, 0]\nstop = [1, 1]\nnum = 2', "2 values"),
        (
            'key = "initial.target.spin"\ndistribution = "uniform"\nlow = [0, 0, 0]\nhigh = [0.1, 0.1, -1]',
            "low = [0, 0, 0] is above high",
        ),
        ('key = "chaser.dimension"\nvalues = ["planar"]', "its base scenario's chaser.dimension"),
    ],
)
def test_bad_spatial_vary_tables_are_one_line(tmp_path, vary, fragment):
    text = f'[campaign]\nscenario = "{PAPER_3D}"\nsamples = 1\n[[vary]]\n{vary}\n'
    with pytest.raises(ScenarioError) as caught:
        load_campaign(_write(tmp_path, text))
    (line,) = str(caught.value).splitlines()
    assert fragment in line, line


def test_a_variant_that_changes_the_dimension_is_refused(tmp_path):
    text = (f'[campaign]\nscenario = "{PAPER_3D}"\nstrategies = ["flat"]\n[campaign.variants.flat]\n'
            'strategy = "combined"\nscenario = { chaser = { dimension = "planar" } }\n')  # fmt: skip
    with pytest.raises(
        ScenarioError, match=r"chaser.dimension = 'planar', and the base scenario's is 'spatial'"
    ):
        load_campaign(_write(tmp_path, text))


def test_the_spatial_campaign_example_loads_with_its_200_scenarios():
    campaign = load_campaign(EXAMPLES / "spatial-campaign.toml")
    specs = run_specs(campaign)
    assert campaign.dimension == "spatial" and len(campaign.base["chaser"]["links"]) == 7
    assert len({s.scenario for s in specs}) >= 200
    assert campaign.campaign.strategies == ["combined", "fixed_base", "allocated_real"]
    real = campaign.campaign.variants["allocated_real"]  # allocated on the realistic actuators
    assert real.strategy == "allocated" and real.scenario["chaser"]["actuators"]["base_force"] == "22 N"
    keys = {k.split("[")[0] for k in specs[0].values}
    drawn = ("spin", "approach_elevation", "vertical_offset", "lateral_offset", "approach_angle")
    target = {f"initial.target.{k}" for k in drawn}
    assert keys == target | {"contact.friction"}
