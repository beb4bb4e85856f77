from __future__ import annotations

import os

import numpy as np
import pytest


@pytest.fixture(scope="session", autouse=True)
def _fresh_code_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Every test session derives and compiles the model once, into its own cache."""
    os.environ["SPACECAPTURE_CACHE"] = str(tmp_path_factory.mktemp("codecache"))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20201125)
