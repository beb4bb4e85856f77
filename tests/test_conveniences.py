"""What people expect of a scientific Python package: ``python -m spacecapture``, rich display of a result
and an evaluation in a notebook, file names valid on every system."""

from __future__ import annotations

import subprocess
import sys

from spacecapture import evaluate, load_scenario, simulate
from spacecapture.outputs import folder_name


def test_python_dash_m_runs_the_command_line():
    proc = subprocess.run([sys.executable, "-m", "spacecapture", "--version"], capture_output=True, text=True,
                          timeout=60)  # fmt: skip
    assert proc.returncode == 0 and proc.stdout.startswith("spacecapture ")


def test_a_result_and_an_evaluation_show_themselves_in_a_notebook():
    scenario = load_scenario()
    result = simulate(scenario, "none", duration=0.2, progress=False)
    page = result._repr_html_()
    assert "completed" in page and "contact_force" in page and "<table>" in page
    table = evaluate(result, scenario)._repr_html_()
    assert "(e) time stable" in table and "FAIL" in table  # 0.2 s is never stable for 10 s


def test_a_user_strategys_file_names_are_valid_everywhere_and_the_same_in_files_and_folders():
    name = folder_name("my.pkg/mod:JointSprings")
    assert ":" not in name and "/" not in name and name == "my.pkg_mod--JointSprings"
    assert folder_name("combined") == "combined"
