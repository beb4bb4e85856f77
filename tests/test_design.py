"""The repository stands alone and its layout is what docs/design.md says."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "spacecapture"


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports at run time, at any depth of its code (lazy imports
    included, those under ``if TYPE_CHECKING:`` not)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    tree = ast.parse(path.read_text())
    for guard in ast.walk(tree):  # imports only a type checker reads are not imports at run time
        if isinstance(guard, ast.If) and "TYPE_CHECKING" in ast.unparse(guard.test):
            guard.body = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rpartition(".")[0]
            target = (f"{base}.{node.module}" if node.module else base) if node.level else node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.add(sub if sub in modules else target)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {m for m in found if m in modules and m != name}


def test_no_import_cycle_anywhere():
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*trail, node, nxt]))
            if nxt not in state:
                visit(nxt, [*trail, node])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [])


def test_design_module_map_matches_the_tree():
    text = (ROOT / "docs" / "design.md").read_text()
    section = text.split("## Module map", 1)[1].split("\n## ", 1)[0]
    listed = set(re.findall(r"^\| `([\w/.]+)` \|", section, flags=re.M))
    files = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")}
    folders = {f.rsplit("/", 1)[0] + "/" for f in files if "/" in f}
    covered = {f for f in files if f in listed or any(f.startswith(d) for d in listed if d.endswith("/"))}
    # an __init__ of a sub-package is its re-exports; it needs no row of its own
    missing = {f for f in files - covered if not (f.endswith("/__init__.py"))}
    stale = {entry for entry in listed if entry not in files and entry not in folders}
    assert not missing, f"modules missing from docs/design.md: {sorted(missing)}"
    assert not stale, f"docs/design.md lists what is not in src/spacecapture: {sorted(stale)}"


def test_the_repository_refers_to_no_file_outside_it():
    texts = [*ROOT.glob("README.md"), *ROOT.glob("docs/*.md"), *PACKAGE.rglob("*.py"),
             *ROOT.glob("tests/*.py"), *ROOT.glob("examples/*")]  # fmt: skip
    outside = re.compile(r"\b(DESIGN|STYLE)\.md\b|\.\./shared")
    hits = [p.name for p in texts if p.name != "test_design.py" and outside.search(p.read_text())]
    assert not hits


def test_campaign_format_is_the_same_in_the_docs_and_the_help():
    from spacecapture.campaign.format import CAMPAIGN_FORMAT

    assert CAMPAIGN_FORMAT in (ROOT / "docs" / "campaigns.md").read_text()


def _example(page: str, heading: str) -> str:
    section = (ROOT / page).read_text().split(heading, 1)[1].split("\n## ", 1)[0]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


def test_the_readme_controller_example_runs():
    from spacecapture import evaluate, load_scenario, simulate

    imported: dict = {"__name__": "mymod"}  # saved as a module and imported
    exec(compile(_example("README.md", "## A controller of your own"), "README.md", "exec"), imported)
    scenario = load_scenario()
    result = simulate(scenario, imported["JointSprings"](), duration=2.0, progress=False)
    assert result.success and result.t[-1] == pytest.approx(2.0)
    assert evaluate(result, scenario).metrics["peak_contact_force"] > 1.0  # it met the target
    # the complete version in the documentation: importing runs nothing, running it as a script runs it
    code = _example("docs/overview.md", "## Your own controller")
    imported = {"__name__": "mymod"}
    exec(compile(code, "overview.md", "exec"), imported)
    assert "result" not in imported and "JointSprings" in imported
    namespace: dict = {"__name__": "__main__"}
    exec(compile(code.replace("duration=20.0", "duration=2.0"), "overview.md", "exec"), namespace)
    assert namespace["result"].t[-1] == pytest.approx(2.0)


@pytest.mark.slow
def test_the_documentation_site_builds_without_a_warning_and_fetches_nothing(tmp_path):
    import subprocess
    import sys

    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    source = str(ROOT / "docs" / "site")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", source, str(tmp_path)],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    pages = list(tmp_path.rglob("*.html"))
    assert {"index.html", "tutorial.html", "controllers.html", "api.html"} <= {p.name for p in pages}
    assert "raise_for_status" in (tmp_path / "api.html").read_text()
    assert "target_twist" in (tmp_path / "controllers.html").read_text()  # every Measurement field
    remote = re.compile(r"""(?:src|href)=["']https?://|url\(\s*["']?https?://""")
    assert not [p.name for p in pages if remote.search(p.read_text())]
