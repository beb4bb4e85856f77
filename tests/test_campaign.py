"""Robustness campaigns on dask.distributed: rows, resume, determinism, failures as rows."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest
from typer.testing import CliRunner

from spacecapture import ScenarioError
from spacecapture.campaign import load_campaign, load_rows, run_campaign, run_specs, summarize
from spacecapture.cli import app

CAMPAIGN = """
[campaign]
strategies = ["combined", "none"]
seed = 11
samples = 2
duration = 0.6

[[vary]]
key = "initial.target.speed"
values = ["10 cm/s", 0.2]

[[vary]]
key = "target.mass"
distribution = "normal"
mean = 115
std = "10 kg"
low = 95
"""


def _write(tmp_path, text: str, name: str = "campaign.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _comparable(table: pd.DataFrame) -> pd.DataFrame:
    return table.drop(columns=["wall_time_s"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp("campaign")
    campaign = load_campaign(_write(folder, CAMPAIGN))
    table = run_campaign(campaign, folder / "out", workers=2, progress=False)
    return campaign, folder, table


def test_specs_are_the_grid_times_the_draws_times_the_strategies(small):
    campaign, _folder, _table = small
    specs = run_specs(campaign)
    assert len(specs) == 2 * 2 * 2
    assert [s.index for s in specs] == list(range(8))
    speeds = sorted({s.values["initial.target.speed"] for s in specs})
    assert speeds == [pytest.approx(0.1), pytest.approx(0.2)]
    masses = {s.values["target.mass"] for s in specs}
    assert len(masses) == 2 and all(m >= 95 for m in masses)
    assert run_specs(load_campaign(_write(_folder_of(small), CAMPAIGN, "again.toml"))) == specs


def _folder_of(small):
    return small[1]


def test_small_campaign_on_a_two_worker_cluster(small):
    _campaign, folder, table = small
    assert len(table) == 8 and list(table["index"]) == list(range(8))
    assert set(table["status"]) == {"completed"}
    for name in ("a_distance", "e_stable_time"):
        assert f"{name}:value" in table and f"{name}:passed" in table
    assert (folder / "out" / "campaign.parquet").exists()
    stored = pd.read_parquet(folder / "out" / "campaign.parquet")
    assert _comparable(stored).equals(_comparable(table))


def test_same_file_and_seed_same_rows(small, tmp_path):
    campaign, _folder, table = small
    again = run_campaign(campaign, tmp_path / "again", workers=1, progress=False)
    assert _comparable(again).equals(_comparable(table))


def test_interrupted_campaign_resumes_to_identical_rows(small, tmp_path):
    campaign, _folder, table = small
    out = tmp_path / "interrupted"
    partial = run_campaign(campaign, out, workers=2, progress=False, limit=3)
    assert len(partial) == 3 and not (out / "campaign.parquet").exists()
    with pytest.raises(ScenarioError, match="pass --resume"):
        run_campaign(campaign, out, workers=2, progress=False)
    resumed = run_campaign(campaign, out, workers=2, progress=False, resume=True)
    assert _comparable(resumed).equals(_comparable(table))  # no row lost, none twice
    assert len(list((out / "rows").glob("*.parquet"))) == 8
    assert _comparable(load_rows(out)).equals(_comparable(table))


def test_a_failing_run_is_a_row(tmp_path):
    text = """
[campaign]
strategies = ["combined"]
duration = 0.2
[[vary]]
key = "initial.target.attitude"
values = [0.0, "10 deg"]
[[vary]]
key = "initial.target.gap"
values = [0.01]
"""
    table = run_campaign(load_campaign(_write(tmp_path, text)), tmp_path / "out", workers=1, progress=False)
    assert len(table) == 2
    ok, bad = table.iloc[0], table.iloc[1]
    assert ok["status"] == "completed"
    assert bad["status"] == "error" and "inside the plate" in bad["message"] and not bad["all_passed"]
    assert math.isnan(bad["a_distance:value"])


def test_summary_rates_and_worst_cases(small):
    campaign, folder, table = small
    summary = summarize(table, campaign, folder / "out")
    assert set(summary["strategies"]) == {"combined", "none"}
    entry = summary["strategies"]["none"]
    assert entry["runs"] == 4 and entry["all_passed"] == 0.0  # 0.6 s cannot hold a 10 s stable state
    assert 0.0 <= entry["requirements"]["c_base_position"] <= 1.0
    worst = entry["worst"][0]
    assert (
        worst["command"].startswith("spacecapture run --scenario ") and "--strategy none" in worst["command"]
    )
    case = worst["command"].split("--scenario ")[1].split(" ")[0]
    from spacecapture import load_scenario

    assert load_scenario(case).initial.target.speed == pytest.approx(worst["values"]["initial.target.speed"])
    assert json.loads((folder / "out" / "summary.json").read_text())["runs"] == 8


def test_a_strategy_that_met_all_five_everywhere_has_no_worst_runs(small, tmp_path):
    """A strategy whose every run passed: no worst runs, and no row of nothing (it was a traceback)."""
    campaign, folder, table = small
    passed = table.copy()
    passed.loc[passed["strategy"] == "none", "all_passed"] = True
    summary = summarize(passed, campaign, tmp_path / "out")
    assert summary["strategies"]["none"]["worst"] == []
    assert summary["strategies"]["combined"]["worst"]  # the other strategy's failures still listed


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ('[campaign]\nstrategies = ["fast"]\n', "'fast': unknown; registered"),
        ('[[vary]]\nkey = "target.mass"\n', "give exactly one of values"),
        ('[[vary]]\nkey = "target.mass"\nstart = 1\nstop = 2\n', "needs start, stop and num"),
        ('[[vary]]\nkey = "target.mas"\nvalues = [1]\n', "unknown key 'target.mas'"),
        ('[[vary]]\nkey = "target.mass"\nvalues = [-1]\n', "target.mass = -1"),
        (
            '[[vary]]\nkey = "target.mass"\ndistribution = "normal"\nmean = 1\nstd = 1\n',
            "campaign.samples = 0",
        ),
        ("[campaign]\nseeds = 3\n", "unknown key 'campaign.seeds'"),
    ],
)
def test_bad_campaign_files(tmp_path, text, fragment):
    with pytest.raises(ScenarioError, match=None) as info:
        load_campaign(_write(tmp_path, text))
    assert fragment in str(info.value)


def test_campaign_cli(tmp_path):
    path = _write(tmp_path, CAMPAIGN.replace("samples = 2", "samples = 1"))
    result = CliRunner().invoke(app, ["campaign", str(path), "--out", str(tmp_path / "out"), "--workers", "1",
                                      "--json"])  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["runs"] == 4 and (tmp_path / "out" / "success_map.png").stat().st_size > 5_000


def test_campaign_on_an_existing_scheduler(small, tmp_path):
    from spacecapture.campaign.execute import local_cluster

    campaign, _folder, table = small
    with local_cluster(2) as cluster:
        rows = run_campaign(
            campaign, tmp_path / "remote", scheduler=cluster.scheduler_address, progress=False
        )
    assert _comparable(rows).equals(_comparable(table))


REALISM = """
[campaign]
strategies = ["allocated", "ideal"]
seed = 3
duration = 0.4

[campaign.variants.ideal]
strategy = "combined"
[campaign.variants.ideal.scenario]
chaser = { actuators = { base_force = "unlimited", base_torque = "unlimited" } }
sensing = { delay = 0, noise = { joint_angles = 0 } }

[[vary]]
key = "sensing.noise.joint_angles"
values = ["0.01 deg", "0.02 deg"]

[[vary]]
key = "chaser.actuators.base_force"
values = ["22 N"]
"""


def test_a_variant_runs_its_strategy_on_its_own_scenario_paired_with_the_others(tmp_path):
    campaign = load_campaign(_write(tmp_path, REALISM))
    specs = run_specs(campaign)
    assert [(s.strategy, s.runs) for s in specs[:2]] == [("allocated", None), ("ideal", "combined")]
    # each scenario's noise seed comes from the campaign's seed and the scenario, the same for both
    seeds = {s.scenario: s.values["sensing.seed"] for s in specs}
    assert all(s.values["sensing.seed"] == seeds[s.scenario] for s in specs) and len(set(seeds.values())) == 2
    table = run_campaign(campaign, tmp_path / "out", workers=1, progress=False)
    # 0.4 s leaves no time before a 10 s stable window: no capture is possible, and every row says so
    assert set(table["strategy"]) == {"allocated", "ideal"} and not table["feasible"].any()
    assert (table["status"] == "completed").all()
    from spacecapture.campaign.execute import run_one
    from spacecapture.campaign.spec import apply_values
    from spacecapture.scenario import scenario_from_dict

    ideal = next(s for s in specs if s.strategy == "ideal")
    scenario = scenario_from_dict(apply_values(campaign.base, ideal.values, ideal.overrides, ideal.variant))
    assert scenario.chaser.actuators.base_force is None  # the variant's tables merged last
    assert scenario.sensing.noise.joint_angles == (0.0,)
    again = run_one(ideal, campaign.base, 0.4)
    assert again["all_passed"] == table.set_index("index").loc[ideal.index, "all_passed"]
    summary = summarize(table, campaign, tmp_path / "out")
    assert summary["feasible"]["infeasible_scenarios"] == 2
    assert summary["feasible"]["passed_although_infeasible"] == 0
    # every scenario of each strategy sorted: here all impossible by the bound, in summary.json and report
    assert {k: v["impossible"] for k, v in summary["outcomes"].items()} == {"allocated": 2, "ideal": 2}
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["outcomes"] == summary["outcomes"]
    assert "impossible by the bound" in (tmp_path / "out" / "report.html").read_text()


def test_a_strategy_named_twice_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match="appears twice"):
        load_campaign(_write(tmp_path, CAMPAIGN.replace('["combined", "none"]', '["combined", "combined"]')))


@pytest.mark.parametrize(
    "name", ["envelope.toml", "robustness.toml", "strategies.toml", "realistic.toml", "realism-costs.toml"]
)
def test_the_example_campaigns_load(name):
    from pathlib import Path

    campaign = load_campaign(Path(__file__).resolve().parents[1] / "examples" / name)
    specs = run_specs(campaign)
    assert len(specs) >= len(campaign.campaign.strategies)
    if name == "realistic.toml":  # the size: >= 500 scenarios, five strategies, the ceiling paired
        assert len({s.scenario for s in specs}) >= 500 and len(campaign.campaign.strategies) == 5


@pytest.mark.parametrize(
    ("name", "strategy"), [("tune-allocated.toml", "allocated"), ("tune-combined.toml", "combined")]
)
def test_the_example_tune_files_load(name, strategy):
    from pathlib import Path

    from spacecapture.tune import _start, load_tune

    tune = load_tune(Path(__file__).resolve().parents[1] / "examples" / name)
    assert tune.file.tune.strategy == strategy and len(tune.bounds) == 5
    assert len(run_specs(tune.training)) == 8
    assert tune.held_out is not None and len(run_specs(tune.held_out)) == 16
    assert _start(tune) is not None  # the hand-set values lie within the bounds: they are the first trial
