"""See it: energy budget, animation, report page."""

from __future__ import annotations

import re
from html.parser import HTMLParser

import pytest
from typer.testing import CliRunner

from spacecapture import load_scenario, simulate
from spacecapture.cli import app
from spacecapture.energy import TERMS, energy_budget

runner = CliRunner()


class _Collector(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[str] = []
        self.refs: list[str] = []
        self.images: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for name, value in attrs:
            if name in ("src", "href", "poster", "data") and value is not None:
                self.refs.append(value)
                if tag == "img":
                    self.images.append(value)


def _parse(text: str) -> _Collector:
    parser = _Collector()
    parser.feed(text)
    parser.close()
    return parser


@pytest.mark.parametrize("strategy", ["combined", "none"])
def test_energy_balance_closes(strategy):
    scenario = load_scenario()
    result = simulate(scenario, strategy, duration=40.0 if strategy == "combined" else 10.0, progress=False)
    budget = energy_budget(result, scenario)
    assert list(budget.terms) == list(TERMS)
    assert budget.closure <= 0.01  # every joule accounted for, to 1 % of the target's initial kinetic energy
    ke0 = budget.terms["kinetic_target"][0]
    assert ke0 == pytest.approx(0.5 * 115 * 0.17**2 + 0.5 * 6.11 * (1.4 * 3.141592653589793 / 180) ** 2)
    # the springs store part of the impact and give it back: nothing left in them at the end
    assert budget.terms["spring_axial"].max() > 0.01 * ke0
    assert budget.terms["spring_axial"][-1] < 1e-3 * budget.terms["spring_axial"].max()
    if strategy == "combined":
        assert budget.terms["kinetic_target"][-1] < 1e-6 * ke0  # the target is stopped
        assert budget.terms["absorbed_joint_actuators"][-1] > 0.5 * ke0
    else:
        assert budget.terms["absorbed_joint_actuators"][-1] == 0.0  # no actuators in the open loop
        assert budget.terms["kinetic_chaser"][-1] > 0.1 * ke0  # the chaser carries the momentum away


def test_run_report_is_one_self_contained_page(tmp_path):
    result = runner.invoke(app, ["run", "--duration", "3", "--quiet", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "report.html").read_text()
    page = _parse(text)
    assert page.tags.count("html") == 1 and "table" in page.tags
    pngs = sorted(tmp_path.glob("*.png"))
    assert len(pngs) == 10  # Fig. 12-20 and the energy budget
    # every figure and the animation are embedded, and nothing is fetched from anywhere else
    assert sum(src.startswith("data:image/png;base64,") for src in page.images) == len(pngs)
    assert (
        sum(src.startswith("data:video/mp4;base64,") for src in page.refs) == 1
        or sum(src.startswith("data:image/gif;base64,") for src in page.images) == 1
    )  # rendered, or drawn in 2-D
    assert all(ref.startswith("data:") for ref in page.refs), [
        r[:40] for r in page.refs if not r.startswith("data:")
    ]
    # nothing fetched: no remote URL in a style (data URIs and the SVG's own #fragments are local)
    assert not re.search(r"""url\(\s*["']?(?:https?:|//)""", text) and "@import" not in text
    # the interactive figure: its plotting library embedded once, inline, and the plot made from it
    assert "Zoom and read off" in text and text.count("plotly.js v") == 1 and "Plotly.newPlot" in text
    for needle in (
        "Requirements of Section 4.1",
        "Energy budget",
        "scenario hash",
        "spacecapture",
        "[target]",
    ):
        assert needle in text
    assert (tmp_path / "capture.mp4").stat().st_size > 10_000


def test_validate_and_compare_write_reports(tmp_path):
    assert runner.invoke(app, ["validate", "--duration", "0.5", "--out", str(tmp_path / "v")]).exit_code == 0
    page = _parse((tmp_path / "v" / "report.html").read_text())
    assert sum(src.startswith("data:image/png") for src in page.images) == 4
    assert all(ref.startswith("data:") for ref in page.refs)
    args = ["compare", "--duration", "1", "--no-animation", "--json", "--out", str(tmp_path / "c")]
    assert runner.invoke(app, args).exit_code == 0
    text = (tmp_path / "c" / "report.html").read_text()
    assert "independent" in text and "combined" in text
    assert all(ref.startswith("data:") for ref in _parse(text).refs)


@pytest.mark.parametrize("name", ["capture.gif", "capture.mp4"])
def test_animate_writes_gif_and_mp4(tmp_path, name):
    assert (
        runner.invoke(
            app, ["run", "--duration", "1", "--quiet", "--no-figures", "--out", str(tmp_path)]
        ).exit_code
        == 0
    )
    out = tmp_path / name
    result = runner.invoke(app, ["animate", str(tmp_path), "--out", str(out), "--speed", "1", "--fps", "5"])
    assert result.exit_code == 0, result.output
    head = out.read_bytes()[:12]
    assert head.startswith(b"GIF8") if name.endswith(".gif") else head[4:8] == b"ftyp"


def test_animate_bad_input(tmp_path):
    result = runner.invoke(app, ["animate", str(tmp_path)])
    assert result.exit_code == 2 and "no saved result there" in result.output


def test_the_captions_say_what_each_figure_checks_with_the_scenarios_own_thresholds():
    from spacecapture.report import figure_captions
    from spacecapture.scenario import scenario_from_dict

    captions = figure_captions(scenario_from_dict({"requirements": {"distance": "3 cm", "stable_time": 12}}))
    assert "requirement (a), at most 3 cm over the last 12 s" in captions["fig12_distance"]
    assert (
        "requirement (d)" in captions["fig17_contact_force"] and "impact" in captions["fig17_contact_force"]
    )
