"""The package layout: the direction of imports, a docstring on every package, errors in one place.

The rule is written down in ``docs/architecture.md``; :data:`ALLOWED` is the same rule as data.
Every ``etsearch.*`` import counts, including those inside functions and under ``TYPE_CHECKING``:
a lazy import is still a dependency.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
PACKAGE = SRC / "etsearch"

#: The base modules: each may import only the base modules named here.
BASE: dict[str, frozenset[str]] = {
    "errors": frozenset(),
    "_version": frozenset(),
    "choices": frozenset({"errors"}),
    "settings": frozenset({"errors"}),
    "assets": frozenset({"errors", "_version"}),
    "files": frozenset({"errors"}),
    "glenv": frozenset(),
    "cachefile": frozenset({"errors", "files"}),
    "stages": frozenset({"errors", "files"}),
    "threads": frozenset({"errors"}),
    "folder_lock": frozenset({"errors"}),
    "limits": frozenset({"errors"}),
    "plugins": frozenset({"errors", "choices"}),
}
_BASE = frozenset(BASE)

#: Subpackage -> the other parts of etsearch it may import (besides itself), lowest layer first.
ALLOWED: dict[str, frozenset[str]] = {
    "robot": _BASE,
    "dynamics": _BASE | {"robot"},
    "vision": _BASE,
    "config": _BASE | {"robot", "dynamics", "vision"},
    "search": _BASE | {"robot", "dynamics", "vision", "config"},
    "sim": _BASE | {"robot", "dynamics", "vision", "config", "search"},
    "experiments": _BASE | {"robot", "dynamics", "vision", "config", "search", "sim"},
    "env": _BASE | {"robot", "dynamics", "vision", "config", "search", "sim"},
    "viz": _BASE | {"robot", "dynamics", "vision", "config", "search", "sim", "experiments"},
    "bench": _BASE
    | {"robot", "dynamics", "vision", "config", "search", "sim", "experiments", "viz"},
}

#: Parts that may import anything: the public re-exports, ``python -m etsearch`` and the CLI.
ANYTHING = frozenset({"__init__", "__main__", "cli"})

#: The parts of etsearch that exist: a base module, a subpackage or the top level.
PARTS = frozenset(BASE) | frozenset(ALLOWED) | ANYTHING


@dataclass(frozen=True)
class Import:
    """One ``etsearch`` import of a module: where it is and which part of etsearch it names."""

    module: str  # dotted name of the importing module
    line: int
    target: str  # dotted name of the imported module, e.g. "etsearch.search.loop"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module a ``from ... import`` names, relative imports included."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _exists(dotted: str) -> bool:
    path = SRC.joinpath(*dotted.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imports_in(source: str, module: str, is_package: bool = False) -> list[Import]:
    """Every ``etsearch`` import in a module's source, anywhere (functions, ``TYPE_CHECKING``)."""
    found: list[Import] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [Import(module, node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            origin = _resolve(module, is_package, node)
            for alias in node.names:
                # ``from etsearch import errors`` imports the module etsearch.errors;
                # ``from etsearch import Scenario`` imports the package etsearch itself.
                sub = f"{origin}.{alias.name}"
                found.append(Import(module, node.lineno, sub if _exists(sub) else origin))
    return [i for i in found if i.target == "etsearch" or i.target.startswith("etsearch.")]


def imports_of(path: Path) -> list[Import]:
    """Every ``etsearch`` import of the module at ``path``."""
    source = path.read_text(encoding="utf-8")
    return imports_in(source, _module_name(path), path.name == "__init__.py")


def part_of(dotted: str) -> str:
    """The part of etsearch a dotted module name belongs to (``"search"``, ``"errors"``...)."""
    parts = dotted.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def violations(imports: list[Import]) -> list[str]:
    """One line per import that the direction of imports forbids."""
    bad: list[str] = []
    for imp in imports:
        source, target = part_of(imp.module), part_of(imp.target)
        if source in ANYTHING or source == target:
            continue
        allowed = BASE.get(source, ALLOWED.get(source, frozenset()))
        if target not in allowed:
            bad.append(
                f"{imp.module} (line {imp.line}) imports {imp.target}; "
                f"{source} may import only {', '.join(sorted(allowed)) or 'nothing'}"
            )
    return bad


def test_every_part_has_a_place_in_the_direction() -> None:
    unknown = {part_of(_module_name(p)) for p in _modules()} - PARTS
    assert not unknown, (
        f"{sorted(unknown)}: add them to the import direction in docs/architecture.md and to "
        "ALLOWED or BASE here"
    )


def test_imports_follow_the_direction() -> None:
    bad = [line for path in _modules() for line in violations(imports_of(path))]
    assert not bad, "imports against the direction (docs/architecture.md):\n" + "\n".join(bad)


def test_the_checker_sees_lazy_relative_and_type_checking_imports() -> None:
    probe = (
        "from typing import TYPE_CHECKING\n"
        "from etsearch.errors import ScenarioError\n"
        "if TYPE_CHECKING:\n"
        "    from etsearch.search.loop import SearchResult\n"
        "def f():\n"
        "    import etsearch.sim.cell\n"
        "    from .. import config\n"
        "    from etsearch import Scenario\n"
        "    from .fields import NoiseField\n"
    )
    found = imports_in(probe, "etsearch.vision.probe")
    assert [i.target for i in found] == [
        "etsearch.errors",
        "etsearch.search.loop",
        "etsearch.sim.cell",
        "etsearch.config",
        "etsearch",
        "etsearch.vision.fields",
    ]
    bad = violations(found)
    assert len(bad) == 4
    assert all(
        "vision may import only _version, assets, cachefile, choices, errors, files, folder_lock, "
        "glenv, limits" in b
        for b in bad
    )


@pytest.mark.parametrize(
    "init",
    sorted(PACKAGE.rglob("__init__.py")),
    ids=lambda p: str(p.parent.relative_to(SRC)),
)
def test_every_package_says_what_it_owns(init: Path) -> None:
    doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8")))
    assert doc and len(doc.split()) >= 12, f"{init.relative_to(REPO)} needs a docstring paragraph"


def test_every_subpackage_is_in_the_architecture_doc() -> None:
    text = (REPO / "docs" / "architecture.md").read_text(encoding="utf-8")
    for init in sorted(PACKAGE.glob("*/__init__.py")):
        assert f"{init.parent.name}/" in text, f"docs/architecture.md lacks {init.parent.name}/"


def test_exception_classes_live_in_errors_py() -> None:
    elsewhere = []
    for path in _modules():
        if path == PACKAGE / "errors.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef):
                bases = [ast.unparse(b) for b in node.bases]
                if any(b.endswith(("Error", "Exception", "Warning")) for b in bases):
                    elsewhere.append(f"{path.relative_to(REPO)}:{node.lineno}: {node.name}")
    assert not elsewhere, "exception classes belong in src/etsearch/errors.py:\n" + "\n".join(
        elsewhere
    )
