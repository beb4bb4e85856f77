"""spacecapture: compliant capture of a tumbling target by a planar free-floating space manipulator."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from .errors import ScenarioError, SimulationDiverged
from .result import Result, Status
from .scenario import Scenario, load_scenario
from .simulate import simulate

try:
    __version__ = version("spacecapture")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

__all__ = [
    "Result",
    "Scenario",
    "ScenarioError",
    "SimulationDiverged",
    "Status",
    "__version__",
    "load_scenario",
    "simulate",
]
