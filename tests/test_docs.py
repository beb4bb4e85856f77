"""The front door and the documentation: every relative link of the README and of docs/ resolves (the file,
and the heading an anchor names), the README's Quick start is what .ci/run runs, the requirements page is
the requirement table of requirements.py, and the examples page lists every example file."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from spacecapture.requirements import REQUIREMENTS

ROOT = Path(__file__).resolve().parents[1]
PAGES = [
    ROOT / "README.md",
    *sorted((ROOT / "docs").glob("*.md")),
    *sorted((ROOT / "docs" / "site").rglob("*.md")),
]
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)


def _slug(heading: str) -> str:
    """GitHub's (and MyST's) anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+?)\s*$", text, re.MULTILINE)}


def _links(page: Path) -> list[str]:
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    text = re.sub(r"`[^`\n]*`", "", text)  # code spans are not links
    return [m.group(1) for m in _LINK.finditer(text)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    broken = []
    for link in _links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", link):  # http:, https:, mailto: ...: not this repository's
            continue
        target, _, anchor = link.partition("#")
        path = (page.parent / target).resolve() if target else page
        if not path.exists():
            broken.append(f"{link}: no {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")
        elif anchor and path.suffix == ".md" and anchor not in _anchors(path):
            broken.append(f"{link}: no heading '{anchor}' in {path.name}")
    assert not broken, f"{page.name}: " + "; ".join(broken)


def test_the_link_check_finds_a_broken_link_and_anchor(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# Title\n\n[ok](#title) [no](#nowhere) [file](missing.md)\n")
    assert _links(page) == ["#title", "#nowhere", "missing.md"]
    assert (
        _anchors(page) == {"title"}
        and _slug("The paper's comparison, settled") == "the-papers-comparison-settled"
    )


def _quick_start() -> list[str]:
    """The README's Quick start block as .ci/run reads it (the same awk program)."""
    program = r"/^## Quick start/{f=1; next} f && /^```/{c++; if (c == 2) exit; next} f && c == 1 {print}"
    out = subprocess.run(
        ["awk", program, str(ROOT / "README.md")], capture_output=True, text=True, check=True
    )
    return out.stdout.splitlines()


def test_the_readme_is_a_front_door_and_its_commands_are_the_ones_ci_runs():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 150
    ci = (ROOT / ".ci" / "run").read_text()
    assert (
        "sed -n 1p" in ci and "sed -n 2p" in ci and 'bash -c "$test_cmd"' in ci and 'bash -c "$run_cmd"' in ci
    )
    run, test = _quick_start()[:2]
    assert run == "python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/spacecapture run"
    assert test == 'python3 -m venv .venv && .venv/bin/pip install ".[test]" && .venv/bin/python -m pytest'
    first_screen = "\n".join(readme.splitlines()[:45])  # the command and the result on the first screen
    assert "## Quick start" in first_screen and "all five met" in first_screen
    assert "(docs/" in readme.split("## What it found")[1]  # the next step: links into the documentation
    verdict = [line for line in readme.splitlines() if "<!-- verdict: realistic -->" in line]
    assert len(verdict) == 1 and verdict[0].startswith("| On a real spacecraft")


def test_the_requirements_page_is_the_requirement_table():
    page = (ROOT / "docs" / "requirements.md").read_text(encoding="utf-8")
    rows = [line for line in page.splitlines() if line.startswith("| (")]
    assert len(rows) == len(REQUIREMENTS)
    for row, req in zip(rows, REQUIREMENTS, strict=True):
        name, threshold, figure = (c.strip() for c in row.strip("|").split("|"))
        assert name == req.name and f"(`{req.field}`)" in threshold and req.display_unit in threshold
        assert figure.startswith(req.figure)
        section = " ".join(page.split(f"### {req.name}\n", 1)[1].split("###", 1)[0].split())
        assert f"Key: `{req.key}`." in section
        assert f"the paper (the combined strategy): {req.paper_text}." in section


def test_the_examples_page_lists_every_example_file():
    page = (ROOT / "docs" / "examples.md").read_text(encoding="utf-8")
    listed = re.findall(r"^\| \[([^\]]+)\]\(\.\./examples/\1\)", page, re.MULTILINE)
    assert sorted(listed) == sorted(p.name for p in (ROOT / "examples").iterdir() if p.is_file())
