"""The same runs (issue 29, item 5): every channel of the paper's run for each registered strategy, and of
examples/realistic-scenario.toml, as main wrote them at fce463a (tests/data/runs-fce463a: 2 s in the loop in
C, 1 s in the Python loop, every 25th logged row), before the scene, the law's parts and the loop were
rebuilt. Held to 1e-12 of each channel's scale (bit for bit on this machine when written: the test says
which where a channel differs at all)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from spacecapture import simulate

FOLDER = Path(__file__).parent / "data" / "runs-fce463a"


def _maker():
    spec = importlib.util.spec_from_file_location("make_runs", FOLDER / "make.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MAKE = _maker()
REFERENCE = np.load(FOLDER / "runs.npz")
CASES = {case[0]: case for case in MAKE.cases()}


def test_every_registered_strategy_has_its_reference():
    from spacecapture.control.registry import resolve_strategy, strategy_names

    # the package's own (other tests register strategies of theirs in the same process)
    builtin = [s for s in strategy_names() if resolve_strategy(s).__module__.startswith("spacecapture.")]
    assert {f"paper-{s}-c" for s in builtin} <= set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_run_is_the_one_main_wrote_before_the_rebuild(name):
    _, scenario, strategy, implementation, duration = CASES[name]
    result = simulate(scenario, strategy, duration=duration, progress=False, implementation=implementation)
    got = MAKE.sampled(result)
    assert result.status.value == str(REFERENCE[f"{name}/status"])
    names = {key.split("/", 1)[1] for key in REFERENCE.files if key.startswith(f"{name}/")} - {"status"}
    assert names == set(got), f"channels differ: {sorted(names ^ set(got))}"
    for channel in sorted(names):
        want, have = REFERENCE[f"{name}/{channel}"], got[channel]
        assert have.shape == want.shape, channel
        scale = max(float(np.nanmax(np.abs(want))) if want.size else 0.0, 1e-300)
        error = float(np.nanmax(np.abs(have - want))) / scale if want.size else 0.0
        assert np.array_equal(np.isnan(have), np.isnan(want)), channel
        assert error <= 1e-12, f"{channel}: {error:.2e} of its scale"
