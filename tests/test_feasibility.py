"""What is possible at all: the bound on constructed cases with answers by hand, against every committed
campaign (no run captures faster than its min_time) and against runs (no run of a scenario called
infeasible meets all five); the campaigns' sorting into captured, impossible and unexplained."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from spacecapture import evaluate, simulate
from spacecapture.errors import ScenarioError
from spacecapture.feasibility import feasibility
from spacecapture.plant import initial_scene
from spacecapture.scenario import scenario_from_dict

LIMITS = {"base_force": "20 N", "base_torque": "0.5 N*m"}
ROOT = Path(__file__).resolve().parents[1]


def _reach(scenario) -> float:
    """rho by hand: (c)'s 5 cm, the mount, the links, the slider and the plate, (a)'s 2 cm and the target's
    half-diagonal."""
    c, ee = scenario.chaser, scenario.chaser.end_effector
    arm = c.base.mount + sum(link.length for link in c.links) + ee.slider.length + ee.plate.length
    return 0.05 + arm + 0.02 + math.hypot(0.55, 0.58) / 2


def _moment(scenario) -> float:
    """The system's angular momentum about the base's starting centre of mass, from the initial state by
    hand: the target's I_t w and the moment of its momentum (the chaser starts at rest)."""
    init = initial_scene(scenario)
    (xb, yb), (xt, yt), (vx, vy, w) = init.qpos[:2], init.qpos[-3:-1], init.qvel[-3:]
    m, inertia = scenario.target.mass, scenario.target.inertia
    return abs(m * ((xt - xb) * vy - (yt - yb) * vx) + inertia * w)


@pytest.mark.parametrize("spin_deg", [3.0, 30.0])
def test_a_pure_spin_is_removed_by_the_wheels_the_thrusters_moment_and_what_may_remain(spin_deg):
    initial = {"target": {"speed": 0.0, "spin": f"{spin_deg} deg/s"}}
    scenario = scenario_from_dict({"chaser": {"actuators": LIMITS}, "initial": initial})
    f = feasibility(scenario)
    inertia, rho = scenario.target.inertia, _reach(scenario)
    assert f["target_reach"] == pytest.approx(rho, rel=1e-12)
    assert f["momentum"] == pytest.approx(0.0, abs=1e-12) and f["linear_time"] == 0.0
    assert f["angular_momentum"] == pytest.approx(inertia * math.radians(spin_deg), rel=1e-9)
    # I_t w0 = I_t w_max + rho |P(t)| + (tau + b F) t, with |P(t)| = F t while below m_t v_max = 0.575 N*s
    excess = inertia * math.radians(spin_deg) - inertia * math.radians(0.05)
    rate = 0.5 + 0.05 * 20.0
    early = excess / (rate + rho * 20.0)
    expected = early if 20.0 * early <= 115 * 0.005 else (excess - rho * 115 * 0.005) / rate
    assert (20.0 * early <= 0.575) == (spin_deg == 3.0)  # both branches: 3 deg/s the first, 30 the second
    assert f["angular_time"] == pytest.approx(expected, rel=1e-9)
    assert f["min_time"] == f["angular_time"] > 0 and f["feasible"]
    # the old bound, I_t w0 / tau, is no bound: it is what the wheels alone take, the base held still
    assert f["plan_time"] == pytest.approx(inertia * math.radians(spin_deg) / 0.5, rel=1e-9)


def test_a_lateral_motion_takes_the_thrusters_for_its_momentum_and_its_moment():
    speed = 0.1
    scenario = scenario_from_dict({"chaser": {"actuators": LIMITS}, "initial": {"target": {
        "speed": speed, "spin": 0.0, "approach_angle": "90 deg"}}})  # fmt: skip
    f = feasibility(scenario)
    m = scenario.target.mass
    assert f["momentum"] == pytest.approx(m * speed, rel=1e-9)
    assert f["linear_time"] == pytest.approx((m * speed - m * 0.005) / 20.0, rel=1e-9)
    qpos = initial_scene(scenario).qpos
    lever = qpos[-3] - qpos[0]  # the target's centre ahead of the base's, across the lateral motion
    assert f["angular_momentum"] == pytest.approx(m * speed * lever, rel=1e-9)
    assert f["angular_momentum"] == pytest.approx(_moment(scenario), rel=1e-9)
    # |P| stays above m_t v_max: the target may keep m_t v_max at rho, the rest at tau + b F
    excess = m * speed * lever - 6.11 * math.radians(0.05) - _reach(scenario) * m * 0.005
    assert f["angular_time"] == pytest.approx(excess / (0.5 + 0.05 * 20.0), rel=1e-9)
    assert f["min_time"] == f["angular_time"] and f["thrust_moment"] == pytest.approx(1.0)
    assert f["friction_needed"] == pytest.approx((speed - 0.005) / 0.005, rel=1e-9)


@pytest.mark.parametrize("base_position", ["1 cm", "5 cm", "20 cm"])
def test_a_base_allowed_to_move_lends_the_thrusters_a_moment(base_position):
    data = {"chaser": {"actuators": {"base_force": "22 N", "base_torque": "1 N*m"}},
            "initial": {"target": {"approach_angle": "12 deg", "spin": 0.0}},
            "requirements": {"base_position": base_position}}  # fmt: skip
    scenario = scenario_from_dict(data)
    f = feasibility(scenario, duration=30.0)
    b = scenario.requirements.base_position
    rho = _reach(scenario) - 0.05 + b
    assert f["angular_momentum"] == pytest.approx(_moment(scenario), rel=1e-9)
    expected = (_moment(scenario) - 6.11 * math.radians(0.05) - rho * 115 * 0.005) / (1.0 + b * 22.0)
    assert f["angular_time"] == pytest.approx(expected, rel=1e-9)
    # the wheels alone would need L / tau, 15.8 s at 12 deg: the bound is below it by the thrusters' moment
    assert f["plan_time"] == pytest.approx(_moment(scenario) / 1.0, rel=1e-9)
    assert f["min_time"] < f["plan_time"] / (1.0 + b * 22.0) + 1e-12


def test_the_targets_spin_is_part_of_the_angular_momentum():
    for spin in ("3 deg/s", "-3 deg/s"):
        scenario = scenario_from_dict({"chaser": {"actuators": LIMITS}, "initial": {"target": {
            "speed": 0.1, "spin": spin, "approach_angle": "30 deg"}}})  # fmt: skip
        L = _moment(scenario)  # the orbital part and I_t w, with their signs
        assert feasibility(scenario)["angular_momentum"] == pytest.approx(L, rel=1e-9)
    spun, still = (feasibility(scenario_from_dict({"chaser": {"actuators": LIMITS}, "initial": {"target": {
        "speed": 0.1, "spin": s, "approach_angle": "30 deg"}}}))["angular_momentum"]
        for s in ("3 deg/s", 0.0))  # fmt: skip
    assert abs(spun - still) == pytest.approx(6.11 * math.radians(3.0), rel=1e-9)


@pytest.mark.parametrize(("angle", "friction"), [(0.0, 0.0), (10.0, None), (90.0, None)])
def test_the_friction_the_plate_needs_is_the_slope_of_the_approach(angle, friction):
    scenario = scenario_from_dict({"initial": {"target": {"approach_angle": f"{angle} deg", "spin": 0.0}}})
    v, allowed = scenario.initial.target.speed, scenario.requirements.velocity
    across, along = v * math.sin(math.radians(angle)), v * math.cos(math.radians(angle))
    expected = max(0.0, across - allowed) / (along + allowed) if friction is None else friction
    assert feasibility(scenario)["friction_needed"] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_unlimited_actuators_make_no_time_and_weak_ones_make_it_infeasible():
    free = feasibility(scenario_from_dict({}))
    assert free["min_time"] == 0.0 and free["thrust_moment"] is None and free["feasible"]
    weak = scenario_from_dict({"chaser": {"actuators": {"base_force": "0.1 N", "base_torque": "0.01 N*m"}},
                               "initial": {"target": {"approach_angle": "10 deg"}}})  # fmt: skip
    f = feasibility(weak, duration=30.0)
    assert not f["feasible"] and f["min_time"] > 20.0 and f["reasons"]
    assert f["linear_time"] == pytest.approx((115 * 0.17 - 115 * 0.005) / 0.1, rel=1e-6)
    assert f["min_time"] == max(f["linear_time"], f["angular_time"])


def test_huge_values_give_an_answer_or_one_clear_error_never_an_overflow():
    def at(speed):  # past the schema, which refuses speeds beyond 1e4 m/s: feasibility's own arithmetic
        scenario = scenario_from_dict({"chaser": {"actuators": LIMITS}})
        target = scenario.initial.target.model_copy(update={"speed": speed})
        return scenario.model_copy(update={"initial": scenario.initial.model_copy(update={"target": target})})

    f = feasibility(at(1e200))  # finite: a (very long) answer
    assert not f["feasible"] and f["min_time"] == pytest.approx(115e200 / 20.0, rel=1e-9)
    with pytest.raises(ScenarioError, match=r"momentum = inf.*initial\.target\.speed = 1e\+307 m/s"):
        feasibility(at(1e307))


def test_the_cli_says_an_overflow_in_one_line_with_exit_2(tmp_path):
    from typer.testing import CliRunner

    from spacecapture.cli import app

    path = tmp_path / "huge.toml"
    path.write_text('[initial.target]\nspeed = 1e307\n[chaser.actuators]\nbase_force = "22 N"\n')
    result = CliRunner().invoke(app, ["scenario", "show", str(path), "--json"])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert (
        len(lines) == 1 and "initial.target.speed = 1e+307" in lines[0] and "Traceback" not in result.output
    )


#: The committed campaigns and the files that made them.
CAMPAIGNS = {"realistic": "realistic", "realistic-heldout": "realistic-heldout",
             "realism-costs": "realism-costs", "strategies": "strategies",
             "realistic-grid": "realistic-grid", "realistic-grid2": "realistic-grid2",
             "realistic-grid3": "realistic-grid3", "realistic-grid4": "realistic-grid4",
             "realistic-grid5": "realistic-grid5", "realistic-grid6": "realistic-grid6",
             "realistic-grid7": "realistic-grid7",
             "spatial-campaign": "spatial-campaign",
             "realistic-grid5-attribution": "realistic-grid5-attribution",
             "spatial-campaign-nav": "spatial-campaign-nav",
             "spatial-campaign-nav-rule-d": "spatial-campaign-nav"}  # fmt: skip


@pytest.mark.parametrize("folder", sorted(CAMPAIGNS))
def test_no_committed_run_captures_faster_than_its_min_time(folder):
    """Each row that met all five began its final stable state (``stable_since``, the capture time) no
    earlier than min_time recomputed now from the row's scenario. The bound reads neither ``[sensing]`` nor
    ``[control]``, so scenarios that differ only there are computed once."""
    import json

    from spacecapture.campaign import load_campaign
    from spacecapture.campaign.summary import row_scenario
    from spacecapture.scenario.files import any_scenario_from_dict  # planar or spatial

    campaign = load_campaign(ROOT / "examples" / f"{CAMPAIGNS[folder]}.toml")
    table = pd.read_parquet(ROOT / "docs" / folder / "campaign.parquet")
    captured = table[table["all_passed"].astype(bool)]
    assert len(captured) > 0
    # what the bound reads: neither sensing nor control, nor an option that sets only those
    quiet = {f"value:{v.key}" for v in campaign.vary
             if v.options and all(set(t) <= {"control", "sensing"} for t in v.options.values())}  # fmt: skip
    varied = [c for c in table if c.startswith("value:") and c not in quiet
              and not c.startswith(("value:sensing.", "value:control."))]  # fmt: skip
    variant = captured["strategy"].map(lambda s: s if s in campaign.campaign.variants else "")
    bounds: dict[str, float] = {}
    for _, rows in captured.groupby([variant, *varied], sort=False, dropna=False):
        data = row_scenario(campaign, rows.iloc[0].to_dict())
        key = json.dumps({k: v for k, v in data.items() if k not in ("control", "sensing")}, sort_keys=True)
        if key not in bounds:
            bounds[key] = feasibility(any_scenario_from_dict(data), campaign.campaign.duration)["min_time"]
        early = rows[rows["stable_since"] < bounds[key]]
        assert early.empty, (
            f"{folder}: runs {list(early['index'])} captured before min_time {bounds[key]:.3g} s"
        )
    assert any(b > 0 for b in bounds.values())  # the check has teeth: some bounds are not zero


def test_campaign_outcomes_sort_every_scenario_of_every_strategy():
    from spacecapture.campaign.summary import outcomes
    from spacecapture.report import _outcome_table

    table = pd.DataFrame({
        "strategy": ["a", "a", "a", "a", "b", "b", "b", "b"],
        "scenario": [0, 1, 2, 3, 0, 1, 2, 3],
        "all_passed": [True, False, False, False, True, True, False, None],
        "feasible": [True, False, True, None, True, False, True, True],
        "plan_feasible": [True, False, False, True, None, None, False, True],
    })  # fmt: skip
    o = outcomes(table)
    assert {k: o["a"][k] for k in ("scenarios", "captured", "impossible", "unexplained")} == {
        "scenarios": 4, "captured": 1, "impossible": 1, "unexplained": 2}  # fmt: skip
    assert o["a"]["captured_although_impossible"] == 0 and o["a"]["unexplained_share"] == 0.5
    # of the unexplained (scenarios 2, 3), the plan foresaw 2 (not 1, impossible by the bound, nor 3)
    assert o["a"]["foreseen"] == 1 and o["b"]["foreseen"] == 1
    assert (o["b"]["captured"], o["b"]["impossible"], o["b"]["unexplained"]) == (2, 0, 2)
    assert o["b"]["captured_although_impossible"] == 1  # a broken bound is counted, not hidden
    html = _outcome_table({"outcomes": o})
    assert "impossible by the bound" in html and "<td>2 <span class='meta'>(50 %)</span></td>" in html


@pytest.mark.slow
def test_no_run_of_an_infeasible_scenario_meets_all_five():
    weak = scenario_from_dict({"chaser": {"actuators": {"base_force": "1 N", "base_torque": "0.1 N*m"}},
                               "initial": {"target": {"approach_angle": "10 deg"}}})  # fmt: skip
    assert not feasibility(weak, duration=30.0)["feasible"]
    for strategy in ("allocated", "fixed_base"):
        result = simulate(weak, strategy, duration=30.0, progress=False)
        assert not evaluate(result, weak).all_passed, strategy
