"""README and docs: short, the contract commands, links that resolve, no tracker numbers."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CHANGELOG = ROOT / "CHANGELOG.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
COMMANDS = (
    "pip install . && etsearch run scenarios/paper.yaml",
    'pip install ".[test]" && python -m pytest',
)
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
ISSUE = re.compile(r"\bissues?\s+\d+", re.IGNORECASE)
RELEASE = re.compile(r"^## \[\d+\.\d+\.\d+\] - \d{4}-\d{2}-\d{2}$", re.MULTILINE)


def relative_links(text: str) -> list[str]:
    """Return the link targets of Markdown text that point into the repository."""
    targets = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        targets.append(target.split("#", 1)[0])
    return targets


def test_readme_is_under_200_lines() -> None:
    assert len(README.read_text(encoding="utf-8").splitlines()) < 200


@pytest.mark.parametrize("command", COMMANDS)
def test_readme_has_the_contract_commands(command: str) -> None:
    assert command in README.read_text(encoding="utf-8")


VENV = "python3 -m venv .venv && . .venv/bin/activate"


def test_readme_install_states_the_floor_the_venv_and_the_system_packages() -> None:
    """A new user reads the venv, the Python floor and the EGL packages before command 1."""
    text = README.read_text(encoding="utf-8")
    before = text[: text.index(COMMANDS[0])]
    blocks = re.findall(r"```bash\n(.*?)```", text, re.DOTALL)
    first = next(k for k, block in enumerate(blocks) if COMMANDS[0] in block)
    assert first > 0 and VENV in blocks[first - 1] + blocks[first], "no venv line above command 1"
    floor = re.search(r'requires-python = ">=(\d+\.\d+)"', (ROOT / "pyproject.toml").read_text())
    assert floor is not None and f"Python ≥ {floor.group(1)}" in before
    for package in ("libegl1", "libgl1-mesa-dri", "mesa-libEGL", "mesa-dri-drivers", "DISPLAY"):
        assert package in before, package


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    lines = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert COMMANDS[1] in lines


@pytest.mark.parametrize("page", [README, *DOCS], ids=lambda p: p.name)
def test_relative_links_resolve(page: Path) -> None:
    missing = [
        target
        for target in relative_links(page.read_text(encoding="utf-8"))
        if not (page.parent / target).exists()
    ]
    assert missing == [], f"{page.name}: links to missing files {missing}"


@pytest.mark.parametrize("page", [README, CHANGELOG, *DOCS], ids=lambda p: p.name)
def test_no_tracker_issue_numbers(page: Path) -> None:
    hits = ISSUE.findall(page.read_text(encoding="utf-8"))
    assert hits == [], f"{page.name}: {hits}"


def test_changelog_has_unreleased_and_a_release() -> None:
    text = CHANGELOG.read_text(encoding="utf-8")
    assert "## [Unreleased]" in text
    assert RELEASE.search(text), "no '## [x.y.z] - YYYY-MM-DD' section"


def empty_fenced_blocks(text: str) -> list[int]:
    """Line numbers (1-based) of fenced code blocks that hold nothing: a doubled fence."""
    lines = text.splitlines()
    opens = [i for i, line in enumerate(lines) if line.startswith("```")]
    return [opens[k] + 1 for k in range(0, len(opens) - 1, 2) if opens[k + 1] == opens[k] + 1]


@pytest.mark.parametrize("page", [README, *DOCS], ids=lambda p: p.name)
def test_code_fences_pair_up(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    assert sum(line.startswith("```") for line in text.splitlines()) % 2 == 0
    assert empty_fenced_blocks(text) == []


def test_the_fence_check_sees_a_doubled_fence() -> None:
    assert empty_fenced_blocks("```bash\n```bash\nls\n```\n```\n") == [1, 4]
    assert empty_fenced_blocks("```bash\nls\n```\n") == []
