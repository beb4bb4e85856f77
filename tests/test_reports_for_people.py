"""Tables and reports for people: the requirements by their names with the units a person expects, the
paper's column only for the paper's scenario, tables that fit 80 columns."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from spacecapture import load_scenario
from spacecapture.cli import app
from spacecapture.report import _joules, is_papers_scenario
from spacecapture.requirements import REQUIREMENTS

runner = CliRunner()


def _lines(output: str) -> list[str]:
    return output.splitlines()


@pytest.fixture
def eighty(monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    monkeypatch.setenv("LINES", "50")


def test_requirement_names_and_units_are_a_persons():
    units = {r.key: r.display_unit for r in REQUIREMENTS}
    assert units["c_base_position"] == units["a_distance"] == "cm"  # (c) in cm like the rest
    assert [r.name[:3] for r in REQUIREMENTS] == ["(a)", "(b)", "(b)", "(c)", "(c)", "(d)", "(e)"]
    assert all("_" not in r.name for r in REQUIREMENTS)
    assert REQUIREMENTS[3].paper_text == "< 2 cm"
    assert REQUIREMENTS[0].number(-0.0) == "0" and _joules(-1e-7) == "0" and _joules(-0.0012) == "-0.0012"


def test_run_and_compare_fit_80_columns_with_the_papers_column_on_its_scenario(tmp_path, eighty):
    run = runner.invoke(app, ["run", "--duration", "1", "--no-figures", "--out", str(tmp_path / "r")])
    assert run.exit_code == 0, run.output
    argv = ["compare", "--duration", "1", "--no-animation", "--out", str(tmp_path / "c")]
    compare = runner.invoke(app, argv)
    assert compare.exit_code == 0, compare.output
    for output in (run.output, compare.output):
        assert max(len(line) for line in _lines(output)) <= 80, output
        assert "…" not in output
        for r in REQUIREMENTS:  # every name whole, on one line, with its unit
            assert sum(line.lstrip().startswith(r.label) for line in _lines(output)) == 1, r.label
        assert "paper" in _lines(output)[2] and "a_distance" not in output
    assert "combined" in _lines(compare.output)[2] and "independent" in _lines(compare.output)[2]


def test_the_papers_column_only_for_the_papers_scenario(tmp_path, eighty):
    mine = tmp_path / "mine.toml"
    mine.write_text("[initial.target]\nspeed = '0.1 m/s'\n")
    assert not is_papers_scenario(load_scenario(mine))
    assert is_papers_scenario(load_scenario())
    faster = tmp_path / "steps.toml"
    faster.write_text("[simulation]\nphysics_step = '0.5 ms'\nduration = '20 s'\n")
    assert is_papers_scenario(load_scenario(faster))  # numerical settings aside
    out = tmp_path / "r"
    argv = ["run", "--scenario", str(mine), "--duration", "1", "--no-animation", "--out", str(out)]
    run = runner.invoke(app, argv)
    assert run.exit_code == 0, run.output
    assert "paper" not in _lines(run.output)[2] and "attached" not in run.output
    page = (out / "report.html").read_text()
    assert "paper (combined)" not in page and "(a) distance to the target" in page
    assert "a_distance" not in page.split("<h2>Scenario")[0]


def test_a_comparison_of_more_than_two_strategies_fits_80_columns_in_parts(tmp_path, eighty):
    argv = ["compare", "--strategies", "combined,none,fixed_base", "--duration", "0.2", "--no-animation",
            "--out", str(tmp_path / "c")]  # fmt: skip
    compare = runner.invoke(app, argv)
    assert compare.exit_code == 0, compare.output
    assert max(len(line) for line in _lines(compare.output)) <= 80, compare.output
    assert "…" not in compare.output
    assert "(1 of 2: combined, none)" in compare.output and "(2 of 2: fixed_base)" in compare.output
    for r in REQUIREMENTS:  # each strategy's table has every requirement
        assert sum(line.lstrip().startswith(r.label) for line in _lines(compare.output)) == 2, r.label
