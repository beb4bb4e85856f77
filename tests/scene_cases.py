"""The scenes whose MJCF main wrote at 237d4e1 (tests/data/scene-237d4e1), which the spec must compile to
field for field: the paper's, the realistic example's, 2 and 4 links, a moved start, no friction."""

from __future__ import annotations

from pathlib import Path

from spacecapture.scenario import Scenario, load_scenario, scenario_from_dict

from .helpers import scenario_with_links

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "data" / "scene-237d4e1"

_MOVED = {
    "initial": {
        "target": {"attitude": 0.1, "gap": 0.1, "lateral_offset": 0.05, "approach_angle": 0.2},
        "base_pose": [0.1, -0.2, 0.5],
        "base_twist": [0.01, -0.02, 0.003],
    }
}
_OTHER = {
    "contact": {"friction": 0.0, "stiffness": 2e4, "damping": 10.0},
    "simulation": {"integrator": "implicitfast", "physics_step": 5e-4},
}

SCENES = ("paper", "realistic", "links2", "links4", "moved", "frictionless")


def scenario_of(name: str) -> Scenario:
    """The scenario of one of :data:`SCENES`."""
    if name == "paper":
        return load_scenario()
    if name == "realistic":
        return load_scenario(ROOT / "examples" / "realistic-scenario.toml")
    if name.startswith("links"):
        return scenario_with_links(int(name.removeprefix("links")))
    return scenario_from_dict(_MOVED if name == "moved" else _OTHER)
