"""The compiled control law equals the readable Python reference on every sample of a capture."""

from __future__ import annotations

import numpy as np
import pytest

from spacecapture import Measurement, load_scenario, simulate
from spacecapture.control import make_controller
from spacecapture.control.strategies import ImpedanceCapture
from spacecapture.layout import ChainLayout
from spacecapture.model.codegen import find_compiler

from .helpers import scenario_with_links


def _measurements(result, n_links: int, k_ctrl: int) -> list[Measurement]:
    states = np.column_stack([result.t, result["q"], result["target_pose"], result["qd"],
                              result["target_twist"]])  # fmt: skip
    layout = ChainLayout(n_links)
    return [Measurement(states[k], layout) for k in range(0, len(states) - 1, k_ctrl)]


@pytest.mark.parametrize(
    ("n_links", "strategy"),
    [
        (3, "combined"),
        (3, "independent"),
        (3, "fixed_base"),
        (3, "combined_jm"),
        (2, "combined"),
        (4, "combined"),
    ],  # fmt: skip
)
def test_compiled_law_equals_the_python_reference_on_every_sample(n_links, strategy):
    scenario = load_scenario() if n_links == 3 else scenario_with_links(n_links)
    reference = make_controller(strategy)
    reference.compiled = False
    result = simulate(scenario, reference, duration=40.0, progress=False)
    samples = _measurements(result, n_links, scenario.simulation.steps_per(scenario.simulation.control_period,
                                                                           "control_period"))  # fmt: skip
    python, compiled = make_controller(strategy), make_controller(strategy)
    assert isinstance(python, ImpedanceCapture) and isinstance(compiled, ImpedanceCapture)
    python.compiled, compiled.compiled = False, True
    python.reset(scenario, samples[0])
    compiled.reset(scenario, samples[0])
    if compiled._law is None and find_compiler() is None:
        pytest.skip("no C compiler here: only the Python reference exists")
    assert compiled._law is not None, "a C compiler is here, but the compiled law is not available"
    worst = 0.0
    for m in samples:
        a, b = python(m.t, m), compiled(m.t, m)
        for x, y in (
            (a.base_wrench, b.base_wrench),
            (a.joint_torques, b.joint_torques),
            (python.ee_ref, compiled.ee_ref),
            (python.joint_acceleration, compiled.joint_acceleration),
        ):
            scale = max(1.0, float(np.abs(x).max()))
            worst = max(worst, float(np.abs(x - y).max()) / scale)  # fmt: skip
    assert worst <= 1e-12, worst
    # every sample of the run: the whole 40 s, or up to where it diverged (independent, at about 1 s)
    assert len(samples) == 40_000 or result.status.value == "diverged"


def test_user_strategies_and_the_python_path_keep_working(monkeypatch):
    monkeypatch.setenv("SPACECAPTURE_CONTROL", "python")
    controller = make_controller("combined")
    result = simulate(load_scenario(), controller, duration=0.5, progress=False)
    assert controller._law is None and result.success
