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
