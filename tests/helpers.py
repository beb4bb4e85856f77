"""Scenario helpers shared by the tests."""

from __future__ import annotations

import numpy as np

from spacecapture import Command
from spacecapture.scenario import scenario_from_dict

LINK = {"mass": 17.1, "length": 1.0, "inertia": 1.52}


def scenario_with_links(n_links: int):
    """The paper's scenario with ``n_links`` links, the extra ones shaped like the paper's first."""
    links = [dict(LINK, length=1.0 - 0.1 * i, mass=17.1 + i) for i in range(n_links)]
    return scenario_from_dict({"chaser": {"links": links}})


def random_state(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random q, qd with angles anywhere and the spring offset within a few centimetres."""
    q = rng.uniform(-np.pi, np.pi, n)
    q[:2] = rng.uniform(-2.0, 2.0, 2)
    q[-2] = rng.uniform(-0.1, 0.1)
    qd = rng.uniform(-1.0, 1.0, n)
    return q, qd


class Lost:
    """A controller that raises after 0.3 s (a navigation fault)."""

    def reset(self, scenario, first):
        pass

    def __call__(self, t, m):
        if t > 0.3:
            raise RuntimeError("navigation lost")
        return Command.zero(3)


def replay_commands_address() -> int:
    """The address of ``replay_commands`` (tests/replay_commands.c, compiled like the package's own C): a
    law in C that replays a table of commands."""
    from pathlib import Path

    from spacecapture.native import build_key, built_library, cache_dir, find_compiler, symbol_address

    source = Path(__file__).with_name("replay_commands.c")
    cc = find_compiler()
    assert cc is not None, "a C compiler is needed"
    lib = built_library(
        source, cache_dir() / f"replay-{build_key(cc, source.read_bytes())}" / "replay.so", cc
    )
    assert lib is not None, "compiling tests/replay_commands.c failed"
    return symbol_address(lib, "replay_commands")
