"""Building the scene: this tree against an earlier revision (default 237d4e1, the last MJCF-text builder),
per run and per campaign run, measured in one invocation.

The earlier revision's ``src`` is taken from git (``git archive``) into a temporary folder and timed in a
subprocess of the same interpreter; this tree's ``src`` is timed the same way, so both pay the same. What is
timed is what the code does before the loop starts:

- a run: ``MujocoPlant(scenario)`` (before: the chaser's MJCF compiled to place the target, then the
  scene's; now: the scene's spec compiled once);
- a campaign run: the plant ``feasibility`` builds and the plant ``simulate`` builds (before: two plants
  from the scenario, four compiles; now: ``build_scene`` once, both plants on it).

Each figure is the process's CPU time (user and system: a shared machine's other work waits outside it),
the least of several repeats, in rounds that alternate the two trees. Run from the repository:
``python benchmarks/bench_scene.py [--before REV]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_TIMER = r"""
import json, sys, time, timeit
from spacecapture.plant import MujocoPlant
from spacecapture.scenario import load_scenario
try:
    from spacecapture.plant.scene import build_scene
except ImportError:  # the MJCF-text builder: each plant builds and compiles its own scene
    build_scene = None

def campaign_run(scenario):
    scene = None if build_scene is None else build_scene(scenario)
    args = (scenario,) if scene is None else (scenario, scene)
    MujocoPlant(*args)  # feasibility's
    MujocoPlant(*args)  # simulate's

out = {}
for name, path in (("paper", None), ("realistic", sys.argv[1])):
    scenario = load_scenario(path)
    for what, call in (("run", MujocoPlant), ("campaign run", campaign_run)):
        call(scenario)  # warm: imports, MuJoCo's first compile
        times = timeit.repeat(lambda: call(scenario), timer=time.process_time, number=20, repeat=7)
        out[f"{name}: {what}"] = min(times) / 20
print(json.dumps(out))
"""


def _timed(src: Path) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(src), PYTHONDONTWRITEBYTECODE="1")
    example = str(ROOT / "examples" / "realistic-scenario.toml")
    proc = subprocess.run([sys.executable, "-c", _TIMER, example], env=env, capture_output=True, text=True,
                          cwd=tempfile.gettempdir(), check=True)  # fmt: skip
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _checkout(rev: str, into: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"], capture_output=True, check=True)
    with tarfile.open(fileobj=__import__("io").BytesIO(archive.stdout)) as tar:
        tar.extractall(into, filter="data")
    return into / "src"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="237d4e1", help="the revision to compare with (default 237d4e1)")
    parser.add_argument("--rounds", type=int, default=3, help="alternated rounds of each (default 3)")
    args = parser.parse_args()
    before: dict[str, float] = {}
    now: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as folder:
        src = _checkout(args.before, Path(folder))
        for _ in range(args.rounds):  # alternated, so that a change of the machine's load hits both
            for into, tree in ((before, src), (now, ROOT / "src")):
                for key, seconds in _timed(tree).items():
                    into[key] = min(seconds, into.get(key, seconds))
    rounds = f"CPU time, least of {args.rounds} x 7 x 20 builds each"
    print(f"building the scene, {args.before} -> this tree ({rounds})")
    print(f"{'':24s} {'before ms':>10s} {'now ms':>10s} {'now/before':>11s}")
    for key, seconds in before.items():
        print(f"{key:24s} {seconds * 1e3:10.3f} {now[key] * 1e3:10.3f} {now[key] / seconds:11.3f}")


if __name__ == "__main__":
    main()
